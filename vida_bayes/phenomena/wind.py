"""Wind from a tree (paper §4): cantilever beam, drag, and the wind scale factor ``kappa``.

The tip displacement of a cantilever branch (generalized SDOF, paper Eq. 6)
in pixels obeys ``x'' + gamma x' + omega0² x = u`` with

    u(t) = kappa V(t)²,   kappa = c_shape C_D sigma_air 2 cos(alpha) / (pi rho_wood D s_px)

(DESIGN.md; ``c_shape = 81/52``, drag ``C_D ½ sigma D l cos(alpha) V²`` over the
mass ``rho_wood pi D² l / 4``, ``s_px`` metres per pixel).  ``kappa`` is in
px/s² per (m/s)²; its lognormal prior is the product of the card's lognormal
priors on each factor.  From every posterior draw of the force,
``V(t) = sqrt(max(u, 0) / kappa)`` (m/s).  The wind pushes the tip towards
``+x`` (the drag is positive).  The mean force comes from the rest position:
``ū = omega0² (mean(x) - x_rest)``; the card therefore needs the user's rest
position (``vida fit --rest X[,SD]``, paper §4.3).

Two force spectra (``spectrum`` in the card's ``[phenomenon]`` table):

``"free"`` (default)
    The knots are ``G_u`` itself.  An optional reference wind
    (``--reference-wind MEAN,SD``, m/s, e.g. a weather station) adds the term
    ``-(V̄ - MEAN)² / (2 SD²)`` to the log-likelihood, with ``V̄`` from
    ``E[V²] = ū/kappa`` and ``Var V ≈ Var u / (4 kappa² V̄²)``; then ``kappa``
    and ``x_rest`` are sampled by emcee with the rest.

``"von_karman"`` (or ``"kaimal"``)
    A physical wind through the drag linearisation.  With ``V = V̄ + v'``,
    ``u = kappa (V̄² + 2 V̄ v' + v'²)``; dropping the second-order ``v'²`` term
    (relative power ``I²/2``, 2 % at ``I = 0.2``) the force fluctuation has the
    one-sided PSD ((px/s²)²/Hz)

        G_u(f) = (2 kappa V̄)² S_v(f) c(f),
        S_v(f) = 4 sigma_v² (L/V̄) / (1 + 70.8 (f L/V̄)²)^(5/6),   sigma_v = I V̄,

    the von Kármán longitudinal gust spectrum ((m/s)²/Hz, :func:`von_karman_psd`;
    with ``spectrum = "kaimal"`` Kaimal's ``4 sigma_v² (L/V̄) / (1 + 6 f L/V̄)^(5/3)``,
    :func:`kaimal_psd`, the wind-engineering standard's form, with its own ``phi``),
    and the mean force is ``ū = kappa E[V²] = kappa V̄² (1 + I²)``.  emcee samples
    ``ln kappa`` (its lognormal prior, as above), ``ln V̄``
    (``wind_mean_speed``, m/s), ``ln I`` (``wind_turbulence_intensity``) and
    ``ln L`` (``wind_length_scale``, m) with the card's priors.  ``c(f)`` is
    the knots' piecewise-linear (log-log) curve, here a *smooth correction
    factor* on the parametric spectrum, as for the JONSWAP sea in
    :mod:`.waves`: the card gives it a tight prior (median 1), so it can tilt
    the spectrum a little where the linearised drag or the von Kármán shape is
    off (foliage, the dropped ``v'²`` term) but cannot make a resonance-like
    feature, and the fit starts it at 1 (``OscillatorModel.knots_from_data``).

    *The mean-force constraint.*  The Whittle likelihood uses the bins
    ``nu >= 1`` of the demeaned record; the DC bin — the record's mean position
    — is an independent Gaussian observation (asymptotically, like every
    other bin) and carries the mean force.  Averaging the ODE over the record
    (length ``T = N dt``) gives ``omega0² (mean(x) - x_rest) = mean(u)`` up to
    boundary terms ``O(std(x)/(omega0 T))``, and the record's mean force
    scatters about the process mean ``ū`` by the variance of a sample mean:

        mean(y) ~ Normal( x_rest + kappa V̄² (1 + I²) / omega0²,
                          Var[mean u] / omega0⁴ + sigma_noise² / N ),
        Var[mean u] = ∫ G_u(f) sinc²(f T) df ≈ (2 kappa V̄ sigma_v)² phi(T V̄ / L) c(f_1)

    with ``phi`` the exact variance of the mean of a unit-variance von Kármán
    process over ``r = T V̄ / L`` length scales (:func:`von_karman_mean_variance`;
    ``phi -> 1`` for a short record, ``2 / r`` for a long one) and ``c(f_1)``
    the correction at the lowest knot ``f_1 = 1/T`` (flat below it).  This is
    the term :meth:`WindPhenomenon.extra_loglike` adds.  With a known rest
    (``--rest X``), ``x_rest = X``; with ``--rest X,SD``, ``x_rest`` is sampled
    with the prior ``Normal(X, SD)``, because the DC term couples it to
    ``kappa``, ``V̄`` and ``omega0`` and the force draws' mean
    ``omega0² (mean(y) - x_rest)`` must come from the same joint draw (drawing
    ``x_rest`` from its prior afterwards, as the free spectrum does, would
    ignore that coupling).  Treating the mean as exact (``ū = omega0² (mean(x)
    - x_rest)`` with no scatter) would be wrong here: for a 60 s record of a
    6 m/s wind with ``L = 60`` m the record's mean speed scatters by about 10 %
    about ``V̄``.  A reference wind adds ``-(V̄ - MEAN)² / (2 SD²)`` directly on
    the sampled ``V̄``.

    What the data identify: the DC term fixes ``kappa V̄²``, the spectrum's
    level ``kappa² V̄³ I² L`` and (when the record is longer than ``L / V̄``)
    its corner ``V̄ / L``; so ``I`` is measured, while ``V̄`` on its own (and
    ``L``) is only as well known as ``kappa`` and the priors make it — as with
    the free spectrum, the spread in m/s is mostly ``kappa``'s.  With a record
    shorter than the corner period only ``I L^(-1/3)`` is measured.

    *Outputs.*  The summaries ``wind_mean_speed``, ``wind_turbulence_intensity``
    and ``wind_length_scale`` (and ``kappa``) are the sampled parameters of the
    wind *process* (from the whole chain, with r_hat and ESS); the record's own
    statistics from the ``V(t)`` draws are ``wind_record_mean_speed`` and
    ``wind_record_turbulence_intensity`` (a short record under-samples the
    slow gusts, so its intensity is below ``I``).  ``phenomenon.nc`` holds the
    ``V(t)`` draws and ``gust_psd_model``, the fitted gust spectrum
    ``G_u / (2 kappa V̄)²`` per draw.  Simulations of this card store the
    process parameters under the same names in ``truth.json``.
"""
from __future__ import annotations

