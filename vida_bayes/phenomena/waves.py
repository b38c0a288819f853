"""Waves from a boat (paper §5): the Froude–Krylov moment on a rectangular block hull.

The mast angle ``alpha(t)`` (rad) obeys ``alpha'' + gamma alpha' + omega0² alpha = M/I``.
For a block hull of length L, beam B, draft d and height H in deep water
(``k = omega²/g``), the wave moment per unit wave amplitude over the inertia is

    T(omega) = (M/a)/I = 24 g [sin(k l/2) - (k l/2) cos(k l/2)] e^{-k d} / (k² c_a l d (l² + H²))

with ``l`` the hull's length along the wave (L for pitch, B for roll; the
density and the other dimension cancel) and ``c_a`` an added-inertia factor
(rad/s² per metre of wave amplitude).  The free spectrum's knots here are the
*wave elevation* PSD ``G_eta`` (m²/Hz) and the force PSD is
``|T|² G_eta``: where the hull cannot see a wavelength (``T`` ≈ 0: the zeros
of the bracket, and long waves), the elevation's conditional falls back to its
prior, so the bands widen instead of dividing by ~0.

``l`` and ``d`` (which shape ``T``) are sampled by emcee; ``H`` and ``c_a``
only scale it and are drawn from their priors afterwards, rescaling each
elevation draw.  Summaries: significant wave height ``H_s = 4 std(eta)``,
peak period and deep-water wavelength ``g T_p² / 2 pi``.
"""
from __future__ import annotations

import numpy as np

from .._errors import VidaInputError
from .base import Phenomenon

G = 9.81


