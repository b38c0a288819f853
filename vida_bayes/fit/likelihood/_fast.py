"""The in-place arithmetic the likelihood kinds share: coefficient rows, the sum of logs, the Whittle sum.

Private: :mod:`.tapered` and :mod:`.debiased` build their expected
periodograms from these pieces; the values equal the plain functions of
:mod:`.periodogram` to rounding (tested against dense references).
"""
from __future__ import annotations

import numpy as np

#: Fast-path limit on ``(omega0 / gamma)²``.  The kernels expand ``|H|^-2`` as
#: ``w^4 + (gamma² - 2 omega0²) w² + omega0^4``, whose rounding error near the
#: resonance is ``~ 4 eps (omega0 / gamma)²`` relative (1e-9 at a quality factor of
#: 500; every card's prior stops at 50); walkers beyond it, or with ``omega0`` above
#: Nyquist (where the aliases resonate too), are computed the plain way
#: (:func:`~.periodogram.model_spectrum`).
FAST_Q2_MAX = 2.5e5


def _oscillator_features(w2, scale):
    """``[w^4, w^2, 1] / scale``, shape (3, M): ``coef @ features`` is ``|H(w)|^-2 / scale``."""
    return np.stack([w2 * w2, w2, np.ones_like(w2)]) / scale


def _alias_features(omega, ws, scale):
    """Features of ``D1 + D2`` (3, M) and of ``D1 D2`` (6, M) for the aliases ``omega -/+ ws``.

    With ``u = [1, c, omega0^4]`` (``c = gamma² - 2 omega0²``), ``D_k = f_k . u``
    and ``D1 D2`` is linear in the monomials ``[1, c, o4, c², c o4, o4²]``: the
    alias pair ``1/D1 + 1/D2 = (D1 + D2) / (D1 D2)`` then costs two small
    matrix products and one division instead of two reciprocals and a sum.
    """
    one = np.ones_like(omega)
    a1, a2 = (omega - ws) ** 2, (omega + ws) ** 2
    f1, f2 = np.stack([a1 * a1, a1, one]), np.stack([a2 * a2, a2, one])
    prod = np.stack([f1[0] * f2[0], f1[0] * f2[1] + f1[1] * f2[0], f1[0] * f2[2] + f1[2] * f2[0],
                     f1[1] * f2[1], f1[1] * f2[2] + f1[2] * f2[1], f1[2] * f2[2]])
    return (f1 + f2) * scale, prod


#: Bins multiplied together before one logarithm in :func:`sum_log_bins` (``2**levels``).
SUM_LOG_LEVELS = 3
_TINY = np.finfo(float).tiny


def sum_log_bins(x, scratch, levels: int = SUM_LOG_LEVELS) -> np.ndarray:
    """``np.log(x).sum(axis=0)`` for positive ``x`` (M, W), one logarithm per ``2**levels`` bins.

    numpy's float64 logarithm costs about fifteen multiplications on this
    project's AVX2 machine (float32's, vectorised, is 5x faster) and was a
    quarter of the tapered likelihood; the log of a product
    of eight expected powers is the sum of their logs to a few ulps.  The
    halves multiplied are contiguous blocks when ``x`` is C-ordered (bins
    first).  Columns with a zero, negative or NaN entry, or whose products
    leave the normal range (powers beyond about ``1e±38``), are summed the
    direct way, so the result equals the direct sum to rounding everywhere.

    Parameters
    ----------
    x : ndarray, shape (M, W)
        Left unchanged.
    scratch : ndarray, shape (>= max(M // 2, 1), W)
        Overwritten.
    """
    a = x
    with np.errstate(over="ignore", under="ignore"):  # products out of range are caught below
        for _ in range(levels):
            m = a.shape[0]
            h = m // 2
            if h == 0:
                break
            out = scratch[:h]
            np.multiply(a[:h], a[h : 2 * h], out=out)
            if m % 2:
                out[0] *= a[2 * h]
            a = out
    if a is x:  # a single bin: nothing to multiply, and x must be left unchanged
        a = scratch[: x.shape[0]]
        a[...] = x
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # a product of two negative powers is positive: check the factors too (whole-array minima are cheap)
        if x.min() > 0.0 and a.min() >= _TINY:
            bad = None
        else:
            bad = ~((x.min(axis=0) > 0.0) & (a.min(axis=0) >= _TINY))  # NaN fails both
        np.log(a, out=a)
        total = a.sum(axis=0)
        overflow = ~np.isfinite(total)
        bad = overflow if bad is None else bad | overflow
        if bad.any():
            total[bad] = np.log(x[:, bad]).sum(axis=0)
    return total


