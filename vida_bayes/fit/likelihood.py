"""The Whittle likelihood of the tracked signal (paper §3.3 made exact; docs/model.md).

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
from scipy.fft import dct, rfft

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


#: Fast-path limit on ``(omega0 / gamma)²``.  The kernels expand ``|H|^-2`` as
#: ``w^4 + (gamma² - 2 omega0²) w² + omega0^4``, whose rounding error near the
#: resonance is ``~ 4 eps (omega0 / gamma)²`` relative (1e-9 at a quality factor of
#: 500; every card's prior stops at 50); walkers beyond it, or with ``omega0`` above
#: Nyquist (where the aliases resonate too), are computed by the reference functions.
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


class WhittleKernel:
    """Fast, allocation-free evaluation of :func:`model_spectrum` and :func:`whittle_loglike`.

    Numpy temporaries of shape (walkers, bins) are large enough to be mapped
    afresh from the OS on every call, which cost 5× the arithmetic; this
    class keeps preallocated buffers per walker count and computes in place.
    Every per-walker factor enters through the coefficients of small matrix
    products (``|H|^-2`` and the alias-plus-noise ratio, see
    :class:`_Coefficients`): broadcasting a (W, 1) column over the bins costs
    three times a contiguous pass.  The result equals
    ``whittle_loglike(power, model_spectrum(...)[0])`` to rounding (tested);
    walkers outside the fast path's accuracy bound (:data:`FAST_Q2_MAX`) are
    computed by those reference functions.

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
        self.omega = np.asarray(omega, dtype=float)
        self.dt, self.n = float(dt), int(n)
        self.power = np.asarray(power, dtype=float)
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
            ll[slow] = self._reference(slow, omega0, gamma, sigma_noise, log_psd_knots, log_gain, log_gain_nyquist)
        return np.where(np.isfinite(ll), ll, -np.inf)

    def _reference(self, sel, omega0, gamma, sigma_noise, log_psd_knots, log_gain, log_gain_nyquist):
        """:func:`whittle_loglike` of :func:`model_spectrum` for the walkers ``sel``."""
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