import functools
from math import gamma as _gamma_fn

import numpy as np

from .._errors import VidaInputError
from ..fit.spectrum import interpolation_matrix
from ..fit.starts import whitened_log_power
from ..integrator import simulate_oscillator, truth_from_card
from ..oscillator import C_SHAPE, transfer_power
from ..priors import Prior, parse_prior
from .base import Phenomenon

#: The von Kármán constant in ``1 + 70.8 (f L / V)²``: ``(2 pi a / L)²`` with ``a`` the Bessel scale of the autocorrelation.
VK_CONSTANT = 70.8
#: Kaimal's constant in ``(1 + 6 f L / V)^(5/3)`` (IEC 61400-1's form, ``L`` the integral length scale).
KAIMAL_CONSTANT = 6.0
SPECTRA = ("free", "von_karman", "kaimal")
#: The gust spectra with sampled wind parameters (``V̄``, ``I``, ``L``) through the drag linearisation.
PARAMETRIC = ("von_karman", "kaimal")
#: The von Kármán card's sampled wind parameters: card key -> unit.
VK_KEYS = {
    "wind_mean_speed": "m/s",
    "wind_turbulence_intensity": "1",
    "wind_length_scale": "m",
}


def von_karman_psd(mean_speed: float, intensity: float, length_scale: float):
    """One-sided von Kármán PSD of the longitudinal gusts, (m/s)²/Hz.

    ``S(f) = 4 sigma² (L/V) / (1 + 70.8 (f L / V)²)^(5/6)``, ``sigma = I V``.
    """
    sigma2 = (intensity * mean_speed) ** 2
    tl = length_scale / mean_speed

    def psd(f):
        f = np.asarray(f, dtype=float)
        return 4 * sigma2 * tl / (1 + VK_CONSTANT * (f * tl) ** 2) ** (5 / 6)

    return psd


