"""A long record as a time series of fits: ``vida series``.

The record is cut into windows (:mod:`._windows`), each window fitted as ``vida
fit`` fits a tracks file, on the batch executor (:mod:`vida_bayes.batch`), and the
windows' posteriors compared (:mod:`._changes`) for changes between them.

* :func:`run_series` — run or continue a series in a folder and write its files.
* :func:`plan_windows` — the windows of a record.
* :func:`find_changes` — the change-point check on the windows' draws.
"""
from ._changes import CHANGE_QUANTITIES, FAMILY_ALPHA, find_changes, probability_greater, threshold
from ._run import fit_window, run_series, window_seed
from ._windows import MAX_INVALID_DEFAULT, Window, plan_windows

__all__ = [
    "CHANGE_QUANTITIES",
    "FAMILY_ALPHA",
    "MAX_INVALID_DEFAULT",
    "Window",
    "find_changes",
    "fit_window",
    "plan_windows",
    "probability_greater",
    "run_series",
    "threshold",
    "window_seed",
]
