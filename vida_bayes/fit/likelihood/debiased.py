"""The debiased Whittle likelihood: the exact expected tapered periodogram, leakage and all.

For a resonance narrow against the record (fewer than about 15 amplitude
decay times ``2 / gamma``) or a spectrum that falls by decades (a wave
spectrum's cut-off, a hull's zero), the taper's window moves power between
bins; the plain ``lambda`` of :mod:`.tapered` cannot see it, and the fit
reads the blur as damping.  This kind computes ``E|Z(nu)|²`` from the model's
autocovariance instead.
"""
from __future__ import annotations

import numpy as np
from scipy.fft import dct, rfft

from ..spectrum import interpolation_matrix
from ._fast import FAST_Q2_MAX, _alias_features, _Coefficients, _oscillator_features, _slow_walkers, whittle_sum  # noqa: F401
from .base import SpectralRecord, WhittleLikelihood, no_gain
from .periodogram import TAPER_FRACTION, taper


class DebiasedWhittle(WhittleLikelihood):
    """The debiased Whittle likelihood (Sykulski et al. 2019) for the tapered periodogram.

    The expected tapered periodogram is computed exactly (up to the sampling
    of the spectrum on a grid twice as fine as the DFT's) from the
    autocovariance: with ``a(tau) = sum_t w_t w_{t+tau}``,

        E|Z(nu)|² = (1/N²) sum_tau a(tau) c(tau) e^{-2 pi i nu tau / N},

    ``c = irfft(S)`` of the two-sided model spectrum (aliases included), and
    the subtraction of the record's mean before tapering (:func:`tapered_power`)
    is modelled too: with ``r_t = sum_s c(t - s)`` and ``W(nu) = sum_t w_t e^{-2 pi i nu t / N}``,

        E|Z(nu)|² = E_0(nu) - (2/N³) Re[W*(nu) sum_t w_t r_t e^{-2 pi i nu t/N}] + |W(nu)|² (sum_t r_t) / N⁴.

    (On a boat's record, whose low-frequency power is only leakage, the lowest
    bins are several times the model without the mean terms.)  This
    takes leakage into account, which the plain approximation cannot when the
    spectrum falls by many decades (a wave spectrum's cut-off below its
    peak, a hull's zero): there the leaked power is far above the model's.
    Cost: a DCT-I of length N + 1 and, for even N, one of length N/2 + 1 per
    walker (only the even outputs of the second transform are analysis bins).
    The spectrum on the fine grid is built like :class:`~.tapered.TaperedWhittle`'s
    (matrix products, no broadcast passes); walkers outside the fast path's
    accuracy bound (:data:`FAST_Q2_MAX`) take the plain two-DCT route.

    Parameters
    ----------
    record : SpectralRecord
    fraction : float
        The taper's cosine fraction (as :func:`~.periodogram.tapered_power`'s).
    """

    name = "debiased_whittle"

    def __init__(self, record: SpectralRecord, fraction: float = TAPER_FRACTION):
        super().__init__(record)
        n, dt = record.n, record.dt
        self.n, self.dt = n, dt
        self.n_knots = record.n_knots
        freq_fine = np.arange(n + 1) / (2 * n * dt)
        freq_fine[0] = freq_fine[1] / 2  # the DC sample of the spectrum (finite)
        B_fine = interpolation_matrix(record.knots_hz, freq_fine)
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
        self.taper_w = w
        W = np.fft.rfft(w)[1 : n // 2]
        q = np.conj(W) * np.exp(2j * np.pi * np.arange(1, n // 2) / n)
        self.mt_alpha = W.real + q.real
        self.mt_beta = W.imag + q.imag
        self.W2_n4 = (W.real**2 + W.imag**2) / float(n) ** 4
        # both transforms' constants folded into the lag window (one pass fewer)
        self.a_scaled = half * ((0.5 / (2 * n * dt)) / n**2)
        ws = 2 * np.pi / dt
        self.wn2 = (0.5 * ws) ** 2
        self.F0 = _oscillator_features(self.w_fine**2, 1.0)
        fsum, prod = _alias_features(self.w_fine, ws, 1.0)
        self.Fsum = np.ascontiguousarray(fsum)
        self.Fden = np.ascontiguousarray(prod)
        self.ones = np.ones(len(self.bins))
        self._buffers = {}
        self._mt_bufs = (None, None)

    # -- the interface ---------------------------------------------------------------
    def log_likelihood(self, theta, log_gain=no_gain) -> np.ndarray:
        """Debiased Whittle log-likelihood per walker of ``theta`` (W, D), shape (W,); non-finite -> ``-inf``."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            lam = self.expected(theta, log_gain)
            return whittle_sum(lam, self.power, self.ones, scratch=self._bufs(lam.shape[0])[6], overwrite=True)

    def expected_parts(self, theta, log_gain=no_gain):
        """``(lambda, lambda - noise)`` at the bins, each (W, M)."""
        theta = np.atleast_2d(theta)
        lam = self.expected(theta, log_gain)
        noise = (np.exp(theta[:, 2]) ** 2 / self.n)[:, None]
        return lam, lam - noise

    def expected(self, theta, log_gain=no_gain) -> np.ndarray:
        """Expected tapered periodogram at the analysis bins, (W, M) (a new array)."""
        theta = np.atleast_2d(theta)
        log_fine, log_nyq = self.fine_log_psd(theta, log_gain)
        out = np.empty((log_fine.shape[0], len(self.bins)))
        return self._expected(np.exp(theta[..., 0]), np.exp(theta[..., 1]), np.exp(theta[..., 2]), log_fine, log_nyq, out)

    def fine_log_psd(self, theta, log_gain=no_gain):
        """``(ln G_u on the fine grid (W, N + 1), ln G_u at Nyquist (W,))``, the phenomenon's gain included."""
        knots = theta[..., 3 : 3 + self.n_knots]
        log_fine = knots @ self.B_fine.T
        log_nyq = knots[:, -1]
        gain, gain_nyq = log_gain(theta, omega=self.w_fine)
        if gain is not None:
            log_fine += gain  # a new array from the product above: in place saves a (W, N + 1) allocation
            log_nyq = log_nyq + gain_nyq
        return log_fine, log_nyq

    def autocovariance_at(self, theta, log_gain=no_gain) -> np.ndarray:
        """The signal's autocovariance at lags 0..N under ``theta`` (W, D), no tracking noise, (W, N + 1)."""
        theta = np.atleast_2d(theta)
        log_fine, log_nyq = self.fine_log_psd(theta, log_gain)
        return self.autocovariance(np.exp(theta[..., 0]), np.exp(theta[..., 1]), log_fine, log_nyq)

    # -- the arithmetic --------------------------------------------------------------

    def autocovariance(self, omega0, gamma, log_psd_fine, log_nyq) -> np.ndarray:
        """The signal's autocovariance at lags 0..N (no tracking noise), (W, N + 1)."""
        o2 = (omega0 * omega0)[:, None]
        g2 = (gamma * gamma)[:, None]
        w2 = self.w_fine**2
        s = np.exp(log_psd_fine) / ((o2 - w2) ** 2 + g2 * w2)
        ws = 2 * np.pi / self.dt
        for sign in (-1.0, 1.0):
            wa2 = (self.w_fine + sign * ws) ** 2
            s = s + np.exp(log_nyq)[:, None] / ((o2 - wa2) ** 2 + g2 * wa2)
        # c(tau) = irfft(S_two-sided = G/2, 2N) / T  ==  DCT-I(G/2) / (2N T) for an even spectrum
        return dct(s, type=1, axis=1) * (0.5 / (2 * self.n * self.dt))

    def _bufs(self, w: int):
        b = self._buffers.get(w)
        if b is None:
            m = self.n + 1
            h = self.n // 2 + 1
            k = len(self.bins)
            b = self._buffers[w] = (np.empty((w, m)), np.empty((w, m)), np.empty((w, m)), np.empty((w, h)),
                                    np.empty((w, k)), _Coefficients(w), np.empty((w, k)))
        return b

    def _expected_plain(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq):
        """:meth:`_expected` the plain way (two full DCT-Is, broadcasting passes), for walkers off the fast path."""
        c = self.autocovariance(omega0, gamma, log_psd_fine, log_nyq)
        mean_terms = self._mean_terms(c, sigma_noise)
        c *= self.a_half
        e = dct(c, type=1, axis=1) / self.n**2
        return e[:, self.bins] + (sigma_noise**2 / self.n)[:, None] + mean_terms

    def _mean_terms(self, c, sigma_noise, scale: float = 1.0):
        """The change in ``E|Z(nu)|²`` from removing the record's mean, (W, M).

        ``scale * c`` (W, N + 1) is the signal's autocovariance at lags 0..N; the
        noise's ``sigma_noise²`` at lag 0 is added here.  With ``P`` the prefix
        sums of the autocovariance, ``r_t = P(t) + P(N-1-t) - c(0)``; the taper is
        symmetric, so ``sum_t w_t P(N-1-t) e_t = e^{2 pi i nu/N} conj(F)`` with
        ``F = rfft(w P)``: one transform per walker.
        """
        n = self.n
        w = c.shape[0]
        if self._mt_bufs[0] != w:
            self._mt_bufs = (w, np.empty((w, n)))
        P = self._mt_bufs[1]
        noise = sigma_noise * sigma_noise
        np.cumsum(c[:, :n], axis=1, out=P)
        P *= scale
        P += noise[:, None]
        c0 = scale * c[:, 0] + noise
        total = 2.0 * P.sum(axis=1) - n * c0  # sum_t r_t
        P *= self.taper_w
        F = rfft(P, axis=1, overwrite_x=True)[:, 1 : n // 2]
        # Re(W* A) = alpha Re F + beta Im F - c(0) |W|², A = F + e^{2 pi i nu/N} conj F - c(0) W
        cross = F.real * self.mt_alpha
        cross += F.imag * self.mt_beta
        out = cross
        out *= -2.0 / float(n) ** 3
        out += (total[:, None] + (2.0 * n) * c0[:, None]) * self.W2_n4
        return out

    def _expected(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq, out):
        w = log_psd_fine.shape[0]
        S, Y, Z, half, _, co, _ = self._bufs(w)
        n = self.n
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            o2, q2 = co.fill(omega0, gamma, np.exp(log_nyq))
            np.exp(log_psd_fine, out=S)
            np.matmul(co.u, self.F0, out=Y)
            S /= Y
            np.matmul(co.tu_full, self.Fsum, out=Y)
            np.matmul(co.mono, self.Fden, out=Z)
            Y /= Z
            S += Y  # the one-sided spectrum S_x on the fine grid
            c = dct(S, type=1, axis=1, overwrite_x=True)
            mean_terms = self._mean_terms(c, sigma_noise, 0.5 / (2 * n * self.dt))
            c *= self.a_scaled
            if n % 2 == 0:
                # the analysis bins are the even outputs 2 nu: cos(2 pi nu tau / N) is even about
                # tau = N/2, so lags tau and N - tau fold into a DCT-I of length N/2 + 1
                h = n // 2
                np.add(c[:, 1:h], c[:, n - 1 : h : -1], out=half[:, 1:h])
                np.add(c[:, 0], c[:, n], out=half[:, 0])
                np.multiply(c[:, h], 2.0, out=half[:, h])
                e = dct(half, type=1, axis=1, overwrite_x=True)
                np.add(e[:, 1:h], ((sigma_noise * sigma_noise) / n)[:, None], out=out)
            else:
                e = dct(c, type=1, axis=1, overwrite_x=True)
                np.add(e[:, self.bins], ((sigma_noise * sigma_noise) / n)[:, None], out=out)
            out += mean_terms
        slow = _slow_walkers(o2, q2, self.wn2)
        if slow is not None:
            out[slow] = self._expected_plain(omega0[slow], gamma[slow], sigma_noise[slow], log_psd_fine[slow],
                                                log_nyq[slow])
        return out
