"""The Whittle likelihood of the tracked signal (DESIGN.md, paper §3.3 made exact).

Model: ``y(tau) = x(tau) + e(tau)`` with ``x`` the oscillator driven by a
stationary force of one-sided PSD ``G_u(f)`` and ``e`` white noise of standard
deviation ``sigma_noise``.  For bins ``nu = 1 .. floor(N/2)-1`` the DFT
coefficients are independent complex Gaussians with

    E|Y(nu)|² = lambda_nu = ( S_x(omega_nu) + G_n ) / (2 N T),   G_n = 2 T sigma_noise²
    log L = - sum_nu [ log lambda_nu + |Y(nu)|² / lambda_nu ]

Two refinements, both measured against the time-domain simulator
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

Everything is vectorised over a leading walker axis.
"""
from __future__ import annotations

import numpy as np
from scipy.signal.windows import tukey

#: Fraction of the record tapered (split between both ends).
TAPER_FRACTION = 0.1


def taper(n: int, fraction: float = TAPER_FRACTION) -> np.ndarray:
    """The split-cosine taper, normalised so that ``mean(w²) = 1``."""
    w = tukey(n, fraction) if fraction > 0 else np.ones(n)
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


class WhittleKernel:
    """Fast, allocation-free evaluation of :func:`model_spectrum` and :func:`whittle_loglike`.

    Numpy temporaries of shape (walkers, bins) are large enough to be mapped
    afresh from the OS on every call, which cost 5× the arithmetic; this
    class keeps preallocated buffers per walker count and computes in place.
    The result equals ``whittle_loglike(power, model_spectrum(...)[0])``
    (tested).

    Parameters
    ----------
    omega : ndarray, shape (M,)
        Bin angular frequencies (rad/s).
    power : ndarray, shape (M,)
        Observed tapered periodogram.
    B : ndarray, shape (M, K)
        Knot interpolation matrix (``ln G = L @ B.T``).
    dt : float
    n : int
    aliases : bool
    """

    def __init__(self, omega, power, B, dt: float, n: int, aliases: bool = True):
        self.w2 = omega * omega
        self.w4 = self.w2 * self.w2
        ws = 2.0 * np.pi / dt
        self.a2 = np.stack([(omega - ws) ** 2, (omega + ws) ** 2])
        self.a4 = self.a2 * self.a2
        self.power = np.asarray(power, dtype=float)
        self.BT = np.ascontiguousarray(B.T)
        self.norm = 1.0 / (2.0 * n * dt)
        self.noise_norm = 2.0 * dt * self.norm
        self.aliases = aliases
        self._buffers = {}

    def _bufs(self, w: int):
        if w not in self._buffers:
            m = self.w2.shape[0]
            self._buffers[w] = (np.empty((w, m)), np.empty((w, m)), np.empty((w, m)))
        return self._buffers[w]

    def loglike(self, omega0, gamma, sigma_noise, log_psd_knots, log_gain=None, log_gain_nyquist=None) -> np.ndarray:
        """Whittle log-likelihood per walker, shape (W,); non-finite -> ``-inf``.

        ``log_gain`` (W, M), optional, is added to ``ln G`` at the bins (a
        phenomenon's transfer, e.g. a hull's wave moment); ``log_gain_nyquist``
        (W,) to the alias level.
        """
        w = log_psd_knots.shape[0]
        lam, tmp, g = self._bufs(w)
        o2 = (omega0 * omega0)[:, None]
        c = (gamma * gamma)[:, None] - 2.0 * o2
        o4 = o2 * o2
        np.matmul(log_psd_knots, self.BT, out=g)
        if log_gain is not None:
            g += log_gain
        np.exp(g, out=g)
        # |H|^2 = 1 / (w^4 + w^2 (gamma^2 - 2 omega0^2) + omega0^4)
        np.multiply(self.w2, c, out=lam)
        lam += self.w4
        lam += o4
        np.reciprocal(lam, out=lam)
        lam *= g
        if self.aliases:
            g_nyq = log_psd_knots[:, -1] if log_gain_nyquist is None else log_psd_knots[:, -1] + log_gain_nyquist
            g_nyq = np.exp(g_nyq)[:, None]
            for k in range(2):
                np.multiply(self.a2[k], c, out=tmp)
                tmp += self.a4[k]
                tmp += o4
                np.reciprocal(tmp, out=tmp)
                tmp *= g_nyq
                lam += tmp
        lam *= self.norm
        lam += (self.noise_norm * sigma_noise * sigma_noise)[:, None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            np.divide(self.power, lam, out=tmp)
            np.log(lam, out=lam)
            lam += tmp
            ll = -lam.sum(axis=1)
        return np.where(np.isfinite(ll), ll, -np.inf)


class DebiasedKernel:
    """The debiased Whittle likelihood (Sykulski et al. 2019) for the tapered periodogram.

    The expected tapered periodogram is computed exactly (up to the sampling
    of the spectrum on a grid twice as fine as the DFT's) from the
    autocovariance: with ``a(tau) = sum_t w_t w_{t+tau}``,

        E|Z(nu)|² = (1/N²) sum_tau a(tau) c(tau) e^{-2 pi i nu tau / N},

    ``c = irfft(S)`` of the two-sided model spectrum (aliases included).  This
    takes leakage into account, which the plain approximation cannot when the
    spectrum falls by many decades (a wave spectrum's cut-off below its
    peak, a hull's zero): there the leaked power is far above the model's.
    Cost: two FFTs of length 2N per walker.
    """

    def __init__(self, omega, power, B_fine, freq_fine, dt: float, n: int, fraction: float = TAPER_FRACTION):
        self.power = np.asarray(power, dtype=float)
        self.n, self.dt = n, dt
        self.freq_fine = freq_fine  # 0 .. Nyquist in steps of 1/(2 N T)
        self.w_fine = 2 * np.pi * freq_fine
        self.B_fine = B_fine
        w = taper(n, fraction)
        a = np.correlate(w, w, mode="full")  # lags -(N-1)..(N-1)
        # the lag window on lags 0..N (lag N does not occur): even sequences of period 2N
        # make both transforms DCT-Is of length N + 1 (half the work of 2N-point FFTs)
        half = np.zeros(n + 1)
        half[:n] = a[n - 1 :]
        self.a_half = half
        self.bins = 2 * np.arange(1, n // 2)

    def expected(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq):
        """Expected tapered periodogram at the analysis bins, (W, M)."""
        o2 = (omega0 * omega0)[:, None]
        g2 = (gamma * gamma)[:, None]
        w2 = self.w_fine**2
        s = np.exp(log_psd_fine) / ((o2 - w2) ** 2 + g2 * w2)
        ws = 2 * np.pi / self.dt
        for sign in (-1.0, 1.0):
            wa2 = (self.w_fine + sign * ws) ** 2
            s = s + np.exp(log_nyq)[:, None] / ((o2 - wa2) ** 2 + g2 * wa2)
        from scipy.fft import dct

        # c(tau) = irfft(S_two-sided = G/2, 2N) / T  ==  DCT-I(G/2) / (2N T) for an even spectrum
        c = dct(s, type=1, axis=1) * (0.5 / (2 * self.n * self.dt))
        c *= self.a_half
        e = dct(c, type=1, axis=1) / self.n**2
        return e[:, self.bins] + (sigma_noise**2 / self.n)[:, None]
