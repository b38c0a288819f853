"""The correlation weighting: each bin's Whittle term divided by its bins' correlation row sum.

A wrapper on either kind (:mod:`.tapered` or :mod:`.debiased`): the expected
periodogram is the base kind's, the log-likelihood
``- sum_k w_k [log lambda_k + I_k / lambda_k]`` with the weights ``w_k`` of
:func:`bin_correlation_weights`, fixed when the wrapper is built (at the
fit's mode, :func:`correlation_at`).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import toeplitz

from ._fast import whittle_sum
from .base import WhittleLikelihood, no_gain
from .debiased import DebiasedWhittle
from .periodogram import TAPER_FRACTION, taper


def bin_correlation(autocov, sigma_noise: float, n: int, bins, fraction: float = TAPER_FRACTION) -> np.ndarray:
    """Correlation matrix of the tapered periodogram's values at ``bins`` under a Gaussian model.

    Exact for a record of length ``n`` with the autocovariance ``autocov``, its
    mean removed and the taper applied: ``C = F D_w P Gamma P D_w F^H`` and the
    pseudo-covariance ``F D_w P Gamma P D_w F^T`` (``P = I - 11'/n``), with
    ``cov(I_j, I_k) = |C_jk|² + |C'_jk|²``.  Cost: dense ``n × n`` arrays and
    ``2n`` FFTs of length ``n`` (about 1 s at n = 1800).

    Parameters
    ----------
    autocov : ndarray, shape (>= n,)
        The signal's autocovariance at lags 0..n-1 (signal units²), without the noise.
    sigma_noise : float
        White tracking noise (signal units).
    n : int
        Record length (samples).
    bins : ndarray of int
        The analysis bins (DFT indices).
    """
    c = np.array(autocov[:n], dtype=float)
    c[0] += sigma_noise**2
    gam = toeplitz(c)
    row = gam.mean(axis=1)  # P Gamma P: the record's mean removed
    gam -= row[:, None]
    gam -= row[None, :]
    gam += row.mean()
    w = taper(n, fraction)
    gam *= w[:, None]
    gam *= w[None, :]
    x = np.fft.fft(gam, axis=0)[bins]  # F_b M, up to 1/n
    cov = np.conj(np.fft.fft(np.conj(x), axis=1)[:, bins])  # F_b M F_b^H
    pseudo = np.fft.fft(x, axis=1)[:, bins]  # F_b M F_b^T
    c2 = np.abs(cov) ** 2 + np.abs(pseudo) ** 2
    var = np.diag(c2).copy()
    return c2 / np.sqrt(var[:, None] * var[None, :])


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
