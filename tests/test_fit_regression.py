"""Behaviour regression: fixed-seed fits of every shipped card against recorded numbers.

Each case simulates a small record from the card (``vida simulate``'s simulator, fixed seed) and fits
it with ``fit_signal`` under a short sampler run.  A change of the fit's behaviour shows in one of
three checks, each as strict as a change of machine allows:

* **The log posterior** of the card's model, at fixed points (prior draws and the recorded mode), and
  of the refined likelihood the card asks for (the debiased kernel, the correlation weights) built at
  the recorded mode: to a relative 1e-10.  This is arithmetic only, so another CPU or BLAS moves it
  by rounding, 1e-15 at most points; any change of a formula, a constant or a bin moves it by far
  more.  At a few prior draws far from the posterior the correlation-weighted log posterior is
  ill-conditioned (scaling the point by 1 + 1e-15 moves it by 1e-8 to 1e-7 of itself; another CPU
  moved it by up to 3e-6), so each point's tolerance is also at least :data:`ROUNDING_FACTOR` times
  what a :data:`ROUNDING_PROBE` perturbation of the point does to it, measured in the test.
* **The deterministic parts of the fit**: the paper's estimate (to 1e-9) and the structure of the
  run (likelihood kind, moves, steps, optimiser starts), exactly; the mode's log posterior and the
  correlation weights computed there to :data:`MODE_RTOL` and :data:`WEIGHTS_RTOL`.  The optimiser
  stops where its tolerance says, so its result moves with the last bits of the arithmetic (from
  one CPU to another, by 1e-10 of the log posterior for the plain cards and 2e-6 for the boats'
  staged search, whose screened starts end on a flat ridge).
* **The posterior**: every parameter's mean and median, and the force spectrum's median, within
  :data:`POSTERIOR_TOL_SD` of the recorded posterior standard deviation; every 90 % interval's
  width within a factor :data:`WIDTH_FACTOR` of the recorded one.  A sampler started from a mode
  that differs in the last bits follows another path (its accept decisions flip), so the draws of
  these short runs agree only to Monte Carlo error, which is larger in the tails (from one CPU to
  another: at most 0.23 sd in the centres, widths within 0.61-1.22 of each other); a sampler that
  is broken (does not move, samples another density) shifts or shrinks them by far more.

Regenerate (only for an intended change of behaviour): ``python tests/test_fit_regression.py``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from vida_bayes.cards import load_card
from vida_bayes.fit.api import write_fit_folder
from vida_bayes.fit.likelihood import correlation_at, debiased_kind, make_likelihood
from vida_bayes.fit.run import build_model, fit_prior_to_record, fit_signal
from vida_bayes.simulate import calibration_rest, simulate_card

FIXTURE = Path(__file__).resolve().parent / "data" / "fit_regression.json"

#: card -> (duration s, fps, simulation seed, fit seed, sampler overrides)
CASES = {
    "generic_oscillator": (60.0, 15.0, 11, 3, dict(min_steps=300, max_steps=300, check_every=300, n_starts=4)),
    "cantilever_tree": (45.0, 10.0, 12, 4, dict(min_steps=250, max_steps=250, check_every=250, n_starts=3)),
    "cantilever_tree_vonkarman": (45.0, 10.0, 13, 5, dict(min_steps=250, max_steps=250, check_every=250, n_starts=3)),
    "sailboat_pitch": (70.0, 4.0, 14, 6, dict(min_steps=200, max_steps=200, check_every=200, n_starts=3,
                                             screen_draws=200)),
    "sailboat_roll": (70.0, 4.0, 15, 7, dict(min_steps=200, max_steps=200, check_every=200, n_starts=3,
                                            screen_draws=200)),
}
#: the log posterior at fixed points: arithmetic only
LOG_PROB_RTOL = 1e-10
#: relative perturbation of the fixed points that shows how much rounding moves a log posterior there
ROUNDING_PROBE = 1e-13
#: where rounding moves it more than LOG_PROB_RTOL, this many times the probe's change is allowed
ROUNDING_FACTOR = 10.0
#: the paper's estimate: deterministic arithmetic
DETERMINISTIC_RTOL = 1e-9
#: the mode's log posterior, where the optimiser stopped
MODE_RTOL = 1e-5
#: the correlation weights, a function of the mode's coordinates
WEIGHTS_RTOL = 1e-4
#: posterior means and medians: Monte Carlo error of a short run, in recorded posterior sd
POSTERIOR_TOL_SD = 0.5
#: 90 % interval widths: at most this factor from the recorded ones, either way
WIDTH_FACTOR = 2.0
#: the run's structure, compared exactly (not the thinning: it follows the chain's autocorrelation time,
#: a Monte Carlo estimate that moves with the chain's path)
STRUCTURE_KEYS = ("likelihood", "n_steps", "n_optimizer_starts", "moves")
N_PRIOR_POINTS = 6


def case(name: str):
    """``(card, record, fit seed)`` of one case."""
    duration, fps, sim_seed, fit_seed, overrides = CASES[name]
    card = load_card(name)
    card = dataclasses.replace(card, sampler=dataclasses.replace(card.sampler, **overrides))
    rec, _ = simulate_card(card, duration=duration, fps=fps, seed=sim_seed)
    return card, rec, fit_seed


def log_posterior_functions(name: str, map_theta) -> tuple[np.ndarray, dict]:
    """``(points, {label: log posterior})``: the case's model and its refined likelihoods built at the mode."""
    card, rec, _ = case(name)
    dt = 1.0 / CASES[name][1]
    fitted_card, _ = fit_prior_to_record(card, len(rec.y), dt)
    model = build_model(rec.y, dt, fitted_card, calibration_rest(card))
    points = np.vstack([model.sample_prior(np.random.default_rng(2024), N_PRIOR_POINTS), np.asarray(map_theta)])
    functions = {"model": model, "debiased": model.with_likelihood(make_likelihood(card.likelihood, model.record, narrow=True))}
    if card.bin_weights == "correlation":
        corr = correlation_at(debiased_kind(model.likelihood), np.asarray(map_theta), model.log_gain)
        functions["correlation_weighted"] = model.with_likelihood(make_likelihood(card.likelihood, model.record, corr=corr))
    return points, functions


