"""``vida synth`` as a function: posterior draws of a phenomenon -> trajectories and clips of a synthetic scene."""
from __future__ import annotations

import contextlib
import platform
from pathlib import Path

import numpy as np

from .. import __version__
from .._errors import VidaInputError
from ..batch import Failure, Task, check_executor_args, connect_dask, describe, run_tasks
from .._io import atomic_path, staged_output_dir, write_json_atomic, write_text_atomic
from .._progress import progress_bar
from .._outputs import check_output_folder
from ._card import load_scene_card
from ._check import fig10_check, plot_fig10
from ._fit import read_fit, select_draws
from .scenes import SCENES, Drive

_VAR = {"wind": "wind_speed", "waves": "eta"}


def _probe_video(path, fit, fps):
    """Open ``--video`` and check it covers the fit's frames at the fit's rate; returns (w, h, fps, offset, count)."""
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    path = Path(path)
    if not path.is_file():
        raise VidaInputError(f"--video: '{path}' not found")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise VidaInputError(f"--video: '{path}' cannot be decoded by OpenCV")
        v_fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    finally:
        cap.release()
    if not (v_fps > 0 and w > 0 and h > 0):
        raise VidaInputError(f"--video: '{path}' reports no frame rate or size")
    if abs(v_fps - fit.fps) > 1e-3 * fit.fps:
        raise VidaInputError(f"--video: '{path}' runs at {v_fps:.4g} fps but the fit is at {fit.fps:.4g} fps; give the video the fit was tracked from")
    if fps is not None and abs(fps - v_fps) > 1e-3 * v_fps:
        raise VidaInputError(f"--fps {fps:g} differs from the video's {v_fps:.4g} fps; leave --fps out with --video")
    offset = int(round(fit.t_start * v_fps))
    if count > 0 and offset + fit.n > count:
        raise VidaInputError(
            f"--video: '{path}' has {count} frames but the fit covers frames {offset}..{offset + fit.n - 1} "
            f"({fit.n} samples from t = {fit.t_start:g} s); give the video the fit was tracked from"
        )
    return w, h, v_fps, offset, count


def _frames(video, offset, n, size, background):
    """Yield ``n`` BGR frames: the video's from ``offset`` on (streamed), or a plain background."""
    if video is None:
        w, h = size
        plain = np.empty((h, w, 3), dtype=np.uint8)
        plain[:] = background
        for _ in range(n):
            yield plain.copy()
        return
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    cap = cv2.VideoCapture(str(video))
    try:
        for i in range(offset + n):
            ok, frame = cap.read()
            if not ok:
                raise VidaInputError(f"--video: '{video}' ended after {i} frames; the fit needs {offset + n}")
            if i >= offset:
                yield frame
    finally:
        cap.release()


def write_trajectories(path, traj: dict, scene, t_abs, idx, attrs) -> None:
    """``trajectories.nc``: every variable (draw, frame[, object]) with units, engine h5netcdf."""
    import xarray as xr

    odim = scene.objects or "particle"
    data = {}
    for name, v in traj.items():
        dims = ("draw", "frame", odim) if v.per_object else ("draw", "frame")
        data[name] = (dims, v.values, {"units": v.units, "long_name": v.doc})
    ds = xr.Dataset(
        data,
        coords={"t": (("frame",), t_abs, {"units": "s"}), "draw": np.arange(len(idx)),
                "phenomenon_draw": (("draw",), np.asarray(idx), {"long_name": "index into phenomenon.nc draws"})},
        attrs=attrs,
    )
    with atomic_path(path) as tmp:
        ds.to_netcdf(str(tmp), engine="h5netcdf")


def draw_csv(traj: dict, scene, t_abs, d: int) -> str:
    """One draw's trajectory as CSV text: ``t`` then ``<var><i>`` per object for the scene's ``csv_vars``."""
    cols, names = [np.asarray(t_abs)], ["t"]
    for name in scene.csv_vars:
        v = traj[name].values[d]
        for i in range(v.shape[1]):
            cols.append(v[:, i])
            names.append(f"{name}{i}")
    for name, v in traj.items():
        if not v.per_object:
            cols.append(v.values[d])
            names.append(name)
    table = np.column_stack(cols)
    body = "\n".join(",".join(f"{x:.7g}" for x in row) for row in table)
    return ",".join(names) + "\n" + body + "\n"