def kaimal_psd(mean_speed: float, intensity: float, length_scale: float):
    """One-sided Kaimal PSD of the longitudinal gusts, (m/s)²/Hz (IEC 61400-1's form).

    ``S(f) = 4 sigma² (L/V) / (1 + 6 f L / V)^(5/3)``, ``sigma = I V``: the same
    variance, integral time scale ``L/V`` and ``f^(-5/3)`` inertial range as
    :func:`von_karman_psd`, with a broader knee.
    """
    sigma2 = (intensity * mean_speed) ** 2
    tl = length_scale / mean_speed

    def psd(f):
        f = np.asarray(f, dtype=float)
        return 4 * sigma2 * tl / (1 + KAIMAL_CONSTANT * f * tl) ** (5 / 3)

    return psd


def gust_psd(kind: str, mean_speed: float, intensity: float, length_scale: float):
    """The gust PSD of ``kind`` (``"von_karman"`` or ``"kaimal"``) as a function of ``f`` (Hz)."""
    return (kaimal_psd if kind == "kaimal" else von_karman_psd)(mean_speed, intensity, length_scale)


def log_linearised_force_psd(f, kappa, mean_speed, intensity, length_scale, kind: str = "von_karman"):
    """``ln G_u(f)`` of the drag-linearised force ``u = kappa V²`` under von Kármán (or Kaimal) gusts.

    ``G_u(f) = (2 kappa V̄)² S_v(f)`` in (px/s²)²/Hz (``kappa`` in px/s² per
    (m/s)², ``V̄`` in m/s, ``L`` in m, ``f`` in Hz); broadcasts over arrays
    (e.g. walkers ``(W, 1)`` against bins ``(M,)``).
    """
    f = np.asarray(f, dtype=float)
    tl = np.asarray(length_scale, dtype=float) / np.asarray(mean_speed, dtype=float)
    log_level = (2 * np.log(2 * np.asarray(kappa) * mean_speed) + np.log(4.0) + 2 * np.log(np.asarray(intensity) * mean_speed)
                 + np.log(tl))
    if kind == "kaimal":
        return log_level - (5 / 3) * np.log1p(KAIMAL_CONSTANT * f * tl)
    return log_level - (5 / 6) * np.log1p(VK_CONSTANT * (f * tl) ** 2)


def linearised_force_psd(kappa: float, mean_speed: float, intensity: float, length_scale: float,
                         kind: str = "von_karman"):
    """``G_u(f) = (2 kappa V̄)² S_v(f)``, (px/s²)²/Hz, as a function of ``f`` (Hz)."""

    def psd(f):
        return np.exp(log_linearised_force_psd(f, kappa, mean_speed, intensity, length_scale, kind))

    return psd


@functools.lru_cache(maxsize=1)
def _mean_variance_table():
    """``(ln r, ln phi)`` on a grid of ``r = T V / L`` from 1e-4 to 1e8 (see :func:`von_karman_mean_variance`)."""
    from scipy import integrate, special

    # autocorrelation rho(s) = 2^(2/3)/Gamma(1/3) s^(1/3) K_(1/3)(s) at lag xi = s a, a = sqrt(70.8) L / (2 pi)
    norm = 2 ** (2 / 3) / _gamma_fn(1 / 3)
    a_over_l = np.sqrt(VK_CONSTANT) / (2 * np.pi)

    def rho(s):
        return norm * s ** (1 / 3) * special.kv(1 / 3, s) if s > 0 else 1.0

    log_r = np.linspace(np.log(1e-4), np.log(1e8), 241)
    log_phi = np.empty_like(log_r)
    for i, lr in enumerate(log_r):
        s_max = np.exp(lr) / a_over_l  # the record in units of a
        upper = min(s_max, 80.0)  # rho(80) ~ e^-80
        val, _ = integrate.quad(lambda s: (1 - s / s_max) * rho(s), 0.0, upper, limit=200)
        log_phi[i] = np.log(2 * val / s_max)
    return log_r, log_phi


