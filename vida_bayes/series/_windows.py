"""Cutting a long record into windows: their times, their rows, and which are skipped.

Window ``k`` starts at ``t0 + k * step`` and lasts ``window`` seconds (rows
with ``start <= t < start + window``); windows may overlap (``step <
window``).  The last window is the last that fits whole in the record.  A
window whose share of invalid frames (the fitted column's validity flags, as
``vida fit`` reads them) exceeds ``max_invalid`` is skipped and listed, never
filled in; the others are fitted as ``vida fit`` fits a tracks file (on the
longest valid run of rows).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import VidaInputError

# the default largest share of invalid frames in a window that is still fitted
from ._cli import MAX_INVALID_DEFAULT  # noqa: E402  (one definition, in the parser's light module)


@dataclass(frozen=True)
class Window:
    """One window of the record: ``index`` (from 0), ``start_s``/``end_s`` (s, end exclusive), rows ``[row0, row1)``."""

    index: int
    start_s: float
    end_s: float
    row0: int
    row1: int
    n_invalid: int

    @property
    def n_rows(self) -> int:
        return self.row1 - self.row0

    @property
    def invalid_fraction(self) -> float:
        return self.n_invalid / self.n_rows if self.n_rows else 1.0


def plan_windows(t, ok, window_s: float, step_s: float | None = None) -> list[Window]:
    """The windows of a record with times ``t`` (s, increasing) and validity ``ok`` (bool per row).

    Parameters
    ----------
    t : array_like
        Time stamps (s).
    ok : array_like of bool
        Validity of each row for the fitted column.
    window_s : float
        Window length (s), > 0.
    step_s : float, optional
        Start-to-start spacing (s), > 0; default ``window_s`` (windows side by side).

    Raises
    ------
    VidaInputError
        Non-positive lengths, or a record shorter than one window.
    """
    t = np.asarray(t, float)
    ok = np.asarray(ok, bool)
    step_s = window_s if step_s is None else step_s
    if not (window_s > 0 and np.isfinite(window_s)):
        raise VidaInputError(f"--window must be a positive number of seconds, got {window_s}")
    if not (step_s > 0 and np.isfinite(step_s)):
        raise VidaInputError(f"--step must be a positive number of seconds, got {step_s}")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    span = t[-1] - t[0] + dt
    n = int(np.floor((span - window_s) / step_s + 1e-9)) + 1 if span >= window_s - 1e-9 * window_s else 0
    if n < 1:
        raise VidaInputError(f"the record lasts {span:g} s, shorter than one --window of {window_s:g} s")
    out = []
    half = 0.5 * dt  # row k is in the window when its time is within [start, end) to half a step
    for k in range(n):
        start = t[0] + k * step_s
        end = start + window_s
        r0 = int(np.searchsorted(t, start - half))
        r1 = int(np.searchsorted(t, end - half))
        out.append(Window(k, float(start), float(end), r0, r1, int((~ok[r0:r1]).sum())))
    return out
