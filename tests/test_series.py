"""``vida series``: windows, one fit folder per window as ``vida fit`` writes, the series files, the change check."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from vida_bayes._errors import VidaInputError
from vida_bayes.batch import read_records
from vida_bayes.cards import load_card
from vida_bayes.cli import main
from vida_bayes.integrator import simulate_oscillator, white_psd
from vida_bayes.series import find_changes, plan_windows, probability_greater, run_series, threshold, window_seed
from vida_bayes.series._changes import mean_spread, process_mean_draws
from vida_bayes.series._outputs import change_draws
from vida_bayes.series._windows import Window
from vida_bayes.tracks_io import write_tracks

WINDOW_S, FPS = 60.0, 10.0
F0_BEFORE, F0_AFTER = 0.8, 0.6  # Hz: a 25 % drop, far outside one window's uncertainty
ZETA, NOISE, LEVEL = 0.05, 0.1, 20.0

CARD = """
# generic_oscillator with narrower priors and a reduced sampler, for fast series tests
[card]
name = "series_test_small"
signal = "displacement"
signal_units = "px"
[prior.omega0]
dist = "loguniform"
lower = 1.885
upper = 9.425
[prior.zeta]
dist = "loguniform"
lower = 0.01
upper = 0.3
[prior.sigma_noise]
dist = "loguniform"
lower = 0.01
upper = 1.0
[force_spectrum]
kind = "free"
n_knots = 3
min_spacing_octaves = 0.333
step_sd = 0.7
[force_spectrum.level]
dist = "loguniform"
lower = 1.0
upper = 100.0
[rest]
kind = "data_mean"
[sampler]
n_walkers = 12
min_steps = 500
max_steps = 1000
check_every = 500
tau_multiple = 30
tau_rtol = 0.1
"""


def _segment(f0, seed):
    w0 = 2 * np.pi * f0
    return simulate_oscillator(w0, 2 * ZETA * w0, white_psd(LEVEL), WINDOW_S, FPS, NOISE, rng=np.random.default_rng(seed))


def _record(path, f0s, seed=3, invalid=None):
    """Windows of the integrator's output, one per frequency in ``f0s``, end to end (each from rest state)."""
    ys = []
    for k, f0 in enumerate(f0s):
        ys.append(_segment(f0, [seed, k]).y)
    y = np.concatenate(ys)
    t = np.arange(y.size) / FPS
    ok = np.ones(y.size, bool)
    if invalid is not None:
        ok[invalid] = False
    write_tracks(path, t, [{"x": y, "y": np.zeros_like(y), "ok": ok.astype(int)}])
    return path


@pytest.fixture(scope="module")
def card_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("card") / "series_test_small.toml"
    p.write_text(CARD)
    return p


def _series(tracks, out, card_path, **kw):
    kw.setdefault("jobs", 1)
    return run_series(tracks, out, card=str(card_path), window=WINDOW_S, seed=2, fit_options={"force_draws": 0}, **kw)


@pytest.fixture(scope="module")
def step_run(card_path, tmp_path_factory):
    d = tmp_path_factory.mktemp("step")
    tracks = _record(d / "step.csv", [F0_BEFORE, F0_AFTER])
    return tracks, d / "serial", _series(tracks, d / "serial", card_path)


# -- the windows and the change check, without fits --------------------------------------------------

def test_windows_overlap_and_the_last_is_whole():
    t = np.arange(1200) / 10.0
    w = plan_windows(t, np.ones(1200, bool), 60.0, 30.0)
    assert [(x.start_s, x.end_s) for x in w] == [(0.0, 60.0), (30.0, 90.0), (60.0, 120.0)]
    assert all(x.n_rows == 600 for x in w) and [x.row0 for x in w] == [0, 300, 600]
    with pytest.raises(VidaInputError, match="shorter than one"):
        plan_windows(t, np.ones(1200, bool), 200.0)


def test_a_window_with_too_many_invalid_frames_is_counted_not_filled():
    t = np.arange(1200) / 10.0
    ok = np.ones(1200, bool)
    ok[700:800] = False  # 100 of window 1's 600 frames
    w = plan_windows(t, ok, 60.0)
    assert [x.n_invalid for x in w] == [0, 100]
    assert w[1].invalid_fraction == pytest.approx(1 / 6)


def test_probability_greater_counts_every_pair():
    assert probability_greater([2.0, 3.0], [1.0]) == 1.0
    assert probability_greater([1.0, 3.0], [2.0, 2.0]) == 0.5
    assert probability_greater([2.0], [2.0]) == 0.5  # a tie counts a half
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 4000), rng.normal(0.0, 1.0, 4000)
    # P(a > b) for two independent normals one SD apart: Phi(1 / sqrt 2) = 0.760
    assert probability_greater(a, b) == pytest.approx(0.760, abs=0.01)


