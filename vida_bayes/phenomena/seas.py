"""Sea-state spectra for real seas: one family, normalised exactly, in Hz and m²/Hz.

Every spectrum here is the one-sided PSD ``S(f)`` of the surface elevation
(m²/Hz) at frequencies ``f`` (Hz), and every component is normalised so that
its zeroth moment is exactly ``m0 = H_s² / 16`` (``H_s = 4 sqrt(m0)``).

The family is the *generalised Pierson–Moskowitz* shape

    S(f) = (H_s² / 16) · s (r/s)^((r-1)/s) / Γ((r-1)/s) · f_p^(r-1) f^(-r) exp(-(r/s) (f_p/f)^s),

peaked at ``f_p = 1 / T_p`` for every ``r > 1``, ``s > 0``: ``r`` is the
high-frequency tail's exponent and ``s`` the steepness of the low-frequency
cut-off.  ``r = 5, s = 4`` is Pierson–Moskowitz (Bretschneider);
``r = 4 lambda + 1, s = 4`` is one component of the Ochi–Hubble spectrum with
shape ``lambda`` (Ochi & Hubble 1976; DNV-RP-C205 §3.5.6, whose ``omega``
form converts to Hz unchanged because the shape is scale-free); a large
``s`` gives the steep low-frequency cut-off of a real sea, which a
Pierson–Moskowitz or JONSWAP spectrum (``s = 4``) cannot follow.

Also here: JONSWAP (DNV-RP-C205 §3.5.5, with either DNV's normalising factor
``A_gamma = 1 - 0.287 ln gamma`` or the exact one), a sum of JONSWAP
components (swell and wind sea, each with its own ``H_s``, ``T_p`` and
``gamma``), the six-parameter Ochi–Hubble spectrum, and a Gaussian record of
any of them for driving a simulated boat.  Pure numpy/scipy functions; the
wave card's adapter lives in :mod:`vida_bayes.phenomena.waves`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.integrate import trapezoid
from scipy.special import gammaln

from .._errors import VidaInputError
from ..priors import parse_prior

__all__ = [
    "generalised_pm",
    "log_generalised_pm",
    "pierson_moskowitz",
    "jonswap",
    "jonswap_normalisation",
    "jonswap_sum",
    "ochi_hubble",
    "spectral_moment",
    "significant_height",
    "peak_frequency",
    "gaussian_sea_record",
    "SeaModel",
    "SEA_KINDS",
    "sea_model_from_table",
]

#: JONSWAP's peak widths below and above the peak (DNV-RP-C205 Eq. 3.5.5).
SIGMA_BELOW, SIGMA_ABOVE = 0.07, 0.09


def log_generalised_pm(f, hs, tp, r=5.0, s=4.0):
    """``ln S(f)`` of the generalised Pierson–Moskowitz spectrum (m²/Hz), broadcasting.

    Parameters
    ----------
    f : array_like
        Frequencies (Hz), ``> 0`` (``-inf`` is returned at ``f <= 0``).
    hs : array_like
        Significant wave height ``H_s`` (m): ``m0 = H_s² / 16`` exactly.
    tp : array_like
        Peak period ``T_p`` (s); the spectrum's maximum is at ``1 / T_p``.
    r : array_like
        High-frequency tail exponent, ``S ~ f^-r``; ``> 1``.
    s : array_like
        Low-frequency cut-off steepness, ``S ~ exp(-(r/s) (f_p/f)^s)``; ``> 0``.

    Returns
    -------
    ndarray
        ``ln S`` in ``ln(m²/Hz)``.
    """
    f = np.asarray(f, dtype=float)
    hs, tp, r, s = (np.asarray(v, dtype=float) for v in (hs, tp, r, s))
    fp = 1.0 / tp
    a = (r - 1.0) / s
    with np.errstate(divide="ignore"):  # H_s = 0: no component (ln S = -inf)
        log_norm = 2 * np.log(hs) - np.log(16.0) + np.log(s) + a * np.log(r / s) - gammaln(a) + (r - 1.0) * np.log(fp)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = fp / f
        out = log_norm - r * np.log(f) - (r / s) * np.power(x, s)
    return np.where(f > 0, out, -np.inf)


def generalised_pm(f, hs, tp, r=5.0, s=4.0):
    """The generalised Pierson–Moskowitz spectrum ``S(f)`` (m²/Hz); see :func:`log_generalised_pm`."""
    with np.errstate(under="ignore"):
        return np.exp(log_generalised_pm(f, hs, tp, r, s))


def pierson_moskowitz(f, hs, tp):
    """Pierson–Moskowitz (Bretschneider) spectrum (m²/Hz): ``(5/16) H_s² f_p⁴ f⁻⁵ exp(-1.25 (f_p/f)⁴)``."""
    return generalised_pm(f, hs, tp, 5.0, 4.0)


def _peak_enhancement_exponent(x, sigma_below=SIGMA_BELOW, sigma_above=SIGMA_ABOVE):
    """``exp(-(x - 1)² / (2 sigma²))`` at ``x = f / f_p``, ``sigma`` by the side of the peak."""
    sig = np.where(x <= 1.0, sigma_below, sigma_above)
    return np.exp(-((x - 1.0) ** 2) / (2 * sig**2))


@lru_cache(maxsize=256)
def _jonswap_m0_ratio(gamma: float, sigma_below: float, sigma_above: float) -> float:
    """``∫ S_PM γ^r df / ∫ S_PM df`` for a peak enhancement ``gamma`` (scale-free: a function of gamma only)."""
    # the PM part integrates to 1 in closed form; only the enhancement's excess, which lives within a
    # few widths of the peak, needs the quadrature
    x = np.linspace(0.3, 3.0, 100001)  # f / f_p
    pm = 5.0 * x**-5 * np.exp(-1.25 * x**-4)  # PM with f_p = 1 and m0 = 1 (its integral over x)
    excess = pm * (gamma ** _peak_enhancement_exponent(x, sigma_below, sigma_above) - 1.0)
    return float(1.0 + trapezoid(excess, x))


def jonswap_normalisation(gamma, exact: bool = True, sigma_below=SIGMA_BELOW, sigma_above=SIGMA_ABOVE) -> float:
    """The factor ``A_gamma`` on ``S_PM γ^r`` that gives the JONSWAP spectrum its ``H_s``.

    ``exact``: ``1 / (∫ S_PM γ^r / ∫ S_PM)`` by quadrature, so ``m0 = H_s² / 16``
    exactly; otherwise DNV-RP-C205's ``1 - 0.287 ln gamma`` (within 2 %
    of it for ``1 <= gamma <= 7`` with the default widths; tested).
    """
    gamma = float(gamma)
    if not gamma >= 1.0:
        raise ValueError(f"JONSWAP's peak enhancement must be >= 1, got {gamma!r}")
    if not exact:
        return 1.0 - 0.287 * np.log(gamma)
    return 1.0 / _jonswap_m0_ratio(gamma, float(sigma_below), float(sigma_above))


def jonswap(f, hs, tp, gamma=3.3, exact: bool = True, sigma_below=SIGMA_BELOW, sigma_above=SIGMA_ABOVE):
    """JONSWAP spectrum (m²/Hz): ``A_gamma S_PM(f) gamma^exp(-(f/f_p - 1)² / (2 sigma²))``.

    Parameters
    ----------
    f : array_like
        Frequencies (Hz).
    hs, tp : float
        ``H_s`` (m) and ``T_p`` (s).
    gamma : float
        Peak enhancement, ``>= 1`` (1: Pierson–Moskowitz).
    exact : bool
        Normalise so that ``m0 = H_s² / 16`` exactly (:func:`jonswap_normalisation`);
        ``False``: DNV's ``A_gamma = 1 - 0.287 ln gamma``, as the wave card's
        :func:`~vida_bayes.phenomena.waves.log_jonswap` uses.
    sigma_below, sigma_above : float
        Peak widths below and above ``f_p``.
    """
    f = np.asarray(f, dtype=float)
    a = jonswap_normalisation(gamma, exact, sigma_below, sigma_above)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = f * float(tp)
        enh = float(gamma) ** _peak_enhancement_exponent(x, sigma_below, sigma_above)
    return np.where(f > 0, a * pierson_moskowitz(f, hs, tp) * enh, 0.0)


def jonswap_sum(f, components, exact: bool = True):
    """A sum of JONSWAP components (m²/Hz): e.g. a swell and a wind sea.

    Parameters
    ----------
    f : array_like
        Frequencies (Hz).
    components : sequence of (hs, tp, gamma)
        Each component's ``H_s`` (m), ``T_p`` (s) and peak enhancement; the
        total ``H_s`` is ``sqrt(sum hs²)``.
    exact : bool
        As in :func:`jonswap`.
    """
    f = np.asarray(f, dtype=float)
    out = np.zeros(np.shape(f))
    for hs, tp, gamma in components:
        out = out + jonswap(f, hs, tp, gamma, exact)
    return out


def ochi_hubble(f, hs1, tp1, lambda1, hs2, tp2, lambda2):
    """The six-parameter Ochi–Hubble spectrum (m²/Hz): two generalised-PM components with ``s = 4``.

    ``S_j = (H_sj² / 16) · 4 ((4 lambda_j + 1)/4)^lambda_j / Γ(lambda_j) · f_pj^(4 lambda_j) f^-(4 lambda_j + 1)
    exp(-((4 lambda_j + 1)/4) (f_pj/f)⁴)`` (DNV-RP-C205 Eq. 3.5.6, in Hz), summed over the
    swell (``j = 1``: the lower frequency) and the wind sea (``j = 2``).  ``lambda_j = 1``
    is Pierson–Moskowitz; a larger ``lambda`` a narrower peak.  ``m0 = (H_s1² + H_s2²) / 16``.

    Parameters
    ----------
    f : array_like
        Frequencies (Hz).
    hs1, tp1, lambda1 : float
        The swell's ``H_s`` (m), ``T_p`` (s) and shape (> 0).
    hs2, tp2, lambda2 : float
        The wind sea's.
    """
    return (generalised_pm(f, hs1, tp1, 4 * np.asarray(lambda1, float) + 1, 4.0)
            + generalised_pm(f, hs2, tp2, 4 * np.asarray(lambda2, float) + 1, 4.0))


def spectral_moment(psd, f, order: int = 0) -> float:
    """``m_n = ∫ f^n S(f) df`` (m² Hz^n) by the trapezoidal rule on the grid ``f`` (Hz)."""
    f = np.asarray(f, dtype=float)
    return float(trapezoid(np.asarray(psd, dtype=float) * f**order, f))


def significant_height(psd, f) -> float:
    """``H_s = 4 sqrt(m0)`` (m) of a spectrum sampled on ``f`` (Hz)."""
    return 4.0 * np.sqrt(spectral_moment(psd, f, 0))


def peak_frequency(psd, f) -> float:
    """The frequency (Hz) of a sampled spectrum's largest value, refined by a parabola through its neighbours."""
    psd = np.asarray(psd, dtype=float)
    f = np.asarray(f, dtype=float)
    j = int(np.argmax(psd))
    if 0 < j < len(f) - 1:
        a, b, c = psd[j - 1], psd[j], psd[j + 1]
        curve = a - 2 * b + c
        if curve < 0:
            return float(f[j] + 0.5 * (a - c) / curve * (f[j + 1] - f[j]))
    return float(f[j])


