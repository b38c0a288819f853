"""Simulation-based calibration (Talts et al. 2018) of a model card: ``vida calibrate``.

Draw every sampled parameter from the card's prior, simulate with the
time-domain simulator (:func:`vida_bayes.simulate.simulate_oscillator`, not
the likelihood run backwards), fit as ``vida fit`` does, and record the rank
of each true value among roughly independent posterior draws and whether each
central 50/80/90/95 % interval covers it.  Ranks must be uniform and the
intervals must cover at their nominal rate.

* :func:`run_calibration` — run or continue a calibration in a folder and write its report.
* :func:`run_simulation` — one simulation (pure; seeded by ``SeedSequence([seed, index])``).
* :func:`uniformity_test`, :func:`coverage_table` — the statistics, on arrays.
"""
from ._runner import run_calibration
from ._sim import LEVELS, parameter_names, ranks_and_coverage, run_simulation
from ._stats import coverage_table, uniformity_test

__all__ = [
    "LEVELS",
    "coverage_table",
    "parameter_names",
    "ranks_and_coverage",
    "run_calibration",
    "run_simulation",
    "uniformity_test",
]