def _render(stage: Path, scene, traj, frames, n_frames, fps, size, alpha, label, idx, progress, clips=None, ensemble=True):
    """Write ``draw_<d>.mp4`` for the draws ``clips`` (default all) and, with ``ensemble``, ``ensemble.mp4``.

    One pass over the frames; each draw's clip and the ensemble are drawn the same way whichever
    of them one call writes, so clips rendered apart (:func:`render_part`) equal those of one call.
    """
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    n_draws = len(idx)
    clips = list(range(n_draws)) if clips is None else list(clips)
    names = [f"draw_{k}.mp4" for k in clips] + (["ensemble.mp4"] if ensemble else [])
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(atomic_path(stage / nm)) for nm in names]
        writers = []
        try:
            for tmp in tmps:
                wr = cv2.VideoWriter(str(tmp), fourcc, float(fps), size)
                if not wr.isOpened():
                    raise VidaInputError("OpenCV cannot open an MP4 ('mp4v') writer here; check the OpenCV build")
                writers.append(wr)
            font = cv2.FONT_HERSHEY_SIMPLEX
            for f, base in enumerate(progress_bar(frames, total=n_frames, desc=f"vida synth {scene.name}", unit="frame",
                                                  enabled=progress)):
                for w, d in enumerate(clips):
                    img = base.copy()
                    scene.draw(img, traj, d, f)
                    if label:
                        cv2.putText(img, f"draw {d} (posterior #{idx[d]})", (8, 18), font, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
                    writers[w].write(img)
                if not ensemble:
                    continue
                ens = base.copy()
                for d in range(n_draws):
                    layer = ens.copy()
                    scene.draw(layer, traj, d, f)
                    cv2.addWeighted(layer, alpha, ens, 1 - alpha, 0, dst=ens)
                if label:
                    cv2.putText(ens, f"ensemble of {n_draws} draws", (8, 18), font, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
                writers[-1].write(ens)
        finally:
            for wr in writers:
                wr.release()
    return names


#: Draws per rendering task when the clips are rendered on an executor (``--jobs N`` / ``--dask``).
DRAWS_PER_TASK = 8


def render_part(stage, scene, traj, video, offset, n_frames, fps, size, background, alpha, label, idx, clips, ensemble):
    """One rendering task of a parallel ``vida synth``: the clips of the draws ``clips`` (and the ensemble).

    Module-level so the executor can send it to a worker; it reads the frames itself (the
    video from ``offset``, or the plain background) and writes into the shared ``stage``.
    """
    frames = _frames(video, offset, n_frames, size, background)
    return _render(Path(stage), scene, traj, frames, n_frames, fps, size, alpha, label, idx, False,
                   clips=clips, ensemble=ensemble)


def _render_batch(stage, scene, traj, video, offset, n_frames, fps, size, background, alpha, label, idx, progress,
                  jobs, client):
    """Every clip: in one pass here (``jobs == 1``, no client), else as tasks on the batch executor.

    The tasks are the ensemble (every draw drawn over each frame: the longest, so first) and
    chunks of :data:`DRAWS_PER_TASK` draws' own clips; the files are the serial run's.
    """
    n_draws = len(idx)
    if client is None and jobs == 1:
        frames = _frames(video, offset, n_frames, size, background)
        return _render(stage, scene, traj, frames, n_frames, fps, size, alpha, label, idx, progress)
    chunks = [list(range(a, min(a + DRAWS_PER_TASK, n_draws))) for a in range(0, n_draws, DRAWS_PER_TASK)]
    parts = [([], True)] + [(c, False) for c in chunks]
    tasks = [Task(k, None, (str(stage), scene, traj, None if video is None else str(video), offset, n_frames, fps, size,
                            background, alpha, label, idx, clips, ens)) for k, (clips, ens) in enumerate(parts)]
    bar = progress_bar(None, total=len(tasks), desc=f"vida synth {scene.name}", unit="task", enabled=progress)
    try:
        for task, outcome in run_tasks(render_part, tasks, jobs=jobs, client=client, key_prefix=f"vida-synth-{stage.name}"):
            if isinstance(outcome, Failure):
                raise RuntimeError(f"rendering task {task.index} failed:\n{outcome.error}")
            bar.update(1)
    finally:
        bar.close()
    return [f"draw_{k}.mp4" for k in range(n_draws)] + ["ensemble.mp4"]


def _spread(traj, scene) -> dict:
    """Spread across draws of the scene's primary variable: per object, the median over frames of the sd across draws."""
    v = traj[scene.primary]
    sd = np.std(np.asarray(v.values, dtype=float), axis=0, ddof=1) if v.values.shape[0] > 1 else np.zeros(v.values.shape[1:])
    return {"variable": scene.primary, "units": v.units,
            "sd_across_draws_median_over_frames": np.median(sd, axis=0).tolist(),
            "sd_across_draws_max_over_frames": np.max(sd, axis=0).tolist()}


def _usd_provenance(summary: dict, fit) -> dict:
    """What a USD stage records of where its batch came from (``customLayerData["vida_bayes"]``)."""
    inp = fit.summary.get("input", {})
    return {"command": summary["provenance"]["command"], "vida_bayes": __version__, "fit_dir": summary["fit_dir"],
            "input_path": inp.get("path"), "input_sha256": inp.get("sha256"),
            "card": fit.summary.get("model", {}).get("card"), "fit_seed": fit.summary.get("seed"),
            "scene": summary["scene"], "seed": summary["seed"], "phenomenon": summary["phenomenon"],
            "phenomenon_draws": summary["phenomenon_draws"], "fps": summary["fps"], "t_start": summary["t_start"],
            "scene_card": summary["scene_card"].get("path")}


def synthesize(fit_dir, out, *, scene: str = "shrub", draws: int = 20, scene_card=None, video=None, seed: int = 0,
               fps: float | None = None, progress: bool = False, command=None, usd: bool = False,
               jobs: int | None = None, dask: str | None = None, client=None) -> dict:
    """Drive a synthetic scene with posterior draws of a fit's phenomenon and write the batch.

    Parameters
    ----------
    fit_dir : path
        Fit folder with a wind (shrub, snow) or wave (boats) phenomenon.
    out : path
        Folder to write: ``trajectories.nc``, ``draw_<k>.csv``, ``draw_<k>.mp4``,
        ``ensemble.mp4``, ``synth_summary.json`` (and ``fig10_check.png`` for wind).
    scene : {"shrub", "snow", "boats"}
    draws : int
        Posterior draws to animate (at most the number in ``phenomenon.nc``).
    scene_card : path, optional
        TOML over the defaults in ``models/scenes/<scene>.toml``.
    video : path, optional
        Source video to composite over (the one the fit was tracked from).
    seed : int
        Chooses the draws and the scene's own randomness; same seed, same output.
    fps : float, optional
        Output frame rate without ``--video`` (default the fit's).
    usd : bool
        Also write the batch as a USD stage, ``<scene>.usdc``: one variant
        per draw plus ``ensemble`` (:mod:`vida_bayes.synthesis.usd`).  Needs
        ``usd-core``; checked before any work.
    jobs, dask, client
        Render the clips on ``jobs`` local processes or a Dask cluster (an address, or a
        ``dask.distributed.Client``) through :mod:`vida_bayes.batch`; by default in this process.
        The trajectories are simulated here either way and the files are the same whatever the
        executor (the workers must share the output's file system).

    Returns
    -------
    dict
        The contents of ``synth_summary.json``.
    """
    if scene not in SCENES:
        raise VidaInputError(f"--scene: unknown scene {scene!r}; choose one of {', '.join(SCENES)}")
    cls = SCENES[scene]
    if usd:
        from .usd import require_pxr

        require_pxr()  # fail before any work when usd-core is missing
    check_output_folder(out, inputs=[fit_dir, scene_card, video])  # out is replaced whole: never over an input
    check_executor_args(jobs, dask, client)
    card = load_scene_card(cls, scene_card)
    fit = read_fit(fit_dir, cls.needs)
    idx = select_draws(fit.n_draws, int(draws), seed)
    if fps is not None and not fps > 0:
        raise VidaInputError(f"--fps must be > 0, got {fps:g}")
    if video is not None:
        w, h, fps_out, offset, _ = _probe_video(video, fit, fps)
    else:
        w, h, offset = card["render"]["width"], card["render"]["height"], 0
        fps_out = float(fps) if fps is not None else fit.fps
    n_frames = fit.n if video is not None else int(round(fit.n * fit.dt * fps_out))
    t_frames = np.arange(n_frames) / fps_out
    ph = fit.phenomenon
    attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in ph.attrs.items()}
    obj = cls(card)
    drive = Drive(series=np.asarray(ph[_VAR[fit.kind]].values, dtype=float)[idx], dt=fit.dt, attrs=attrs,
                  t_frames=t_frames, width=w, height=h, rng=np.random.default_rng([int(seed), 12]))
    traj = obj.simulate(drive)
    t_abs = fit.t_start + t_frames
    check = fig10_check(fit, idx) if fit.kind == "wind" else {"available": False, "reason": "the Fig. 10 check is for wind fits"}
    warnings = []
    if check.get("available") and check["correlation"] < 0.8:
        clip = check.get("fraction_force_below_zero")
        warnings.append(
            f"Fig. 10 check: the observed tree re-driven by its posterior wind correlates only {check['correlation']:.2f} "
            "with its observed motion"
            + (f"; {100 * clip:.0f}% of the force samples are negative, which V = sqrt(max(u, 0)/kappa) cannot represent "
               "(check the fit's rest position / mean force and its convergence)" if clip and clip > 0.05 else "")
        )
    summary = {
        "tool": "vida_bayes",
        "scene": scene,
        "fit_dir": str(Path(fit_dir)),
        "phenomenon": fit.kind,
        "seed": int(seed),
        "n_draws": int(len(idx)),
        "phenomenon_draws": idx.tolist(),
        "fps": fps_out,
        "n_frames": int(n_frames),
        "frame_size": [int(w), int(h)],
        "t_start": fit.t_start,
        "video": {"path": str(video), "first_frame": offset} if video is not None else None,
        "scene_card": {k: v for k, v in card.items()},
        "spread": _spread(traj, obj),
        "fig10_check": {k: v for k, v in check.items() if k != "_series"},
        "warnings": warnings,
        "files": {},
        "provenance": {"command": " ".join(command) if command else None, "vida_bayes": __version__,
                       "python": platform.python_version(), "numpy": np.__version__},
    }
    label = card["render"]["label"]
    background = tuple(int(c) for c in card["render"]["background"][::-1])
    with staged_output_dir(out) as stage:
        nc_attrs = {"scene": scene, "seed": int(seed), "fit_dir": str(Path(fit_dir)), "phenomenon": fit.kind,
                    "fps": fps_out, "tool": "vida_bayes"}
        write_trajectories(stage / "trajectories.nc", traj, obj, t_abs, idx, nc_attrs)
        if usd:
            from .usd import write_batch

            write_batch(stage / f"{scene}.usdc", obj, traj, idx, fit.t_start, fps_out, _usd_provenance(summary, fit))
        csvs = []
        for d in range(len(idx)):
            write_text_atomic(stage / f"draw_{d}.csv", draw_csv(traj, obj, t_abs, d))
            csvs.append(f"draw_{d}.csv")
        own_client = dask is not None
        if own_client:
            client = connect_dask(dask)
        try:
            clips = _render_batch(stage, obj, traj, video, offset, n_frames, fps_out, (w, h), background,
                                  card["render"]["ensemble_alpha"], label, idx, progress, jobs or 1, client)
        finally:
            if own_client:
                client.close()
        summary["provenance"]["executor"] = describe(jobs or 1, client)
        summary["files"] = {"trajectories": "trajectories.nc", "csv": csvs, "clips": clips}
        if usd:
            summary["files"]["usd"] = f"{scene}.usdc"
        if check.get("available"):
            plot_fig10(check, stage / "fig10_check.png", fit.summary.get("model", {}).get("signal_units", "px"))
            summary["files"]["fig10_check"] = "fig10_check.png"
        write_json_atomic(stage / "synth_summary.json", summary)
    return summary