def jonswap_psd(hs: float, tp: float, gamma: float = 3.3):
    """One-sided JONSWAP elevation PSD (m²/Hz) scaled to ``H_s = 4 sqrt(m0)``."""
    fp = 1.0 / tp

    def shape(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros_like(f)
        pos = f > 0
        fr = f[pos] / fp
        sigma = np.where(f[pos] <= fp, 0.07, 0.09)
        peak = gamma ** np.exp(-((fr - 1) ** 2) / (2 * sigma**2))
        out[pos] = fr**-5 * np.exp(-1.25 * fr**-4) * peak
        return out

    f = np.linspace(1e-4, 20 * fp, 200_000)
    m0 = np.trapezoid(shape(f), f) if hasattr(np, "trapezoid") else np.trapz(shape(f), f)
    scale = (hs / 4) ** 2 / m0
    return lambda f: scale * shape(f)


def hull_transfer(omega, length_along, draft, height, added=1.0):
    """``T(omega)`` (rad/s² per m of wave amplitude), broadcasting over arrays."""
    omega = np.asarray(omega, dtype=float)
    k = omega**2 / G
    z = k * length_along / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        bracket = np.sin(z) - z * np.cos(z)
        t = 24 * G * bracket * np.exp(-k * draft) / (k**2 * added * length_along * draft * (length_along**2 + height**2))
    return np.where(k > 0, t, 0.0)


class WavePhenomenon(Phenomenon):
    kind = "waves"
    PRIOR_KEYS = {
        "hull_length": "L, m",
        "hull_beam": "B, m",
        "draft": "d, m",
        "hull_height": "H, m (block height for the inertia)",
        "water_density": "kg/m^3 (cancels in the moment over inertia; kept for the record)",
        "added_inertia": "factor on the dry inertia (1 = none)",
    }
    OTHER_KEYS = {"axis", "wave_direction_deg"}

    def validate(self):
        axis = self.table.get("axis", "pitch")
        if axis not in ("pitch", "roll"):
            raise VidaInputError(f"phenomenon.axis: must be 'pitch' or 'roll', got {axis!r}")
        self.axis = axis
        if self.median("draft") >= self.median("hull_height"):
            raise VidaInputError("phenomenon.draft: the draft must be smaller than the hull height")
        self.along = "hull_length" if axis == "pitch" else "hull_beam"
        self.extra_names = ("log_hull_along", "log_draft")

    def extra_priors(self):
        return [self.priors[self.along], self.priors["draft"]]

    def bind(self, y, dt, rest, options):
        super().bind(y, dt, rest, options)
        self.extra_names = ("log_hull_along", "log_draft")
        return self

    def transfer(self, model, theta, height=None, added=None):
        theta = np.atleast_2d(theta)
        la = np.exp(theta[:, model.n_base])[:, None]
        d = np.exp(theta[:, model.n_base + 1])[:, None]
        h = self.median("hull_height") if height is None else np.asarray(height)[:, None]
        a = self.median("added_inertia") if added is None else np.asarray(added)[:, None]
        return hull_transfer(model.omega[None, :], la, d, h, a)

    def log_gain(self, model, theta):
        t = self.transfer(model, theta)
        with np.errstate(divide="ignore"):
            gain = np.log(t * t + 1e-300)
        return gain, np.full(gain.shape[0], -np.inf)

    def derive(self, result, idx, theta, force, t, rng):
        from ..fit.force import wiener_terms, wiener_draws

        model = result.model
        g_u, H, g_e = wiener_terms(model, theta)
        tr = self.transfer(model, theta)
        g_eta = np.exp(theta[:, 3 : 3 + model.n_knots] @ model.B.T)
        eta = wiener_draws(model, g_eta, H * tr, g_e, rng=rng)
        # H and the added inertia only scale T: draw them and rescale
        la = np.exp(theta[:, model.n_base])
        h_s = np.exp(self.priors["hull_height"].sample(rng, len(la)))
        a_s = np.exp(self.priors["added_inertia"].sample(rng, len(la)))
        h0, a0 = self.median("hull_height"), self.median("added_inertia")
        scale = (a_s * (la**2 + h_s**2)) / (a0 * (la**2 + h0**2))
        eta = eta * scale[:, None]
        n, dt = eta.shape[1], model.dt
        hs = 4 * eta.std(axis=1)
        freq = np.fft.rfftfreq(n, dt)
        spec = np.abs(np.fft.rfft(eta, axis=1)) ** 2 * 2 * dt / n
        # smooth over ~0.1 octave before picking the peak
        kernel = np.ones(5) / 5
        smooth = np.apply_along_axis(lambda s: np.convolve(s, kernel, mode="same"), 1, spec[:, 1:])
        fp = freq[1:][np.argmax(smooth, axis=1)]
        tp = 1.0 / fp
        data = {
            "eta": (("draw", "time"), eta, {"units": "m", "long_name": "surface elevation at the observed boat"}),
            "wave_height_significant": (("draw",), hs, {"units": "m"}),
            "wave_period_peak": (("draw",), tp, {"units": "s"}),
            "wave_length_peak": (("draw",), G * tp**2 / (2 * np.pi), {"units": "m"}),
            "eta_psd": (("draw", "freq"), spec[:, 1:], {"units": "m^2/Hz"}),
        }
        coords = {"freq": (("freq",), freq[1:], {"units": "Hz"})}
        scalars = {
            "wave_height_significant": hs,
            "wave_period_peak": tp,
            "wave_length_peak": G * tp**2 / (2 * np.pi),
        }
        units = {"wave_height_significant": "m", "wave_period_peak": "s", "wave_length_peak": "m"}
        return data, coords, scalars, units

    def simulate(self, card, duration, fps, rng, from_prior=False, eta_record=None):
        """A boat under a known wave record (JONSWAP, or a given ``(t, eta)``); truth saved."""
        from ..simulate import simulate_oscillator
        from ..simulate._card import truth_from_card

        args = truth_from_card(card)
        la, d = self.median(self.along), self.median("draft")
        h, a = self.median("hull_height"), self.median("added_inertia")
        if eta_record is None:
            for key in ("hs", "tp"):
                if key not in self.sim:
                    raise VidaInputError(f"card '{card.name}' needs phenomenon.simulate.{key} to simulate waves")
            psd = jonswap_psd(float(self.sim["hs"]), float(self.sim["tp"]), float(self.sim.get("gamma", 3.3)))

        def generator(m, hstep, rng):
            f = np.fft.rfftfreq(m, d=hstep)
            if eta_record is None:
                E = np.fft.rfft(rng.standard_normal(m)) * np.sqrt(psd(f) / (2 * hstep))
            else:
                te, ze = eta_record
                z = np.interp(np.arange(m) * hstep, te - te[0], ze, period=te[-1] - te[0] + (te[1] - te[0]))
                E = np.fft.rfft(z - z.mean())
            E[0] = 0
            eta = np.fft.irfft(E, n=m)
            u = np.fft.irfft(E * hull_transfer(2 * np.pi * f, la, d, h, a), n=m)
            return u, {"eta": eta}

        rec = simulate_oscillator(
            args["omega0"], args["gamma"], None, duration, fps, args["sigma_noise"],
            x_rest=args["x_rest"], oversample=args["oversample"], rng=rng, force_generator=generator,
        )
        eta = rec.extra["eta"]
        rec.params.update({"wave_height_significant": float(4 * eta.std())})
        if eta_record is None:
            rec.params["wave_period_peak"] = float(self.sim["tp"])
        return rec