def log_posteriors(name: str, map_theta) -> dict:
    """The log posterior of the case's model at fixed points, and of its refined likelihoods at the mode."""
    points, functions = log_posterior_functions(name, map_theta)
    return {"points": points.tolist(), **{label: f(points).tolist() for label, f in functions.items()}}


def rounding_spread(log_posterior, points) -> np.ndarray:
    """How far rounding moves ``log_posterior`` at each point: its largest change when the points are
    scaled by ``1 + ROUNDING_PROBE * u`` (u standard normal, three draws, fixed seed)."""
    rng = np.random.default_rng(7)
    at = log_posterior(points)
    moved = [log_posterior(points * (1 + ROUNDING_PROBE * rng.standard_normal(points.shape))) for _ in range(3)]
    return np.max(np.abs(np.array(moved) - at), axis=0)


def fit_numbers(name: str, out: Path) -> dict:
    """The checked numbers of one case's fit."""
    card, rec, fit_seed = case(name)
    result = fit_signal(rec.y, 1.0 / CASES[name][1], card, seed=fit_seed, rest=calibration_rest(card))
    summary = write_fit_folder(result, out, n_force_draws=0, seed=fit_seed)
    keep = ("mean", "sd", "q05", "q50", "q95")
    sampler = summary["sampler"]
    return {
        "parameters": {k: {s: v.get(s) for s in keep} for k, v in summary["parameters"].items() if isinstance(v, dict)},
        "force_spectrum": summary["force_spectrum"],
        "paper": summary["paper"],
        "structure": {k: sampler[k] for k in STRUCTURE_KEYS},
        "map_log_prob": sampler["map_log_prob"],
        "map_theta": np.asarray(result.map_theta).tolist(),
        "bin_weights": sampler["bin_weights"],
    }


