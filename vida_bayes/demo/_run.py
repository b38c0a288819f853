"""``run_demo``: the whole pipeline on two rendered videos with known truth, each stage timed."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..cards import load_card
from ..fit import fit_tracks
from ..report import make_report
from ..synthesis import synthesize
from ..track import track_video
from ._render import render_boat, render_tree
from ._truth import format_table, truth_table

#: Tree record (the card's prior on f0 starts at 0.2 Hz: 8 cycles need >= 40 s).
TREE_DURATION, TREE_FPS = 60.0, 30.0
#: Boat record (prior from 0.125 Hz: 8 cycles need >= 64 s); 10 fps keeps N = 1200.
BOAT_DURATION, BOAT_FPS = 120.0, 10.0
#: Heave of the rendered boat, px per metre of wave elevation.
HEAVE_PX_PER_M = 8.0
TREE_PATCH, BOAT_PATCH = 41, 31



class _Stages:
    """``with stages("name"):`` times a stage (wall seconds into ``times``) and logs its start and end."""

    def __init__(self, log):
        self.times = {}
        self.log = log

    def __call__(self, name):
        stages = self

        class _T:
            def __enter__(self):
                self.t0 = time.perf_counter()
                stages.log(f"[{name}] ...")

            def __exit__(self, *exc):
                dt = time.perf_counter() - self.t0
                stages.times[name] = dt
                if exc[0] is None:
                    stages.log(f"[{name}] done in {dt:.1f} s")

        return _T()


def run_demo(out="demo_output", seed: int = 0, progress: bool = False, command=None, draws: int = 8,
             log=print) -> dict:
    """Run the whole demo into ``out``; returns ``{"rows", "times", "paths", "summaries"}``."""
    out = Path(out)
    tree_dir, boat_dir = out / "tree", out / "boat"
    tree_dir.mkdir(parents=True, exist_ok=True)
    boat_dir.mkdir(parents=True, exist_ok=True)
    stage = _Stages(log)
    t_all = time.perf_counter()
    paths = {}

    with stage("truth"):
        tree_card = load_card("cantilever_tree")
        tree_rec = tree_card.phenomenon.simulate(tree_card, TREE_DURATION, TREE_FPS, np.random.default_rng([seed, 1]))
        boat_card = load_card("sailboat_pitch")
        boat_rec = boat_card.phenomenon.simulate(boat_card, BOAT_DURATION, BOAT_FPS, np.random.default_rng([seed, 2]))
        x_rest = tree_rec.params["x_rest"]
        _write_truth(tree_dir / "truth.json", tree_rec, {"wind_speed": tree_rec.extra["wind_speed"]})
        _write_truth(boat_dir / "truth.json", boat_rec, {"eta": boat_rec.extra["eta"]})

    with stage("render tree"):
        paths["tree_video"] = tree_dir / "tree.avi"
        tip = render_tree(paths["tree_video"], tree_rec.x - x_rest, fps=TREE_FPS, seed=seed + 10)
        tree_rest_img = float(tip[0, 0] - (tree_rec.x[0] - x_rest))  # the tip's image x at zero deflection
    with stage("render boat"):
        paths["boat_video"] = boat_dir / "boat.avi"
        top, base, _ = render_boat(paths["boat_video"], boat_rec.x, HEAVE_PX_PER_M * boat_rec.extra["eta"],
                                   fps=BOAT_FPS, seed=seed + 20)

    with stage("track tree"):
        paths["tree_tracks"] = tree_dir / "tracks.csv"
        tr = track_video(paths["tree_video"], [tuple(tip[0])], patch=TREE_PATCH, out=paths["tree_tracks"], progress=progress)
        tree_track_rms = float(np.sqrt(np.nanmean((tr.x[:, 0] - tip[:, 0]) ** 2)))
    with stage("track boat"):
        paths["boat_tracks"] = boat_dir / "tracks.csv"
        tb = track_video(paths["boat_video"], [tuple(top[0]), tuple(base[0])], patch=BOAT_PATCH, out=paths["boat_tracks"],
                         progress=progress)
        boat_track_rms = float(np.sqrt(np.nanmean((tb.angle - boat_rec.x) ** 2)))

    with stage("fit tree"):
        paths["tree_fit"] = tree_dir / "fit"
        _, tree_sum = fit_tracks(paths["tree_tracks"], paths["tree_fit"], card=tree_card, rest=f"{tree_rest_img:.4f},0.5",
                                 seed=seed, progress=progress, command=command)
    with stage("fit boat"):
        paths["boat_fit"] = boat_dir / "fit"
        _, boat_sum = fit_tracks(paths["boat_tracks"], paths["boat_fit"], card=boat_card, signal="angle", seed=seed,
                                 progress=progress, command=command)

    with stage("reports"):
        paths["tree_report"] = make_report(paths["tree_fit"], tree_dir / "report", command=command)
        paths["boat_report"] = make_report(paths["boat_fit"], boat_dir / "report", command=command)

    synth_sums = {}
    for name, fitdir, video, scene in (("shrub", paths["tree_fit"], paths["tree_video"], "shrub"),
                                       ("snow", paths["tree_fit"], paths["tree_video"], "snow"),
                                       ("boats", paths["boat_fit"], paths["boat_video"], "boats")):
        with stage(f"synth {name}"):
            d = (tree_dir if scene != "boats" else boat_dir) / f"synth_{name}"
            synth_sums[name] = synthesize(fitdir, d, scene=scene, draws=draws, video=video, seed=seed,
                                          progress=progress, command=command)
            paths[f"synth_{name}"] = d
            _still(d / "ensemble.mp4", d / "ensemble_still.png", 0.5)

    rows = truth_table(tree_rec, tree_sum, boat_rec, boat_sum, 1.0 / BOAT_FPS)
    total = time.perf_counter() - t_all
    result = {
        "rows": rows,
        "times": {**stage.times, "total": total},
        "paths": {k: str(v) for k, v in paths.items()},
        "tracking": {"tree_tip_x_rms_px": tree_track_rms, "boat_angle_rms_rad": boat_track_rms,
                     "tree_rest_px": tree_rest_img},
        "warnings": {"tree_fit": tree_sum.get("warnings", []), "boat_fit": boat_sum.get("warnings", []),
                     **{f"synth_{k}": v.get("warnings", []) for k, v in synth_sums.items()}},
        "sampler": {"tree": tree_sum.get("sampler"), "boat": boat_sum.get("sampler")},
        "seed": seed,
        "draws": draws,
    }
    (out / "demo_summary.json").write_text(json.dumps(result, indent=2, default=float), encoding="utf-8")
    (out / "truth_vs_posterior.txt").write_text(format_table(rows) + "\n", encoding="utf-8")
    result["summaries"] = {"tree": tree_sum, "boat": boat_sum, **synth_sums}
    return result


def _write_truth(path: Path, rec, series: dict) -> None:
    data = {"parameters": {k: float(v) for k, v in rec.params.items()},
            "t": np.asarray(rec.t).tolist(), "x": np.asarray(rec.x).tolist(),
            **{k: np.asarray(v).tolist() for k, v in series.items()}}
    path.write_text(json.dumps(data), encoding="utf-8")


def _still(video: Path, png: Path, where: float) -> None:
    """Save the frame at fraction ``where`` of ``video`` as a PNG (a look without a video player)."""
    import cv2  # heavy: imported only when the still is taken

    cap = cv2.VideoCapture(str(video))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        cap.set(cv2.CAP_PROP_POS_FRAMES, max(0, int(n * where)))
        ok, frame = cap.read()
    finally:
        cap.release()
    if ok:
        cv2.imwrite(str(png), frame)
