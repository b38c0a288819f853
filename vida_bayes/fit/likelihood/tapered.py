"""The tapered Whittle likelihood (the default kind).

Bins ``nu = 1 .. floor(N/2) - 1`` of the tapered record's DFT are taken as
independent, with the expected periodogram ``lambda = (S_x + G_n) / (2 N T)``
of :func:`~.periodogram.model_spectrum` (the oscillator's ``|H|² G_u``, its
first aliases and the white tracking noise).  Accurate while the resonance is
wide against the DFT's bins; for a narrow one the taper's window blurs the
peak, which :mod:`.debiased` models.
"""
from __future__ import annotations

import numpy as np

from ._fast import FAST_Q2_MAX, _alias_features, _Coefficients, _oscillator_features, _slow_walkers, sum_log_bins  # noqa: F401
from .base import SpectralRecord, WhittleLikelihood, no_gain
from .periodogram import model_spectrum, whittle_loglike


class TaperedWhittle(WhittleLikelihood):
    """The tapered Whittle likelihood: :func:`model_spectrum` and :func:`whittle_loglike`, fast and in place.

    Numpy temporaries of shape (walkers, bins) are large enough to be mapped
    afresh from the OS on every call, which cost 5× the arithmetic; this
    class keeps preallocated buffers per walker count and computes in place.
    Every per-walker factor enters through the coefficients of small matrix
    products (``|H|^-2`` and the alias-plus-noise ratio, see
    :class:`_Coefficients`): broadcasting a (W, 1) column over the bins costs
    three times a contiguous pass.  The result equals
    ``whittle_loglike(power, model_spectrum(...)[0])`` to rounding (tested);
    walkers outside the fast path's accuracy bound (:data:`FAST_Q2_MAX`) are
    computed by those plain functions.

    Parameters
    ----------
    record : SpectralRecord
    aliases : bool
        Whether ``S_x`` includes the first aliases (the fit's model does).
    """

    name = "tapered_whittle"

    def __init__(self, record: SpectralRecord, aliases: bool = True):
        super().__init__(record)
        omega, B, dt, n = record.omega, record.B, record.dt, record.n
        self.omega = np.asarray(omega, dtype=float)
        self.dt, self.n = float(dt), int(n)
        self.n_knots = record.n_knots
        self.B = np.ascontiguousarray(np.asarray(B, dtype=float))
        self.BT = np.ascontiguousarray(self.B.T)
        self.norm = 1.0 / (2.0 * n * dt)
        self.noise_norm = 2.0 * dt * self.norm
        self.aliases = aliases
        ws = 2.0 * np.pi / dt
        self.wn2 = (0.5 * ws) ** 2 if aliases else np.inf
        # lambda = G / (D0 / norm) + (t (D1 + D2) + nn D1 D2) / (D1 D2),  t = norm G_nyq;
        # the features are stored bins first, like the buffers
        self.F0 = np.ascontiguousarray(_oscillator_features(self.omega * self.omega, self.norm).T)
        fsum, prod = _alias_features(self.omega, ws, 1.0)
        if not aliases:
            fsum, prod = np.zeros_like(fsum), np.zeros_like(prod)
            prod[0] = 1.0  # D1 D2 := 1, D1 + D2 := 0: the ratio is the noise alone
        self.Fnum = np.ascontiguousarray(np.concatenate([fsum, prod]).T)
        self.Fden = np.ascontiguousarray(prod.T)
        self._buffers = {}

    def _bufs(self, w: int):
        b = self._buffers.get(w)
        if b is None:
            m = self.omega.shape[0]
            b = self._buffers[w] = (np.empty((m, w)), np.empty((m, w)), np.empty((m, w)), _Coefficients(w))
        return b

    def log_likelihood(self, theta, log_gain=no_gain) -> np.ndarray:
        """Whittle log-likelihood per walker of ``theta`` (W, D), shape (W,); non-finite -> ``-inf``."""
        gain, gain_nyq = log_gain(theta)
        return self.loglike(np.exp(theta[:, 0]), np.exp(theta[:, 1]), np.exp(theta[:, 2]),
                            theta[:, 3 : 3 + self.n_knots], gain, gain_nyq)

    def expected_parts(self, theta, log_gain=no_gain):
        """``(lambda, force_part)`` at the bins (:func:`model_spectrum`), each (W, M)."""
        theta = np.atleast_2d(theta)
        knots = theta[..., 3 : 3 + self.n_knots]
        log_psd = knots @ self.B.T
        log_nyq = knots[:, -1]
        gain, gain_nyq = log_gain(theta)
        if gain is not None:
            log_psd, log_nyq = log_psd + gain, log_nyq + gain_nyq
        return model_spectrum(self.omega, np.exp(theta[..., 0]), np.exp(theta[..., 1]), np.exp(theta[..., 2]), log_psd,
                              log_nyq, self.dt, self.n, self.aliases)

    def loglike(self, omega0, gamma, sigma_noise, log_psd_knots, log_gain=None, log_gain_nyquist=None) -> np.ndarray:
        """Whittle log-likelihood per walker, shape (W,); non-finite -> ``-inf``.

        ``log_gain`` (W, M), optional, is added to ``ln G`` at the bins (a
        phenomenon's transfer, e.g. a hull's wave moment); ``log_gain_nyquist``
        (W,) to the alias level.
        """
        w = log_psd_knots.shape[0]
        X, Y, Z, co = self._bufs(w)  # (bins, walkers): sum_log_bins then multiplies contiguous halves
        log_nyq = log_psd_knots[:, -1] if log_gain_nyquist is None else log_psd_knots[:, -1] + log_gain_nyquist
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            t = np.exp(log_nyq)
            t *= self.norm
            o2, q2 = co.fill(omega0, gamma, t, (self.noise_norm * sigma_noise) * sigma_noise)
            np.matmul(self.B, log_psd_knots.T, out=X)
            if log_gain is not None:
                X += log_gain.T
            np.exp(X, out=X)
            np.matmul(self.F0, co.u.T, out=Y)
            X /= Y  # the force part, norm G |H|²
            np.matmul(self.Fnum, co.num_t.T, out=Y)
            np.matmul(self.Fden, co.mono.T, out=Z)
            Y /= Z  # aliases + noise
            X += Y  # lambda
            np.divide(1.0, X, out=Y)  # 1/x is twice as fast as np.reciprocal
            ll = self.power @ Y
            ll += sum_log_bins(X, Y)
            np.negative(ll, out=ll)
        slow = _slow_walkers(o2, q2, self.wn2)
        if slow is not None:
            ll[slow] = self._plain(slow, omega0, gamma, sigma_noise, log_psd_knots, log_gain, log_gain_nyquist)
        return np.where(np.isfinite(ll), ll, -np.inf)

    def _plain(self, sel, omega0, gamma, sigma_noise, log_psd_knots, log_gain, log_gain_nyquist):
        """:func:`whittle_loglike` of :func:`model_spectrum` for the walkers ``sel`` (outside the fast path)."""
        log_psd = log_psd_knots[sel] @ self.BT
        log_nyq = log_psd_knots[sel, -1]
        if log_gain is not None:
            log_psd = log_psd + log_gain[sel]
        if log_gain_nyquist is not None:
            log_nyq = log_nyq + log_gain_nyquist[sel]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            lam, _ = model_spectrum(self.omega, omega0[sel], gamma[sel], sigma_noise[sel], log_psd, log_nyq,
                                    self.dt, self.n, self.aliases)
        return whittle_loglike(self.power, lam)
