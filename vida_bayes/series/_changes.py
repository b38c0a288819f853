"""The change-point check: the posterior probability that a quantity differs between two windows.

What is compared
----------------
The check asks whether the *process* changed (the tree, the wind's regime, the
sea state), not whether two stretches of record differ: any two stretches of a
turbulent record differ.  So it compares only quantities whose window
posteriors describe the process:

* the oscillator's sampled parameters ``f0``, ``zeta``, ``sigma_noise``, and a
  parametric phenomenon's sampled process parameters (the von Kármán/Kaimal
  wind's ``wind_mean_speed`` and ``wind_turbulence_intensity``, the JONSWAP
  sea's ``jonswap_hs`` and ``jonswap_tp``) — every quantity of
  :data:`CHANGE_QUANTITIES` a window's ``posterior.nc`` holds;
* the mean wind speed of a free-spectrum wind card, as the *process* mean
  (:func:`process_mean_draws`): that card's ``wind_mean_speed`` is the mean of
  the window's ``V(t)`` draws, a realised-record statistic whose posterior is
  narrower than the window-to-window scatter of 10-minute means of a steady
  turbulent wind (about ``I sqrt(2 L / (V T))``, 4 % for ``I = 0.2``,
  ``L = 60`` m, ``V = 6`` m/s, ``T = 600`` s).  The scatter is added back from
  the window itself by batch means.

Left out: the realised-record statistics of the free spectra —
``wind_turbulence_intensity`` (std/mean of ``V(t)`` over the window),
``wave_height_significant`` and ``wave_period_peak`` (from the elevation
draws), ``wind_record_*``.  Their posteriors are sharp and they vary from
window to window in a constant process, so a check on them flags changes that
are not there; they are still in ``series.csv``, ``series.nc`` and the page.

Constants the data do not measure and the windows share — the wind card's
drag factor ``kappa`` (``u = kappa V²``: drag coefficient, diameter, wood
density, pixel scale) — are cancelled: the mean speeds are compared as
``sqrt(kappa) V̄``, the part the record measures (the mean force fixes
``kappa V̄²``).  Each window draws ``kappa`` from its prior on its own, so
comparing ``V̄`` itself would add that prior's spread (about 25 % per window
for the tree card) to every ratio and hide a 4 → 7 m/s step.  The ratio
of ``sqrt(kappa) V̄`` is the ratio of the mean speeds for the same branch.

The test
--------
The windows are fitted apart, on disjoint data, so their posteriors are
independent: the ratio ``x_after / x_before`` of a draw of each is a draw of
the ratio's posterior.  For every compared quantity and every pair of
consecutive *disjoint* windows (window ``k`` and the first fitted window
starting at or after its end; overlapping windows share data, so their
posteriors are not independent), the check computes

* ``P(ratio > 1)`` over all pairs of draws (every draw of one window against
  every draw of the other), and reports ``probability = max(P, 1 - P)``, the
  posterior probability of the direction the quantity moved in;
* the 5, 50 and 95 % quantiles of the ratio over pairs of draws.

**Threshold.**  With no change, ``1 - probability`` behaves as half a
two-sided p-value (uniform on ``[0, 1/2]`` for calibrated posteriors), so one
test passes ``1 - probability < c`` with chance ``2c``.  A series has ``m``
tests (pairs × compared quantities); a change is listed when ``probability >
1 - alpha / (2 m)`` with ``alpha = FAMILY_ALPHA`` (Bonferroni): the chance of
any false alarm in a constant series is at most ``alpha``, however many
windows and quantities.  Bonferroni needs no independence; the correlation
between quantities of one window (``f0`` and ``zeta``) and between the pairs
sharing a window only makes the bound conservative.  Counting every test is
what keeps the guarantee about the *series* (one alarm anywhere is what a user
acts on); counting per quantity would allow ``alpha`` per quantity.  The
price is small: the threshold grows like ``sqrt(2 ln m)`` standard deviations
(3.0 for ``m = 20``), and a step of the mean wind from 4 to 7 m/s is many times that.
The guarantee holds as far as the posteriors are calibrated; the benchmark
(``benchmarks/bench_series.py``, part ``false_alarm``) measures the rate on
constant-wind records.  Derivation and the measured rates: ``docs/series.md``.
"""
from __future__ import annotations

import numpy as np

#: The process quantities the check compares when a window's posterior samples them (positive by construction);
#: ``wind_mean_speed`` of a free-spectrum wind card is compared as the process mean (:func:`process_mean_draws`).
CHANGE_QUANTITIES = ("f0", "zeta", "sigma_noise", "wind_mean_speed", "wind_turbulence_intensity",
                     "jonswap_hs", "jonswap_tp")
#: Chance of at least one false alarm in a series with no change (family-wise, over all tests).
FAMILY_ALPHA = 0.05
#: Batches a window's record is cut into for the spread of its mean (:func:`mean_spread`).
N_BATCHES = 10


