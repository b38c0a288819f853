"""``vida synth``: outputs, physics against independent references, the Fig. 10 check, seeds, bad inputs.

The wind fit is the real pipeline (``vida simulate`` + ``vida fit`` with the
cantilever_tree card, shortened sampler); the wave fit is fabricated (a
Pierson–Moskowitz sea, per-draw height spread) so the boat physics can be
checked against a frequency-domain reference without a long fit.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vida_bayes.cli import main

ROOT = Path(__file__).resolve().parents[1]
SMALL = "[render]\nwidth = 160\nheight = 96\n"


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _quick(card: str, tmp: Path) -> Path:
    text = (ROOT / "models" / f"{card}.toml").read_text()
    text = text.replace("[sampler]\n", "[sampler]\nmin_steps = 250\ncheck_every = 250\nn_starts = 3\n", 1)
    text = text.replace("max_steps = 30000", "max_steps = 750")
    p = tmp / f"{card}_quick.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def tree_fit(tmp_path_factory):
    """A real wind fit folder: simulated tree (known wind), quick fit with the cantilever_tree card."""
    d = tmp_path_factory.mktemp("tree")
    card = _quick("cantilever_tree", d)
    assert main(["simulate", "--model", str(card), "--duration", "40", "--fps", "30", "--seed", "2", "--out", str(d / "sim")]) == 0
    assert main(["fit", str(d / "sim" / "tracks.csv"), "--model", str(card), "--rest", "100", "--f0-range", "0.3,4",
                 "--force-draws", "40", "--seed", "2", "--out", str(d / "fit")]) == 0
    return d / "fit"


def _pm_sea(rng, n, dt, hs, tp):
    """Gaussian sea with a Pierson–Moskowitz spectrum (significant height hs, peak period tp), circular."""
    f = np.fft.rfftfreq(n, dt)
    fp = 1 / tp
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = np.where(f > 0, f**-5 * np.exp(-1.25 * (fp / f) ** 4), 0.0)
    E = np.fft.rfft(rng.standard_normal(n)) * np.sqrt(s)
    eta = np.fft.irfft(E, n)
    return eta * hs / (4 * eta.std())


@pytest.fixture(scope="module")
def wave_fit(tmp_path_factory):
    """A fabricated wave fit folder (summary.json + phenomenon.nc), 30 s at 10 fps."""
    import xarray as xr

    d = tmp_path_factory.mktemp("waves") / "fit"
    d.mkdir()
    n, dt, n_draws = 300, 0.1, 30
    rng = np.random.default_rng(4)
    eta = np.stack([_pm_sea(rng, n, dt, 0.8 * np.exp(0.2 * rng.standard_normal()), 5.0) for _ in range(n_draws)])
    xr.Dataset({"eta": (("draw", "time"), eta, {"units": "m"})}, coords={"t": (("time",), np.arange(n) * dt)},
               attrs={"kind": "waves", "axis": "pitch", "wave_direction_deg": 0.0}).to_netcdf(d / "phenomenon.nc", engine="h5netcdf")
    summary = {"tool": "vida_bayes", "format_version": 1, "method": "bayes", "model": {"card": "sailboat_pitch"},
               "input": {"n_samples": n, "dt": dt, "fps": 1 / dt, "t_start": 0.0, "path": None, "signal": "angle"},
               "phenomenon": {"kind": "waves", "file": "phenomenon.nc", "n_draws": n_draws, "axis": "pitch", "wave_direction_deg": 0.0}}
    (d / "summary.json").write_text(json.dumps(summary))
    return d


@pytest.fixture(scope="module")
def generic_fit(tree_fit, tmp_path_factory):
    """The tree fit as a generic card would leave it: no phenomenon."""
    d = tmp_path_factory.mktemp("generic") / "fit"
    d.mkdir()
    s = json.loads((tree_fit / "summary.json").read_text())
    s.pop("phenomenon")
    s["model"]["card"] = "generic_oscillator"
    (d / "summary.json").write_text(json.dumps(s))
    shutil.copy(tree_fit / "force_draws.nc", d / "force_draws.nc")
    return d


@pytest.fixture(scope="module")
def shrub_out(tree_fit, tmp_path_factory):
    d = tmp_path_factory.mktemp("shrub")
    card = d / "small.toml"
    card.write_text(SMALL)
    code = main(["synth", str(tree_fit), "--scene", "shrub", "--scene-card", str(card), "--draws", "12", "--fps", "10",
                 "--seed", "1", "--no-progress", "--out", str(d / "out")])
    assert code == 0
    return d / "out"


def _clip(path):
    import cv2

    cap = cv2.VideoCapture(str(path))
    n, size = 0, None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        n, size = n + 1, frame.shape[1::-1]
    cap.release()
    return n, size


# --- outputs ---------------------------------------------------------------------------


def test_shrub_batch_writes_every_file_readably(shrub_out):
    import xarray as xr

    s = json.loads((shrub_out / "synth_summary.json").read_text())
    n_frames, n_draws = 400, 12  # 40 s at --fps 10
    assert s["n_frames"] == n_frames and s["n_draws"] == n_draws and s["frame_size"] == [160, 96]
    with xr.open_dataset(shrub_out / "trajectories.nc", engine="h5netcdf") as ds:
        assert ds["tip_displacement"].shape == (n_draws, n_frames, 3) and ds["t"].size == n_frames
        assert ds["tip_displacement"].attrs["units"] == "m"
        assert list(ds["phenomenon_draw"].values) == s["phenomenon_draws"]
    for k in range(n_draws):
        rows = (shrub_out / f"draw_{k}.csv").read_text().splitlines()
        assert rows[0].startswith("t,tip_displacement0,tip_displacement1,tip_displacement2,tip_x_px0")
        assert len(rows) == n_frames + 1
        assert _clip(shrub_out / f"draw_{k}.mp4") == (n_frames, (160, 96))
    assert _clip(shrub_out / "ensemble.mp4") == (n_frames, (160, 96))
    assert (shrub_out / "fig10_check.png").stat().st_size > 10_000
    assert not list(shrub_out.glob(".*")), "no temporary files left"


def test_fig10_check_reproduces_the_observed_tree(shrub_out):
    """Paper Fig. 10: the observed tree's own posterior omega0, gamma, kappa and wind give back its motion."""
    chk = json.loads((shrub_out / "synth_summary.json").read_text())["fig10_check"]
    assert chk["available"] and chk["pairing"] == "force_draws.nc, same draw index"
    assert chk["correlation"] >= 0.8, chk
    assert chk["rms_residual_over_sd_observed"] < 0.6, chk