def assert_close(got, want, rtol: float, where: str = "") -> None:
    """``got`` equals ``want`` (nested dicts and lists) with floats to a relative ``rtol``."""
    if isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for k in want:
            assert_close(got[k], want[k], rtol, f"{where}.{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want)):
            assert_close(g, w, rtol, f"{where}[{i}]")
    elif isinstance(want, float) and isinstance(got, float):
        if math.isnan(want) or math.isinf(want):
            assert got == want or (math.isnan(want) and math.isnan(got)), where
        else:
            assert got == pytest.approx(want, rel=rtol, abs=0.0), where
    else:
        assert got == want, where


def posterior_differences(got: dict, want: dict) -> tuple[dict, dict]:
    """``({where: |got - want| / recorded sd}, {where: got's 90 % width / recorded width})``.

    Over every parameter's mean and median and every force knot's median (its sd taken as a
    normal's: the 90 % width / 3.29); a fixed quantity (no spread) must be equal.
    """
    shifts, widths = {}, {}

    def compare(where, g_lo, g_mid, g_hi, w_lo, w_mid, w_hi, w_sd, g_mean=None, w_mean=None):
        if not (w_sd > 0 and w_hi > w_lo):
            same = g_mid == pytest.approx(w_mid, rel=DETERMINISTIC_RTOL)
            shifts[where] = 0.0 if same else math.inf
            return
        shifts[f"{where}.q50"] = abs(g_mid - w_mid) / w_sd
        if w_mean is not None:
            shifts[f"{where}.mean"] = abs(g_mean - w_mean) / w_sd
        widths[where] = (g_hi - g_lo) / (w_hi - w_lo)

    for name, w in want["parameters"].items():
        g = got["parameters"][name]
        compare(name, g["q05"], g["q50"], g["q95"], w["q05"], w["q50"], w["q95"], w.get("sd") or 0.0,
                g["mean"], w["mean"])
    fg, fw = got["force_spectrum"], want["force_spectrum"]
    for k in range(len(fw["log_psd_q50"])):
        lo, mid, hi = (fw[f"log_psd_{q}"][k] for q in ("q05", "q50", "q95"))
        compare(f"force_spectrum[{k}]", *(fg[f"log_psd_{q}"][k] for q in ("q05", "q50", "q95")), lo, mid, hi,
                (hi - lo) / 3.29)
    return shifts, widths


@pytest.fixture(scope="module")
def recorded():
    return json.loads(FIXTURE.read_text())


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = fit_numbers(name, tmp_path_factory.mktemp("fit") / name)
        return cache[name]

    return get


@pytest.mark.parametrize("name", list(CASES))
def test_the_log_posterior_at_fixed_points_is_the_recorded_one(name, recorded):
    want = recorded[name]["log_posterior"]
    points, functions = log_posterior_functions(name, recorded[name]["fit"]["map_theta"])
    assert_close(points.tolist(), want["points"], LOG_PROB_RTOL, f"{name}.points")
    assert set(functions) == set(want) - {"points"}, name
    for label, log_posterior in functions.items():
        got, expected = log_posterior(points), np.asarray(want[label])
        tolerance = np.maximum(LOG_PROB_RTOL * np.abs(expected), ROUNDING_FACTOR * rounding_spread(log_posterior, points))
        for i in range(len(points)):
            assert abs(got[i] - expected[i]) <= tolerance[i], (
                f"{name}.{label}[{i}]: {got[i]!r} against {expected[i]!r} (tolerance {tolerance[i]:.3g})")


@pytest.mark.parametrize("name", list(CASES))
def test_the_fit_is_the_recorded_one(name, recorded, fits):
    want, got = recorded[name]["fit"], fits(name)
    assert_close(got["paper"], want["paper"], DETERMINISTIC_RTOL, f"{name}.paper")
    assert_close(got["structure"], {k: want["structure"][k] for k in STRUCTURE_KEYS}, 0.0, f"{name}.structure")
    assert got["map_log_prob"] == pytest.approx(want["map_log_prob"], rel=MODE_RTOL, abs=0.0)
    assert_close(got["bin_weights"], want["bin_weights"], WEIGHTS_RTOL, f"{name}.bin_weights")
    shifts, widths = posterior_differences(got, want)
    worst = max(shifts, key=shifts.get)
    assert shifts[worst] <= POSTERIOR_TOL_SD, f"{name}: {worst} moved {shifts[worst]:.2f} sd"
    for where, ratio in widths.items():
        assert 1 / WIDTH_FACTOR <= ratio <= WIDTH_FACTOR, f"{name}: {where}'s 90 % width changed {ratio:.2f}x"


if __name__ == "__main__":
    import tempfile
    import time

    names = sys.argv[1:] or list(CASES)
    data = json.loads(FIXTURE.read_text()) if FIXTURE.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            t0 = time.perf_counter()
            fit = fit_numbers(name, Path(tmp) / name)
            data[name] = {"fit": fit, "log_posterior": log_posteriors(name, fit["map_theta"])}
            print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
    FIXTURE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
