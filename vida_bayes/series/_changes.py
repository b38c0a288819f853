"""The change-point check: the posterior probability that a quantity differs between two windows.

The windows are fitted apart, on disjoint data, so their posteriors are
independent: the ratio ``x_after / x_before`` of a draw of each is a draw of
the ratio's posterior.  For every quantity and every pair of consecutive
*disjoint* windows (window ``k`` and the first fitted window starting at or
after its end; overlapping windows share data, so their posteriors are not
independent), the check computes

* ``P(ratio > 1)`` over all pairs of draws (every draw of one window against
  every draw of the other), and reports ``probability = max(P, 1 - P)``, the
  posterior probability of the direction the quantity moved in;
* the 5, 50 and 95 % quantiles of the ratio over pairs of draws.

**Threshold.**  With no change, ``1 - probability`` behaves as a two-sided
p-value's half (uniform on ``[0, 1/2]`` for calibrated posteriors), so a test
passes ``1 - probability < c`` with chance ``2c``.  A series has ``m`` tests
(pairs × quantities); a change is listed when ``probability > 1 - alpha /
(2 m)`` with ``alpha = FAMILY_ALPHA`` (Bonferroni): the chance of any false
alarm in a constant series is at most ``alpha``, however many windows.  The
correlation between quantities of one window (``f0`` and ``zeta``, say) only
makes the bound conservative.
"""
from __future__ import annotations

import numpy as np

#: The quantities the check runs on, when the fit folder has them (positive by construction).
CHANGE_QUANTITIES = ("f0", "zeta", "sigma_noise", "wind_mean_speed", "wind_turbulence_intensity",
                     "wave_height_significant", "wave_period_peak")
#: Chance of at least one false alarm in a series with no change (family-wise, over all tests).
FAMILY_ALPHA = 0.05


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