# --- physics against independent references --------------------------------------------


def _lerp_periodic(y, dt, t):
    """Independent periodic linear interpolation (np.interp on a wrapped grid)."""
    n = y.size
    grid = np.arange(n + 1) * dt
    return np.interp(np.mod(t, n * dt), grid, np.append(y, y[0]))


def test_shrub_spread_matches_an_independent_integration(tree_fit):
    """Per-frame sd across draws of each tip vs the same wind draws pushed through solve_ivp (RK45)."""
    import xarray as xr

    from vida_bayes.synthesis import load_scene_card
    from vida_bayes.synthesis.scenes import Drive, Shrub

    with xr.open_dataset(tree_fit / "phenomenon.nc", engine="h5netcdf") as ds:
        V = ds["wind_speed"].values[:10]
        dt = float(ds["t"][1] - ds["t"][0])
    n = V.shape[1]
    period = n * dt
    scene = Shrub(load_scene_card(Shrub))
    t_frames = np.arange(0, n, 3) * dt
    traj = scene.simulate(Drive(V, dt, {}, t_frames, 640, 360, np.random.default_rng(0)))
    ours = traj["tip_displacement"].values  # (D, F, B)

    kap = [1.5577 * b["drag_coefficient"] * 1.2 * 2 / (np.pi * b["wood_density"] * b["diameter_m"]) for b in scene.items]
    w0 = [2 * np.pi * b["f0_hz"] for b in scene.items]
    gam = [2 * b["damping_ratio"] * w for b, w in zip(scene.items, w0)]
    kap, w0, gam = (np.tile(np.array(q), V.shape[0]) for q in (kap, w0, gam))  # state order: draw-major, branch-minor
    n_b = len(scene.items)

    def rhs(t, s):
        x, v = s.reshape(2, -1)
        i = np.floor(t / dt)
        frac = t / dt - i
        i0 = int(i) % n
        vt = V[:, i0] * (1 - frac) + V[:, (i0 + 1) % n] * frac  # periodic linear interpolation, (D,)
        return np.concatenate([v, kap * np.repeat(vt, n_b) ** 2 - gam * v - w0**2 * x])

    sol = solve_ivp(rhs, (-2 * period, period), np.zeros(2 * kap.size), t_eval=t_frames, rtol=1e-8, atol=1e-10)
    ref = sol.y[: kap.size].reshape(V.shape[0], n_b, -1).transpose(0, 2, 1)
    sd_ours, sd_ref = ours.std(axis=0, ddof=1), ref.std(axis=0, ddof=1)
    # sampling error of an sd from 10 draws is ~ 24 %; the two integrations must agree far inside that
    rel = np.median(np.abs(sd_ours - sd_ref) / sd_ref, axis=0)
    assert np.all(rel < 0.01), rel
    assert np.max(np.abs(ours - ref)) < 0.01 * np.max(np.abs(ref))
    assert np.all(np.median(sd_ref, axis=0) > 1e-3)  # the draws really differ (mm-scale spread)


