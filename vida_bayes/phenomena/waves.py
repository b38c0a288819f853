"""Waves from a boat (paper §5): the Froude–Krylov moment on a rectangular block hull.

The mast angle ``alpha(t)`` (rad) obeys ``alpha'' + gamma alpha' + omega0² alpha = M/I``.
For a block hull of length L, beam B, draft d and height H in deep water
(``k = omega²/g``), the wave moment per unit wave amplitude over the inertia is

    T(omega) = (M/a)/I = 24 g [sin(k l/2) - (k l/2) cos(k l/2)] e^{-k d} / (k² c_a l d (l² + H²))

with ``l`` the hull's length along the wave (L for pitch, B for roll; the
density and the other dimension cancel) and ``c_a`` an added-inertia factor
(rad/s² per metre of wave amplitude).  In water of finite depth ``h`` (the
card's ``water_depth``) ``k`` solves ``omega² = g k tanh(k h)`` and ``e^{-kd}``
becomes ``cosh(k (h - d)) / cosh(k h)``: the bottom pressure of a long wave
decays less, so a boat in shallow water sees more of the swell.  The free spectrum's knots here are the
*wave elevation* PSD ``G_eta`` (m²/Hz) and the force PSD is
``|T|² G_eta``: where the hull cannot see a wavelength (``T`` ≈ 0: the zeros
of the bracket, and long waves), the elevation's conditional falls back to its
prior, so the bands widen instead of dividing by ~0.

With ``spectrum = "jonswap"`` in the card (the physical alternative), ``G_eta``
is a JONSWAP spectrum with sampled ``H_s`` and ``T_p`` (and the card's peak
enhancement) times the knots' smooth correction (then given a tight prior):
fewer free shapes, directly physical posteriors.  With the free spectrum a
peaked sea near the resonance is poorly identified (the resonance drifts
towards the wave peak), which the paper's assumption excludes.

``l`` and ``d`` (which shape ``T``) are sampled by emcee; ``H`` and ``c_a``
only scale it and are drawn from their priors afterwards, rescaling each
elevation draw.  Summaries: significant wave height ``H_s = 4 std(eta)``,
peak period (:func:`smooth_peak_period` of the elevation's periodogram) and
the wavelength ``2 pi / k`` at that period (``g T_p² / 2 pi`` in deep water) — all over the band
the hull sees (``|T| >= 10 %`` of its maximum, recorded as
``visible_band_hz``): a small hull cannot see long swell, and the elevation
it cannot see is only its prior.
"""
from __future__ import annotations

import numpy as np

from .._errors import VidaInputError
from ..fit.force import latent_draws
from ..fit.spectrum import interpolation_matrix
from ..integrator import simulate_oscillator, truth_from_card
from ..oscillator import transfer_function
from ..priors import parse_prior
from .base import Phenomenon
from .seas import sea_model_from_table

G = 9.81
#: Fraction of the hull transfer's maximum above which a wave frequency counts as seen by the hull.
VISIBLE_FRACTION = 0.3


#: Floor on the JONSWAP peak enhancement's exponent in :func:`log_jonswap`.
_LOG_R_MIN = -40.0