class _Coefficients:
    """Per-walker coefficient rows for the kernels' matrix products, in one (W, 15) buffer.

    Columns: ``0:6`` the monomials ``[1, c, o4, c², c o4, o4²]``; ``6:9``
    ``t u`` (``t`` the alias level); ``9:15`` ``nn`` times the monomials (``nn``
    the noise level), so that ``nn + t/D1 + t/D2 = (t (D1+D2) + nn D1 D2) / (D1 D2)``
    is one ratio of two matrix products (no per-walker broadcast pass over the bins).
    """

    def __init__(self, w: int):
        self.V = np.empty((w, 15))
        self.V[:, 0] = 1.0
        V = self.V
        self.c, self.o4, self.c_o4, self.sq, self.o4sq = V[:, 1], V[:, 2], V[:, 1:3], V[:, 3:5], V[:, 5]
        self.t, self.tu, self.tu_full = V[:, 6], V[:, 7:9], V[:, 6:9]
        self.u, self.mono, self.num, self.num_t = V[:, :3], V[:, :6], V[:, 9:15], V[:, 6:15]

    def fill(self, omega0, gamma, t, nn=None):
        """Fill the rows; returns ``(omega0², (omega0/gamma)²)`` for the fast-path test."""
        o2 = omega0 * omega0
        g2 = gamma * gamma
        np.multiply(o2, o2, out=self.o4)
        np.subtract(g2, o2 + o2, out=self.c)
        np.multiply(self.c_o4, self.c[:, None], out=self.sq)
        np.multiply(self.o4, self.o4, out=self.o4sq)
        self.t[:] = t
        np.multiply(self.c_o4, t[:, None], out=self.tu)
        if nn is not None:
            np.multiply(self.mono, nn[:, None], out=self.num)
        return o2, o2 / g2


def _slow_walkers(o2, q2, wn2):
    """Boolean mask of walkers the fast path must not take (see :data:`FAST_Q2_MAX`), or ``None``."""
    if q2.max() < FAST_Q2_MAX and o2.max() <= wn2:
        return None
    slow = ~((q2 < FAST_Q2_MAX) & (o2 <= wn2))  # NaN -> slow
    return slow if slow.any() else None


def whittle_sum(lam, power_weighted, weights, scratch=None, overwrite: bool = False) -> np.ndarray:
    """``- sum_k w_k [log lam_k + P_k / lam_k]`` over the bins of ``lam`` (W, M); non-finite -> ``-inf``.

    Parameters
    ----------
    lam : ndarray, shape (W, M)
        Expected periodogram per walker.
    power_weighted : ndarray, shape (M,)
        ``w_k P_k``: the weights times the observed periodogram.
    weights : ndarray, shape (M,)
        ``w_k`` (all 1 for the unweighted likelihood).
    scratch : ndarray, shape (W, M), optional
        Overwritten (saves an allocation).
    overwrite : bool
        Whether ``lam`` may be used as scratch too.
    """
    lam = np.asarray(lam, dtype=float)
    r = np.empty_like(lam) if scratch is None or scratch is lam or scratch.shape != lam.shape else scratch
    x = lam if overwrite else np.empty_like(lam)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        np.divide(1.0, lam, out=r)
        ll = r @ power_weighted
        # (sum_log_bins would multiply strided columns here, walkers first: measured no faster)
        np.log(lam, out=x)
        ll += x @ weights
        np.negative(ll, out=ll)
    return np.where(np.isfinite(ll), ll, -np.inf)