def _fk_pitch_head_seas(omega, L, B, d, rho=1025.0, g=9.81):
    """Froude-Krylov: |M_p/a| = rho g B (2/k²)[sin(kL/2) − (kL/2)cos(kL/2)] e^{−kd}; phase −j (odd moment arm)."""
    k = omega**2 / g
    with np.errstate(divide="ignore", invalid="ignore"):
        m = rho * g * B * (2 / k**2) * (np.sin(k * L / 2) - (k * L / 2) * np.cos(k * L / 2)) * np.exp(-k * d)
    return -1j * np.where(k > 0, m, 0.0)


def test_boat_spread_matches_the_frequency_domain_steady_state(wave_fit, tmp_path):
    """Pitch and heave of a boat 20 m down-wave vs H(omega) * FK(omega) * eta(omega) exp(-jkx), per draw."""
    import xarray as xr

    from vida_bayes.synthesis import load_scene_card
    from vida_bayes.synthesis.scenes import Boats, Drive

    card = tmp_path / "one.toml"
    card.write_text("[[boat]]\nx_m = 20.0\ny_m = 0.0\nheading_deg = 0.0\nexaggerate = 1.0\n")
    scene = Boats(load_scene_card(Boats, card))
    b = scene.items[0]
    with xr.open_dataset(wave_fit / "phenomenon.nc", engine="h5netcdf") as ds:
        eta = ds["eta"].values
    n, dt = eta.shape[1], 0.1
    t_frames = np.arange(n) * dt
    traj = scene.simulate(Drive(eta, dt, {"wave_direction_deg": 0.0}, t_frames, 640, 360, np.random.default_rng(0)))

    omega = 2 * np.pi * np.fft.rfftfreq(n, dt)
    k = omega**2 / 9.81
    E = np.fft.rfft(eta, axis=1) * np.exp(-1j * k * 20.0)
    L, B, d, H, f = b["length_m"], b["beam_m"], b["draft_m"], b["height_m"], b["added_inertia_factor"]
    m = 1025.0 * L * B * d * f
    w0 = 2 * np.pi * b["pitch_f0_hz"]
    Hp = 1 / (w0**2 - omega**2 + 1j * 2 * b["pitch_damping_ratio"] * w0 * omega)
    pitch_ref = np.fft.irfft(Hp * _fk_pitch_head_seas(omega, L, B, d) / (m * (L**2 + H**2) / 12) * E, n, axis=1)
    wh = 2 * np.pi * b["heave_f0_hz"]
    Hh = 1 / (wh**2 - omega**2 + 1j * 2 * b["heave_damping_ratio"] * wh * omega)
    with np.errstate(divide="ignore", invalid="ignore"):
        sinc = np.where(k > 0, 2 * np.sin(k * L / 2) / k, L)
    heave_ref = np.fft.irfft(Hh * 1025 * 9.81 * sinc * B * np.exp(-k * d) / m * E, n, axis=1)

    for name, ref in (("pitch", pitch_ref), ("heave", heave_ref)):
        ours = traj[name].values[:, :, 0]
        sd_o, sd_r = ours.std(axis=0, ddof=1), ref.std(axis=0, ddof=1)
        assert np.median(np.abs(sd_o - sd_r) / sd_r) < 0.02, name
        assert np.max(np.abs(ours - ref)) < 0.03 * np.max(np.abs(ref)), name
    assert np.allclose(traj["roll"].values, 0.0, atol=1e-12)  # head seas on a symmetric hull: no roll


