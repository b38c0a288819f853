"""Wind from a tree (paper §4): cantilever beam, drag, and the wind scale factor ``kappa``.

The tip displacement of a cantilever branch (generalized SDOF, paper Eq. 6)
in pixels obeys ``x'' + gamma x' + omega0² x = u`` with

    u(t) = kappa V(t)²,   kappa = c_shape C_D sigma_air 2 cos(alpha) / (pi rho_wood D s_px)

(DESIGN.md; ``c_shape = 81/52``, drag ``C_D ½ sigma D l cos(alpha) V²`` over the
mass ``rho_wood pi D² l / 4``, ``s_px`` metres per pixel).  ``kappa`` is in
px/s² per (m/s)²; its lognormal prior is the product of the card's lognormal
priors on each factor.  From every posterior draw of the force,
``V(t) = sqrt(max(u, 0) / kappa)`` (m/s).  The mean force comes from the rest
position: ``ū = omega0² (mean(x) - x_rest)``; the card therefore needs the
user's rest position (``vida fit --rest X[,SD]``, paper §4.3).

An optional reference wind (``--reference-wind MEAN,SD``, m/s, e.g. a weather
station) adds the term ``-(V̄ - MEAN)² / (2 SD²)`` to the log-likelihood, with
``V̄`` from ``E[V²] = ū/kappa`` and ``Var V ≈ Var u / (4 kappa² V̄²)``; then
``kappa`` and ``x_rest`` are sampled by emcee with the rest.
"""
from __future__ import annotations

import numpy as np

from .._errors import VidaInputError
from ..oscillator import C_SHAPE
from ..priors import Prior
from .base import Phenomenon


def von_karman_psd(mean_speed: float, intensity: float, length_scale: float):
    """One-sided von Kármán PSD of the longitudinal gusts, (m/s)²/Hz.

    ``S(f) = 4 sigma² (L/V) / (1 + 70.8 (f L / V)²)^(5/6)``, ``sigma = I V``.
    """
    sigma2 = (intensity * mean_speed) ** 2
    tl = length_scale / mean_speed

    def psd(f):
        f = np.asarray(f, dtype=float)
        return 4 * sigma2 * tl / (1 + 70.8 * (f * tl) ** 2) ** (5 / 6)

    return psd


