"""Reading and writing the tracks CSV (the format in the README's "Files").

Columns: ``t`` (s) first; per point ``i`` the columns ``x<i>``, ``y<i>``
(pixels), ``ok<i>`` (1 valid, 0 lost) and ``quality<i>``; with two points
also ``angle`` (radians).  ``vida fit`` needs only ``t`` and the signal
column; a missing ``ok<i>`` means all valid.  Lines starting with ``#`` are
comments.
"""
from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._errors import VidaInputError
from ._io import write_text_atomic

#: Relative deviation of a time step from the median that counts as uneven.
UNEVEN_TOLERANCE = 0.01
#: Largest ``max |y - mean(y)| * N`` read: the periodogram squares it (and the likelihood squares that again
#: for its curvature), which must stay far inside float64's 1.8e308.
MAX_MAGNITUDE = 1e60
#: Smallest standard deviation of a signal read: the card's priors and the optimiser's tolerances are in signal
#: units, and below this a signal is indistinguishable from rounding noise in them.
MIN_SPREAD = 1e-12


@dataclass
class Signal:
    """The signal ``vida fit`` analyses.

    Attributes
    ----------
    t : ndarray
        Times of the samples used (s).
    y : ndarray
        The signal (signal units) over the segment used.
    dt : float
        Sampling period (s).
    column : str
        Which CSV column the signal came from.
    segment : tuple of int
        ``(first, last + 1)`` row indices of the segment used.
    n_rows : int
        Rows in the file.
    n_invalid : int
        Rows flagged ``ok = 0`` in the file.
    t_all, y_all, ok_all : ndarray
        The whole column, for reports.
    """

    t: np.ndarray
    y: np.ndarray
    dt: float
    column: str
    segment: tuple
    n_rows: int
    n_invalid: int
    t_all: np.ndarray
    y_all: np.ndarray
    ok_all: np.ndarray
    path: str | None = None


def read_table(path: str | os.PathLike) -> dict:
    """Read a tracks CSV into ``{column: float array}``."""
    path = Path(path)
    if path.is_dir():
        raise VidaInputError(f"tracks file '{path}' is a folder; give the CSV written by 'vida track' or 'vida simulate'")
    if not path.is_file():
        raise VidaInputError(f"tracks file '{path}' not found; give the CSV written by 'vida track' or 'vida simulate'")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's byte-order mark is not part of the header
    except UnicodeDecodeError as exc:
        raise VidaInputError(f"'{path}' is not a text CSV (byte {exc.start} is not UTF-8); give the CSV written by "
                             "'vida track' or 'vida simulate'") from None
    except OSError as exc:
        raise VidaInputError(f"cannot read '{path}' ({exc.strerror or exc.__class__.__name__})") from None
    if "\x00" in text:
        raise VidaInputError(f"'{path}' holds NUL bytes: it is a binary file, not a text CSV")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise VidaInputError(f"'{path}' is empty; expected a header line starting with 't'")
    try:
        parsed = list(csv.reader(lines))
    except csv.Error as exc:
        raise VidaInputError(f"'{path}' is not a readable CSV ({exc})") from None
    header = [h.strip() for h in parsed[0]]
    rows = parsed[1:]
    if not rows:
        raise VidaInputError(f"'{path}' has a header but no data rows")
    seen = set()
    for h in header:
        if h == "":
            raise VidaInputError(f"'{path}': the header has an empty column name")
        if h in seen:
            raise VidaInputError(f"'{path}': the header names column '{h}' twice; each column needs its own name")
        seen.add(h)
    cols = {h: [] for h in header}
    for lineno, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise VidaInputError(f"'{path}' line {lineno}: {len(row)} fields, the header has {len(header)}")
        for h, v in zip(header, row):
            v = v.strip()
            try:
                cols[h].append(float(v) if v != "" else np.nan)
            except ValueError:
                raise VidaInputError(f"'{path}' line {lineno}, column '{h}': '{v}' is not a number") from None
    return {h: np.asarray(v, dtype=float) for h, v in cols.items()} | {"__header__": header}