def test_snow_follows_the_delayed_wind(tree_fit, tmp_path):
    """With a tiny drag time a flake moves with V(t - (downwind distance)/mean V): frozen turbulence."""
    import xarray as xr

    from vida_bayes.synthesis import load_scene_card
    from vida_bayes.synthesis.scenes import Drive, Snow

    card = tmp_path / "fast.toml"
    card.write_text("[scene]\ndrag_time_s = 0.005\nn_particles = 40\noversample = 8\n")
    scene = Snow(load_scene_card(Snow, card))
    with xr.open_dataset(tree_fit / "phenomenon.nc", engine="h5netcdf") as ds:
        V = ds["wind_speed"].values[:4]
        dt = float(ds["t"][1] - ds["t"][0])
    t_frames = np.arange(200) / 10.0
    traj = scene.simulate(Drive(V, dt, {}, t_frames, 640, 360, np.random.default_rng(3)))
    x, vx = traj["x"].values, traj["vx"].values
    ppm, ref_x = scene.p["pixels_per_metre"], scene.p["tree_x"] * 640 / scene.p["pixels_per_metre"]
    for d in range(V.shape[0]):
        delay = (x[d] - ref_x) / V[d].mean()
        expect = np.stack([_lerp_periodic(V[d], dt, t_frames - delay[:, p]) for p in range(x.shape[2])], axis=1)
        assert np.median(np.abs(vx[d] - expect)) < 0.02 * V[d].mean()
    y = traj["y_px"].values
    assert y.min() >= 0 and y.max() <= 360 and x.min() >= 0 and x.max() <= 640 / ppm


# --- other scenes end to end, seeds, video ------------------------------------------------


def test_boats_and_snow_batches(wave_fit, tree_fit, tmp_path, capsys):
    import xarray as xr

    card = tmp_path / "small.toml"
    card.write_text(SMALL)
    for scene, fit, n_frames, obj in (("boats", wave_fit, 300, "boat"), ("snow", tree_fit, 80, "particle")):
        out = tmp_path / scene
        code, stdout, err = _run(capsys, ["synth", str(fit), "--scene", scene, "--scene-card", str(card), "--draws", "3",
                                          "--fps", "10" if scene == "boats" else "2", "--out", str(out)])
        assert code == 0, err
        with xr.open_dataset(out / "trajectories.nc", engine="h5netcdf") as ds:
            assert ds.sizes["frame"] == n_frames and ds.sizes["draw"] == 3 and obj in ds.dims
        for name in ("draw_0.mp4", "draw_2.mp4", "ensemble.mp4"):
            assert _clip(out / name) == (n_frames, (160, 96))
        assert len((out / "draw_1.csv").read_text().splitlines()) == n_frames + 1
        assert "vida synth" in err  # the progress bar goes to stderr
    s = json.loads((tmp_path / "boats" / "synth_summary.json").read_text())
    assert not s["fig10_check"]["available"] and not (tmp_path / "boats" / "fig10_check.png").exists()


