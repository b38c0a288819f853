"""The correlation weighting: each bin's Whittle term divided by its bins' correlation row sum.

A wrapper on either kind (:mod:`.tapered` or :mod:`.debiased`): the expected
periodogram is the base kind's, the log-likelihood
``- sum_k w_k [log lambda_k + I_k / lambda_k]`` with the weights ``w_k`` of
:func:`bin_correlation_weights`, fixed when the wrapper is built (at the
fit's mode, :func:`correlation_at`).
"""
from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from ._fast import whittle_sum
from .base import WhittleLikelihood, no_gain
from .debiased import DebiasedWhittle
from .periodogram import TAPER_FRACTION, taper


#: Bytes of one complex scratch array (a block of rows) in :func:`bin_correlation`.
CORRELATION_BLOCK_BYTES = 32 * 2**20


def bin_correlation(autocov, sigma_noise: float, n: int, bins, fraction: float = TAPER_FRACTION) -> np.ndarray:
    """Correlation matrix of the tapered periodogram's values at ``bins`` under a Gaussian model.

    Exact for a record of length ``n`` with the autocovariance ``autocov``, its
    mean removed and the taper applied: ``C = F D_w P Gamma P D_w F^H`` and the
    pseudo-covariance ``F D_w P Gamma P D_w F^T`` (``P = I - 11'/n``), with
    ``cov(I_j, I_k) = |C_jk|² + |C'_jk|²``.

    Computed a block of rows at a time, never as ``n × n`` arrays: row ``j`` of
    ``C`` over every frequency ``k = 0 .. n-1`` is ``n`` times the inverse DFT of
    ``x_j = D_w P Gamma P D_w phi_j`` (``phi_j(t) = e^{-2 pi i j t / n}``), with
    ``Gamma`` applied through its circulant embedding of length ``2n``, and since
    ``M = D_w P Gamma P D_w`` is real and symmetric ``C'_jk = C_{j, n-k}``.  On
    the embedding's grid the transform of ``D_w phi_j`` is the padded taper's
    shifted by ``2j`` bins, so each row costs two inverse FFTs (of ``2n`` and
    ``n`` points).  Memory:
    the ``M × M`` result and about three times :data:`CORRELATION_BLOCK_BYTES`
    of scratch; time ``O(M n log n)``.

    Parameters
    ----------
    autocov : ndarray, shape (>= n,)
        The signal's autocovariance at lags 0..n-1 (signal units²), without the noise.
    sigma_noise : float
        White tracking noise (signal units).
    n : int
        Record length (samples).
    bins : ndarray of int
        The analysis bins (DFT indices, ``1 <= bins < n / 2``).
    """
    c = np.array(autocov[:n], dtype=float)
    c[0] += sigma_noise**2
    bins = np.asarray(bins)
    size = 2 * n  # the circulant embedding's length: phi_j is then a shift by 2j of its frequencies
    column = np.zeros(size)
    column[:n] = c
    column[n + 1 :] = c[:0:-1]
    eigenvalues = sfft.fft(column).real  # of a real symmetric circulant: real up to rounding
    w = taper(n, fraction)
    w_hat = sfft.fft(w, n=size)  # FFT of the zero-padded taper
    ones_hat = sfft.fft(np.ones(n), n=size)
    m = len(bins)
    c2 = np.empty((m, m))
    block = max(1, CORRELATION_BLOCK_BYTES // (16 * size))
    shifted = np.lib.stride_tricks.sliding_window_view(np.concatenate([w_hat, w_hat[:-1]]), size)
    for start in range(0, m, block):
        rows = bins[start : start + block]
        row = _covariance_rows(rows, shifted, w_hat, ones_hat, eigenvalues, w)
        cov, pseudo = row[:, bins], row[:, n - bins]
        c2[start : start + len(rows)] = cov.real**2 + cov.imag**2 + pseudo.real**2 + pseudo.imag**2
    inv_sd = 1.0 / np.sqrt(np.diag(c2).copy())
    c2 *= inv_sd[:, None]
    c2 *= inv_sd[None, :]
    return c2


def _covariance_rows(rows, shifted, w_hat, ones_hat, eigenvalues, w) -> np.ndarray:
    """Rows ``rows`` of ``C`` over every frequency, divided by ``n`` (:func:`bin_correlation`)."""
    n = len(w)
    # the padded FFT of P D_w phi_j: the taper's, shifted by 2j, less the mean's share (w_hat[2j] / n)
    z = shifted[2 * rows]  # a copy
    z -= (w_hat[2 * rows] / n)[:, None] * ones_hat
    z *= eigenvalues
    x = sfft.ifft(z, axis=1)[:, :n]  # Gamma P D_w phi_j
    del z
    x -= x.mean(axis=1, keepdims=True)
    x *= w
    return sfft.ifft(x, axis=1)


def bin_correlation_weights(corr) -> np.ndarray:
    """Weights ``1 / sum_k corr(I_j, I_k)`` for the Whittle terms, from :func:`bin_correlation`.

    The Whittle likelihood treats the bins as independent.  Where a steep
    spectrum's leaked power dominates (below a wave spectrum's cut-off, at a
    hull's zero) the tapered DFT at many adjacent bins is the same leaked
    peak, and their periodogram values move together (strongly below a boat's
    wave cut-off, hardly at all far above its resonance): counted as independent they overstate what the record
    says about the peak's shape.  Weighting each term by the inverse of its
    row sum counts a block of ``m`` fully correlated bins once (each weight
    ``1/m``) and leaves independent bins at 1 — the effective-sample-size
    correction of equicorrelated observations.
    """
    return 1.0 / np.asarray(corr).sum(axis=1)


def correlation_at(debiased: DebiasedWhittle, theta, log_gain=no_gain) -> np.ndarray:
    """:func:`bin_correlation` of the record's bins under ``theta`` (D,) (the autocovariance from ``debiased``)."""
    theta = np.atleast_2d(theta)
    c = debiased.autocovariance_at(theta, log_gain)[0]
    return bin_correlation(c, float(np.exp(theta[..., 2])[0]), debiased.n, np.arange(1, debiased.n // 2))


class CorrelationWeighted(WhittleLikelihood):
    """``base``'s likelihood with each bin's term weighted by :func:`bin_correlation_weights` of ``corr``.

    Parameters
    ----------
    base : WhittleLikelihood
        The kind whose expected periodogram is used.
    corr : ndarray, shape (M, M)
        The bins' periodogram correlation (:func:`correlation_at`), kept as ``corr``.
    """

    def __init__(self, base: WhittleLikelihood, corr):
        super().__init__(base.record)
        self.base = base
        self.corr = np.asarray(corr, dtype=float)
        self.weights = bin_correlation_weights(self.corr)
        self.power_weighted = self.weights * self.power
        self.name = f"{base.name}, bins weighted by their correlation"

    def log_likelihood(self, theta, log_gain=no_gain) -> np.ndarray:
        """The weighted Whittle log-likelihood per walker of ``theta`` (W, D), shape (W,)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return whittle_sum(self.base.expected(theta, log_gain), self.power_weighted, self.weights, overwrite=True)

    def expected_parts(self, theta, log_gain=no_gain):
        """The base kind's ``(lambda, force_part)`` (the weights change the terms' weights, not ``lambda``)."""
        return self.base.expected_parts(theta, log_gain)