def log_jonswap(f, hs, tp, gamma: float = 3.3, out=None, scratch=None):
    """``ln`` of the one-sided JONSWAP elevation PSD (m²/Hz), broadcasting over arrays.

    ``S(f) = (5/16) H_s² f_p⁴ f⁻⁵ exp(-1.25 (f_p/f)⁴) gamma^r (1 - 0.287 ln gamma)``,
    ``r = exp(-(f - f_p)² / (2 s² f_p²))``, ``s = 0.07`` below and ``0.09`` above
    the peak (Goda's normalisation: ``4 sqrt(m0)`` is ``H_s`` within ~2 %).

    ``out`` and ``scratch`` (an array and a pair of arrays of the broadcast
    shape), optional, are used instead of new arrays: the fit calls this for
    every step with (walkers, 1801) arrays, whose fresh allocation costs more
    than the arithmetic.
    """
    f = np.asarray(f, dtype=float)
    fp = 1.0 / np.asarray(tp, dtype=float)
    shape = np.broadcast_shapes(f.shape, fp.shape)
    a, d = scratch if scratch is not None else (np.empty(shape), np.empty(shape))
    out = np.empty(shape) if out is None else out
    # 1 / (2 s² f_p²) by the width's choice times a constant (np.where with scalars is slower)
    wide, narrow = 1.0 / (2 * 0.09**2), 1.0 / (2 * 0.07**2)
    np.less_equal(f, fp, out=a, casting="unsafe")
    a *= narrow - wide
    a += wide
    a /= fp * fp
    np.subtract(f, fp, out=d)
    d *= d
    d *= a
    np.negative(d, out=d)
    # below e^-40 the enhancement adds < 1e-17 to a log-PSD: cut there (the exponent reaches -1e4 far from the peak)
    np.maximum(d, _LOG_R_MIN, out=d)
    np.exp(d, out=d)
    d *= np.log(gamma)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        # (f_p / f)⁴ by products: np.power's general path costs tens of multiplications
        np.divide(fp, f, out=a)
        a *= a
        a *= a
        a *= -1.25
        np.add(np.log(5 / 16) + 2 * np.log(hs) + 4 * np.log(fp) + np.log(1 - 0.287 * np.log(gamma)), -5 * np.log(f),
               out=out)
    out += a
    out += d
    return out if out.ndim else float(out)