def gaussian_sea_record(psd, duration: float, dt: float, rng: np.random.Generator):
    """A Gaussian surface-elevation record of one-sided PSD ``psd`` (a callable of Hz, m²/Hz).

    Spectral synthesis on ``ceil(duration / dt)`` samples: complex Gaussian
    DFT coefficients with ``E|E_k|² = psd(f_k) n / (2 dt)`` (numpy's DFT
    convention), the mean removed.  Returns ``(t, eta)`` (s, m), usable as a
    wave card's ``eta_record``; sample it finer than the boat's frames (the
    simulator interpolates it linearly onto its own steps).
    """
    n = int(np.ceil(duration / dt))
    f = np.fft.rfftfreq(n, d=dt)
    E = np.fft.rfft(rng.standard_normal(n)) * np.sqrt(np.maximum(psd(np.maximum(f, 1e-300)), 0.0) / (2.0 * dt))
    E[0] = 0.0
    return np.arange(n) * dt, np.fft.irfft(E, n=n)


# -- sea models for a wave card: sampled coordinates -> ln S at the bins ------------------------------

@dataclass(frozen=True)
class SeaModel:
    """A parametric sea spectrum as a wave card samples it: ``ln S(f)`` from log-scale coordinates.

    Attributes
    ----------
    kind : str
        ``"jonswap"``, ``"jonswap_sum"``, ``"ochi_hubble"`` or ``"generalised"`` (:data:`SEA_KINDS`).
    keys : tuple of str
        The card's prior tables, in the order of the sampled coordinates ``ln value``
        (``hs``, ``tp`` first: the sea's, or the wind sea's for the two-component kinds).
    fixed : dict
        Shape constants the card fixes (JONSWAP's ``peak_enhancement``, ``swell_peak_enhancement``).
    """

    kind: str
    keys: tuple
    fixed: dict

    @property
    def names(self) -> tuple:
        """The sampled coordinates' names (``log_`` + key)."""
        return tuple("log_" + k for k in self.keys)

    def log_psd(self, freq, z) -> np.ndarray:
        """``ln S`` (m²/Hz) at ``freq`` (M,) for coordinates ``z`` (W, P): shape (W, M)."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        v = {k: np.exp(z[:, i])[:, None] for i, k in enumerate(self.keys)}
        f = np.asarray(freq, dtype=float)[None, :]
        with np.errstate(divide="ignore", under="ignore"):
            if self.kind == "jonswap":
                return _log_jonswap_columns(f, v["hs"], v["tp"], self.fixed["peak_enhancement"])
            if self.kind == "generalised":
                return log_generalised_pm(f, v["hs"], v["tp"], v["tail"], v["cutoff"])
            if self.kind == "jonswap_sum":
                return np.logaddexp(_log_jonswap_columns(f, v["hs"], v["tp"], self.fixed["peak_enhancement"]),
                                    _log_jonswap_columns(f, v["hs_swell"], v["tp_swell"],
                                                         self.fixed["swell_peak_enhancement"]))
            if self.kind == "ochi_hubble":
                return np.logaddexp(log_generalised_pm(f, v["hs"], v["tp"], 4 * v["shape"] + 1, 4.0),
                                    log_generalised_pm(f, v["hs_swell"], v["tp_swell"], 4 * v["shape_swell"] + 1, 4.0))
        raise ValueError(f"unknown sea kind {self.kind!r}")

    def log_prior_extra(self, z) -> np.ndarray:
        """Order constraint of the two-component kinds (the swell's period above the wind sea's), else 0; (W,)."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        if "tp_swell" not in self.keys:
            return np.zeros(z.shape[0])
        ok = z[:, self.keys.index("tp_swell")] > z[:, self.keys.index("tp")]
        return np.where(ok, 0.0, -np.inf)

    def total_hs(self, z) -> np.ndarray:
        """``H_s`` of the whole sea (m), ``sqrt`` of the components' ``H_s²`` sum; (W,)."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        hs2 = sum(np.exp(2 * z[:, self.keys.index(k)]) for k in ("hs", "hs_swell") if k in self.keys)
        return np.sqrt(hs2)


def _log_jonswap_columns(f, hs, tp, gamma):
    """``ln`` JONSWAP (exact normalisation) for columns ``hs``, ``tp`` (W, 1) at ``f`` (1, M)."""
    a = jonswap_normalisation(gamma)
    x = f * tp
    return np.log(a) + log_generalised_pm(f, hs, tp, 5.0, 4.0) + np.log(gamma) * _peak_enhancement_exponent(x)


#: The sea kinds a wave card may name, and the prior tables each needs (log-scale priors).
SEA_KINDS = {
    "jonswap": ("hs", "tp"),
    "jonswap_sum": ("hs", "tp", "hs_swell", "tp_swell"),
    "ochi_hubble": ("hs", "tp", "shape", "hs_swell", "tp_swell", "shape_swell"),
    "generalised": ("hs", "tp", "tail", "cutoff"),
}


def sea_model_from_table(kind: str, table: dict, where: str = "phenomenon"):
    """The :class:`SeaModel` of ``kind`` and its priors (:class:`~vida_bayes.priors.Prior`, log-scale) from a card table.

    Raises :class:`~vida_bayes._errors.VidaInputError` (one line, naming the key) for an unknown
    kind, a missing prior or a prior that is not on the log scale; for ``generalised`` the
    tail exponent must lie above 1 (its prior's support, or 99.9 % of it, too).
    """
    if kind not in SEA_KINDS:
        raise VidaInputError(f"{where}.spectrum: one of {', '.join(['free', *SEA_KINDS])}; got {kind!r}")
    priors = []
    for key in SEA_KINDS[kind]:
        if key not in table:
            raise VidaInputError(f"{where}.spectrum = {kind!r} needs a [{where}.{key}] prior")
        p = parse_prior(key, table[key], f"{where}.{key}")
        if not p.log_scale:
            raise VidaInputError(f"{where}.{key}: positive; use a lognormal or loguniform prior")
        priors.append(p)
    if kind == "generalised":
        p = priors[SEA_KINDS[kind].index("tail")]
        low = p.a if p.dist == "loguniform" else p.a * np.exp(-3.1 * p.b)
        if not low > 1.0:
            raise VidaInputError(f"{where}.tail: the tail exponent must exceed 1 (its prior reaches {low:.3g})")
    fixed = {}
    for key, default in (("peak_enhancement", 3.3), ("swell_peak_enhancement", 5.0)):
        fixed[key] = float(table.get(key, default))
        if not 1.0 <= fixed[key] <= 10.0:
            raise VidaInputError(f"{where}.{key}: JONSWAP's gamma must lie in [1, 10], got {fixed[key]:g}")
    return SeaModel(kind, SEA_KINDS[kind], fixed), priors