def test_the_threshold_controls_false_alarms_over_all_tests():
    """Draws of a constant quantity from calibrated posteriors: the listed changes are rare in the family."""
    rng = np.random.default_rng(1)
    n_series, n_windows, alarms = 400, 6, 0
    wins = [Window(k, 10.0 * k, 10.0 * (k + 1), 0, 1, 0) for k in range(n_windows)]
    for _ in range(n_series):
        centre = 1.0 + 0.05 * rng.normal(size=n_windows)  # each window's posterior centred on a noisy estimate
        draws = {"f0": np.exp(np.log(centre)[:, None] + 0.05 * rng.normal(size=(n_windows, 500)))}
        alarms += bool(find_changes(wins, draws)["changes"])
    assert find_changes(wins, draws)["n_tests"] == n_windows - 1
    assert threshold(5) == pytest.approx(0.995)
    assert alarms / n_series <= 0.05 + 3 * np.sqrt(0.05 * 0.95 / n_series)  # the family-wise rate, with its sampling error


def test_overlapping_windows_are_compared_with_the_next_disjoint_one():
    wins = [Window(k, 30.0 * k, 30.0 * k + 60.0, 0, 1, 0) for k in range(4)]
    draws = {"f0": np.vstack([np.full(10, 1.0), np.full(10, 1.0), np.full(10, 2.0), np.full(10, 2.0)])}
    out = find_changes(wins, draws)
    assert [(t["before_window"], t["after_window"]) for t in out["tests"]] == [(0, 2), (1, 3)]
    assert [(c["before_window"], c["after_window"], c["ratio_q50"]) for c in out["changes"]] == [(0, 2, 2.0), (1, 3, 2.0)]


def _gusts(rng, n_records, n, mean, intensity, corr_samples):
    """Positive AR(1) records about ``mean`` (relative SD ``intensity``, correlation time ``corr_samples``)."""
    phi = np.exp(-1.0 / corr_samples)
    e = rng.normal(size=(n_records, n)) * np.sqrt(1 - phi**2)
    x = np.empty_like(e)
    x[:, 0] = rng.normal(size=n_records)
    for k in range(1, n):
        x[:, k] = phi * x[:, k - 1] + e[:, k]
    return mean * (1 + intensity * x)


def test_mean_spread_is_the_scatter_of_record_means_about_the_process_mean():
    rng = np.random.default_rng(4)
    v = _gusts(rng, 400, 6000, 6.0, 0.2, 20.0)
    scatter = np.std(v.mean(axis=1)) / 6.0  # the truth: how far 400 records' means fall from the process mean
    spreads = [mean_spread(r) for r in v]
    assert np.median(spreads) == pytest.approx(scatter, rel=0.15)
    with pytest.raises(ValueError):
        mean_spread(np.ones(5))


def test_process_mean_draws_keep_a_constant_wind_quiet_and_see_a_step():
    """Record means are sharp (posterior draws 0.2 % apart) but scatter by ~2 % between records of one wind:
    compared raw, most constant pairs are 'changes'; as process means, one test in 2c passes 1 - P < c."""
    rng = np.random.default_rng(5)
    wins = [Window(k, 600.0 * k, 600.0 * (k + 1), 0, 1, 0) for k in range(2)]
    c, n_pairs, raw_alarms, alarms = 0.025, 300, 0, 0
    v = _gusts(rng, 2 * n_pairs, 6000, 6.0, 0.2, 20.0)
    for k in range(n_pairs):
        a, b = v[2 * k], v[2 * k + 1]
        sharp = [r.mean() * np.exp(0.002 * rng.normal(size=400)) for r in (a, b)]
        raw_alarms += 1 - probability_greater(sharp[1], sharp[0]) < c or probability_greater(sharp[1], sharp[0]) < c
        proc = [process_mean_draws(m, mean_spread(r), rng) for m, r in zip(sharp, (a, b))]
        p = probability_greater(proc[1], proc[0])
        alarms += min(p, 1 - p) < c
    assert raw_alarms / n_pairs > 0.5
    assert abs(alarms / n_pairs - 2 * c) < 3 * np.sqrt(2 * c * (1 - 2 * c) / n_pairs) + 0.01
    slow, fast = _gusts(rng, 2, 6000, 4.0, 0.2, 20.0)[0], _gusts(rng, 2, 6000, 7.0, 0.2, 20.0)[0]
    step = find_changes(wins, {"wind_mean_speed": np.stack([process_mean_draws(np.full(1000, r.mean()), mean_spread(r), rng)
                                                            for r in (slow, fast)])})
    assert step["changes"] and 1.6 < step["changes"][0]["ratio_q05"] < 1.75 < step["changes"][0]["ratio_q95"] < 1.9