@functools.lru_cache(maxsize=1)
def _kaimal_mean_variance_table():
    """``(ln r, ln phi)`` for the Kaimal spectrum (see :func:`kaimal_mean_variance`)."""
    from scipy import integrate

    # phi(r) = ∫ s(x) sinc²(x r) dx, x = f L / V, s(x) = 4 / (1 + 6x)^(5/3) (unit integral);
    # sinc²(z) = (1 - cos 2 pi z) / (2 pi² z²): below x0 as it stands, above as a smooth part
    # minus a Fourier integral (QUADPACK's QAWF)
    def s(x):
        return 4.0 / (1.0 + KAIMAL_CONSTANT * x) ** (5 / 3)

    # from r = 1e-4 up to 1e4 (within 0.1 % of the asymptote 2/r; beyond, the two parts cancel too finely)
    log_r = np.linspace(np.log(1e-4), np.log(1e4), 161)
    log_phi = np.empty_like(log_r)
    for i, lr in enumerate(log_r):
        r = np.exp(lr)
        x0 = 1.0 / r
        low, _ = integrate.quad(lambda x: s(x) * np.sinc(x * r) ** 2, 0.0, x0, limit=200)
        smooth, _ = integrate.quad(lambda x: s(x) / (2 * np.pi**2 * r**2 * x**2), x0, np.inf, limit=200)
        wave, _ = integrate.quad(lambda x: s(x) / (2 * np.pi**2 * r**2 * x**2), x0, np.inf, weight="cos",
                                 wvar=2 * np.pi * r, limlst=200)
        log_phi[i] = np.log(low + smooth - wave)
    return log_r, log_phi


def kaimal_mean_variance(r):
    """Variance of the time average of a unit-variance Kaimal process over ``r = T V̄ / L`` length scales.

    ``∫ S_v(f) sinc²(f T) df / sigma_v²`` (:func:`kaimal_psd`), tabulated once
    and interpolated in log-log for ``1e-4 <= r <= 1e4``; beyond, its asymptotes
    ``1 - c r^(2/3)`` (the inertial range) and ``2 / r`` (the same integral
    time scale ``L / V̄`` as von Kármán's).
    """
    log_r, log_phi = _kaimal_mean_variance_table()
    lr = np.log(np.asarray(r, dtype=float))
    out = np.exp(np.where(lr > log_r[-1], np.log(2.0) - lr, np.interp(lr, log_r, log_phi)))
    # below the table the f^(-5/3) tail gives 1 - phi proportional to r^(2/3)
    short = 1.0 - (1.0 - np.exp(log_phi[0])) * np.exp((2 / 3) * (lr - log_r[0]))
    return np.where(lr < log_r[0], short, out)


def mean_variance(kind: str, r):
    """:func:`von_karman_mean_variance` or :func:`kaimal_mean_variance`."""
    return kaimal_mean_variance(r) if kind == "kaimal" else von_karman_mean_variance(r)


def von_karman_mean_variance(r):
    """Variance of the time average of a unit-variance von Kármán process, ``phi(r)``.

    Parameters
    ----------
    r : array_like
        Record length in length scales, ``T V̄ / L`` (dimensionless).

    Returns
    -------
    ndarray
        ``Var[(1/T) ∫_0^T v'(t) dt] / sigma_v²`` — exactly
        ``(2/T) ∫_0^T (1 - tau/T) rho(tau) dtau`` with the von Kármán
        autocorrelation ``rho`` (the Fourier pair of :func:`von_karman_psd`),
        equal to ``∫ S_v(f) sinc²(f T) df / sigma_v²``.  Tabulated once and
        interpolated in log-log (relative error below 1e-3); ``1`` for
        ``r -> 0`` and ``2 / r`` (twice the integral time scale over the
        record) for ``r -> inf``.
    """
    log_r, log_phi = _mean_variance_table()
    lr = np.log(np.asarray(r, dtype=float))
    inside = np.interp(lr, log_r, log_phi)
    # beyond the table: the asymptotes (slope 0 below, 2/r above)
    out = np.where(lr > log_r[-1], np.log(2.0) - lr, inside)
    return np.exp(out)