def read_signal(path, column: str | None = None, fps: float | None = None) -> Signal:
    """Read and validate the signal for a fit.

    Parameters
    ----------
    path : str or Path
        Tracks CSV.
    column : str, optional
        Signal column; default ``angle`` if present, else ``x0``.
    fps : float, optional
        Frame rate that overrides the ``t`` column (time stamps rebuilt as
        ``t0 + k / fps``).

    The fit uses the longest run of consecutive valid rows (``ok<i> = 1`` for
    the point the column belongs to; for ``angle`` both points).
    """
    table = read_table(path)
    header = table.pop("__header__")
    if not header or header[0] != "t":
        raise VidaInputError(f"'{path}': the first column must be 't' (seconds); found {header[0] if header else 'nothing'!r}")
    if column is None:
        column = "angle" if "angle" in table else "x0"
    if column == "t" or column.startswith(("ok", "quality")) and column[len("ok" if column.startswith("ok") else "quality"):].isdigit():
        raise VidaInputError(f"--signal {column!r} is the time stamps or a tracking flag, not a signal; choose a position "
                             "or angle column (x0, y0, angle, ...)")
    if column not in table:
        have = ", ".join(h for h in header if h != "t")
        raise VidaInputError(f"'{path}' has no column '{column}' (columns: {have}); choose one with --signal")
    t = table["t"]
    y = table[column]
    n_rows = len(t)
    if fps is not None:
        if not (fps > 0 and np.isfinite(fps)):
            raise VidaInputError(f"--fps must be a positive number, got {fps}")
        t0 = t[0] if np.isfinite(t[0]) else 0.0
        t = t0 + np.arange(n_rows) / fps
    # validity flags of the points the column depends on
    if column == "angle":
        ok_cols = [c for c in ("ok0", "ok1") if c in table]
    elif column[:1] in "xy" and column[1:].isdigit():
        ok_cols = [f"ok{column[1:]}"] if f"ok{column[1:]}" in table else []
    else:
        ok_cols = []
    ok = np.ones(n_rows, dtype=bool)
    for c in ok_cols:
        ok &= table[c] > 0.5
    bad_t = ~np.isfinite(t)
    if np.any(bad_t):
        raise VidaInputError(f"'{path}': column 't' has {bad_t.sum()} NaN/inf values (first at row {np.argmax(bad_t) + 2})")
    bad_y = ~np.isfinite(y) & ok
    if np.any(bad_y):
        raise VidaInputError(
            f"'{path}': column '{column}' has {bad_y.sum()} NaN/inf values in rows marked valid "
            f"(first at row {np.argmax(bad_y) + 2}); mark them ok=0 or remove them"
        )
    if n_rows < 2:
        raise VidaInputError(f"'{path}' has {n_rows} data row; a signal needs many samples")
    dts = np.diff(t)
    if np.any(dts <= 0):
        i = int(np.argmax(dts <= 0)) if n_rows > 1 else 0
        raise VidaInputError(
            f"'{path}': 't' is not increasing (row {i + 3} has t={t[i + 1] if n_rows > 1 else t[0]:g} after {t[i]:g}); "
            "fix the time stamps or pass --fps to rebuild them"
        )
    dt = float((t[-1] - t[0]) / (n_rows - 1))  # the mean step: robust to rounding in the CSV
    dev = np.abs(dts - dt) / dt
    if np.any(dev > UNEVEN_TOLERANCE):
        i = int(np.argmax(dev))
        raise VidaInputError(
            f"'{path}': 't' is unevenly spaced (step {dts[i]:.6g} s at row {i + 3} vs median {dt:.6g} s, "
            f"{100 * dev[i]:.1f}% off, tolerance {100 * UNEVEN_TOLERANCE:g}%); resample the track or pass --fps to override"
        )
    # longest run of valid samples
    best = (0, 0)
    start = None
    for i, v in enumerate(np.append(ok, False)):
        if v and start is None:
            start = i
        elif not v and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    if best[1] - best[0] < 2:
        n_ok = int(ok.sum())
        if n_ok == 0:
            raise VidaInputError(f"'{path}': no valid samples in column '{column}' (all rows flagged ok=0)")
        raise VidaInputError(
            f"'{path}': column '{column}' has {n_ok} valid rows of {n_rows} but no two consecutive ones "
            "(the ok flags alternate); the fit needs a run of consecutive valid samples"
        )
    seg = slice(*best)
    ys = y[seg]
    spread = float(np.max(np.abs(ys - np.mean(ys)))) if np.all(np.isfinite(ys)) else np.inf
    if not spread * len(ys) < MAX_MAGNITUDE:
        raise VidaInputError(
            f"'{path}': column '{column}' swings by up to {spread:.3g} signal units over {len(ys)} samples, too large "
            f"for the periodogram's squares in floating point (|y - mean| x N must stay below {MAX_MAGNITUDE:.0e}); "
            "rescale the column (e.g. to other units) and fit again"
        )
    if np.ptp(ys) == 0 or np.std(ys) < 1e-12 * np.abs(ys).max():
        raise VidaInputError(f"'{path}': column '{column}' is constant; there is no motion to fit")
    if np.std(ys) < MIN_SPREAD:
        raise VidaInputError(
            f"'{path}': column '{column}' varies by only {np.std(ys):.3g} signal units (standard deviation), below "
            f"{MIN_SPREAD:g}; rescale the column (e.g. to other units) and fit again"
        )
    return Signal(
        t=t[seg],
        y=ys,
        dt=dt,
        column=column,
        segment=best,
        n_rows=n_rows,
        n_invalid=int((~ok).sum()),
        t_all=t,
        y_all=y,
        ok_all=ok,
        path=str(path),
    )


def format_table(columns: dict, precision: int = 9) -> str:
    """CSV text from ``{name: array}`` (``t`` must come first)."""
    names = list(columns)
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    arrays = [np.asarray(columns[k]) for k in names]
    fmts = ["{:.12g}" if k == "t" else "{:.%dg}" % precision for k in names]
    for row in zip(*arrays):
        buf.write(",".join(f.format(v) if isinstance(v, (float, np.floating)) else str(v) for f, v in zip(fmts, row)) + "\n")
    return buf.getvalue()


def write_tracks(path, t, points, angle=None) -> None:
    """Write a tracks CSV atomically.

    Parameters
    ----------
    t : array_like
        Times (s).
    points : list of dict
        Per point: ``x``, ``y`` (pixels), optional ``ok`` (bool/int) and ``quality``.
    angle : array_like, optional
        Mast angle (radians); written when given.
    """
    cols = {"t": np.asarray(t, dtype=float)}
    for i, p in enumerate(points):
        n = len(cols["t"])
        cols[f"x{i}"] = np.asarray(p["x"], dtype=float)
        cols[f"y{i}"] = np.asarray(p["y"], dtype=float)
        cols[f"ok{i}"] = np.asarray(p.get("ok", np.ones(n)), dtype=int)
        cols[f"quality{i}"] = np.asarray(p.get("quality", np.ones(n)), dtype=float)
    if angle is not None:
        cols["angle"] = np.asarray(angle, dtype=float)
    write_text_atomic(path, format_table(cols))
