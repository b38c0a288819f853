"""The DFT with the paper's convention (§3.2) and the quantities built on it.

For samples ``y(tau)``, ``tau = 0..N-1`` at period ``T`` (s)::

    Y(nu) = (1/N) sum_tau y(tau) exp(-j 2 pi nu tau / N)
    omega_nu = 2 pi nu / (N T)            (rad/s)
    x_i = 2 |Y(i)|                        (amplitude at bin i)

The likelihood and the paper's estimator use the bins ``nu = 1 .. floor(N/2) - 1``
(DC and Nyquist excluded): :func:`analysis_bins`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def dft(y) -> np.ndarray:
    """Paper-convention DFT of a real series, bins ``0 .. floor(N/2)``: ``rfft(y) / N``."""
    y = np.asarray(y, dtype=float)
    return np.fft.rfft(y) / y.shape[-1]


def inverse_dft(Y_half, n: int) -> np.ndarray:
    """Inverse of :func:`dft`: the real series of length ``n`` with these bins."""
    return np.fft.irfft(np.asarray(Y_half) * n, n=n)


def angular_frequencies(n: int, dt: float) -> np.ndarray:
    """``omega_nu = 2 pi nu / (N T)`` for ``nu = 0 .. floor(N/2)`` (rad/s)."""
    return 2.0 * np.pi * np.arange(n // 2 + 1) / (n * dt)


@dataclass(frozen=True)
class Spectrum:
    """The analysis bins of one series.

    Attributes
    ----------
    nu : ndarray of int
        Bin indices ``1 .. floor(N/2)-1``.
    omega : ndarray
        Angular frequencies of those bins (rad/s).
    freq : ndarray
        Frequencies (Hz).
    Y : ndarray of complex
        Paper-convention DFT coefficients at those bins.
    power : ndarray
        ``|Y(nu)|²`` (signal units²): the periodogram the paper inspects.
    n : int
        Number of samples N.
    dt : float
        Sampling period T (s).
    mean : float
        ``Y(0)``, the sample mean.
    """

    nu: np.ndarray
    omega: np.ndarray
    freq: np.ndarray
    Y: np.ndarray
    power: np.ndarray
    n: int
    dt: float
    mean: float

    @property
    def duration(self) -> float:
        """Record length ``N T`` (s)."""
        return self.n * self.dt


def analysis_bins(y, dt: float) -> Spectrum:
    """DFT of ``y`` restricted to the bins ``1 .. floor(N/2)-1`` (DC, Nyquist excluded)."""
    y = np.asarray(y, dtype=float)
    n = y.shape[-1]
    Y_all = dft(y)
    nu = np.arange(1, n // 2)
    omega = 2.0 * np.pi * nu / (n * dt)
    Y = Y_all[1 : n // 2]
    return Spectrum(
        nu=nu,
        omega=omega,
        freq=omega / (2.0 * np.pi),
        Y=Y,
        power=(Y.real**2 + Y.imag**2),
        n=n,
        dt=float(dt),
        mean=float(Y_all[0].real),
    )


def psd_to_bin_variance(psd_one_sided, n: int, dt: float):
    """Expected ``|Y(nu)|²`` of a process with one-sided PSD ``G`` (units²/Hz): ``G / (2 N T)``."""
    return np.asarray(psd_one_sided) / (2.0 * n * dt)


def white_noise_psd(sigma, dt: float):
    """One-sided PSD of white noise of standard deviation ``sigma`` sampled at ``dt``: ``2 T sigma²``."""
    return 2.0 * dt * np.asarray(sigma) ** 2