def _sea_psd(sea, z):
    """A :class:`~vida_bayes.phenomena.seas.SeaModel`'s PSD (m²/Hz) at coordinates ``z`` as a function of Hz."""

    def psd(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros_like(f)
        pos = f > 0
        out[pos] = np.exp(sea.log_psd(f[pos], z[None]))[0]
        return out

    return psd


def jonswap_psd(hs: float, tp: float, gamma: float = 3.3):
    """One-sided JONSWAP elevation PSD (m²/Hz) as a function of frequency (Hz)."""

    def psd(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros_like(f)
        pos = f > 0
        out[pos] = np.exp(log_jonswap(f[pos], hs, tp, gamma))
        return out

    return psd


def smooth_peak_period(spec, freq):
    """Peak period (s) of a spectrum: its 5-bin running mean's maximum, refined by a parabola.

    The parabola through the largest bin and its two neighbours places the
    peak between bins (SWAN's and WAVEWATCH III's "smooth" peak period), so
    the period is continuous rather than one of the record's ``1/(N dt)``
    frequency bins.

    Parameters
    ----------
    spec : ndarray, shape (..., F)
        One-sided PSD (any units) at ``freq``, evenly spaced, ``freq > 0``.
    freq : ndarray, shape (F,)
        Frequencies (Hz).

    Returns
    -------
    ndarray, shape (...)
        ``1 / f_peak`` in s.
    """
    spec = np.asarray(spec, dtype=float)
    freq = np.asarray(freq, dtype=float)
    # running mean over the bins that exist (an end bin averages 3), so a spectrum falling from
    # the first bin peaks there
    width = [(0, 0)] * (spec.ndim - 1) + [(2, 2)]
    pad = np.pad(spec, width)
    count = np.pad(np.ones(spec.shape[-1]), 2)
    m = spec.shape[-1]
    smooth = sum(pad[..., i : i + m] for i in range(5)) / sum(count[i : i + m] for i in range(5))
    j = np.argmax(smooth, axis=-1)
    inner = np.clip(j, 1, len(freq) - 2)
    take = lambda k: np.take_along_axis(smooth, k[..., None], axis=-1)[..., 0]  # noqa: E731
    left, mid, right = take(inner - 1), take(inner), take(inner + 1)
    curve = left - 2 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where((curve < 0) & (j == inner), 0.5 * (left - right) / curve, 0.0)
    df = freq[1] - freq[0]
    return 1.0 / (freq[j] + np.clip(shift, -0.5, 0.5) * df)


def wavenumber(omega, depth=None, g: float = G):
    """Wavenumber ``k`` (rad/m) of linear waves: ``omega² = g k tanh(k h)``, broadcasting.

    ``depth`` (m) ``None`` or infinite: deep water, ``k = omega²/g``.  Otherwise
    Newton's method from Eckart's (1952) approximation, to machine precision
    (the residual's relative size falls below 1e-14 in at most 8 steps).
    """
    omega = np.asarray(omega, dtype=float)
    k_deep = omega**2 / g
    if depth is None or not np.isfinite(depth):
        return k_deep
    h = float(depth)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        k = k_deep / np.sqrt(np.tanh(k_deep * h))  # Eckart: within 5 %
        k = np.where(omega > 0, k, 0.0)
        for _ in range(8):
            th = np.tanh(k * h)
            f = g * k * th - omega**2
            df = g * th + g * k * h * (1 - th * th)
            k = np.where(omega > 0, k - f / np.where(df > 0, df, 1.0), 0.0)
    return k


def pressure_attenuation(k, draft, depth=None):
    """Dynamic pressure at ``draft`` (m) below the surface per unit at the surface: ``e^{-kd}`` in deep
    water, ``cosh(k (h - d)) / cosh(k h)`` in water of ``depth`` h."""
    k = np.asarray(k, dtype=float)
    if depth is None or not np.isfinite(depth):
        return np.exp(-k * draft)
    h = float(depth)
    # the ratio of cosh written with exponentials: no overflow for large k h
    return (np.exp(-k * draft) + np.exp(-k * (2 * h - draft))) / (1 + np.exp(-2 * k * h))


def hull_transfer(omega, length_along, draft, height, added=1.0, depth=None):
    """``T(omega)`` (rad/s² per m of wave amplitude), broadcasting over arrays.

    ``depth`` (m): the water's depth; ``None`` for deep water.  It sets the
    wavenumber (:func:`wavenumber`) and the pressure's decay to the bottom of
    the hull (:func:`pressure_attenuation`).
    """
    omega = np.asarray(omega, dtype=float)
    k = wavenumber(omega, depth)
    z = k * length_along / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        bracket = np.sin(z) - z * np.cos(z)
        t = 24 * G * bracket * pressure_attenuation(k, draft, depth) / (
            k**2 * added * length_along * draft * (length_along**2 + height**2))
    return np.where(k > 0, t, 0.0)


#: Floor on ``|T|²`` in the likelihood's gain (rad²/s⁴ per m²): ``ln`` stays finite at ``T``'s zeros.
T2_FLOOR = 1e-300


def log_hull_transfer2(k, length_along, draft, height, added=1.0, depth=None, out=None, scratch=None):
    """``ln(|T|² + T2_FLOOR)`` from the wavenumbers ``k`` (rad/m) (:func:`hull_transfer`), broadcasting.

    The fit's gain: written as a sum of logarithms, it needs one ``sin``, one
    ``cos`` and one ``log`` per value, and in deep water no exponential (the
    pressure's ``e^{-kd}`` enters as ``-2 k d``).  Equal to
    ``ln(hull_transfer(...)² + T2_FLOOR)`` to rounding (tested), and
    ``ln T2_FLOOR`` where ``k = 0``.

    Parameters
    ----------
    k : ndarray, shape (M,) or (1, M)
        Wavenumbers (:func:`wavenumber` of the angular frequencies).
    length_along, draft : ndarray, shape (W, 1)
        Hull length along the waves and draft (m).
    height, added : float or ndarray (W, 1)
        Block height (m) and added-inertia factor.
    depth : float or None
        Water depth (m); ``None``: deep water.
    out, scratch : ndarray, shape (W, M), optional
        Used instead of new arrays.
    """
    k = np.asarray(k, dtype=float)
    shape = np.broadcast_shapes(k.shape, np.shape(length_along), np.shape(draft))
    out = np.empty(shape) if out is None else out
    z = np.multiply(k, 0.5 * length_along, out=np.empty(shape) if scratch is None else scratch)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        np.cos(z, out=out)
        out *= z
        np.sin(z, out=z)
        np.subtract(z, out, out=out)  # the bracket, sin z - z cos z
        out *= out
        np.log(out, out=out)
        out += np.log((24 * G) ** 2) - 2 * np.log(added * length_along * draft * (length_along**2 + height**2))
        out -= 4 * np.log(k)
        if depth is None or not np.isfinite(depth):
            np.multiply(k, 2 * draft, out=z)
            out -= z
        else:
            out += 2 * np.log(pressure_attenuation(k, draft, depth))
        # ln(|T|² + floor) exactly where the floor is not below rounding (near T's zeros: a few values)
        near = out < np.log(T2_FLOOR) + 40.0
        if near.any():
            out[near] = np.log(np.exp(out[near]) + T2_FLOOR)
        out[..., k.reshape(-1) <= 0] = np.log(T2_FLOOR)  # T = 0 at k = 0 (hull_transfer's convention)
    return out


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
    OTHER_KEYS = {"axis", "wave_direction_deg", "spectrum", "peak_enhancement", "hs", "tp", "water_depth",
                  # the other sea kinds' keys (phenomena/seas.py: SEA_KINDS)
                  "hs_swell", "tp_swell", "shape", "shape_swell", "tail", "cutoff", "swell_peak_enhancement"}
    #: the sea model of ``spectrum`` = one of :data:`~vida_bayes.phenomena.seas.SEA_KINDS` but "jonswap", else ``None``
    sea = None

    def validate(self):
        axis = self.table.get("axis", "pitch")
        if axis not in ("pitch", "roll"):
            raise VidaInputError(f"phenomenon.axis: must be 'pitch' or 'roll', got {axis!r}")
        self.axis = axis
        if self.median("draft") >= self.median("hull_height"):
            raise VidaInputError("phenomenon.draft: the draft must be smaller than the hull height")
        self.along = "hull_length" if axis == "pitch" else "hull_beam"
        depth = self.table.get("water_depth", "deep")
        if depth == "deep":
            self.water_depth = None
        elif isinstance(depth, (int, float)) and not isinstance(depth, bool) and depth > 0:
            self.water_depth = float(depth)
            if self.water_depth <= self.median("draft"):
                raise VidaInputError(
                    f"phenomenon.water_depth: {self.water_depth:g} m is not deeper than the draft "
                    f"({self.median('draft'):g} m): the boat would be aground")
        else:
            raise VidaInputError(f'phenomenon.water_depth: a depth in m > 0, or "deep"; got {depth!r}')
        self.spectrum = self.table.get("spectrum", "free")
        names = ["log_hull_along", "log_draft"]
        self.spectrum_priors = []
        if self.spectrum not in ("free", "jonswap"):
            # the sea kinds for real seas: phenomena/seas.py parses and evaluates them
            self.sea, self.spectrum_priors = sea_model_from_table(self.spectrum, self.table)
            names += list(self.sea.names)
        elif self.spectrum == "jonswap":
            for key in ("hs", "tp"):
                if key not in self.table:
                    raise VidaInputError(f"phenomenon.spectrum = 'jonswap' needs a [phenomenon.{key}] prior")
                p = parse_prior(key, self.table[key], f"phenomenon.{key}")
                if not p.log_scale:
                    raise VidaInputError(f"phenomenon.{key}: positive; use a lognormal or loguniform prior")
                self.spectrum_priors.append(p)
            self.peak_enhancement = float(self.table.get("peak_enhancement", 3.3))
            if not 1.0 <= self.peak_enhancement <= 7.0:
                raise VidaInputError("phenomenon.peak_enhancement: JONSWAP's gamma must lie in [1, 7]")
            names += ["log_hs", "log_tp"]
        self.extra_names = tuple(names)

    def extra_priors(self):
        return [self.priors[self.along], self.priors["draft"], *self.spectrum_priors]

    def log_eta_shape(self, model, theta, omega=None):
        """``ln`` of the parametric part of ``G_eta`` at the bins (JONSWAP), or 0 for the free spectrum."""
        if self.spectrum == "free":
            return 0.0
        theta = np.atleast_2d(theta)
        freq = model.spectrum.freq if omega is None else omega / (2 * np.pi)
        if self.sea is not None:
            return self.sea.log_psd(freq, theta[:, model.n_base + 2 : model.n_base + 2 + len(self.sea.keys)])
        hs = np.exp(theta[:, model.n_base + 2])[:, None]
        tp = np.exp(theta[:, model.n_base + 3])[:, None]
        return log_jonswap(freq[None, :], hs, tp, self.peak_enhancement)

    def transfer(self, model, theta, height=None, added=None, omega=None):
        theta = np.atleast_2d(theta)
        omega = model.omega if omega is None else omega
        la = np.exp(theta[:, model.n_base])[:, None]
        d = np.exp(theta[:, model.n_base + 1])[:, None]
        h = self.median("hull_height") if height is None else np.asarray(height)[:, None]
        a = self.median("added_inertia") if added is None else np.asarray(added)[:, None]
        return hull_transfer(omega[None, :], la, d, h, a, depth=self.water_depth)

    def staged_hold(self, model):
        # the hull's zeros move with its length: let the sea and the knots settle first, or the
        # optimiser slides the length across a zero into a basin the tight prior forbids
        return [model.n_base, model.n_base + 1]

    def scale_coordinate(self, model):
        # G_eta is proportional to H_s^2 (JONSWAP); the free spectrum's knots carry the scale themselves
        return (model.n_base + 2, 2.0) if self.spectrum != "free" else None

    def _grid(self, omega, walkers):
        """Wavenumbers of a frequency grid and scratch arrays, kept for the grids the likelihood uses."""
        cache = self.__dict__.setdefault("_grid_cache", {})
        key = (id(omega), walkers)
        hit = cache.get(key)
        if hit is None or hit[0] is not omega:
            if len(cache) >= 4:  # a fit uses two grids (the bins, the debiased kernel's fine grid)
                cache.clear()
            m = np.shape(omega)[-1]
            hit = cache[key] = (omega, wavenumber(omega, self.water_depth), np.empty((walkers, m)),
                                np.empty((walkers, m)), np.empty((walkers, m)))
        return hit[1:]

    def log_gain(self, model, theta, omega=None):
        theta = np.atleast_2d(theta)
        extra = theta[:, model.n_base : model.n_base + len(self.extra_names)]
        if theta.shape[0] > 2:
            # the optimiser's gradient batches move one coordinate per row: most rows share the hull and
            # the sea, and the gain depends on nothing else; each distinct row is computed once (the same
            # elementwise arithmetic row by row, so the values are those of the full batch)
            rows, first, inverse = np.unique(extra, axis=0, return_index=True, return_inverse=True)
            if len(rows) <= 2 * theta.shape[0] // 3:
                gain, gain_nyq = self._log_gain(model, theta[np.sort(first)], omega)
                order = np.argsort(np.argsort(first))  # unique rows sorted by first appearance
                pick = order[inverse.reshape(-1)]
                return gain[pick], gain_nyq[pick]
        return self._log_gain(model, theta, omega)

    def _log_gain(self, model, theta, omega=None):
        freq = model.spectrum.freq if omega is None else omega / (2 * np.pi)
        omega = model.omega if omega is None else omega
        k, s1, s2, s3 = self._grid(omega, theta.shape[0])
        la = np.exp(theta[:, model.n_base])[:, None]
        d = np.exp(theta[:, model.n_base + 1])[:, None]
        gain = log_hull_transfer2(k, la, d, self.median("hull_height"), self.median("added_inertia"),
                                  self.water_depth, scratch=s1)
        if self.spectrum == "jonswap":
            hs = np.exp(theta[:, model.n_base + 2])[:, None]
            tp = np.exp(theta[:, model.n_base + 3])[:, None]
            gain += log_jonswap(freq[None, :], hs, tp, self.peak_enhancement, out=s1, scratch=(s2, s3))
        elif self.sea is not None:
            gain += self.sea.log_psd(freq, theta[:, model.n_base + 2 : model.n_base + 2 + len(self.sea.keys)])
        return gain, np.full(gain.shape[0], -np.inf)

    def log_prior(self, z):
        out = super().log_prior(z)
        if self.sea is not None:  # a two-component sea: the swell's period above the wind sea's
            out = out + self.sea.log_prior_extra(z[:, 2:])
        return out

    def sample_prior(self, rng, size):
        z = super().sample_prior(rng, size)
        if self.sea is not None:  # the prior truncated to the components' order, as log_prior has it
            bad = ~np.isfinite(self.sea.log_prior_extra(z[:, 2:]))
            while bad.any():
                z[bad] = super().sample_prior(rng, int(bad.sum()))
                bad = ~np.isfinite(self.sea.log_prior_extra(z[:, 2:]))
        return z

    def derive(self, result, idx, theta, force, t, rng):
        model = result.model
        tr = self.transfer(model, theta)

        def elevation(th, omega):
            # the latent eta: PSD G_eta (m²/Hz) and its transfer H T (rad per m) to the mast angle, for
            # draws th at any frequencies (the exact conditional evaluates them on a fine grid)
            log_g = th[:, 3 : 3 + model.n_knots] @ interpolation_matrix(model.knots_hz, omega / (2 * np.pi)).T
            g_eta = np.exp(log_g + self.log_eta_shape(model, th, omega=omega))
            H = transfer_function(omega[None, :], np.exp(th[:, 0])[:, None], np.exp(th[:, 1])[:, None])
            return g_eta, H * self.transfer(model, th, omega=omega)

        eta = latent_draws(model, theta, elevation, rng=rng)
        # H and the added inertia only scale T: draw them and rescale
        la = np.exp(theta[:, model.n_base])
        h_s = np.exp(self.priors["hull_height"].sample(rng, len(la)))
        a_s = np.exp(self.priors["added_inertia"].sample(rng, len(la)))
        h0, a0 = self.median("hull_height"), self.median("added_inertia")
        scale = (a_s * (la**2 + h_s**2)) / (a0 * (la**2 + h0**2))
        eta = eta * scale[:, None]
        n, dt = eta.shape[1], model.dt
        # the hull sees only part of the wave band (T -> 0 for long waves and at the bracket's zeros);
        # there the elevation is its prior. H_s and T_p are stated for the visible band:
        # |T| >= VISIBLE_FRACTION of its maximum, per draw (the band is recorded).
        absT = np.abs(tr)
        visible = absT >= VISIBLE_FRACTION * absT.max(axis=1, keepdims=True)
        E = np.fft.rfft(eta, axis=1)
        mask = np.zeros_like(E, dtype=bool)
        mask[:, model.spectrum.nu] = visible
        E_vis = np.where(mask, E, 0)
        eta = np.fft.irfft(E_vis, n=n, axis=1)
        hs = 4 * eta.std(axis=1)
        freq = np.fft.rfftfreq(n, dt)
        spec = np.abs(E_vis) ** 2 * 2 * dt / n
        tp = smooth_peak_period(spec[:, 1:], freq[1:])
        length = 2 * np.pi / wavenumber(2 * np.pi / tp, self.water_depth)
        band = model.spectrum.freq[visible.any(axis=0)]
        self.visible_band_hz = [float(band.min()), float(band.max())] if band.size else [0.0, 0.0]
        data = {
            "eta": (("draw", "time"), eta, {"units": "m", "long_name": "surface elevation at the observed boat"}),
            "wave_height_significant": (("draw",), hs, {"units": "m"}),
            "wave_period_peak": (("draw",), tp, {"units": "s"}),
            "wave_length_peak": (("draw",), length, {"units": "m"}),
            "eta_psd": (("draw", "freq"), spec[:, 1:], {"units": "m^2/Hz"}),
        }
        coords = {"freq": (("freq",), freq[1:], {"units": "Hz"})}
        scalars = {
            "wave_height_significant": hs,
            "wave_period_peak": tp,
            "wave_length_peak": length,
        }
        units = {"wave_height_significant": "m", "wave_period_peak": "s", "wave_length_peak": "m"}
        return data, coords, scalars, units

    def simulate(self, card, duration, fps, rng, from_prior=False, eta_record=None):
        """A boat under a known wave record (JONSWAP, or a given ``(t, eta)``); truth saved.

        With ``from_prior`` the hull (its length along the waves, draft,
        height and added inertia) and, for the JONSWAP card, the sea state
        ``H_s``, ``T_p`` are drawn from the card's priors instead of taken at
        the priors' medians and ``[phenomenon.simulate]``: a design where the
        90 % intervals should cover 90 % of the time.

        The truth uses the summary's names: ``hull_along``, ``draft``,
        ``jonswap_hs`` and ``jonswap_tp`` (the sea state), ``wave_height_significant``
        (``4 std`` of the whole record) and ``wave_period_peak``
        (:func:`smooth_peak_period` of the record over the band the true hull sees).
        """
        args = truth_from_card(card)
        draw = (lambda key: float(np.exp(self.priors[key].sample(rng)))) if from_prior else self.median
        la, d, h, a = (draw(k) for k in (self.along, "draft", "hull_height", "added_inertia"))
        sea = {}
        if eta_record is None:
            for key in ("hs", "tp"):
                if key not in self.sim:
                    raise VidaInputError(f"card '{card.name}' needs phenomenon.simulate.{key} to simulate waves")
            hs, tp = float(self.sim["hs"]), float(self.sim["tp"])
            gamma = float(self.sim.get("gamma", 3.3))
            if self.spectrum == "jonswap":
                gamma = self.peak_enhancement
                if from_prior:
                    hs, tp = (float(np.exp(p.sample(rng))) for p in self.spectrum_priors)
            psd = jonswap_psd(hs, tp, gamma)
            sea = {"jonswap_hs": hs, "jonswap_tp": tp}
            if self.sea is not None and from_prior:
                z = np.array([p.sample(rng) for p in self.spectrum_priors], dtype=float)
                while not np.isfinite(self.sea.log_prior_extra(z[None])[0]):  # the components' order
                    z = np.array([p.sample(rng) for p in self.spectrum_priors], dtype=float)
                psd = _sea_psd(self.sea, z)
                sea = {("jonswap_" + k if k in ("hs", "tp") else k): float(np.exp(v)) for k, v in zip(self.sea.keys, z)}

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
            u = np.fft.irfft(E * hull_transfer(2 * np.pi * f, la, d, h, a, depth=self.water_depth), n=m)
            return u, {"eta": eta}

        rec = simulate_oscillator(
            args["omega0"], args["gamma"], None, duration, fps, args["sigma_noise"],
            x_rest=args["x_rest"], oversample=args["oversample"], rng=rng, force_generator=generator,
        )
        eta = rec.extra["eta"]
        # the record's peak over the band the true hull sees, as the fit states it
        freq = np.fft.rfftfreq(eta.size, 1.0 / fps)[1:]
        absT = np.abs(hull_transfer(2 * np.pi * freq, la, d, h, a, depth=self.water_depth))
        spec = np.abs(np.fft.rfft(eta - eta.mean())[1:]) ** 2
        spec[absT < VISIBLE_FRACTION * absT.max()] = 0
        rec.params.update({
            self.along: la, "hull_along": la, "draft": d, "hull_height": h, "added_inertia": a, **sea,
            "wave_height_significant": float(4 * eta.std()),
            "wave_period_peak": float(smooth_peak_period(spec, freq)),
        })
        return rec
