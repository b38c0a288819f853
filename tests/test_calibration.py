"""Simulation-based calibration (``vida calibrate``): it passes for the real likelihood,
fails for a deliberately miscalibrated model with the same number of simulations, gives
the same ranks on a Dask cluster as on the local pool, resumes (also after a torn record),
and refuses bad input.

The SBC here is small: a card derived from ``generic_oscillator`` with narrower priors
(f0 in 0.3–1.5 Hz, so a 60 s record holds >= 18 cycles of the lowest frequency),
3 force knots, 12 walkers and a short sampler cap; records of N = 600 samples at
10 fps.  Thresholds (stated): every parameter's uniformity p >= 0.001 (8 parameters,
so a calibrated model fails by chance with probability < 1 %), and every parameter's
observed 90 % coverage inside the 99 % binomial interval around 0.90.
"""
from __future__ import annotations

import gzip
import json
import math
import shutil
import time

import numpy as np
import pytest

import vida_bayes.calibration._sim as calibration_sim
from vida_bayes import VidaInputError
from vida_bayes.calibration import (
    acceptance_interval,
    append_record,
    compact,
    coverage_table,
    read_records,
    records_path,
    run_calibration,
    uniformity_test,
    write_records,
)
from vida_bayes.cards import load_card
from vida_bayes.cli import main

N_SIMS = 24
SEED = 11
DURATION, FPS = 60.0, 10.0
P_MIN = 1e-3

SMALL_CARD = """
# generic_oscillator with narrower priors and a reduced sampler, for fast SBC tests
[card]
name = "sbc_test_small"
signal = "displacement"
signal_units = "px"
[prior.omega0]
dist = "loguniform"
lower = 1.885     # 0.3 Hz: 18 cycles in 60 s
upper = 9.425     # 1.5 Hz (Nyquist at 10 fps: 5 Hz)
[prior.zeta]
dist = "loguniform"
lower = 0.03
upper = 0.2
[prior.sigma_noise]
dist = "loguniform"
lower = 0.05
upper = 0.5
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
n_starts = 2
"""


@pytest.fixture(scope="module")
def card_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("card") / "small.toml"
    p.write_text(SMALL_CARD)
    card = load_card(p)
    assert card.lowest_frequency_hz() * DURATION >= 8
    return p


