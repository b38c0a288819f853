"""The posterior of the oscillator: parameters, priors and the vectorised log-probability.

Sampled coordinates (all unconstrained; docs/model.md)::

    theta = [ln omega0, ln gamma, ln sigma_noise, ln G_0, ..., ln G_{K-1}]

``omega0`` in rad/s, ``gamma`` in 1/s, ``sigma_noise`` in signal units and
``G_k`` the one-sided force PSD at the knots ((signal/s²)²/Hz).  The prior on
damping may be stated on ``zeta = gamma / (2 omega0)``; the map from
``(ln omega0, ln gamma)`` to ``(ln omega0, ln zeta)`` is a shift, so its
Jacobian is 1.  The knots carry a random-walk (smoothness) prior.
"""
from __future__ import annotations

import numpy as np

from ..cards import Card
from ..oscillator import transfer_power
from ..spectral import analysis_bins
from .likelihood import DebiasedKernel, WhittleKernel, model_spectrum, tapered_power, whittle_loglike
from .spectrum import interpolation_matrix, knot_frequencies

BASE_NAMES = ("log_omega0", "log_gamma", "log_sigma_noise")


class OscillatorModel:
    """Vectorised log-posterior of one tracked signal under a model card.

    Parameters
    ----------
    y : array_like
        The signal, evenly sampled.
    dt : float
        Sampling period (s).
    card : Card
        Model card with the priors.

    Calling the model on ``theta`` of shape ``(W, D)`` returns the log
    posterior, shape ``(W,)``, with ``-inf`` for every non-finite value.
    """

    def __init__(self, y, dt: float, card: Card, phenomenon=None):
        self.y = np.asarray(y, dtype=float)
        self.dt = float(dt)
        self.n = len(self.y)
        self.card = card
        self.spectrum = analysis_bins(self.y, self.dt)
        self.omega = self.spectrum.omega
        self.power = tapered_power(self.y)
        self.knots_hz = knot_frequencies(self.n, self.dt, card.n_knots, card.min_spacing_octaves, card.band_hz)
        self.B = interpolation_matrix(self.knots_hz, self.spectrum.freq)
        spacing = np.log2(self.knots_hz[-1] / self.knots_hz[0]) / (card.n_knots - 1)
        self.step_sd = card.step_sd * np.sqrt(spacing)
        self.n_knots = card.n_knots
        self.names = list(BASE_NAMES) + [f"log_psd_{k}" for k in range(card.n_knots)]
        #: optional phenomenon hooks (extra parameters, transfer gain, extra likelihood terms)
        self.phenomenon = phenomenon
        self.n_base = len(self.names)
        if phenomenon is not None:
            self.names += list(phenomenon.extra_names)
        self.ndim = len(self.names)
        self.kernel = WhittleKernel(self.omega, self.power, self.B, self.dt, self.n)
        self.debiased = None
        #: ``(theta_hat, C)`` once :meth:`use_curvature_adjustment` is on: the Whittle terms are read at
        #: ``theta_hat + C (theta - theta_hat)``
        self.curvature = None
        self.likelihood_kind = "tapered_whittle"
        if card.likelihood == "debiased_whittle":
            self.use_debiased()

    def use_debiased(self) -> None:
        """Switch to the debiased Whittle likelihood (the exact expected tapered periodogram)."""
        if self.debiased is not None:
            return
        freq_fine = np.arange(self.n + 1) / (2 * self.n * self.dt)
        freq_fine[0] = freq_fine[1] / 2  # the DC sample of the spectrum (finite)
        self._omega_fine = 2 * np.pi * freq_fine
        self.debiased = DebiasedKernel(
            self.omega, self.power, interpolation_matrix(self.knots_hz, freq_fine), freq_fine, self.dt, self.n
        )
        self.likelihood_kind = "debiased_whittle"

    # -- unpacking -------------------------------------------------------------
    def unpack(self, theta) -> dict:
        """Physical parameters from ``theta`` (..., D)."""
        theta = np.asarray(theta, dtype=float)
        omega0 = np.exp(theta[..., 0])
        gamma = np.exp(theta[..., 1])
        return {
            "omega0": omega0,
            "gamma": gamma,
            "sigma_noise": np.exp(theta[..., 2]),
            "zeta": gamma / (2 * omega0),
            "f0": omega0 / (2 * np.pi),
            "log_psd_knots": theta[..., 3 : 3 + self.n_knots],
            **{name: theta[..., self.n_base + i] for i, name in enumerate(self.names[self.n_base :])},
        }

    def log_gain(self, theta):
        """The phenomenon's ``ln`` gain on the force PSD at the bins and at Nyquist, or ``(None, None)``."""
        if self.phenomenon is None:
            return None, None
        return self.phenomenon.log_gain(self, theta)

    def pack(self, omega0, gamma, sigma_noise, log_psd_knots, extra=None) -> np.ndarray:
        """``theta`` from physical values (inverse of :meth:`unpack`); ``extra`` in sampled coordinates."""
        if extra is None and self.phenomenon is not None:
            extra = self.phenomenon.default_extra(self)
        parts = [[np.log(omega0), np.log(gamma), np.log(sigma_noise)], np.asarray(log_psd_knots, float)]
        if extra is not None:
            parts.append(np.asarray(extra, dtype=float))
        return np.concatenate(parts)

    # -- prior -----------------------------------------------------------------
    def _prior_tables(self):
        """Per-coordinate priors of ``(omega0, sigma_noise, damping, level)`` split into bounded-flat and other."""
        pri = self.card.priors
        items = [(0, pri["omega0"]), (2, pri["sigma_noise"]), (1, pri[self.card.damping]), (3, self.card.level_prior)]
        flat = [(i, p) for i, p in items if p.dist in ("loguniform", "uniform")]
        other = [(i, p) for i, p in items if p.dist not in ("loguniform", "uniform")]
        cols = np.array([i for i, _ in flat], dtype=int)
        lo = np.array([p.bounds()[0] for _, p in flat])
        hi = np.array([p.bounds()[1] for _, p in flat])
        const = -float(np.sum(np.log(hi - lo))) - (self.n_knots - 1) * np.log(self.step_sd * np.sqrt(2 * np.pi))
        return cols, lo, hi, const, other

    def log_prior(self, theta) -> np.ndarray:
        """Log prior density of ``theta`` (W, D) in the sampled coordinates."""
        theta = np.atleast_2d(theta)
        if not hasattr(self, "_prior_cache"):
            self._prior_cache = self._prior_tables()
        cols, lo, hi, const, other = self._prior_cache
        z = theta[:, :4]
        if self.card.damping == "zeta":
            z = z.copy()
            z[:, 1] -= np.log(2.0) + theta[:, 0]
        zf = z[:, cols]
        outside = np.any((zf < lo) | (zf > hi), axis=1)
        steps = np.diff(theta[:, 3 : 3 + self.n_knots], axis=1)
        lp = const - (0.5 / self.step_sd**2) * np.einsum("ij,ij->i", steps, steps)
        for i, p in other:
            lp = lp + p.logpdf(z[:, i])
        lp[outside] = -np.inf
        if self.phenomenon is not None:
            lp = lp + self.phenomenon.log_prior(theta[:, self.n_base :])
        return lp

    def sample_prior(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Draws of ``theta`` from the prior, shape (size, D)."""
        pri = self.card.priors
        out = np.empty((size, self.ndim))
        out[:, 0] = pri["omega0"].sample(rng, size)
        if self.card.damping == "zeta":
            out[:, 1] = pri["zeta"].sample(rng, size) + np.log(2.0) + out[:, 0]
        else:
            out[:, 1] = pri["gamma"].sample(rng, size)
        out[:, 2] = pri["sigma_noise"].sample(rng, size)
        k0 = self.card.level_prior.sample(rng, size)
        steps = rng.normal(0.0, self.step_sd, (size, self.n_knots - 1))
        out[:, 3] = k0
        out[:, 4 : 3 + self.n_knots] = k0[:, None] + np.cumsum(steps, axis=1)
        if self.phenomenon is not None:
            out[:, self.n_base :] = self.phenomenon.sample_prior(rng, size)
        return out

    # -- likelihood --------------------------------------------------------------
    def expected_power(self, theta):
        """``(lambda, force_part)`` of the tapered periodogram, each (W, M)."""
        theta = np.atleast_2d(theta)
        if self.debiased is not None:
            lam = self._debiased_expected(theta)
            noise = (np.exp(theta[:, 2]) ** 2 / self.n)[:, None]
            return lam, lam - noise
        p = self.unpack(theta)
        log_psd = p["log_psd_knots"] @ self.B.T
        log_nyq = p["log_psd_knots"][:, -1]
        gain, gain_nyq = self.log_gain(theta)
        if gain is not None:
            log_psd, log_nyq = log_psd + gain, log_nyq + gain_nyq
        return model_spectrum(self.omega, p["omega0"], p["gamma"], p["sigma_noise"], log_psd, log_nyq, self.dt, self.n)

    def _fine_log_psd(self, theta):
        """``(p, ln G_u on the debiased kernel's fine grid, ln G_u at Nyquist)``, the phenomenon's gain included."""
        p = self.unpack(theta)
        log_fine = p["log_psd_knots"] @ self.debiased.B_fine.T
        log_nyq = p["log_psd_knots"][:, -1]
        if self.phenomenon is not None:
            gain, gain_nyq = self.phenomenon.log_gain(self, theta, omega=self._omega_fine)
            if gain is not None:
                log_fine += gain  # a new array from the product above: in place saves a (W, N + 1) allocation
                log_nyq = log_nyq + gain_nyq
        return p, log_fine, log_nyq

    def _debiased_expected(self, theta):
        p, log_fine, log_nyq = self._fine_log_psd(theta)
        return self.debiased.expected(p["omega0"], p["gamma"], p["sigma_noise"], log_fine, log_nyq)

    def bin_correlation(self, theta) -> np.ndarray:
        """:func:`~vida_bayes.fit.likelihood.bin_correlation` of the record's bins under ``theta`` (D,)."""
        from .likelihood import bin_correlation

        self.use_debiased()
        theta = np.atleast_2d(theta)
        p, log_fine, log_nyq = self._fine_log_psd(theta)
        c = self.debiased.autocovariance(p["omega0"], p["gamma"], log_fine, log_nyq)[0]
        return bin_correlation(c, float(p["sigma_noise"][0]), self.n, np.arange(1, self.n // 2))

    def use_bin_weights(self, theta) -> np.ndarray:
        """Weight the debiased Whittle terms by the bins' correlation at ``theta``; returns the weights.

        See :func:`~vida_bayes.fit.likelihood.bin_correlation_weights`.
        """
        from .likelihood import bin_correlation_weights

        self._bin_corr = self.bin_correlation(theta)
        weights = bin_correlation_weights(self._bin_corr)
        self.debiased.set_bin_weights(weights)
        self.likelihood_kind = "debiased_whittle, bins weighted by their correlation"
        return weights

    def log_expected_jacobian(self, theta, step: float = 1e-4) -> np.ndarray:
        """``d log lambda_k / d theta_j`` of the debiased expected periodogram at ``theta`` (D,), shape (M, D).

        Central differences of ``step`` in each coordinate (all are logs or log-PSD knots, so one step fits all).
        """
        self.use_debiased()
        theta = np.asarray(theta, dtype=float)
        shifted = np.concatenate([theta + step * np.eye(self.ndim), theta - step * np.eye(self.ndim)])
        with np.errstate(divide="ignore", invalid="ignore"):
            log_lam = np.log(self._debiased_expected(shifted))
        return ((log_lam[: self.ndim] - log_lam[self.ndim :]) / (2 * step)).T

    def prior_precision(self, theta, step: float = 1e-4) -> np.ndarray:
        """Minus the log prior's Hessian at ``theta`` (D,), by central differences; 0 where it is not finite."""
        theta = np.asarray(theta, dtype=float)
        eye = step * np.eye(self.ndim)
        i, j = np.triu_indices(self.ndim)
        rows = [theta + eye[i] + eye[j], theta + eye[i] - eye[j], theta - eye[i] + eye[j], theta - eye[i] - eye[j]]
        lp = self.log_prior(np.concatenate(rows)).reshape(4, -1)
        with np.errstate(invalid="ignore"):
            h = -(lp[0] - lp[1] - lp[2] + lp[3]) / (4 * step * step)
        P = np.zeros((self.ndim, self.ndim))
        P[i, j] = np.where(np.isfinite(h), h, 0.0)
        P[j, i] = P[i, j]
        return P

    def _godambe_inputs(self, theta):
        self.use_debiased()
        theta = np.asarray(theta, dtype=float)
        corr = getattr(self, "_bin_corr", None)
        if corr is None:
            corr = self.bin_correlation(theta)
        return self.log_expected_jacobian(theta), self.debiased.bin_weights, corr, self.prior_precision(theta)

    @property
    def sandwich_held(self) -> list:
        """Indices of the coordinates the sandwich map holds fixed (``[likelihood] sandwich_conditional_on``)."""
        missing = [name for name in self.card.sandwich_conditional_on if name not in self.names]
        if missing:
            # the card checks the names it can see; a phenomenon can drop a coordinate when bound to a record
            from .._errors import VidaInputError

            raise VidaInputError(f"likelihood.sandwich_conditional_on: this fit samples no coordinate {missing[0]!r}; "
                                 f"it samples {', '.join(self.names)}")
        return [self.names.index(name) for name in self.card.sandwich_conditional_on]

    def sandwich_map(self, theta, draws_cov=None):
        """``(Omega, ratios)`` of :func:`~vida_bayes.fit.likelihood.sandwich_draw_map` at ``theta`` (the mode),
        whitened by the draws' covariance ``draws_cov`` if given, given the card's held coordinates."""
        from .likelihood import sandwich_draw_map

        return sandwich_draw_map(*self._godambe_inputs(theta), draws_cov=draws_cov, held=self.sandwich_held)

    def sandwich_spread(self, theta, draws_cov) -> np.ndarray:
        """:func:`~vida_bayes.fit.likelihood.informed_spread` at ``theta`` (the mode) for ``draws_cov``."""
        from .likelihood import informed_spread

        return informed_spread(*self._godambe_inputs(theta), draws_cov, held=self.sandwich_held)

    def use_curvature_adjustment(self, theta) -> np.ndarray:
        """Give the Whittle terms the Godambe curvature about ``theta`` (the mode); returns the information ratios.

        The bins' correlation is the one the weights came from (else computed at ``theta``).  See
        :func:`~vida_bayes.fit.likelihood.curvature_adjustment`; the phenomenon's own terms are not adjusted.
        """
        from .likelihood import curvature_adjustment

        theta = np.asarray(theta, dtype=float)
        C, ratios = curvature_adjustment(*self._godambe_inputs(theta))
        self.curvature = (theta.copy(), C)
        self.likelihood_kind += ", Godambe curvature"
        return ratios

    def log_likelihood(self, theta) -> np.ndarray:
        theta = np.atleast_2d(theta)
        if self.debiased is not None:
            at = theta
            if self.curvature is not None:
                center, C = self.curvature
                at = center + (theta - center) @ C.T
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                ll = self.debiased.whittle(self._debiased_expected(at), overwrite=True)
            if self.phenomenon is not None:
                ll = ll + self.phenomenon.extra_loglike(self, theta)
            return ll
        gain, gain_nyq = self.log_gain(theta)
        ll = self.kernel.loglike(
            np.exp(theta[:, 0]), np.exp(theta[:, 1]), np.exp(theta[:, 2]), theta[:, 3 : 3 + self.n_knots], gain, gain_nyq
        )
        if self.phenomenon is not None:
            ll = ll + self.phenomenon.extra_loglike(self, theta)
        return ll

    def log_likelihood_reference(self, theta) -> np.ndarray:
        """The same value through the plain, allocating functions (for tests)."""
        if self.debiased is not None:
            return self.log_likelihood(theta)
        lam, _ = self.expected_power(theta)
        ll = whittle_loglike(self.power, lam)
        if self.phenomenon is not None:
            ll = ll + self.phenomenon.extra_loglike(self, np.atleast_2d(theta))
        return ll

    def floor_coordinates(self):
        """The :class:`~vida_bayes.fit.sampler.FloorCoordinates` the sampler works in, or ``None``.

        ``a`` is the displacement PSD per unit force PSD at Nyquist, ``|H(omega_N)|²``
        plus the two aliases at ``omega_N ∓ omega_s`` that the likelihood adds; a
        phenomenon's gain would enter ``a`` (and a hull's vanishes there), so
        phenomenon cards sample in ``theta`` itself.
        """
        if self.phenomenon is not None or self.n_knots < 2:
            return None
        from .sampler import FloorCoordinates

        w_n = np.pi / self.dt

        def log_a(theta):
            # differential evolution proposes far-out points: non-finite values there give -inf
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                o2, g2 = np.exp(2 * theta[:, 0]), np.exp(2 * theta[:, 1])
                h2 = lambda w: 1.0 / ((o2 - w * w) ** 2 + g2 * w * w)  # noqa: E731
                return np.log(2.0 * h2(w_n) + h2(3.0 * w_n))

        return FloorCoordinates(log_a, 2, 3 + self.n_knots - 1, self.dt)

    def __call__(self, theta) -> np.ndarray:
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = self.log_prior(theta)
        ok = np.isfinite(lp) & np.all(np.isfinite(theta), axis=1)
        if ok.all():
            with np.errstate(over="ignore", invalid="ignore"):
                out = lp + self.log_likelihood(theta)
            out[~np.isfinite(out)] = -np.inf
            return out
        out = np.full(theta.shape[0], -np.inf)
        if np.any(ok):
            with np.errstate(over="ignore", invalid="ignore"):
                ll = self.log_likelihood(theta[ok])
            out[ok] = lp[ok] + ll
        out[~np.isfinite(out)] = -np.inf
        return out

    # -- starting points -----------------------------------------------------------
    def knots_from_data(self, omega0: float, gamma: float, sigma_noise: float) -> np.ndarray:
        """Rough ``ln G`` at the knots: the periodogram divided by ``|H|²``, noise removed."""
        if self.phenomenon is not None and getattr(self.phenomenon, "spectrum", "free") != "free":
            return np.zeros(self.n_knots)  # the knots are a correction factor on a parametric spectrum
        n, dt = self.n, self.dt
        h2 = transfer_power(self.omega, omega0, gamma)
        if self.phenomenon is not None:
            gain, _ = self.log_gain(self.pack(omega0, gamma, sigma_noise, np.zeros(self.n_knots))[None])
            if gain is not None:
                h2 = h2 * np.exp(gain[0])
        g_n = 2 * dt * sigma_noise**2
        raw = 2 * n * dt * self.power
        g = np.maximum(raw - g_n, 0.05 * raw) / h2
        lf, lk = np.log(self.spectrum.freq), np.log(self.knots_hz)
        half = 0.5 * (lk[1] - lk[0])
        out = np.empty(self.n_knots)
        for k, c in enumerate(lk):
            sel = np.abs(lf - c) <= half
            if not np.any(sel):
                sel = np.argsort(np.abs(lf - c))[:3]
            vals = g[sel][np.isfinite(g[sel])]
            out[k] = np.log(np.mean(vals) + 1e-300) if vals.size else np.nan
        if not np.all(np.isfinite(out)):
            fill = np.nanmedian(out) if np.any(np.isfinite(out)) else 0.0
            out = np.where(np.isfinite(out), out, fill)
        lo, hi = self.card.level_prior.bounds()
        if lo is not None:
            out[0] = np.clip(out[0], lo + 1e-6, hi - 1e-6)
        return out

    def clip_to_prior(self, omega0, gamma, sigma_noise):
        """Move a starting point inside the prior's support."""
        pri = self.card.priors

        def clip(p, z):
            lo, hi = p.bounds()
            if lo is None:
                return z
            eps = 1e-3 * (hi - lo)
            return float(np.clip(z, lo + eps, hi - eps))

        lw = clip(pri["omega0"], np.log(omega0))
        if self.card.damping == "zeta":
            lg = clip(pri["zeta"], np.log(gamma) - np.log(2.0) - lw) + np.log(2.0) + lw
        else:
            lg = clip(pri["gamma"], np.log(gamma))
        ls = clip(pri["sigma_noise"], np.log(sigma_noise))
        return float(np.exp(lw)), float(np.exp(lg)), float(np.exp(ls))