def test_same_seed_same_batch_other_seed_other_draws(tree_fit, tmp_path):
    import xarray as xr

    from vida_bayes.synthesis import synthesize

    card = tmp_path / "tiny.toml"
    card.write_text(SMALL + "[scene]\nn_particles = 20\n")
    runs = {}
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        synthesize(tree_fit, tmp_path / name, scene="snow", draws=4, scene_card=card, seed=seed, fps=2)
        with xr.open_dataset(tmp_path / name / "trajectories.nc", engine="h5netcdf") as ds:
            runs[name] = ds.load()
    assert runs["a"].equals(runs["b"])
    assert (tmp_path / "a" / "draw_2.csv").read_text() == (tmp_path / "b" / "draw_2.csv").read_text()
    assert list(runs["a"]["phenomenon_draw"].values) != list(runs["c"]["phenomenon_draw"].values)


def _video(path, n, fps, size=(160, 120)):
    import cv2

    w, h = size
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    frame = np.zeros((h, w, 3), np.uint8)
    frame[:] = (30, 90, 160)
    for i in range(n):
        wr.write(frame)
    wr.release()
    return path


def test_composited_over_the_source_video(tree_fit, tmp_path):
    import cv2

    from vida_bayes.synthesis import synthesize

    src = _video(tmp_path / "src.mp4", 1200, 30.0)
    s = synthesize(tree_fit, tmp_path / "out", scene="shrub", draws=2, video=src)
    assert s["fps"] == pytest.approx(30.0) and s["frame_size"] == [160, 120] and s["n_frames"] == 1200
    assert _clip(tmp_path / "out" / "draw_1.mp4") == (1200, (160, 120))
    cap = cv2.VideoCapture(str(tmp_path / "out" / "ensemble.mp4"))
    ok, frame = cap.read()
    cap.release()
    assert ok and np.abs(frame[60:110, 120:155].astype(int) - (30, 90, 160)).max() < 12  # the source shows through


# --- bad input ------------------------------------------------------------------------------


def _bad(capsys, argv, out, match):
    code, _, err = _run(capsys, argv + ["--no-progress", "--out", str(out)])
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("vida synth: error:") and match.lower() in lines[0].lower(), lines[0]
    assert not out.exists() and not list(out.parent.glob(f".{out.name}*"))