def _fake_wind_fit(folder, speeds, kappa_prior_sd, turbulence, rng):
    """A fit folder of a free-spectrum wind card as far as the change check reads it: posterior.nc, phenomenon.nc."""
    import arviz as az
    import xarray as xr

    folder.mkdir(parents=True)
    az.from_dict(posterior={"f0": 1.0 + 0.001 * rng.normal(size=(2, 300)), "zeta": 0.06 + 0.001 * rng.normal(size=(2, 300)),
                            "sigma_noise": 0.05 + 0.0005 * rng.normal(size=(2, 300))}).to_netcdf(str(folder / "posterior.nc"))
    kappa = np.exp(np.log(4.5) + kappa_prior_sd * rng.normal(size=speeds.shape[0]))  # drawn from its prior, per draw
    v = speeds / np.sqrt(kappa)[:, None] * np.sqrt(4.5)
    xr.Dataset({"wind_speed": (("draw", "time"), v), "kappa": (("draw",), kappa),
                "wind_mean_speed": (("draw",), v.mean(axis=1)),
                "wind_turbulence_intensity": (("draw",), np.full(speeds.shape[0], turbulence))}).to_netcdf(
        folder / "phenomenon.nc", engine="h5netcdf")


def test_the_change_check_compares_process_quantities_only(tmp_path):
    """The realised turbulence intensity is not compared (it differs, sharply, between two windows of one wind);
    the mean speed is compared with the drag factor kappa cancelled, so a 4 -> 7 m/s step shows through kappa's prior."""
    rng = np.random.default_rng(6)
    wins = [Window(k, 600.0 * k, 600.0 * (k + 1), 0, 1, 0) for k in range(3)]
    records = [_gusts(rng, 1, 6000, m, 0.2, 20.0)[0] for m in (4.0, 4.0, 7.0)]
    for k, (r, ti) in enumerate(zip(records, (0.15, 0.25, 0.2))):  # draws of V(t): the record plus a little posterior noise
        _fake_wind_fit(tmp_path / str(k), r * (1 + 0.01 * rng.normal(size=(200, r.size))), 0.5, ti, rng)
    per = [change_draws(tmp_path / str(k), seed=k) for k in range(3)]
    assert all(set(d) == {"f0", "zeta", "sigma_noise", "wind_mean_speed"} for d in per)
    check = find_changes(wins, {q: np.stack([d[q] for d in per]) for q in per[0]})
    assert check["n_tests"] == 2 * 4
    assert [(c["quantity"], c["before_window"], c["after_window"]) for c in check["changes"]] == [("wind_mean_speed", 1, 2)]
    change = check["changes"][0]
    assert change["ratio_q05"] < 7.0 / 4.0 < change["ratio_q95"] and change["ratio_q95"] / change["ratio_q05"] < 1.3
    assert change_draws(tmp_path / "2", seed=2)["wind_mean_speed"].tolist() == per[2]["wind_mean_speed"].tolist()


# -- whole series -------------------------------------------------------------------------------------

def test_a_step_in_the_natural_frequency_is_detected_and_its_ratio_covers_the_truth(step_run):
    _, out, s = step_run
    assert [w["window"] for w in s["windows"]] == [0, 1] and not s["skipped"] and not s["failed"]
    f0 = [c for c in s["changes"] if c["quantity"] == "f0"]
    assert len(f0) == 1 and (f0[0]["before_window"], f0[0]["after_window"]) == (0, 1)
    assert f0[0]["probability"] > s["change_check"]["threshold"] > 0.95
    assert f0[0]["ratio_q05"] <= F0_AFTER / F0_BEFORE <= f0[0]["ratio_q95"]
    for w, truth in zip(s["windows"], (F0_BEFORE, F0_AFTER)):
        summary = json.loads((out / w["fit_folder"] / "summary.json").read_text())
        assert summary["parameters"]["f0"]["q05"] <= truth <= summary["parameters"]["f0"]["q95"]
        assert summary["seed"] == window_seed(2, w["window"])