class WindPhenomenon(Phenomenon):
    kind = "wind"
    PRIOR_KEYS = {
        "drag_coefficient": "C_D, dimensionless",
        "air_density": "kg/m^3",
        "diameter": "branch diameter, m",
        "cos_projection": "cos(alpha), projection of the branch on the plane across the wind",
        "wood_density": "kg/m^3",
        "branch_length_m": "the tracked branch's length in metres (with the pixel length: the pixel scale)",
    }
    OTHER_KEYS = {"branch_length_px"}

    def validate(self):
        px = self.table.get("branch_length_px")
        if not isinstance(px, (int, float)) or isinstance(px, bool) or not px > 0:
            raise VidaInputError("phenomenon.branch_length_px: must be a positive number of pixels")
        if self.median("cos_projection") > 1.0:
            raise VidaInputError("phenomenon.cos_projection: a cosine cannot exceed 1; give a median <= 1")
        for key in ("diameter", "air_density", "wood_density", "drag_coefficient", "branch_length_m"):
            if not self.median(key) > 0:  # parse_prior already refuses <= 0 medians
                raise VidaInputError(f"phenomenon.{key}: must be positive")
        self.pixel_scale = self.median("branch_length_m") / float(px)
        # kappa's lognormal prior: product of lognormals (diameter, wood density and pixel scale divide)
        med = C_SHAPE * 2 * self.median("drag_coefficient") * self.median("air_density") * self.median("cos_projection")
        med /= np.pi * self.median("wood_density") * self.median("diameter") * self.pixel_scale
        sig = np.sqrt(sum(self.priors[k].b ** 2 for k in self.PRIOR_KEYS))
        self.kappa_prior = Prior("kappa", "lognormal", float(med), float(sig))

    # -- fit hooks -----------------------------------------------------------------
    def bind(self, y, dt, rest, options):
        super().bind(y, dt, rest, options)
        if rest is None or rest.kind == "data_mean":
            raise VidaInputError(
                "the wind card needs the rest position of the tracked point (the mean force comes from it, paper §4.3): "
                "pass --rest X or --rest X,SD in pixels"
            )
        self.reference = self.options.get("reference_wind")
        names = []
        if self.reference is not None:
            names.append("log_kappa")
            if rest.kind in ("normal", "offset") and rest.sd > 0:
                names.append("x_rest")
        self.extra_names = tuple(names)
        return self

    def extra_priors(self):
        pri = []
        if "log_kappa" in self.extra_names:
            pri.append(self.kappa_prior)
        if "x_rest" in self.extra_names:
            base = self.y_mean + self.rest.value if self.rest.kind == "offset" else self.rest.value
            pri.append(Prior("x_rest", "normal", base, self.rest.sd))
        return pri

    def _x_rest(self, model, theta):
        if "x_rest" in self.extra_names:
            return theta[:, model.n_base + self.extra_names.index("x_rest")]
        base = self.y_mean + self.rest.value if self.rest.kind == "offset" else self.rest.value
        return np.full(theta.shape[0], base)

    def mean_speed_model(self, model, theta):
        """``V̄`` (m/s) per walker from the mean force, the force variance and ``kappa``."""
        theta = np.atleast_2d(theta)
        kappa = np.exp(theta[:, model.n_base + self.extra_names.index("log_kappa")])
        omega0 = np.exp(theta[:, 0])
        u_mean = omega0**2 * (model.spectrum.mean - self._x_rest(model, theta))
        g_u = np.exp(theta[:, 3 : 3 + model.n_knots] @ model.B.T)
        var_u = g_u.sum(axis=1) / (model.n * model.dt)
        ev2 = u_mean / kappa
        disc = ev2**2 - var_u / kappa**2
        z = np.where(disc > 0, 0.5 * (ev2 + np.sqrt(np.maximum(disc, 0))), 0.5 * ev2)
        return np.where(u_mean > 0, np.sqrt(np.maximum(z, 0)), -np.inf)

    def extra_loglike(self, model, theta):
        if self.reference is None:
            return np.zeros(np.atleast_2d(theta).shape[0])
        mean, sd = self.reference
        v = self.mean_speed_model(model, theta)
        with np.errstate(invalid="ignore"):
            out = -0.5 * ((v - mean) / sd) ** 2
        return np.where(np.isfinite(out), out, -np.inf)

    # -- outputs -----------------------------------------------------------------------
    def derive(self, result, idx, theta, force, t, rng):
        model = result.model
        if "log_kappa" in self.extra_names:
            kappa = np.exp(theta[:, model.n_base + self.extra_names.index("log_kappa")])
        else:
            kappa = np.exp(self.kappa_prior.sample(rng, theta.shape[0]))
        speed = np.sqrt(np.maximum(force, 0.0) / kappa[:, None])
        mean_speed = speed.mean(axis=1)
        ti = speed.std(axis=1) / np.where(mean_speed > 0, mean_speed, np.nan)
        shape = speed / np.where(mean_speed > 0, mean_speed, np.nan)[:, None]
        n, dt = speed.shape[1], model.dt
        gust = np.abs(np.fft.rfft(speed - mean_speed[:, None], axis=1)) ** 2 * 2 * dt / n
        freq = np.fft.rfftfreq(n, dt)
        data = {
            "wind_speed": (("draw", "time"), speed, {"units": "m/s"}),
            "wind_shape": (("draw", "time"), shape, {"units": "1", "long_name": "V(t)/mean(V): needs no scale"}),
            "kappa": (("draw",), kappa, {"units": "px/s^2 per (m/s)^2"}),
            "wind_mean_speed": (("draw",), mean_speed, {"units": "m/s"}),
            "wind_turbulence_intensity": (("draw",), ti, {"units": "1"}),
            "gust_psd": (("draw", "freq"), gust[:, 1:], {"units": "(m/s)^2/Hz"}),
        }
        coords = {"freq": (("freq",), freq[1:], {"units": "Hz"})}
        scalars = {
            "wind_mean_speed": mean_speed,
            "wind_turbulence_intensity": ti,
            "kappa": kappa,
            "wind_speed_max": speed.max(axis=1),
        }
        units = {"wind_mean_speed": "m/s", "wind_turbulence_intensity": "1", "kappa": "px/s^2/(m/s)^2", "wind_speed_max": "m/s"}
        return data, coords, scalars, units

    def simulate(self, card, duration, fps, rng, from_prior=False):
        """Tree under a known turbulent wind: V(t) von Kármán about a mean, u = kappa V² (truth saved)."""
        from ..simulate import simulate_oscillator
        from ..simulate._card import truth_from_card

        sim = self.sim
        for key in ("mean_speed", "turbulence_intensity", "length_scale"):
            if key not in sim:
                raise VidaInputError(f"card '{card.name}' needs phenomenon.simulate.{key} to simulate the wind")
        args = truth_from_card(card)
        kappa = float(sim.get("kappa", self.kappa_prior.a))
        if from_prior:
            kappa = float(np.exp(self.kappa_prior.sample(rng)))
        vbar, ti, ls = float(sim["mean_speed"]), float(sim["turbulence_intensity"]), float(sim["length_scale"])
        psd = von_karman_psd(vbar, ti, ls)

        def generator(m, h, rng):
            f = np.fft.rfftfreq(m, d=h)
            W = np.fft.rfft(rng.standard_normal(m)) * np.sqrt(psd(f) / (2 * h))
            W[0] = 0
            speed = np.maximum(vbar + np.fft.irfft(W, n=m), 0.0)
            return kappa * speed**2, {"wind_speed": speed}

        rec = simulate_oscillator(
            args["omega0"], args["gamma"], None, duration, fps, args["sigma_noise"],
            x_rest=args["x_rest"], oversample=args["oversample"], rng=rng, force_generator=generator,
        )
        v = rec.extra["wind_speed"]
        rec.params.update({
            "kappa": kappa,
            "wind_mean_speed": float(v.mean()),
            "wind_turbulence_intensity": float(v.std() / v.mean()),
        })
        rec.params["force_mean"] = float(np.mean(rec.u))
        return rec