def test_bad_inputs(tree_fit, wave_fit, generic_fit, tmp_path, capsys):
    out = tmp_path / "out"
    _bad(capsys, ["synth", str(tree_fit), "--scene", "boats"], out, "needs waves")
    _bad(capsys, ["synth", str(wave_fit), "--scene", "shrub"], out, "needs wind")
    _bad(capsys, ["synth", str(wave_fit), "--scene", "snow"], out, "needs wind")
    _bad(capsys, ["synth", str(generic_fit), "--scene", "shrub"], out, "has no phenomenon")
    _bad(capsys, ["synth", str(tmp_path), "--scene", "shrub"], out, "not a fit folder")
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--draws", "201"], out, "exceeds the 200")
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--draws", "0"], out, "--draws: must be an integer >= 1")
    slow = _video(tmp_path / "slow.mp4", 1200, 25.0)
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--video", str(slow)], out, "25 fps but the fit is at 30")
    short = _video(tmp_path / "short.mp4", 600, 30.0)
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--video", str(short)], out, "has 600 frames")
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--video", str(tmp_path / "none.mp4")], out, "not found")
    ok = _video(tmp_path / "ok.mp4", 1200, 30.0)
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--video", str(ok), "--fps", "10"], out, "differs from the video")
    for text, match in (("[scene]\nair_densty = 1.2\n", "unknown key 'air_densty'"),
                        ("[scene]\nair_density = -1.0\n", "'air_density' must be >"),
                        ("[scene]\nsegments = 'many'\n", "'segments' must be an integer"),
                        ("[[branch]]\nlength_m = 1.0\nleaf = 3\n", "unknown key 'leaf'"),
                        ("[wind]\nspeed = 3\n", "unknown table or key 'wind'"),
                        ("[render]\nbackground = [1, 2]\n", "[R, G, B]"),
                        ("[scene\n", "not valid TOML")):
        card = tmp_path / "bad.toml"
        card.write_text(text)
        _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--scene-card", str(card)], out, match)
    card.write_text("[[boat]]\nheight_m = 0.3\ndraft_m = 0.5\n")
    _bad(capsys, ["synth", str(wave_fit), "--scene", "boats", "--scene-card", str(card)], out, "must exceed 'draft_m'")
    _bad(capsys, ["synth", str(tree_fit), "--scene", "shrub", "--scene-card", str(tmp_path / "nope.toml")], out, "not found")


# --- cards and import -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["shrub", "snow", "boats"])
def test_shipped_cards_document_every_key(name):
    import re

    from vida_bayes.synthesis import RENDER_KEYS, load_scene_card
    from vida_bayes.synthesis.scenes import SCENES

    cls = SCENES[name]
    card = load_scene_card(cls)
    assert set(card["scene"]) == set(cls.scene_keys) and set(card["render"]) == set(RENDER_KEYS)
    if cls.objects:
        assert all(set(o) == set(cls.object_keys) for o in card[cls.objects]) and len(card[cls.objects]) >= 2
    text = (ROOT / "models" / "scenes" / f"{name}.toml").read_text()
    first = {}
    for line in text.splitlines():
        m = re.match(r"^(\w+)\s*=", line)
        if m:
            first.setdefault(m.group(1), line)
    for key, line in first.items():
        assert "#" in line, f"{name}.toml: key '{key}' has no comment on its first use"
    assert all(spec.doc for spec in {**cls.scene_keys, **cls.object_keys, **RENDER_KEYS}.values())


def test_import_is_cheap():
    code = "import sys, vida_bayes.synthesis, vida_bayes.synthesis.scenes; print('cv2' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_clips_rendered_on_two_workers_equal_the_serial_batch(tree_fit, shrub_out, tmp_path, capsys):
    """--jobs 2: the ensemble and chunks of draws rendered apart; every file is the serial run's, byte for byte."""
    card = shrub_out.parent / "small.toml"  # the serial batch's own card file (its path is in the summary)
    code = main(["synth", str(tree_fit), "--scene", "shrub", "--scene-card", str(card), "--draws", "12", "--fps", "10",
                 "--seed", "1", "--jobs", "2", "--no-progress", "--out", str(tmp_path / "par")])
    assert code == 0
    capsys.readouterr()
    serial = sorted(p.name for p in shrub_out.iterdir())
    assert sorted(p.name for p in (tmp_path / "par").iterdir()) == serial and "draw_11.mp4" in serial
    for name in serial:
        if name == "synth_summary.json":
            a, b = (json.loads((d / name).read_text()) for d in (shrub_out, tmp_path / "par"))
            assert b["provenance"].pop("executor") == "local pool, 2 process(es)"
            assert {k: v for k, v in a.items() if k != "provenance"} == {k: v for k, v in b.items() if k != "provenance"}
        elif name != "fig10_check.png":  # the plot's metadata may name the time it was drawn
            assert (shrub_out / name).read_bytes() == (tmp_path / "par" / name).read_bytes(), name
    assert _clip(tmp_path / "par" / "ensemble.mp4") == _clip(shrub_out / "ensemble.mp4")
