"""Behaviour regression: fixed-seed fits of every shipped card give the recorded ``summary.json`` numbers.

Each case simulates a small record from the card (``vida simulate``'s simulator, fixed seed), fits it
with ``fit_signal`` under a short sampler run (the numbers, not the convergence, are what is checked)
and writes the fit folder; the summary's parameter quantiles and means, the force spectrum's quantiles
and the paper's estimate must equal the numbers in ``data/fit_regression.json``, recorded before the
fit core was reorganised.  The comparison is to a relative 1e-12 (not bitwise, so that a BLAS
library summing in another order does not fail it; any change of the random stream or of the
arithmetic's order in the fit moves these numbers by far more).  After the reorganisation the
numbers were bitwise equal on the machine that recorded them.

Regenerate (only for an intended change of behaviour): ``python tests/test_fit_regression.py``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import pytest

from vida_bayes.cards import load_card
from vida_bayes.fit.api import write_fit_folder
from vida_bayes.fit.run import fit_signal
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
RTOL = 1e-12
#: the sampler summary's entries compared (the run's length, the mode, the weights and the sandwich map)
SAMPLER_KEYS = ("likelihood", "n_steps", "burn_in", "thin", "map_log_prob", "n_optimizer_starts", "walkers_excluded",
                "bin_weights", "curvature_adjustment", "moves")


def fit_numbers(name: str, out: Path) -> dict:
    """The checked numbers of one case's ``summary.json``."""
    duration, fps, sim_seed, fit_seed, overrides = CASES[name]
    card = load_card(name)
    card = dataclasses.replace(card, sampler=dataclasses.replace(card.sampler, **overrides))
    rec, _ = simulate_card(card, duration=duration, fps=fps, seed=sim_seed)
    result = fit_signal(rec.y, 1.0 / fps, card, seed=fit_seed, rest=calibration_rest(card))
    summary = write_fit_folder(result, out, n_force_draws=0, seed=fit_seed)
    keep = ("mean", "q05", "q50", "q95")
    params = {k: {s: v.get(s) for s in keep} for k, v in summary["parameters"].items() if isinstance(v, dict)}
    return {
        "parameters": params,
        "force_spectrum": summary["force_spectrum"],
        "paper": summary["paper"],
        "sampler": {k: summary["sampler"][k] for k in SAMPLER_KEYS},
    }


def _compare(got, want, where=""):
    if isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for k in want:
            _compare(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and isinstance(got, float):
        if math.isnan(want):
            assert math.isnan(got), where
        else:
            assert got == pytest.approx(want, rel=RTOL, abs=0.0), where
    else:
        assert got == want, where


@pytest.mark.parametrize("name", list(CASES))
def test_fixed_seed_fit_gives_the_recorded_summary(name, tmp_path):
    want = json.loads(FIXTURE.read_text())[name]
    _compare(fit_numbers(name, tmp_path / name), want, name)


if __name__ == "__main__":
    import tempfile
    import time

    names = sys.argv[1:] or list(CASES)
    data = json.loads(FIXTURE.read_text()) if FIXTURE.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            t0 = time.perf_counter()
            data[name] = fit_numbers(name, Path(tmp) / name)
            print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
    FIXTURE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