class WindPhenomenon(Phenomenon):
    """Wind on a tree: ``u = kappa V²``; a free force spectrum or a drag-linearised von Kármán one (see the module)."""

    kind = "wind"
    PRIOR_KEYS = {
        "drag_coefficient": "C_D, dimensionless",
        "air_density": "kg/m^3",
        "diameter": "branch diameter, m",
        "cos_projection": "cos(alpha), projection of the branch on the plane across the wind",
        "wood_density": "kg/m^3",
        "branch_length_m": "the tracked branch's length in metres (with the pixel length: the pixel scale)",
    }
    OTHER_KEYS = {"branch_length_px", "spectrum", *VK_KEYS}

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
        self._validate_spectrum()

    def _validate_spectrum(self):
        spectrum = self.table.get("spectrum", "free")
        if spectrum not in SPECTRA:
            raise VidaInputError(f"phenomenon.spectrum: 'free', 'von_karman' or 'kaimal', got {spectrum!r}")
        self.spectrum = spectrum
        self.vk_priors = []
        if spectrum == "free":
            given = [k for k in VK_KEYS if k in self.table]
            if given:
                raise VidaInputError(f"phenomenon.{given[0]}: only used with phenomenon.spectrum = 'von_karman' or 'kaimal'")
            return
        for key, unit in VK_KEYS.items():
            if key not in self.table:
                raise VidaInputError(f"phenomenon.spectrum = '{spectrum}' needs a [phenomenon.{key}] prior ({unit})")
            p = parse_prior(key, self.table[key], f"phenomenon.{key}")
            if not p.log_scale:
                raise VidaInputError(f"phenomenon.{key}: a positive quantity; use a lognormal or loguniform prior")
            self.vk_priors.append(p)
        ti = self.vk_priors[1]
        if (ti.dist == "loguniform" and ti.b > 1.0) or (ti.dist == "lognormal" and ti.a >= 1.0):
            raise VidaInputError("phenomenon.wind_turbulence_intensity: the drag linearisation needs I well below 1; "
                                 "keep a loguniform upper bound <= 1 (a lognormal median < 1)")
        # the most parameters a fit can sample (cards.py sizes the walkers from this): kappa, V, I, L, x_rest
        self.extra_names = ("log_kappa", *(f"log_{k}" for k in VK_KEYS), "x_rest")

    # -- fit hooks -----------------------------------------------------------------
    def bind(self, y, dt, rest, options):
        super().bind(y, dt, rest, options)
        if rest is None or rest.kind == "data_mean":
            raise VidaInputError(
                "the wind card needs the rest position of the tracked point (the mean force comes from it, paper §4.3): "
                "pass --rest X or --rest X,SD in pixels"
            )
        self.reference = self.options.get("reference_wind")
        rest_uncertain = rest.kind in ("normal", "offset") and rest.sd > 0
        names = []
        if self.spectrum in PARAMETRIC:
            names = ["log_kappa", *(f"log_{k}" for k in VK_KEYS)]
            if rest_uncertain:
                names.append("x_rest")
            offset = self.y_mean - self._rest_base()
            # a record's mean scatters about the mean deflection (slow gusts): refuse only an offset
            # well beyond that scatter, as a flipped axis or a wrong rest position gives
            if offset < -(3 * rest.sd if rest_uncertain else 0.0) - 0.25 * float(np.std(y)):
                raise VidaInputError(
                    f"--rest: the mean position is not downwind of the rest position (mean(x) - x_rest = {offset:.3g} px); "
                    "the drag pushes the tip towards +x: check --rest or flip the axis"
                )
        elif self.reference is not None:
            names.append("log_kappa")
            if rest_uncertain:
                names.append("x_rest")
        self.extra_names = tuple(names)
        self._start = None
        return self

    def _rest_base(self):
        return self.y_mean + self.rest.value if self.rest.kind == "offset" else self.rest.value

    def extra_priors(self):
        pri = []
        if "log_kappa" in self.extra_names:
            pri.append(self.kappa_prior)
        if self.spectrum in PARAMETRIC:
            pri += self.vk_priors
        if "x_rest" in self.extra_names:
            pri.append(Prior("x_rest", "normal", self._rest_base(), self.rest.sd))
        return pri

    def _x_rest(self, model, theta):
        if "x_rest" in self.extra_names:
            return theta[:, model.n_base + self.extra_names.index("x_rest")]
        return np.full(theta.shape[0], self._rest_base())

    def _column(self, model, theta, name):
        return theta[:, model.n_base + self.extra_names.index(name)]

    def wind_parameters(self, model, theta):
        """``(kappa, V̄, I, L)`` per walker (von Kármán spectrum), each (W,)."""
        theta = np.atleast_2d(theta)
        return tuple(np.exp(self._column(model, theta, n)) for n in ("log_kappa", *(f"log_{k}" for k in VK_KEYS)))

    def log_gain(self, model, theta, omega=None):
        """``ln`` of ``(2 kappa V̄)² S_v(f)`` at the bins and at Nyquist (the knots multiply it), or none (free)."""
        if self.spectrum not in PARAMETRIC:
            return None, None
        theta = np.atleast_2d(theta)
        freq = model.spectrum.freq if omega is None else np.asarray(omega) / (2 * np.pi)
        kappa, vbar, ti, ls = (p[:, None] for p in self.wind_parameters(model, theta))
        gain = log_linearised_force_psd(freq[None, :], kappa, vbar, ti, ls, self.spectrum)
        gain_nyq = log_linearised_force_psd(0.5 / model.dt, kappa, vbar, ti, ls, self.spectrum)[:, 0]
        return gain, gain_nyq

    def mean_position_terms(self, model, theta):
        """Mean and variance of the record's mean position ``mean(y)`` (px, px²) under the von Kármán wind.

        ``x_rest + kappa V̄² (1 + I²) / omega0²`` and
        ``(2 kappa V̄ I V̄)² phi(T V̄ / L) c(f_1) / omega0⁴ + sigma_noise² / N``
        (module docstring), per walker.
        """
        theta = np.atleast_2d(theta)
        kappa, vbar, ti, ls = self.wind_parameters(model, theta)
        omega0_2 = np.exp(2 * theta[:, 0])
        mean = self._x_rest(model, theta) + kappa * vbar**2 * (1 + ti**2) / omega0_2
        duration = model.n * model.dt
        # a far-out proposal can underflow the length scale to 0: its terms become inf/nan, which the
        # posterior maps to -inf, without a warning on the user's terminal
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            var_u_mean = (2 * kappa * vbar * ti * vbar) ** 2 * mean_variance(self.spectrum, duration * vbar / ls) * np.exp(theta[:, 3])
        var = var_u_mean / omega0_2**2 + np.exp(2 * theta[:, 2]) / model.n
        return mean, var

    def simulation_force_mean(self, model, theta) -> float:
        """Mean force (px/s²) of the model's generative process at one ``theta`` (calibration simulations).

        ``kappa V̄² (1 + I²)`` for the von Kármán spectrum; for the free spectrum
        the mean force is not a parameter (it follows from the data and the
        rest position), so the simulations use none.
        """
        if self.spectrum not in PARAMETRIC:
            return 0.0
        kappa, vbar, ti, _ = (float(v[0]) for v in self.wind_parameters(model, np.atleast_2d(theta)))
        return kappa * vbar**2 * (1 + ti**2)

    def mean_speed_model(self, model, theta):
        """``V̄`` (m/s) per walker from the mean force, the force variance and ``kappa`` (free spectrum)."""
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
        theta = np.atleast_2d(theta)
        out = np.zeros(theta.shape[0])
        if self.spectrum in PARAMETRIC:
            mean, var = self.mean_position_terms(model, theta)
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                out = -0.5 * (model.spectrum.mean - mean) ** 2 / var - 0.5 * np.log(2 * np.pi * var)
            if self.reference is not None:
                ref_mean, ref_sd = self.reference
                out = out - 0.5 * ((self.wind_parameters(model, theta)[1] - ref_mean) / ref_sd) ** 2
            return np.where(np.isfinite(out), out, -np.inf)
        if self.reference is None:
            return out
        mean, sd = self.reference
        v = self.mean_speed_model(model, theta)
        with np.errstate(invalid="ignore"):
            out = -0.5 * ((v - mean) / sd) ** 2
        return np.where(np.isfinite(out), out, -np.inf)

    def default_extra(self, model):
        """Starting values of the sampled extras; for the von Kármán spectrum matched to the data.

        ``kappa`` and ``L`` at their prior medians; ``I`` from the level of the
        force spectrum below the resonance (periodogram over ``|H|²`` at the
        whitened periodogram's peak), ``V̄`` from the mean force; all clipped
        into the priors.  Only a start: the optimiser moves every coordinate.
        """
        if self.spectrum not in PARAMETRIC:
            return super().default_extra(model)
        if self._start is None:
            self._start = self._data_start(model)
        return self._start.copy()

    def _data_start(self, model):

        def inside(prior, z):
            lo, hi = prior.bounds()
            if lo is None:
                return float(z)
            eps = 1e-3 * (hi - lo)
            return float(np.clip(z, lo + eps, hi - eps))

        p_v, p_i, p_l = self.vk_priors
        log_kappa = np.log(self.kappa_prior.a)
        log_ls = np.log(p_l.a) if p_l.dist == "lognormal" else 0.5 * sum(p_l.bounds())
        log_ti = np.log(p_i.a) if p_i.dist == "lognormal" else 0.5 * sum(p_i.bounds())
        log_v = np.log(p_v.a) if p_v.dist == "lognormal" else 0.5 * sum(p_v.bounds())
        smooth = np.convolve(whitened_log_power(model.omega, model.power), np.ones(5) / 5, mode="same")
        omega0 = float(model.omega[int(np.argmax(smooth))])
        u_mean = omega0**2 * (model.spectrum.mean - self._rest_base())
        for _ in range(3):  # V from the mean force, I from the spectrum level: alternate (they interact through V)
            if u_mean > 0:
                log_v = inside(p_v, 0.5 * np.log(u_mean / (np.exp(log_kappa) * (1 + np.exp(2 * log_ti)))))
            low = model.omega < 0.5 * omega0
            if np.count_nonzero(low) >= 3:
                g_obs = 2 * model.n * model.dt * model.power[low] / transfer_power(model.omega[low], omega0, 0.1 * omega0)
                g_unit = np.exp(log_linearised_force_psd(model.spectrum.freq[low], np.exp(log_kappa), np.exp(log_v), 1.0,
                                                         np.exp(log_ls), self.spectrum))
                log_ti = inside(p_i, 0.5 * np.log(np.sum(g_obs) / np.sum(g_unit)))
        start = [log_kappa, log_v, log_ti, inside(p_l, log_ls)]
        if "x_rest" in self.extra_names:
            start.append(self._rest_base())
        return np.array(start, dtype=float)

    # -- outputs -----------------------------------------------------------------------
    def derive(self, result, idx, theta, force, t, rng):
        """``V(t) = sqrt(max(u, 0)/kappa)`` draws, their record statistics and (von Kármán) the gust model."""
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
            "gust_psd": (("draw", "freq"), gust[:, 1:], {"units": "(m/s)^2/Hz"}),
        }
        coords = {"freq": (("freq",), freq[1:], {"units": "Hz"})}
        units = {"kappa": "px/s^2/(m/s)^2", "wind_speed_max": "m/s"}
        if self.spectrum not in PARAMETRIC:
            data["wind_mean_speed"] = (("draw",), mean_speed, {"units": "m/s"})
            data["wind_turbulence_intensity"] = (("draw",), ti, {"units": "1"})
            scalars = {
                "wind_mean_speed": mean_speed,
                "wind_turbulence_intensity": ti,
                "kappa": kappa,
                "wind_speed_max": speed.max(axis=1),
            }
            units.update({"wind_mean_speed": "m/s", "wind_turbulence_intensity": "1"})
            return data, coords, scalars, units
        # von Kármán: the process parameters are sampled (summarised from the whole chain, not overwritten
        # here); the record's own statistics get their own names

        _, vbar, ip, ls = self.wind_parameters(model, theta)
        correction = np.exp(theta[:, 3 : 3 + model.n_knots] @ interpolation_matrix(model.knots_hz, freq[1:]).T)
        gust_model = np.exp(log_linearised_force_psd(freq[None, 1:], 1.0, vbar[:, None], ip[:, None], ls[:, None],
                                                     self.spectrum) - 2 * np.log(2 * vbar[:, None])) * correction
        data.update({
            "wind_mean_speed": (("draw",), vbar, {"units": "m/s", "long_name": "mean speed of the wind process (sampled)"}),
            "wind_turbulence_intensity": (("draw",), ip, {"units": "1", "long_name": f"{self.spectrum} sigma_v / V (sampled)"}),
            "wind_length_scale": (("draw",), ls, {"units": "m", "long_name": f"{self.spectrum} length scale (sampled)"}),
            "wind_record_mean_speed": (("draw",), mean_speed, {"units": "m/s", "long_name": "mean of V(t) over the record"}),
            "wind_record_turbulence_intensity": (("draw",), ti, {"units": "1", "long_name": "std/mean of V(t) over the record"}),
            "gust_psd_model": (("draw", "freq"), gust_model,
                               {"units": "(m/s)^2/Hz", "long_name": f"fitted gust spectrum G_u / (2 kappa V)^2 ({self.spectrum} x correction)"}),
        })
        scalars = {
            "wind_record_mean_speed": mean_speed,
            "wind_record_turbulence_intensity": ti,
            "wind_speed_max": speed.max(axis=1),
        }
        units.update({"wind_mean_speed": "m/s", "wind_turbulence_intensity": "1", "wind_length_scale": "m",
                      "wind_record_mean_speed": "m/s", "wind_record_turbulence_intensity": "1"})
        return data, coords, scalars, units

    def simulate(self, card, duration, fps, rng, from_prior=False):
        """Tree under a known turbulent wind: V(t) von Kármán about a mean, u = kappa V² (truth saved).

        With ``from_prior`` the wind scale ``kappa`` (and, for the von Kármán
        card, ``V̄``, ``I`` and ``L``) are drawn from the card's priors.
        """
        sim = self.sim
        for key in ("mean_speed", "turbulence_intensity", "length_scale"):
            if key not in sim:
                raise VidaInputError(f"card '{card.name}' needs phenomenon.simulate.{key} to simulate the wind")
        args = truth_from_card(card)
        kappa = float(sim.get("kappa", self.kappa_prior.a))
        if from_prior:
            kappa = float(np.exp(self.kappa_prior.sample(rng)))
        vbar, ti, ls = float(sim["mean_speed"]), float(sim["turbulence_intensity"]), float(sim["length_scale"])
        if from_prior and self.spectrum in PARAMETRIC:
            vbar, ti, ls = (float(np.exp(p.sample(rng))) for p in self.vk_priors)
        if not (vbar > 0 and 0 < ti < 1 and ls > 0):
            raise VidaInputError("phenomenon.simulate: need mean_speed > 0, 0 < turbulence_intensity < 1, length_scale > 0")
        # the card's own gust spectrum (the free card's simulations use von Kármán's)
        psd = gust_psd(self.spectrum if self.spectrum in PARAMETRIC else "von_karman", vbar, ti, ls)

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
        if self.spectrum in PARAMETRIC:
            # this card estimates the process: its parameters are the truth, the record's statistics are extra
            rec.params.update({
                "wind_mean_speed": vbar,
                "wind_turbulence_intensity": ti,
                "wind_length_scale": ls,
                "wind_record_mean_speed": float(v.mean()),
                "wind_record_turbulence_intensity": float(v.std() / v.mean()),
            })
        rec.params["force_mean"] = float(np.mean(rec.u))
        return rec