class DebiasedKernel:
    """The debiased Whittle likelihood (Sykulski et al. 2019) for the tapered periodogram.

    The expected tapered periodogram is computed exactly (up to the sampling
    of the spectrum on a grid twice as fine as the DFT's) from the
    autocovariance: with ``a(tau) = sum_t w_t w_{t+tau}``,

        E|Z(nu)|² = (1/N²) sum_tau a(tau) c(tau) e^{-2 pi i nu tau / N},

    ``c = irfft(S)`` of the two-sided model spectrum (aliases included), and
    the subtraction of the record's mean before tapering (:func:`tapered_power`)
    is modelled too: with ``r_t = sum_s c(t - s)`` and ``W(nu) = sum_t w_t e^{-2 pi i nu t / N}``,

        E|Z(nu)|² = E_0(nu) - (2/N³) Re[W*(nu) sum_t w_t r_t e^{-2 pi i nu t/N}] + |W(nu)|² (sum_t r_t) / N⁴.

    (Measured on simulated boats, whose low-frequency power is only leakage:
    without the mean terms the lowest eight bins averaged 1.3–4.7× the model.)  This
    takes leakage into account, which the plain approximation cannot when the
    spectrum falls by many decades (a wave spectrum's cut-off below its
    peak, a hull's zero): there the leaked power is far above the model's.
    Cost: a DCT-I of length N + 1 and, for even N, one of length N/2 + 1 per
    walker (only the even outputs of the second transform are analysis bins).
    The spectrum on the fine grid is built like :class:`WhittleKernel`'s
    (matrix products, no broadcast passes); walkers outside the fast path's
    accuracy bound (:data:`FAST_Q2_MAX`) take :meth:`expected_reference`.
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
        self.power_weighted = self.power
        self.bin_weights = None
        self._buffers = {}

    def set_bin_weights(self, weights) -> None:
        """Weight each bin's Whittle term (``None``: all 1); see :func:`bin_correlation_weights`."""
        if weights is None:
            self.ones, self.power_weighted, self.bin_weights = np.ones(len(self.bins)), self.power, None
            return
        weights = np.asarray(weights, dtype=float)
        self.ones, self.power_weighted, self.bin_weights = weights, weights * self.power, weights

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

    def expected_reference(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq):
        """:meth:`expected` the plain way (two full DCT-Is, broadcasting passes); the test reference."""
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
        if getattr(self, "_mt_bufs", (None,))[0] != w:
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

    def expected(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq):
        """Expected tapered periodogram at the analysis bins, (W, M) (a new array)."""
        out = np.empty((log_psd_fine.shape[0], len(self.bins)))
        return self._expected(omega0, gamma, sigma_noise, log_psd_fine, log_nyq, out)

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
            out[slow] = self.expected_reference(omega0[slow], gamma[slow], sigma_noise[slow], log_psd_fine[slow],
                                                log_nyq[slow])
        return out

    def loglike(self, omega0, gamma, sigma_noise, log_psd_fine, log_nyq) -> np.ndarray:
        """``whittle_loglike(power, expected(...))`` with preallocated buffers, shape (W,)."""
        lam = self._bufs(log_psd_fine.shape[0])[4]
        return self.whittle(self._expected(omega0, gamma, sigma_noise, log_psd_fine, log_nyq, lam), overwrite=True)

    def whittle(self, lam, overwrite: bool = False) -> np.ndarray:
        """:func:`whittle_loglike` of ``lam`` (W, M); ``overwrite`` lets it use ``lam`` as scratch."""
        lam = np.asarray(lam, dtype=float)
        scratch = self._bufs(lam.shape[0])[6] if lam.ndim == 2 and lam.shape[1] == len(self.bins) else None
        r = np.empty_like(lam) if scratch is None or scratch is lam else scratch
        x = lam if overwrite else np.empty_like(lam)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            np.divide(1.0, lam, out=r)
            ll = r @ self.power_weighted
            # (sum_log_bins would multiply strided columns here, walkers first: measured no faster)
            np.log(lam, out=x)
            ll += x @ self.ones
            np.negative(ll, out=ll)
        return np.where(np.isfinite(ll), ll, -np.inf)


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
    from scipy.linalg import toeplitz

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
    peak, and their periodogram values move together (measured on a simulated
    boat: mean correlation 0.66 between the bins below 0.05 Hz, 0.002 between
    those at 1-2 Hz): counted as independent they overstate what the record
    says about the peak's shape.  Weighting each term by the inverse of its
    row sum counts a block of ``m`` fully correlated bins once (each weight
    ``1/m``) and leaves independent bins at 1 — the effective-sample-size
    correction of equicorrelated observations.
    """
    return 1.0 / np.asarray(corr).sum(axis=1)


#: A direction is adjusted only where the record gives at least this share of the posterior precision.
CURVATURE_MIN_SHARE = 0.1
#: Largest change of information the curvature adjustment may make in one direction (a factor on
#: the precision, so the posterior sd changes by at most its square root, 2).
CURVATURE_MAX_RATIO = 4.0
#: The sandwich map leaves alone a direction where the draws' variance exceeds the mode's Gaussian's by
#: more than this factor (:func:`informed_spread`): there the posterior is not in the asymptotic regime
#: the Godambe correction assumes, and a precision increase sized for the mode's curvature narrows a
#: wide posterior far more than the at most 2x in sd it allows for a Gaussian one (measured on a roll
#: record: a resonance frequency's interval 0.90-2.90 rad/s became 1.54-1.80, missing the truth 1.48).
SANDWICH_MAX_SPREAD = 2.0


def curvature_adjustment(jacobian, weights, corr, prior_precision, min_share: float = CURVATURE_MIN_SHARE,
                         max_ratio: float = CURVATURE_MAX_RATIO):
    """The linear map that gives a composite Whittle likelihood its Godambe curvature.

    The (weighted) Whittle log-likelihood ``l(theta) = - sum_k w_k [log lambda_k + I_k / lambda_k]``
    treats the bins as independent.  Its score ``sum_k w_k (I_k/lambda_k - 1) g_k``
    (``g_k = d log lambda_k / d theta``) has sensitivity ``H = G' W G`` but,
    when the periodogram's bins are correlated (``corr``), variability
    ``J = G' W R W G``; the estimator's variance is ``H^-1 J H^-1``, not ``H^-1``.
    Per-bin weights (:func:`bin_correlation_weights`) make ``J = H`` only
    where ``g`` is flat over a block of correlated bins: a peak's position
    (``g`` changes sign across it) stays too wide.  Following Ribatet,
    Cooley & Davison (2012), the adjusted likelihood
    ``l(theta_hat + C (theta - theta_hat))`` has curvature ``C' H C = H J^-1 H``
    (the Godambe information), so its posterior has the estimator's spread.

    The map is built in coordinates whitened by the posterior precision
    ``Q = H + prior_precision`` (``Q = L L'``, ``z = L' (theta - theta_hat)``),
    and only in the directions where the record gives at least ``min_share``
    of ``Q`` (eigenvalues of ``L^-1 H L^-T``, which lie in [0, 1]).  Elsewhere
    the prior rules, and ``C`` is the identity.  In raw coordinates, directions
    that ``H`` knows 10⁵ times better than others would be mixed by factors
    of hundreds, far outside the range where the quadratic picture holds.

    Parameters
    ----------
    jacobian : ndarray, shape (M, D)
        ``g_k``: derivative of each bin's ``log lambda`` with respect to each coordinate.
    weights : ndarray, shape (M,) or None
        The Whittle terms' weights (``None``: all 1).
    corr : ndarray, shape (M, M)
        Correlation of the periodogram's bins (:func:`bin_correlation`).
    prior_precision : ndarray, shape (D, D)
        Minus the log prior's Hessian at ``theta_hat`` (zeros where it is flat).
    min_share : float
        Directions where the record's share of the posterior precision is below this are left alone.
    max_ratio : float
        The information ratios (eigenvalues of ``H^1/2 J^-1 H^1/2`` in the
        adjusted subspace) are clipped to ``[1/max_ratio, max_ratio]``.

    Returns
    -------
    C : ndarray, shape (D, D)
    ratios : ndarray
        The information ratios before clipping, one per adjusted direction
        (1: the likelihood was right there; above 1: it was too wide).
    """
    W = _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, max_ratio)
    D = W["L"].shape[0]
    if W["U"] is None:
        return np.eye(D), np.ones(0)
    U, root, V, clipped = W["U"], W["root"], W["V"], W["clipped"]
    # C_r = H^-1/2 V sqrt(mu) V' H^1/2: C_r' H C_r = H^1/2 M H^1/2 = H J^-1 H
    Cr = (V * np.sqrt(clipped)) @ V.T
    Cr = (Cr / root[:, None]) * root[None, :]
    Cz = np.eye(D) + U @ (Cr - np.eye(len(root))) @ U.T
    # theta - theta_hat = L^-T z
    return W["Li"].T @ Cz @ W["L"].T, W["mu"]


def _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, max_ratio, draws_cov=None,
                      max_spread: float = np.inf) -> dict:
    """The pieces both adjustments share: ``Q = L L'``, the adjusted subspace ``U`` of ``L^-1 H L^-T`` (its
    eigenvalues ``share``), and the eigen-decomposition ``V mu V'`` of ``H^1/2 J^-1 H^1/2`` there.

    With ``draws_cov``, ``spread`` is :func:`informed_spread` over the directions the record informs, and
    those where it exceeds ``max_spread`` are left out of ``U`` (``acted`` marks the ones kept)."""
    G = np.asarray(jacobian, dtype=float)
    D = G.shape[1]
    w = np.ones(G.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    WG = w[:, None] * G
    H = G.T @ WG
    J = WG.T @ (np.asarray(corr, dtype=float) @ WG)
    Q = H + np.asarray(prior_precision, dtype=float)
    Q = 0.5 * (Q + Q.T) + 1e-10 * max(np.trace(Q) / D, 1e-300) * np.eye(D)  # a flat, unseen direction
    L = np.linalg.cholesky(Q)
    Li = np.linalg.inv(L)
    Hz = Li @ H @ Li.T
    Jz = Li @ J @ Li.T
    share, U = np.linalg.eigh(0.5 * (Hz + Hz.T))
    keep = share > min_share
    out = {"L": L, "Li": Li, "U": None, "mu": np.ones(0)}
    if not np.any(keep):
        return out
    U, share = U[:, keep], share[keep]
    if draws_cov is not None:
        A = L @ U  # the subspace's components of z = L' x are (L U)' x
        out["spread"] = spread = np.einsum("ij,ik,kj->j", A, np.asarray(draws_cov, dtype=float), A)
        out["acted"] = acted = spread <= max_spread
        if not np.any(acted):
            return out
        U, share = U[:, acted], share[acted]
    root = np.sqrt(share)
    Jr = U.T @ Jz @ U
    # H^1/2 J^-1 H^1/2 in the adjusted subspace, symmetric
    M = root[:, None] * np.linalg.solve(0.5 * (Jr + Jr.T), np.diag(root))
    mu, V = np.linalg.eigh(0.5 * (M + M.T))
    out.update(U=U, share=share, root=root, V=V, mu=mu, clipped=np.clip(mu, 1.0 / max_ratio, max_ratio))
    return out


def sandwich_draw_map(jacobian, weights, corr, prior_precision, min_share: float = CURVATURE_MIN_SHARE,
                      max_ratio: float = CURVATURE_MAX_RATIO, draws_cov=None,
                      max_spread: float = SANDWICH_MAX_SPREAD, held=None):
    """The linear map of posterior draws that gives them the Godambe spread (the open-faced sandwich).

    The same correction as :func:`curvature_adjustment`, applied to the draws
    of the unadjusted (weighted) posterior instead of inside the likelihood
    (Shaby 2014): ``theta -> mean + Omega (theta - mean)``.  In the
    coordinates whitened by ``Q = H + prior_precision`` the posterior
    precision ``I`` becomes ``I + U (H_adj - diag(share)) U'`` with
    ``H_adj = H^1/2 V mu V' H^1/2`` (the Godambe information in the adjusted
    subspace), and ``Omega_z`` is its inverse square root, so the draws'
    covariance goes from ``Q^-1`` to ``(prior_precision + H J^-1 H)^-1``.  The
    sampler keeps the unadjusted posterior's geometry (measured: reading the
    likelihood through ``C`` instead left a boat's damping with 4 times the
    autocorrelation time).  Only narrowing is applied (``mu`` below 1 is
    taken as 1), so the draws only move towards the mean.

    With ``draws_cov`` (the draws' own covariance) the same precision increment
    ``Delta = Q^1/2 U (H_adj - diag(share)) U' Q^1/2`` is applied in coordinates
    whitened by it instead: the covariance goes from ``draws_cov`` to
    ``(draws_cov^-1 + Delta)^-1``.  The two agree for draws from ``N(mean, Q^-1)``;
    they differ where a flat prior's bounds, not ``Q``, hold the draws (``Q``
    then claims a spread of hundreds in that direction, and the ``Q``-whitened
    map moved a damping by 1000 times another coordinate's shift: measured on
    a pitch record, 97 % of the mapped draws left the prior's support).  It then
    also acts only in the directions where the draws' variance is at most
    ``max_spread`` times the mode's Gaussian's (:data:`SANDWICH_MAX_SPREAD`):
    elsewhere the posterior is not the local Gaussian the correction is for.

    With ``held`` (coordinate indices) the map leaves those coordinates as they are and acts on the
    others' distribution given them: writing the others as ``B x_held + r`` (``r`` uncorrelated with
    ``x_held``), only ``r`` is mapped, by this same map computed for the sub-model with ``x_held``
    fixed (the Jacobian's other columns, the prior precision's block, and ``r``'s covariance, the
    conditional one).  Used for a transfer function's geometry (a hull's length), whose information
    comes from the position of the response's zeros: there the linearised Godambe correction narrowed
    well-calibrated draws (see ``[likelihood] sandwich_conditional_on`` in the cards).

    Returns
    -------
    Omega : ndarray, shape (D, D)
    ratios : ndarray
        The information ratios before clipping, one per adjusted direction.
    """
    if held is not None and len(held):
        sub = _held_split(jacobian, weights, prior_precision, draws_cov, held)
        Om_r, ratios = sandwich_draw_map(sub["jacobian"], weights, corr, sub["prior_precision"], min_share, max_ratio,
                                         draws_cov=sub["draws_cov"], max_spread=max_spread)
        A, F = sub["free"], sub["held"]
        Omega = np.eye(len(A) + len(F))
        Omega[np.ix_(A, A)] = Om_r
        # x_A - m_A = B d_F + r  ->  B d_F + Om_r r = Om_r d_A + (I - Om_r) B d_F
        Omega[np.ix_(A, F)] = (np.eye(len(A)) - Om_r) @ sub["B"]
        return Omega, ratios
    W = _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, max_ratio,
                          draws_cov=draws_cov, max_spread=max_spread)
    D = W["L"].shape[0]
    if W["U"] is None:
        return np.eye(D), np.ones(0)
    U, root, V = W["U"], W["root"], W["V"]
    narrow = np.clip(W["mu"], 1.0, max_ratio)
    h_adj = (root[:, None] * ((V * narrow) @ V.T)) * root[None, :]
    inc = U @ (h_adj - np.diag(W["share"])) @ U.T  # the precision's increase, whitened by Q: z = L'(x - mean)
    if draws_cov is None:
        to_x, from_x = W["Li"].T, W["L"].T
    else:
        # whitened by the draws instead, x - mean = C u: the increase L inc L' seen from u is (L'C)' inc (L'C)
        C = np.linalg.cholesky(_regularised(draws_cov))
        inc = (W["L"].T @ C).T @ inc @ (W["L"].T @ C)
        to_x, from_x = C, np.linalg.inv(C)
    e, E = np.linalg.eigh(np.eye(D) + 0.5 * (inc + inc.T))
    return to_x @ ((E / np.sqrt(e)) @ E.T) @ from_x, W["mu"]


def _held_split(jacobian, weights, prior_precision, draws_cov, held) -> dict:
    """The sub-model with the ``held`` coordinates fixed: the other columns of the Jacobian, the prior
    precision's block, the others' covariance given the held ones and their regression ``B`` on them.

    Without ``draws_cov`` the covariance is the mode's Gaussian's, ``(H + prior_precision)^-1``."""
    G = np.asarray(jacobian, dtype=float)
    D = G.shape[1]
    F = np.unique(np.asarray(held, dtype=int))
    if F.min() < 0 or F.max() >= D:
        raise ValueError(f"held coordinates {F.tolist()} outside 0..{D - 1}")
    A = np.setdiff1d(np.arange(D), F)
    P = np.asarray(prior_precision, dtype=float)
    if draws_cov is None:
        w = np.ones(G.shape[0]) if weights is None else np.asarray(weights, dtype=float)
        draws_cov = np.linalg.inv(G.T @ (w[:, None] * G) + P)
    S = _regularised(draws_cov)
    B = np.linalg.solve(S[np.ix_(F, F)], S[np.ix_(F, A)]).T
    return {"free": A, "held": F, "jacobian": G[:, A], "prior_precision": P[np.ix_(A, A)], "B": B,
            "draws_cov": S[np.ix_(A, A)] - B @ S[np.ix_(F, A)]}


def informed_spread(jacobian, weights, corr, prior_precision, draws_cov, min_share: float = CURVATURE_MIN_SHARE,
                    held=None) -> np.ndarray:
    """The draws' variance along each direction the curvature adjustment acts on, in units of the mode's.

    In coordinates whitened by ``Q = H + prior_precision`` the mode's Gaussian has unit variance; this
    is ``diag(U' L' draws_cov L U)`` over the adjusted subspace ``U`` (empty if there is none).  About 1
    where the posterior is the local Gaussian the adjustment assumes (below 1 where a bound truncates
    it); well above 1 where it is wider than the mode's curvature says (several modes, a long ridge):
    there the adjustment's precision increase, sized for the mode, narrows the draws too much, and
    :func:`sandwich_draw_map` leaves a direction alone whose spread is above :data:`SANDWICH_MAX_SPREAD`.
    """
    if held is not None and len(held):
        sub = _held_split(jacobian, weights, prior_precision, draws_cov, held)
        jacobian, prior_precision, draws_cov = sub["jacobian"], sub["prior_precision"], sub["draws_cov"]
    W = _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, CURVATURE_MAX_RATIO, draws_cov=draws_cov)
    return W.get("spread", np.ones(0))


def _regularised(cov):
    """``cov`` symmetrised, with a relative jitter of 1e-12 on the diagonal (a Cholesky factor exists)."""
    cov = np.asarray(cov, dtype=float)
    cov = 0.5 * (cov + cov.T)
    return cov + 1e-12 * np.diag(np.maximum(np.diag(cov), 1e-300))
