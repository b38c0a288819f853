"""The tapered periodogram and the plain Whittle functions (paper §3.3 made exact).

Model: ``y(tau) = x(tau) + e(tau)`` with ``x`` the oscillator driven by a
stationary force of one-sided PSD ``G_u(f)`` and ``e`` white noise of standard
deviation ``sigma_noise``.  For bins ``nu = 1 .. floor(N/2)-1`` the DFT
coefficients are independent complex Gaussians with

    E|Y(nu)|² = lambda_nu = ( S_x(omega_nu) + G_n ) / (2 N T),   G_n = 2 T sigma_noise²
    log L = - sum_nu [ log lambda_nu + |Y(nu)|² / lambda_nu ]

Two refinements, both checked against the time-domain simulator
(``tests/test_likelihood.py``):

* **Taper.** The DFT is taken of the data multiplied by a 10 % split-cosine
  (Tukey) taper normalised to unit mean square.  With the plain rectangular
  window, leakage of the large low-frequency power inflated the high-frequency
  periodogram of a red-forced oscillator 3–2000 times above ``lambda`` (it would
  be read as tracking noise); with the taper the averaged periodogram matches
  ``lambda`` within 3 % across the band and neighbouring bins stay uncorrelated
  (correlation ≈ 0.003).
* **Aliasing.** ``S_x`` is the spectrum of the *sampled* displacement: the
  continuous ``|H|² G_u`` plus its first aliases ``k = ±1`` (frequencies
  ``omega ± 2 pi / T``, where the force spectrum is held at its value at Nyquist).

Everything is vectorised over a leading walker axis.  :func:`model_spectrum` and
:func:`whittle_loglike` are the plain, allocating forms; the likelihood kinds
(:mod:`.tapered`, :mod:`.debiased`) compute the same values in place.
"""
from __future__ import annotations

import numpy as np

#: Fraction of the record tapered (split between both ends).
TAPER_FRACTION = 0.1


def tukey_window(n: int, fraction: float) -> np.ndarray:
    """The Tukey (split-cosine) window of ``n`` points, cosine over ``fraction`` of it.

    As ``scipy.signal.windows.tukey(n, fraction)`` (tested equal), written out so
    that a fit does not import ``scipy.signal`` (~0.9 s).
    """
    if fraction <= 0 or n < 2:
        return np.ones(n)
    if fraction >= 1:
        fraction = 1.0
    x = np.arange(n) / (n - 1)
    w = np.ones(n)
    edge = fraction / 2
    lo, hi = x < edge, x > 1 - edge
    w[lo] = 0.5 * (1 + np.cos(np.pi * (2 * x[lo] / fraction - 1)))
    w[hi] = 0.5 * (1 + np.cos(np.pi * (2 * x[hi] / fraction - 2 / fraction + 1)))
    return w


def taper(n: int, fraction: float = TAPER_FRACTION) -> np.ndarray:
    """The split-cosine taper, normalised so that ``mean(w²) = 1``."""
    w = tukey_window(n, fraction)
    return w / np.sqrt(np.mean(w**2))


def tapered_power(y, fraction: float = TAPER_FRACTION) -> np.ndarray:
    """``|Y_w(nu)|²`` for ``nu = 1 .. floor(N/2)-1``, with the mean removed before tapering."""
    y = np.asarray(y, dtype=float)
    n = y.shape[-1]
    Yw = np.fft.rfft((y - y.mean()) * taper(n, fraction)) / n
    Yw = Yw[1 : n // 2]
    return Yw.real**2 + Yw.imag**2


def _h2(w2, omega0_2, gamma_2):
    d = omega0_2 - w2
    return 1.0 / (d * d + gamma_2 * w2)


def model_spectrum(omega, omega0, gamma, sigma_noise, log_psd, log_psd_nyquist, dt, n, aliases=True):
    """Expected periodogram ``lambda`` (signal²), vectorised over walkers.

    Parameters
    ----------
    omega : ndarray, shape (M,)
        Bin angular frequencies (rad/s).
    omega0, gamma, sigma_noise : ndarray, shape (W,) or scalars
        rad/s, 1/s, signal units.
    log_psd : ndarray, shape (W, M)
        ``ln G_u`` at the bins ((signal/s²)²/Hz).
    log_psd_nyquist : ndarray, shape (W,)
        ``ln G_u`` at and beyond Nyquist (used for the aliases).
    dt : float
        Sampling period (s).
    n : int
        Number of samples.

    Returns
    -------
    lam : ndarray, shape (W, M)
    force_part : ndarray, shape (W, M)
        The oscillator × force part ``S_x / (2 N T)`` alone.
    """
    omega0 = np.atleast_1d(omega0)[:, None]
    gamma = np.atleast_1d(gamma)[:, None]
    sigma_noise = np.atleast_1d(sigma_noise)[:, None]
    o2, g2 = omega0 * omega0, gamma * gamma
    w2 = omega * omega
    s_x = _h2(w2, o2, g2) * np.exp(log_psd)
    if aliases:
        ws = 2.0 * np.pi / dt
        alias = _h2((omega - ws) ** 2, o2, g2) + _h2((omega + ws) ** 2, o2, g2)
        s_x = s_x + alias * np.exp(np.atleast_1d(log_psd_nyquist))[:, None]
    norm = 1.0 / (2.0 * n * dt)
    force_part = s_x * norm
    lam = force_part + (2.0 * dt * norm) * sigma_noise * sigma_noise
    return lam, force_part


def whittle_loglike(power, lam) -> np.ndarray:
    """``- sum [log lambda + P / lambda]`` over the last axis; non-finite -> ``-inf``.

    Parameters
    ----------
    power : ndarray, shape (M,)
        Observed (tapered) periodogram.
    lam : ndarray, shape (..., M)
        Expected periodogram.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ll = -np.sum(np.log(lam) + power / lam, axis=-1)
    return np.where(np.isfinite(ll), ll, -np.inf)