def mean_spread(records, n_batches: int = N_BATCHES) -> float:
    """Relative standard deviation of a stationary record's mean, by batch means.

    The record (each row one draw of it) is cut into ``n_batches`` equal
    batches; the standard deviation of the batch means over ``sqrt(n_batches)``
    estimates that of the whole record's mean about the process mean, for gusts
    whose correlation time is short against a batch.  Returned relative to the
    record's mean, the median over the draws.

    Parameters
    ----------
    records : array_like, (n_draws, n_times) or (n_times,)
        Positive records (e.g. ``sqrt(kappa) V(t)``, m/s up to the common factor).
    n_batches : int
        Batches (>= 2).
    """
    x = np.atleast_2d(np.asarray(records, float))
    n = x.shape[1] // n_batches * n_batches
    if n_batches < 2 or n < n_batches:
        raise ValueError(f"need at least {n_batches} >= 2 samples to cut into {n_batches} batches")
    means = x[:, :n].reshape(x.shape[0], n_batches, -1).mean(axis=2)
    sd = means.std(axis=1, ddof=1) / np.sqrt(n_batches)
    return float(np.median(sd / x[:, :n].mean(axis=1)))


def process_mean_draws(record_means, spread: float, rng, n_batches: int = N_BATCHES):
    """Draws of a process mean from draws of one record's mean and that mean's relative spread.

    With the batch-means spread ``s`` (relative, :func:`mean_spread`), the process
    mean is the record's times ``exp(s t)``, ``t`` Student's with ``n_batches - 1``
    degrees of freedom (the spread is itself estimated from ``n_batches`` batches;
    flat prior on the log mean).  ``rng`` makes the draws reproducible.
    """
    m = np.asarray(record_means, float)
    return m * np.exp(spread * rng.standard_t(n_batches - 1, size=m.shape))


def probability_greater(after, before) -> float:
    """``P(after > before)`` over every pair of draws (ties count a half)."""
    a = np.sort(np.asarray(after, float))
    b = np.asarray(before, float)
    below = np.searchsorted(a, b, side="right")  # draws of ``after`` <= each draw of ``before``
    strictly = np.searchsorted(a, b, side="left")
    greater = len(a) - below
    ties = below - strictly
    return float((greater + 0.5 * ties).sum() / (len(a) * len(b)))


def ratio_quantiles(after, before) -> tuple[float, float, float]:
    """5, 50, 95 % quantiles of ``after / before`` over every pair of draws."""
    r = np.asarray(after, float)[:, None] / np.asarray(before, float)[None, :]
    return tuple(float(q) for q in np.percentile(r, [5, 50, 95]))


def comparison_pairs(windows) -> list[tuple[int, int]]:
    """``(before, after)`` indices into ``windows`` (fitted, in time order): each with the next disjoint one."""
    pairs = []
    for i, w in enumerate(windows):
        for j in range(i + 1, len(windows)):
            if windows[j].start_s >= w.end_s - 1e-9 * (w.end_s - w.start_s):
                pairs.append((i, j))
                break
    return pairs


def threshold(n_tests: int, alpha: float = FAMILY_ALPHA) -> float:
    """The probability a change must exceed to be listed among ``n_tests`` tests."""
    return 1.0 - alpha / (2 * max(1, n_tests))


def find_changes(windows, draws: dict, alpha: float = FAMILY_ALPHA) -> dict:
    """Every test and the changes above the threshold.

    Parameters
    ----------
    windows : list of Window
        The fitted windows, in time order.
    draws : dict
        ``{quantity: array (n_windows, n_draws)}``, positive.

    Returns
    -------
    dict
        ``threshold``, ``n_tests``, ``alpha``, ``tests`` (every comparison) and ``changes``
        (those above the threshold), each ``{"quantity", "before_window", "after_window",
        "probability", "ratio_q05", "ratio_q50", "ratio_q95"}``.
    """
    pairs = comparison_pairs(windows)
    names = [q for q in CHANGE_QUANTITIES if q in draws]
    n_tests = len(pairs) * len(names)
    cut = threshold(n_tests, alpha)
    tests = []
    for q in names:
        x = np.asarray(draws[q], float)
        for i, j in pairs:
            p = probability_greater(x[j], x[i])
            q05, q50, q95 = ratio_quantiles(x[j], x[i])
            tests.append({"quantity": q, "before_window": windows[i].index, "after_window": windows[j].index,
                          "probability": max(p, 1.0 - p), "ratio_q05": q05, "ratio_q50": q50, "ratio_q95": q95})
    return {"alpha": alpha, "n_tests": n_tests, "threshold": cut, "tests": tests,
            "changes": [t for t in tests if t["probability"] > cut]}


def describe_change(change: dict, windows_by_index: dict) -> str:
    """A sentence for the report: "f0 dropped by 4–7 % after 600 s (P = 0.999)"."""
    lo, mid, hi = change["ratio_q05"], change["ratio_q50"], change["ratio_q95"]
    verb = "rose" if mid > 1 else "dropped"
    a, b = sorted(abs(100 * (v - 1)) for v in (lo, hi)) if (lo - 1) * (hi - 1) > 0 else (0.0, max(abs(100 * (lo - 1)), abs(100 * (hi - 1))))
    after = windows_by_index[change["after_window"]]
    return (f"{change['quantity']} {verb} by {a:.3g}–{b:.3g} % (90 % interval; median {100 * (mid - 1):+.3g} %) "
            f"between window {change['before_window']} and window {change['after_window']} "
            f"(starting {after.start_s:g} s), P = {change['probability']:.4f}")
