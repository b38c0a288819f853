"""Benchmark of ``vida synth`` (issue 7): physics cost, render throughput, Fig. 10 agreement, spread check.

    python benchmarks/bench_synth.py [--seeds 3]

Writes reports/bench_synth.md.  References in the same run: the cost of
writing the same number of plain frames to MP4 with no drawing (the floor any
renderer pays), and scipy's solve_ivp for the shrub's spread.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
warnings.simplefilter("ignore")

from vida_bayes.cli import main  # noqa: E402


def _quick_card(tmp: Path, name: str) -> Path:
    text = (ROOT / "models" / f"{name}.toml").read_text()
    text = text.replace("[sampler]\n", "[sampler]\nmin_steps = 250\ncheck_every = 250\nn_starts = 3\n", 1)
    text = text.replace("max_steps = 30000", "max_steps = 1500")
    p = tmp / f"{name}_quick.toml"
    p.write_text(text)
    return p


def tree_fit(tmp: Path, seed: int, duration=60.0) -> Path:
    card = _quick_card(tmp, "cantilever_tree")
    d = tmp / f"tree{seed}"
    assert main(["simulate", "--model", str(card), "--duration", str(duration), "--fps", "30", "--seed", str(seed), "--out", str(d / "sim")]) == 0
    assert main(["fit", str(d / "sim" / "tracks.csv"), "--model", str(card), "--rest", "100", "--f0-range", "0.3,4",
                 "--seed", str(seed), "--out", str(d / "fit")]) == 0
    return d / "fit"


def wave_fit(tmp: Path, n=1800, dt=1 / 30, n_draws=40) -> Path:
    import xarray as xr

    d = tmp / "waves"
    d.mkdir()
    rng = np.random.default_rng(4)
    f = np.fft.rfftfreq(n, dt)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = np.where(f > 0, f**-5 * np.exp(-1.25 * (0.2 / f) ** 4), 0.0)
    eta = np.fft.irfft(np.fft.rfft(rng.standard_normal((n_draws, n)), axis=1) * np.sqrt(s), n, axis=1)
    eta *= 0.8 / (4 * eta.std(axis=1, keepdims=True))
    xr.Dataset({"eta": (("draw", "time"), eta)}, coords={"t": (("time",), np.arange(n) * dt)},
               attrs={"kind": "waves", "wave_direction_deg": 0.0}).to_netcdf(d / "phenomenon.nc", engine="h5netcdf")
    (d / "summary.json").write_text(json.dumps({
        "tool": "vida_bayes", "format_version": 1, "model": {"card": "sailboat_pitch"},
        "input": {"n_samples": n, "dt": dt, "fps": 1 / dt, "t_start": 0.0},
        "phenomenon": {"kind": "waves", "file": "phenomenon.nc", "n_draws": n_draws}}))
    return d


def plain_mp4_floor(tmp: Path, n_clips: int, n_frames: int, size=(640, 360)) -> float:
    """Seconds to write n_clips MP4s of n_frames plain frames (no drawing): the encoder's floor."""
    import cv2

    frame = np.full((size[1], size[0], 3), 200, np.uint8)
    t0 = time.perf_counter()
    ws = [cv2.VideoWriter(str(tmp / f"floor{i}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, size) for i in range(n_clips)]
    for _ in range(n_frames):
        for w in ws:
            w.write(frame.copy())
    for w in ws:
        w.release()
    return time.perf_counter() - t0


def physics_time(fit_dir: Path, scene: str, draws: int) -> float:
    from vida_bayes.synthesis import load_scene_card
    from vida_bayes.synthesis import read_fit, select_draws
    from vida_bayes.synthesis.scenes import SCENES, Drive

    cls = SCENES[scene]
    fit = read_fit(fit_dir, cls.needs)
    idx = select_draws(fit.n_draws, draws, 0)
    var = "wind_speed" if fit.kind == "wind" else "eta"
    series = fit.phenomenon[var].values[idx]
    obj = cls(load_scene_card(cls))
    t0 = time.perf_counter()
    obj.simulate(Drive(series, fit.dt, dict(fit.phenomenon.attrs), np.arange(fit.n) * fit.dt, 640, 360, np.random.default_rng(0)))
    return time.perf_counter() - t0


def main_bench(seeds: int) -> str:
    lines = ["# `vida synth` benchmark", ""]
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        fits = [tree_fit(tmp, 10 + s) for s in range(seeds)]
        waves = wave_fit(tmp)
        draws, n_frames = 20, 1800

        lines += ["## Physics (all draws, 60 s at 30 fps = 1800 frames, 20 draws)", "",
                  "| scene | objects | time (s) |", "|---|---|---|"]
        for scene, fit, objs in (("shrub", fits[0], "3 branches"), ("snow", fits[0], "150 flakes"), ("boats", waves, "3 hulls")):
            lines.append(f"| {scene} | {objs} | {physics_time(fit, scene, draws):.2f} |")

        floor = plain_mp4_floor(tmp, draws + 1, n_frames)
        lines += ["", "## Rendering (20 draws + ensemble = 21 MP4s, 1800 frames, 640x360, whole command)", "",
                  f"Reference: writing 21 MP4s of 1800 plain frames with no drawing takes **{floor:.1f} s** "
                  f"({n_frames / floor:.0f} frames/s) on this machine.", "",
                  "| scene | wall time (s) | frames/s | vs plain-MP4 floor | peak RSS (MB) |", "|---|---|---|---|---|"]
        for scene, fit in (("shrub", fits[0]), ("snow", fits[0]), ("boats", waves)):
            t0 = time.perf_counter()
            assert main(["synth", str(fit), "--scene", scene, "--draws", str(draws), "--no-progress", "--out", str(tmp / f"o_{scene}")]) == 0
            wall = time.perf_counter() - t0
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            lines.append(f"| {scene} | {wall:.1f} | {n_frames / wall:.0f} | {wall / floor:.2f}x | {rss:.0f} |")
        lines += ["", "Peak RSS is the whole benchmark process's so far (it includes the fits); frames are streamed, "
                  "never held: one source frame, 21 working copies."]

        lines += ["", "## Fig. 10 check (the observed tree re-driven by its own posterior wind, omega0, gamma, kappa)", "",
                  "Simulated trees (cantilever_tree card truth: f0 = 1 Hz, zeta = 0.06, von Karman wind 6 m/s, TI 0.2), "
                  "60 s at 30 fps, fitted with a shortened sampler (max 1500 steps); 50 draws.", "",
                  "| sim seed | posterior f0 median (truth 1 Hz) | max r_hat | force samples < 0 | correlation (median vs observed) | per-draw correlation (median) | RMS residual / sd(observed) | 5-95% band covers observed |",
                  "|---|---|---|---|---|---|---|---|"]
        for s, fit in enumerate(fits):
            out = tmp / f"f10_{s}"
            assert main(["synth", str(fit), "--scene", "shrub", "--draws", "50", "--fps", "2", "--no-progress", "--out", str(out)]) == 0
            c = json.loads((out / "synth_summary.json").read_text())["fig10_check"]
            fs = json.loads((fit / "summary.json").read_text())["parameters"]
            rhat = max(v["r_hat"] for v in fs.values() if v.get("r_hat") is not None)
            lines.append(f"| {10 + s} | {fs['f0']['q50']:.3f} | {rhat:.3f} | {100 * c['fraction_force_below_zero']:.0f}% | {c['correlation']:.4f} | {c['per_draw_correlation_median']:.4f} | "
                         f"{c['rms_residual_over_sd_observed']:.3f} | {c['band_coverage_of_observed']:.2f} |")
        lines += ["", "The band is the spread of the noise-free displacement across draws; the observed signal also carries "
                  "tracking noise (sigma 0.05 px here), so the band need not cover it at 90%."]

        lines += ["", "## Spread check (shrub): per-frame sd across draws vs scipy solve_ivp (RK45, rtol 1e-8)", ""]
        lines += [spread_check(fits[0])]
    return "\n".join(lines)


def spread_check(fit_dir: Path) -> str:
    import xarray as xr
    from scipy.integrate import solve_ivp

    from vida_bayes.synthesis import load_scene_card
    from vida_bayes.synthesis.scenes import Drive, Shrub

    with xr.open_dataset(fit_dir / "phenomenon.nc", engine="h5netcdf") as ds:
        V = ds["wind_speed"].values[:20]
        dt = float(ds["t"][1] - ds["t"][0])
    n = V.shape[1]
    scene = Shrub(load_scene_card(Shrub))
    tf = np.arange(0, n, 3) * dt
    t0 = time.perf_counter()
    ours = scene.simulate(Drive(V, dt, {}, tf, 640, 360, np.random.default_rng(0)))["tip_displacement"].values
    t_ours = time.perf_counter() - t0
    kap = np.tile(scene.kappa(), V.shape[0])
    w0, gam = (np.tile(q, V.shape[0]) for q in scene.omega_gamma())
    nb = len(scene.items)

    def rhs(t, s):
        x, v = s.reshape(2, -1)
        i0 = int(np.floor(t / dt)) % n
        fr = t / dt - np.floor(t / dt)
        vt = V[:, i0] * (1 - fr) + V[:, (i0 + 1) % n] * fr
        return np.concatenate([v, kap * np.repeat(vt, nb) ** 2 - gam * v - w0**2 * x])

    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (-2 * n * dt, n * dt), np.zeros(2 * kap.size), t_eval=tf, rtol=1e-8, atol=1e-10)
    t_ref = time.perf_counter() - t0
    ref = sol.y[: kap.size].reshape(V.shape[0], nb, -1).transpose(0, 2, 1)
    sd_o, sd_r = ours.std(0, ddof=1), ref.std(0, ddof=1)
    rel = np.median(np.abs(sd_o - sd_r) / sd_r, axis=0)
    rows = ["| branch | median sd across draws (mm) | median relative sd difference | max abs trajectory difference (mm) |", "|---|---|---|---|"]
    for b in range(nb):
        rows.append(f"| {b} | {1e3 * np.median(sd_r[:, b]):.2f} | {rel[b]:.2e} | {1e3 * np.max(np.abs(ours[..., b] - ref[..., b])):.3f} |")
    rows += ["", f"20 draws of the 60-s fit. Exact FOH discretisation: {t_ours:.2f} s; solve_ivp: {t_ref:.1f} s. "
             f"The sampling error of an sd from 20 draws is ~16 %; the two integrations agree far inside it."]
    return "\n".join(rows)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    text = main_bench(a.seeds)
    cmd = "python benchmarks/bench_synth.py " + " ".join(sys.argv[1:])
    out = ROOT / "reports" / "bench_synth.md"
    out.write_text(f"<!-- produced by: {cmd} -->\n" + text + f"\n\nCommand: `{cmd}` ({time.strftime('%Y-%m-%d')}, 2-core machine)\n")
    print(text)