def test_the_series_files_hold_every_quantity_of_the_windows(step_run):
    import xarray as xr

    _, out, s = step_run
    lines = (out / "series.csv").read_text().splitlines()
    head = lines[0].split(",")
    summary = json.loads((out / "windows/0/summary.json").read_text())
    assert head[:3] == ["window", "start_s", "end_s"]
    for q in summary["parameters"]:
        assert {f"{q}_q05", f"{q}_q50", f"{q}_q95"} <= set(head)
    assert {"r_hat_max", "ess_bulk_min", "diagnostics_ok"} <= set(head) and len(lines) == 3
    row0 = dict(zip(head, lines[1].split(",")))
    assert float(row0["f0_q50"]) == pytest.approx(summary["parameters"]["f0"]["q50"], rel=1e-7)
    ds = xr.open_dataset(out / "series.nc", engine="h5netcdf")
    assert ds["f0"].dims == ("window", "draw") and ds["f0"].shape[0] == 2
    assert float(ds["f0"][1].median()) == pytest.approx(summary_f0 := json.loads(
        (out / "windows/1/summary.json").read_text())["parameters"]["f0"]["q50"], rel=0.01), summary_f0
    page = (out / "index.html").read_text()
    assert "series.png" in page and "windows/1/summary.json" in page and "f0 dropped by" in page


def test_a_constant_record_shows_no_change(card_path, tmp_path):
    tracks = _record(tmp_path / "constant.csv", [F0_BEFORE, F0_BEFORE], seed=4)
    s = _series(tracks, tmp_path / "out", card_path)
    assert len(s["windows"]) == 2 and s["change_check"]["n_tests"] == 3  # f0, zeta, sigma_noise
    assert s["changes"] == [], s["changes"]


def test_two_local_workers_give_the_serial_series(step_run, card_path, tmp_path):
    tracks, serial, _ = step_run
    _series(tracks, tmp_path / "pool", card_path, jobs=2)
    assert (tmp_path / "pool" / "series.csv").read_text() == (serial / "series.csv").read_text()
    a, b = (json.loads((d / "series.json").read_text())["changes"] for d in (serial, tmp_path / "pool"))
    assert a == b


def test_a_killed_run_rerun_equals_an_uninterrupted_one(step_run, card_path, tmp_path):
    tracks, serial, _ = step_run
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "vida_bayes.cli", "series", str(tracks), "--window", str(WINDOW_S), "--model",
           str(card_path), "--seed", "2", "--force-draws", "0", "--jobs", "1", "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not read_records(out) and proc.poll() is None:
            time.sleep(0.2)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the whole process group: nothing is left to finish cleanly
    finally:
        proc.wait(timeout=30)
    assert len(read_records(out)) == 1 and not (out / "series.csv").exists()
    s = _series(tracks, out, card_path)
    assert s["n_new"] == 1
    assert (out / "series.csv").read_text() == (serial / "series.csv").read_text()
    assert [r["index"] for r in read_records(out)] == [0, 1]


def test_a_window_with_invalid_frames_is_skipped_and_listed(card_path, tmp_path):
    tracks = _record(tmp_path / "gappy.csv", [F0_BEFORE, F0_BEFORE], invalid=slice(700, 800))
    s = _series(tracks, tmp_path / "out", card_path)
    assert [w["window"] for w in s["windows"]] == [0]
    assert [(k["window"], k["invalid_fraction"]) for k in s["skipped"]] == [(1, pytest.approx(1 / 6))]
    assert not (tmp_path / "out" / "windows" / "1").exists()  # not filled, not fitted
    assert s["change_check"]["n_tests"] == 0 and s["changes"] == []
    assert len((tmp_path / "out" / "series.csv").read_text().splitlines()) == 2


def test_bad_input_is_one_line_and_writes_nothing(card_path, tmp_path, capsys):
    tracks = _record(tmp_path / "short.csv", [F0_BEFORE])
    rc = main(["series", str(tracks), "--window", "600", "--model", str(card_path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "shorter than one --window" in err
    assert not (tmp_path / "o").exists()


def test_an_output_folder_of_other_files_or_in_use_is_refused_in_one_line(card_path, tmp_path, capsys):
    tracks = _record(tmp_path / "r.csv", [F0_BEFORE, F0_AFTER])
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    args = ["series", str(tracks), "--window", str(WINDOW_S), "--model", str(card_path), "--force-draws", "0", "--jobs", "1"]
    assert main([*args, "--out", str(theirs)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "folder of other files" in err
    assert sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]
    assert main([*args, "--out", str(tmp_path)]) == 2  # the folder holding the tracks file: the input would be at risk
    assert "holds the input" in capsys.readouterr().err
    fit_folder = tmp_path / "a_fit"
    fit_folder.mkdir()
    (fit_folder / "summary.json").write_text("{}")
    assert main([*args, "--out", str(fit_folder)]) == 2  # another command's output is not continued as a series
    assert "not a series" in capsys.readouterr().err and sorted(p.name for p in fit_folder.iterdir()) == ["summary.json"]
    busy = tmp_path / "busy"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom vida_bayes._outputs import output_lock\n"
                               f"with output_lock({str(busy)!r}):\n    print('held', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main([*args, "--out", str(busy)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "being written by another vida command" in err
        assert not busy.exists()
    finally:
        holder.kill()
        holder.wait()
