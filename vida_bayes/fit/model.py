"""The posterior of the oscillator: parameters, priors and the vectorised log-probability.

Sampled coordinates (all unconstrained)::

    theta = [ln omega0, ln gamma, ln sigma_noise, ln G_0, ..., ln G_{K-1}]

``omega0`` in rad/s, ``gamma`` in 1/s, ``sigma_noise`` in signal units and
``G_k`` the one-sided force PSD at the knots ((signal/s²)²/Hz).  The prior on
damping may be stated on ``zeta = gamma / (2 omega0)``; the map from
``(ln omega0, ln gamma)`` to ``(ln omega0, ln zeta)`` is a shift, so its
Jacobian is 1.  The knots carry a random-walk (smoothness) prior.
"""
from __future__ import annotations

import copy

import numpy as np

from ..cards import BASE_NAMES, Card
from ..oscillator import transfer_power
from ..spectral import analysis_bins
from .likelihood import SpectralRecord, WhittleLikelihood, make_likelihood
from .phenomenon import NoPhenomenon, PhenomenonHooks
from .proposals import FloorCoordinates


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
    phenomenon : PhenomenonHooks, optional
        The card's phenomenon bound to this record; default :class:`~vida_bayes.fit.phenomenon.NoPhenomenon`.
    likelihood : WhittleLikelihood, optional
        Default: the card's (:func:`~vida_bayes.fit.likelihood.make_likelihood`) before any mode is known.

    Calling the model on ``theta`` of shape ``(W, D)`` returns the log
    posterior, shape ``(W,)``, with ``-inf`` for every non-finite value.  A
    model is not changed after it is built: :meth:`with_likelihood` gives a new one.
    """

    def __init__(self, y, dt: float, card: Card, phenomenon: PhenomenonHooks | None = None,
                 likelihood: WhittleLikelihood | None = None):
        self.y = np.asarray(y, dtype=float)
        self.dt = float(dt)
        self.n = len(self.y)
        self.card = card
        self.spectrum = analysis_bins(self.y, self.dt)
        self.record = SpectralRecord.from_signal(self.y, self.dt, card.n_knots, card.min_spacing_octaves, card.band_hz,
                                                 bins=self.spectrum)
        self.omega = self.spectrum.omega
        self.power = self.record.power
        self.knots_hz = self.record.knots_hz
        self.B = self.record.B
        spacing = np.log2(self.knots_hz[-1] / self.knots_hz[0]) / (card.n_knots - 1)
        self.step_sd = card.step_sd * np.sqrt(spacing)
        self.n_knots = card.n_knots
        self.names = list(BASE_NAMES) + [f"log_psd_{k}" for k in range(card.n_knots)]
        #: the phenomenon's hooks (extra parameters, transfer gain, extra likelihood terms)
        self.phenomenon = phenomenon if phenomenon is not None else NoPhenomenon(card.name)
        self.n_base = len(self.names)
        self.names += list(self.phenomenon.extra_names)
        self.ndim = len(self.names)
        self.likelihood = likelihood if likelihood is not None else make_likelihood(card.likelihood, self.record)
        self._prior_tables = self._build_prior_tables()

    def with_likelihood(self, likelihood: WhittleLikelihood) -> "OscillatorModel":
        """The same model (record, card, phenomenon) with another likelihood; ``self`` is unchanged."""
        other = copy.copy(self)
        other.likelihood = likelihood
        return other

    @property
    def likelihood_kind(self) -> str:
        """The likelihood's name, as ``summary.json`` records it."""
        return self.likelihood.name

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

    def log_gain(self, theta, omega=None):
        """The phenomenon's ``ln`` gain on the force PSD at ``omega`` (default the bins) and at Nyquist, or
        ``(None, None)``: the ``log_gain`` the likelihood kinds take."""
        return self.phenomenon.log_gain(self, theta, omega=omega)

    def pack(self, omega0, gamma, sigma_noise, log_psd_knots, extra=None) -> np.ndarray:
        """``theta`` from physical values (inverse of :meth:`unpack`); ``extra`` in sampled coordinates."""
        if extra is None:
            extra = self.phenomenon.default_extra(self)
        parts = [[np.log(omega0), np.log(gamma), np.log(sigma_noise)], np.asarray(log_psd_knots, float)]
        if extra is not None:
            parts.append(np.asarray(extra, dtype=float))
        return np.concatenate(parts)

    # -- prior -----------------------------------------------------------------
    def _build_prior_tables(self):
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
        cols, lo, hi, const, other = self._prior_tables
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
        return lp + self.phenomenon.log_prior(theta[:, self.n_base :])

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
        out[:, self.n_base :] = self.phenomenon.sample_prior(rng, size)
        return out

    # -- likelihood --------------------------------------------------------------
    def expected_power(self, theta):
        """``(lambda, force_part)`` of the tapered periodogram under the model's likelihood, each (W, M)."""
        return self.likelihood.expected_parts(np.atleast_2d(theta), self.log_gain)

    def log_likelihood(self, theta) -> np.ndarray:
        """The Whittle terms (the model's likelihood kind) plus the phenomenon's own, (W,)."""
        theta = np.atleast_2d(theta)
        ll = self.likelihood.log_likelihood(theta, self.log_gain)
        return ll + self.phenomenon.extra_loglike(self, theta)

    def reported_scalars(self, theta) -> np.ndarray:
        """The scalar parameters ``summary.json`` gives an R-hat, as it computes them, stacked: (..., k).

        ``omega0``, ``gamma``, ``sigma_noise``, ``zeta`` and the phenomenon's parameters (``exp`` of the
        ``log_`` ones), and ``force_mean`` where ``x_rest`` is sampled.  ``f0`` is a multiple of ``omega0``
        and left out (the same R-hat).  The transform matters: ArviZ's R-hat takes the larger of the
        rank-normalised and the folded (``|x - median|``) one, and folding is not invariant under ``exp``.
        """
        theta = np.asarray(theta, dtype=float)
        cols = [np.exp(theta[..., :3]), np.exp(theta[..., 1:2] - theta[..., 0:1]) / 2]
        for i, name in enumerate(self.names[self.n_base :]):
            value = theta[..., self.n_base + i : self.n_base + i + 1]
            cols.append(np.exp(value) if name.startswith("log_") else value)
        if "x_rest" in self.names:
            x_rest = theta[..., self.names.index("x_rest")]
            cols.append((np.exp(2 * theta[..., 0]) * (np.mean(self.y) - x_rest))[..., None])
        return np.concatenate(cols, axis=-1)

    def floor_coordinates(self):
        """The :class:`~vida_bayes.fit.proposals.FloorCoordinates` the sampler works in, or ``None``.

        ``a`` is the displacement PSD per unit force PSD at Nyquist, ``|H(omega_N)|²``
        plus the two aliases at ``omega_N ∓ omega_s`` that the likelihood adds; a
        phenomenon's gain would enter ``a`` (and a hull's vanishes there), so
        phenomenon cards sample in ``theta`` itself.
        """
        if not self.phenomenon.allows_floor_coordinates or self.n_knots < 2:
            return None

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
        if self.phenomenon.knots_are_correction:
            return np.zeros(self.n_knots)  # the knots are a correction factor on a parametric spectrum
        n, dt = self.n, self.dt
        h2 = transfer_power(self.omega, omega0, gamma)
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