@pytest.fixture(scope="module")
def sbc_ok(card_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("sbc") / "ok"
    s = run_calibration(card_path, N_SIMS, out, seed=SEED, duration=DURATION, fps=FPS, jobs=2, progress=False)
    return out, s


@pytest.fixture(scope="module")
def sbc_bad(card_path, tmp_path_factory):
    """The same SBC with a deliberately miscalibrated model: the simulated records carry half the noise
    variance that the model, and the recorded truth, say.  For ``sigma_noise`` this is the same as a
    likelihood that believes the noise variance is twice sigma_noise^2; the broken model lives here,
    in the test, and runs in this process (jobs=1) where the patch applies."""
    real = calibration_sim.simulate_oscillator

    def halved_noise_variance(**kwargs):
        return real(**{**kwargs, "sigma_noise": kwargs["sigma_noise"] / math.sqrt(2.0)})

    out = tmp_path_factory.mktemp("sbc") / "bad"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(calibration_sim, "simulate_oscillator", halved_noise_variance)
        s = run_calibration(card_path, N_SIMS, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    return out, s


def _ranks(out):
    return {r["index"]: {k: v["rank"] for k, v in r["parameters"].items()} for r in read_records(out)}


def _indices(out):
    return [r["index"] for r in read_records(out)]


# -- the statistics on their own ----------------------------------------------------
def test_uniformity_test_passes_uniform_and_fails_biased():
    rng = np.random.default_rng(0)
    assert uniformity_test(rng.random(200))["ks_p"] > 0.01
    assert uniformity_test(rng.random(200) ** 2)["ks_p"] < 1e-3  # piled low
    assert uniformity_test(rng.beta(0.5, 0.5, 200))["chi2_p"] < 1e-3  # U shape (over-confident)


def test_coverage_table_intervals():
    flags = {"0.9": [True] * 90 + [False] * 10, "0.5": [True] * 80 + [False] * 20}
    t = coverage_table(flags)
    assert t["0.9"]["observed"] == 0.9 and t["0.9"]["ok"]
    assert not t["0.5"]["ok"]
    lo, hi = acceptance_interval(200, 0.9)
    assert 0.83 < lo < 0.87 < 0.93 < hi < 0.96


# -- (1) and (2): SBC passes for the real likelihood, fails for a broken one -----------
def _check(summary):
    """(passes, reasons) under the stated thresholds."""
    reasons = []
    for name, p in summary["parameters"].items():
        if p["uniformity_p"] < P_MIN:
            reasons.append(f"{name}: uniformity p = {p['uniformity_p']:.2g}")
        lo, hi = p["coverage_detail"]["0.9"]["accept99"]
        if not lo <= p["coverage"]["0.9"] <= hi:
            reasons.append(f"{name}: 90 % coverage {p['coverage']['0.9']:.2f} outside [{lo:.2f}, {hi:.2f}]")
    return not reasons, reasons


def test_sbc_passes_for_the_real_likelihood(sbc_ok):
    out, s = sbc_ok
    assert s["n_simulations"] == N_SIMS and s["n_failed"] == 0
    ok, reasons = _check(s)
    assert ok, reasons
    for name in ("omega0", "gamma", "zeta", "f0", "sigma_noise", "log_psd_0", "log_psd_1", "log_psd_2"):
        assert name in s["parameters"]


def test_sbc_fails_for_a_miscalibrated_noise_variance(sbc_bad):
    out, s = sbc_bad
    assert s["n_simulations"] == N_SIMS
    ok, reasons = _check(s)
    assert not ok
    # the data hold half the noise variance the model says: the posterior of sigma_noise sits
    # low, so the truth ranks high
    p = s["parameters"]["sigma_noise"]
    assert p["uniformity_p"] < P_MIN
    assert "piled high" in p["shape"]


def test_report_files_and_summary_contract(sbc_ok):
    out, s = sbc_ok
    for f in ("index.html", "summary.json", "ranks.png", "ecdf.png", "coverage.png", "ranks.csv", "run.json",
              "records.jsonl.gz"):
        assert (out / f).is_file(), f
    disk = json.loads((out / "summary.json").read_text())
    assert disk["n_simulations"] == N_SIMS and disk["n_failed"] == 0
    for name, p in disk["parameters"].items():
        assert 0 <= p["uniformity_p"] <= 1
        assert set(p["coverage"]) == {"0.5", "0.8", "0.9", "0.95"}
    prov = disk["provenance"]
    assert prov["seed"] == SEED and prov["card"] == "sbc_test_small" and "numpy" in prov["versions"]
    html = (out / "index.html").read_text()
    assert "<img" in html and "http" not in html.split("<body>")[1].split("Provenance")[0].replace("https://", "")


# -- (3) a Dask cluster gives the same ranks as the local pool ---------------------------
def test_dask_local_cluster_gives_the_same_ranks(card_path, sbc_ok, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    out_pool, _ = sbc_ok
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        s = run_calibration(
            card_path, 4, tmp_path / "dask", seed=SEED, duration=DURATION, fps=FPS,
            dask=cluster.scheduler_address, progress=False,
        )
    assert s["n_simulations"] == 4
    pool = _ranks(out_pool)
    dask_ranks = _ranks(tmp_path / "dask")
    assert dask_ranks == {i: pool[i] for i in range(4)}


# -- (4) resume and mixing ------------------------------------------------------------
def _stopped_run(out_pool, out, n_kept):
    """A run folder as a run stopped after ``n_kept`` simulations leaves it (the pool run's first records)."""
    out.mkdir(parents=True)
    shutil.copy(out_pool / "run.json", out / "run.json")
    write_records(out, read_records(out_pool)[:n_kept])


def test_resume_runs_only_the_missing_simulations(card_path, sbc_ok, tmp_path):
    out_pool, _ = sbc_ok
    out = tmp_path / "resume"
    # a run killed after 3 simulations, in the middle of appending the 4th record (saves 3 fits)
    _stopped_run(out_pool, out, 3)
    kept = read_records(out)
    with open(records_path(out), "ab") as fh:
        fh.write(gzip.compress(json.dumps(read_records(out_pool)[3]).encode() + b"\n")[:-12])
    assert _indices(out) == [0, 1, 2]
    s5 = run_calibration(card_path, 5, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s5["n_new"] == 2 and s5["n_simulations"] == 5
    assert read_records(out)[:3] == kept  # the finished records are kept as they were, not recomputed
    # in-process serial records equal the pool's: seeds are per simulation, not per worker
    pool = _ranks(out_pool)
    assert _ranks(out) == {i: pool[i] for i in range(5)}
    # asking for fewer reports on the first ones and runs nothing
    s2 = run_calibration(card_path, 2, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s2["n_new"] == 0 and s2["n_simulations"] == 2


@pytest.mark.parametrize(
    "change",
    [{"seed": SEED + 1}, {"fps": 12.0}, {"duration": 70.0}, {"card": "generic_oscillator"}],
)
def test_mixing_runs_is_refused(card_path, sbc_ok, change, tmp_path):
    out_pool, _ = sbc_ok
    out = tmp_path / "mix"
    shutil.copytree(out_pool, out)
    n_before = len(read_records(out))
    kw = dict(seed=SEED, duration=DURATION, fps=FPS)
    card = change.pop("card", card_path)
    kw.update(change)
    if card == "generic_oscillator":
        kw.update(duration=60.0, fps=30.0, seed=SEED)
    with pytest.raises(VidaInputError, match="different calibration run"):
        run_calibration(card, N_SIMS + 1, out, jobs=1, progress=False, **kw)
    assert len(read_records(out)) == n_before


# -- the records file ------------------------------------------------------------------
def test_records_file_keeps_earlier_records_through_a_torn_append(tmp_path):
    """Appends never touch earlier records: a torn last record (a killed run) is dropped on reading
    and cut off by the next append, and compacting keeps every record."""
    records = [{"index": i, "status": "ok", "x": [0.1 * i, float("nan")]} for i in range(4)]
    for r in records[:3]:
        append_record(tmp_path, r)
    size = records_path(tmp_path).stat().st_size
    append_record(tmp_path, records[3])
    with open(records_path(tmp_path), "r+b") as fh:
        fh.truncate(size + 10)  # the fourth append cut short
    expected = [{**r, "x": [r["x"][0], None]} for r in records]  # non-finite floats stored as null
    assert read_records(tmp_path) == expected[:3]
    append_record(tmp_path, records[3])
    assert read_records(tmp_path) == expected
    assert read_records(tmp_path, 2) == expected[:2]
    compact(tmp_path)
    assert read_records(tmp_path) == expected
    with gzip.open(records_path(tmp_path), "rt") as fh:  # plain gzip'd JSON lines for any tool
        assert [json.loads(line) for line in fh] == expected


def test_loose_json_records_of_earlier_runs_are_moved_into_the_file(card_path, sbc_ok, tmp_path):
    """A run folder of an earlier version (``sims/sim_*.json``) continues: its records move into
    ``records.jsonl.gz`` unchanged, and the report from them is the same."""
    out_pool, s_pool = sbc_ok
    out = tmp_path / "legacy"
    (out / "sims").mkdir(parents=True)
    shutil.copy(out_pool / "run.json", out / "run.json")
    for r in read_records(out_pool):
        (out / "sims" / f"sim_{r['index']:05d}.json").write_text(json.dumps(r, indent=2) + "\n")
    s = run_calibration(card_path, N_SIMS, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s["n_new"] == 0 and not (out / "sims").exists()
    assert read_records(out) == read_records(out_pool)
    assert s["parameters"] == s_pool["parameters"]
    assert (out / "ranks.csv").read_text() == (out_pool / "ranks.csv").read_text()


# -- crashes are recorded, not fatal ----------------------------------------------------
def test_a_crashing_simulation_is_recorded(card_path, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("synthetic crash in the fit")

    monkeypatch.setattr(calibration_sim, "fit_signal", boom)
    out = tmp_path / "crash"
    s = run_calibration(card_path, 2, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s["n_simulations"] == 2 and s["n_failed"] == 2
    rec = read_records(out)[1]
    assert rec["status"] == "failed" and rec["seed"] == [SEED, 1]
    assert "synthetic crash in the fit" in rec["error"] and "Traceback" in rec["error"]
    assert "SeedSequence([11, 1])" in (out / "index.html").read_text()


# -- (5) bad input: one line, exit 2 ------------------------------------------------------
def _cli(capsys, *argv):
    rc = main(["calibrate", *argv])
    err = capsys.readouterr().err.strip()
    return rc, err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--model", "no_such_card", "--sims", "3"], "not found"),
        (["--model", "generic_oscillator", "--sims", "0"], "--sims"),
        (["--model", "generic_oscillator", "--sims", "3", "--duration", "20"], "cycles"),
        (["--model", "generic_oscillator", "--sims", "3", "--jobs", "0"], "--jobs"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, tmp_path, argv, message):
    rc, err = _cli(capsys, *argv, "--no-progress", "--out", str(tmp_path / "o"))
    assert rc == 2
    assert len(err.splitlines()) == 1 and message in err
    assert not (tmp_path / "o").exists()


def test_unreachable_dask_fails_fast(capsys, card_path, tmp_path):
    t0 = time.perf_counter()
    rc, err = _cli(
        capsys, "--model", str(card_path), "--sims", "2", "--duration", "60", "--fps", "10",
        "--dask", "tcp://127.0.0.1:9", "--no-progress", "--out", str(tmp_path / "o"),
    )
    assert rc == 2 and len(err.splitlines()) == 1 and "Dask scheduler" in err
    assert time.perf_counter() - t0 < 20


def test_cli_mixing_refused(capsys, card_path, sbc_ok, tmp_path):
    out_pool, _ = sbc_ok
    rc, err = _cli(capsys, "--model", str(card_path), "--sims", "3", "--seed", "99", "--duration", "60", "--fps", "10",
                   "--no-progress", "--out", str(out_pool))
    assert rc == 2 and len(err.splitlines()) == 1 and "different calibration run" in err


@pytest.mark.parametrize("signame, jobs", [("SIGINT", 2), ("SIGTERM", 2), ("SIGTERM", 1)])
def test_ctrl_c_stops_the_pool_and_keeps_finished_simulations(card_path, tmp_path, signame, jobs, terminal_signals):
    """Ctrl-C (SIGINT) and `kill` (SIGTERM) both stop at once, keep what finished and write the report;
    in a serial run the signal lands inside a fit, and emcee's dump of the walkers stays out of it."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "interrupted"
    # faulthandler: a run that does not stop is sent SIGABRT and its threads' stacks end up in the message
    cmd = [sys.executable, "-X", "faulthandler", "-c", "from vida_bayes.cli import main; raise SystemExit(main())", "calibrate",
           "--model", str(card_path), "--sims", "40", "--jobs", str(jobs), "--seed", str(SEED),
           "--duration", str(DURATION), "--fps", str(FPS), "--no-progress", "--out", str(out)]
    started = time.time()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=terminal_signals)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and len(read_records(out)) < 2:
            time.sleep(0.2)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        with open(f"/proc/{proc.pid}/status") as fh:  # for the message below: ignored / blocked signals
            masks = [line.strip() for line in fh if line.startswith(("SigIgn", "SigBlk", "SigCgt"))]
        if jobs == 1:  # into the middle of the next fit, where the sampler spends its time
            time.sleep(0.5 * np.median([r["elapsed_s"] for r in read_records(out)]))
        proc.send_signal(getattr(signal, signame))
        t0 = time.time()
        until_two_records = t0 - started
        try:
            out_text, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            try:
                _, err = proc.communicate(timeout=10)
            except subprocess.TimeoutExpired as exc:  # a child still holds the pipes
                err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else str(exc.stderr)
            raise AssertionError("the run did not stop within 30 s of the signal:\n" + err[-12000:])
        stopped_in = time.time() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + getattr(signal, signame), (err, masks)  # 130 for SIGINT, 143 for SIGTERM
    assert "interrupted" in err and "Traceback" not in err and "emcee" not in out_text + err, (out_text, err)
    kept = read_records(out)
    # at once: measured 4-8 s with the cores shared by two other fits (starting and finishing two
    # simulations took 9-20 s there). On a machine loaded further both grow, hence the second bound.
    assert stopped_in < max(10.0, until_two_records), (stopped_in, until_two_records)
    assert 2 <= len(kept) < 40
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_simulations"] == len(kept)
    # no worker left running
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert not children
    # rerunning continues: the kept records are not recomputed, only the gaps the pool left below them
    done = [r["index"] for r in kept]
    s = run_calibration(card_path, done[-1] + 1, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s["n_new"] == done[-1] + 1 - len(done)
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_a_stop_request_ends_the_run_after_the_simulation_in_progress(card_path, sbc_ok, tmp_path):
    """The CLI's fallback for a KeyboardInterrupt that a library swallowed: ``should_stop`` answering
    True after a finished simulation stops the run there, as Ctrl-C does (records kept, report written)."""
    out_pool, _ = sbc_ok
    out = tmp_path / "stopped"
    _stopped_run(out_pool, out, 2)
    with pytest.raises(KeyboardInterrupt):
        run_calibration(card_path, 5, out, seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False,
                        should_stop=lambda: True)
    assert _indices(out) == [0, 1, 2]
    assert json.loads((out / "summary.json").read_text())["n_simulations"] == 3
    assert json.loads((out / "history.json").read_text())[-1]["this_invocation"]["interrupted"] is True


@pytest.mark.parametrize("name", ["sailboat_pitch", "cantilever_tree_vonkarman", "cantilever_tree"])
def test_phenomenon_cards_draw_their_own_parameters_and_force(name):
    """A phenomenon card's calibration draws the hull / sea / wind parameters too, and forces the
    oscillator with the spectrum the model implies at the draw (knots times the phenomenon's gain)."""
    from vida_bayes.calibration import card_parameter_names
    from vida_bayes.simulate import calibration_rest, prior_model, truth_from_prior

    card = load_card(name)
    duration, fps = 180.0, 10.0
    model = prior_model(card, int(duration * fps), 1.0 / fps)
    names = card_parameter_names(card, duration, fps)
    assert names[: 5 + card.n_knots] == ["omega0", "gamma", "zeta", "f0", "sigma_noise"] + [f"log_psd_{k}" for k in range(card.n_knots)]
    assert names[5 + card.n_knots :] == list(model.names[model.n_base :])
    kwargs, theta = truth_from_prior(card, duration, fps, np.random.default_rng(4))
    assert theta.shape == (model.ndim,) and np.isfinite(model(theta[None])[0] - model.log_likelihood(theta[None])[0])
    f = model.spectrum.freq
    gain, _ = model.log_gain(theta[None])
    expected = model.B @ theta[3 : 3 + card.n_knots] + (0.0 if gain is None else gain[0])
    finite = expected > -700  # a JONSWAP sea's cut-off below its peak underflows to 0
    assert finite.sum() > len(f) // 2
    assert np.allclose(np.log(kwargs["force_psd"](f[finite])), expected[finite])
    # flat beyond Nyquist (the likelihood's alias terms assume it), zero at DC
    assert kwargs["force_psd"](np.array([5.0, 40.0, 0.0])).tolist()[:2] == [kwargs["force_psd"](np.array([5.0]))[0]] * 2
    assert kwargs["force_psd"](np.array([0.0]))[0] == 0.0
    if card.phenomenon.kind == "wind":
        assert calibration_rest(card).kind == "fixed"
        if card.phenomenon.spectrum == "von_karman":
            kappa, vbar, ti = (np.exp(theta[model.names.index(k)]) for k in
                               ("log_kappa", "log_wind_mean_speed", "log_wind_turbulence_intensity"))
            assert kwargs["force_mean"] == pytest.approx(kappa * vbar**2 * (1 + ti**2))
    else:
        assert gain is not None and {"log_hull_along", "log_draft"} <= set(names)


def test_a_dying_worker_does_not_fail_the_queue(card_path, tmp_path, monkeypatch):
    """A worker process killed mid-run breaks the pool: the pool restarts and the queued simulations still run."""
    import os

    from vida_bayes.batch import executor as _runner  # the executor every batch shares

    calls = {"n": 0}
    real = _runner._new_pool

    def pool_that_loses_a_worker(jobs):
        ex = real(jobs)
        calls["n"] += 1
        if calls["n"] == 1:  # the first pool: kill one worker once it is busy
            fut = ex.submit(os.getpid)
            os.kill(fut.result(timeout=60), 9)
        return ex

    monkeypatch.setattr(_runner, "_new_pool", pool_that_loses_a_worker)
    out = tmp_path / "broken"
    s = run_calibration(card_path, 4, out, seed=SEED, duration=DURATION, fps=FPS, jobs=2, progress=False)
    assert calls["n"] >= 2
    assert s["n_simulations"] == 4 and s["n_failed"] == 0


def test_sandwich_card_records_the_unadjusted_ranks_too(tmp_path):
    """A card with the curvature adjustment: each record also ranks the same fit's draws before the
    sandwich map (the card without it), and the summary reports both; the map only narrows."""
    text = SMALL_CARD.replace("[rest]", '[likelihood]\nkind = "debiased_whittle"\nbin_weights = "correlation"\n'
                              'curvature_adjustment = "sandwich"\n\n[rest]')
    p = tmp_path / "sandwich.toml"
    p.write_text(text)
    s = run_calibration(p, 2, tmp_path / "out", seed=SEED, duration=DURATION, fps=FPS, jobs=1, progress=False)
    assert s["unadjusted"]["n_simulations"] == 2
    assert set(s["unadjusted"]["parameters"]) == set(s["parameters"])
    wide = []
    for rec in read_records(tmp_path / "out"):
        assert rec["status"] == "ok" and set(rec["unadjusted"]) == set(rec["parameters"])
        assert rec["curvature_ratios"] and min(rec["curvature_ratios"]) >= 1.0
        for name in ("omega0", "gamma"):
            adj, raw = rec["parameters"][name], rec["unadjusted"][name]
            assert adj["q95"] - adj["q05"] <= (raw["q95"] - raw["q05"]) * 1.001
        # the map acts only in the directions whose draws are close to the mode's Gaussian
        spread = np.asarray(rec["sandwich"]["draws_spread"])
        assert len(rec["curvature_ratios"]) == np.sum(spread <= s["sandwich"]["max_spread"])
        wide.append(int(np.sum(spread > s["sandwich"]["max_spread"])))
    assert s["sandwich"]["n_simulations"] == 2 and s["sandwich"]["n_with_wide_directions"] == sum(w > 0 for w in wide)
    page = (tmp_path / "out" / "index.html").read_text()
    assert "Without the curvature adjustment" in page and "The map was applied in" in page
