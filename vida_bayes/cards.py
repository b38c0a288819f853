"""Model cards: the physical system and its priors, as TOML files in ``models/``.

A card is named by a path or by the stem of a file shipped in ``models/``
(``generic_oscillator``, ...).  Every key is checked: an unknown or mistyped
key is an error that names it, and every prior must be proper and non-empty.
See ``models/generic_oscillator.toml`` for the documented keys.
"""
from __future__ import annotations

import hashlib
import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._errors import VidaInputError
from ._io import read_toml
from ._resources import models_dir
from .priors import Prior, parse_prior

#: Folder of the cards shipped with the project (``models/``, installed as ``vida_bayes.models``).
MODELS_DIR = models_dir()

#: ``auto``: the tapered Whittle likelihood, switched to the debiased one when the resonance is
#: narrow for the record (see :data:`vida_bayes.fit.run.AUTO_DEBIAS_DECAYS`).
LIKELIHOODS = ("tapered_whittle", "debiased_whittle", "auto")
#: ``correlation``: each bin's Whittle term weighted by the inverse row sum of the bins' correlation at
#: the mode (:func:`vida_bayes.fit.likelihood.bin_correlation_weights`); implies the debiased likelihood.
BIN_WEIGHTS = ("none", "correlation")
#: ``sandwich``: the posterior draws get the Godambe spread of the Whittle estimator, by a linear map
#: about their mean after sampling (:func:`vida_bayes.fit.sandwich.apply_sandwich`)
CURVATURES = ("none", "sandwich")
#: The sampled coordinates every card has, before the force spectrum's knots ``log_psd_0 ..`` and a
#: phenomenon's own: ``ln omega0`` (rad/s), ``ln gamma`` (1/s), ``ln sigma_noise`` (signal units).
BASE_NAMES = ("log_omega0", "log_gamma", "log_sigma_noise")
#: ``[phenomenon] kind`` -> ``"module:Class"``: the phenomena are plug-ins of the layer above, found by name
#: when a card names one (adding a phenomenon is its module plus a line here)
PHENOMENA = {
    "wind": "vida_bayes.phenomena.wind:WindPhenomenon",
    "waves": "vida_bayes.phenomena.waves:WavePhenomenon",
}
_TOP_KEYS = {"card", "prior", "force_spectrum", "rest", "sampler", "simulate", "phenomenon", "likelihood"}
_CARD_KEYS = {"name", "description", "signal", "signal_units"}
_PRIOR_KEYS = {"omega0", "zeta", "gamma", "sigma_noise"}
_SPECTRUM_KEYS = {"kind", "n_knots", "min_spacing_octaves", "level", "step_sd", "band_hz"}
_REST_KEYS = {"kind", "prior"}
_SAMPLER_DEFAULTS = {
    "n_walkers": 24,
    "min_steps": 250,
    "max_steps": 30000,
    "check_every": 100,
    "tau_multiple": 50.0,
    "tau_rtol": 0.05,
    "ess_target": 400.0,
    "n_starts": 12,
    "screen_draws": 0,
}
_SIM_KEYS = {"omega0", "zeta", "gamma", "sigma_noise", "x_rest", "force_mean", "force_psd", "oversample"}
_SIM_PSD_KEYS = {"kind", "level", "corner_hz", "slope"}


@dataclass
class SamplerSettings:
    """How long and how widely emcee runs (``[sampler]`` in a card)."""

    n_walkers: int = 24
    min_steps: int = 250
    max_steps: int = 30000
    check_every: int = 100
    tau_multiple: float = 50.0
    tau_rtol: float = 0.05
    #: bulk ESS every reported parameter must reach (the rule asks for ``ESS_MARGIN`` times it);
    #: see :func:`vida_bayes.fit.sampler.sample`
    ess_target: float = 400.0
    n_starts: int = 12
    #: prior draws screened for extra optimiser starts (0: none); see :func:`vida_bayes.fit.run.screened_starts`
    screen_draws: int = 0


@dataclass
class Card:
    """A validated model card.

    Attributes
    ----------
    name, description : str
    signal : str
        ``displacement`` (pixels) or ``angle`` (radians): which tracks column
        the card expects by default.
    signal_units : str
        Units of the observed signal (``px`` or ``rad``).
    priors : dict of str -> Prior
        ``omega0`` (rad/s), ``zeta`` or ``gamma`` (1/s), ``sigma_noise``.
    damping : str
        Which damping parameter carries the prior: ``"zeta"`` or ``"gamma"``.
    n_knots, min_spacing_octaves, level_prior, step_sd :
        The free force spectrum: ``log G_u`` at ``n_knots`` log-spaced knots,
        piecewise linear in log-log, first knot ``level_prior`` (on
        ``ln G_u``, G_u in signal²/s⁴/Hz), random-walk steps with standard
        deviation ``step_sd * sqrt(spacing in octaves)``.
    rest_kind : str
        ``data_mean`` (no mean force), ``offset`` (``x_rest - mean(y)`` has
        ``rest_prior``) or ``absolute`` (``x_rest`` has ``rest_prior``).
    sampler : SamplerSettings
    simulate : dict
        Truth used by ``vida simulate`` (validated).
    raw : dict
        The parsed TOML, for phenomenon modules.
    """

    name: str
    description: str
    signal: str
    signal_units: str
    priors: dict
    damping: str
    n_knots: int
    min_spacing_octaves: float
    level_prior: Prior
    step_sd: float
    rest_kind: str
    rest_prior: Prior | None
    sampler: SamplerSettings
    simulate: dict
    path: Path | None = None
    raw: dict = field(default_factory=dict)
    phenomenon: object = None
    band_hz: list | None = None
    likelihood: str = "tapered_whittle"
    bin_weights: str = "none"
    curvature_adjustment: str = "none"
    #: sampled coordinates the sandwich map holds fixed, acting on the others given them (``[likelihood]
    #: sandwich_conditional_on``; see :func:`vida_bayes.fit.sandwich.sandwich_draw_map`)
    sandwich_conditional_on: tuple = ()
    #: ``--set`` overrides applied over the card file, dotted key -> value (:mod:`vida_bayes.card_set`)
    overrides: dict = field(default_factory=dict)

    def checksum(self) -> str:
        """SHA-256 of the card's parsed content (a reformatted but equal card has the same)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True, default=str).encode()).hexdigest()

    def lowest_frequency_hz(self) -> float:
        """Lowest natural frequency the prior allows (Hz)."""
        lo, _ = self.priors["omega0"].bounds()
        p = self.priors["omega0"]
        if lo is None:  # lognormal: 3 sigma below the median
            return float(np.exp(np.log(p.a) - 3 * p.b) / (2 * np.pi))
        return float(np.exp(lo) / (2 * np.pi))


def _sandwich_held(lik: dict, curvature: str, n_knots: int, phenomenon) -> tuple:
    """``[likelihood] sandwich_conditional_on``: a list of the fit's sampled coordinates (names as in
    ``posterior.nc``), only with ``curvature_adjustment = "sandwich"``."""
    held = lik.get("sandwich_conditional_on", [])
    if not isinstance(held, list) or not all(isinstance(v, str) for v in held):
        raise VidaInputError(f"likelihood.sandwich_conditional_on: a list of coordinate names, got {held!r}")
    if held and curvature != "sandwich":
        raise VidaInputError('likelihood.sandwich_conditional_on: needs curvature_adjustment = "sandwich"')
    names = [*BASE_NAMES, *(f"log_psd_{k}" for k in range(n_knots)),
             *(phenomenon.extra_names if phenomenon is not None else ())]
    unknown = [v for v in held if v not in names]
    if unknown:
        raise VidaInputError(f"likelihood.sandwich_conditional_on: unknown coordinate {unknown[0]!r}; "
                             f"the card samples {', '.join(names)}")
    if len(set(held)) == len(names):
        raise VidaInputError("likelihood.sandwich_conditional_on: holds every coordinate; the map would do nothing")
    return tuple(dict.fromkeys(held))


def parse_phenomenon(table: dict):
    """The phenomenon object of a card's ``[phenomenon]`` table (its class found in :data:`PHENOMENA`)."""
    kind = table.get("kind") if isinstance(table, dict) else None
    if kind not in PHENOMENA:
        raise VidaInputError(f"phenomenon.kind: unknown kind {kind!r}; use one of {', '.join(PHENOMENA)}")
    module, cls = PHENOMENA[kind].split(":")
    return getattr(importlib.import_module(module), cls)(table)


def _check_keys(table: dict, allowed: set, where: str) -> None:
    if not isinstance(table, dict):
        raise VidaInputError(f"{where}: expected a table")
    for key in table:
        if key not in allowed:
            hint = ", ".join(sorted(allowed))
            raise VidaInputError(f"unknown key '{where}.{key}' in the model card (allowed here: {hint})")


def resolve_card_path(card: str | Path) -> Path:
    """Find a card by path or by the name of a card shipped in ``models/``."""
    p = Path(card)
    if p.is_file():
        return p
    for candidate in (MODELS_DIR / f"{card}.toml", MODELS_DIR / str(card)):
        if candidate.is_file():
            return candidate
    shipped = sorted(q.stem for q in MODELS_DIR.glob("*.toml"))
    raise VidaInputError(
        f"model card '{card}' not found: give a path to a TOML file or one of: {', '.join(shipped) or '(none)'}"
    )


#: The most force-spectrum knots a card may ask for (the shipped cards use 6-8; each is a sampled coordinate).
MAX_KNOTS = 64


def _number(table, key, where, default=None, positive=False, integer=False):
    if key not in table:
        if default is None:
            raise VidaInputError(f"{where}: missing required key '{key}'")
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise VidaInputError(f"{where}.{key}: must be a finite number, got {v!r}")
    if integer and int(v) != v:
        raise VidaInputError(f"{where}.{key}: must be an integer, got {v!r}")
    if positive and v <= 0:
        raise VidaInputError(f"{where}.{key}: must be > 0, got {v!r}")
    return int(v) if integer else float(v)


def load_card(card: str | Path) -> Card:
    """Read and validate a model card.

    Parameters
    ----------
    card : str or Path
        A path to a TOML file, or the name of a card in ``models/``.

    Raises
    ------
    VidaInputError
        On a missing file, invalid TOML, an unknown key (named), or an
        improper or empty prior.
    """
    path = resolve_card_path(card)
    raw = read_toml(path, f"model card {path}")
    return card_from_dict(raw, path=path)


def card_from_dict(raw: dict, path: Path | None = None) -> Card:
    """Validate a parsed card (see :func:`load_card`)."""
    _check_keys(raw, _TOP_KEYS, "card file")
    meta = raw.get("card", {})
    _check_keys(meta, _CARD_KEYS, "card")
    name = str(meta.get("name", path.stem if path else "card"))
    signal = meta.get("signal", "displacement")
    if signal not in ("displacement", "angle"):
        raise VidaInputError(f"card.signal: must be 'displacement' or 'angle', got {signal!r}")
    units = str(meta.get("signal_units", "px" if signal == "displacement" else "rad"))

    ptab = raw.get("prior", {})
    _check_keys(ptab, _PRIOR_KEYS, "prior")
    for required in ("omega0", "sigma_noise"):
        if required not in ptab:
            raise VidaInputError(f"the model card needs a [prior.{required}] table")
    if ("zeta" in ptab) == ("gamma" in ptab):
        raise VidaInputError("the model card needs exactly one of [prior.zeta] or [prior.gamma]")
    damping = "zeta" if "zeta" in ptab else "gamma"
    priors = {k: parse_prior(k, v, f"prior.{k}") for k, v in ptab.items()}
    for k in ("omega0", "sigma_noise", damping):
        if not priors[k].log_scale:
            raise VidaInputError(f"prior.{k}: a positive quantity needs a loguniform or lognormal prior")

    spec = raw.get("force_spectrum", {})
    _check_keys(spec, _SPECTRUM_KEYS, "force_spectrum")
    kind = spec.get("kind", "free")
    if kind != "free":
        raise VidaInputError(f"force_spectrum.kind: unknown kind {kind!r} (this card type supports 'free')")
    n_knots = _number(spec, "n_knots", "force_spectrum", 8, positive=True, integer=True)
    if not 2 <= n_knots <= MAX_KNOTS:
        raise VidaInputError(f"force_spectrum.n_knots: between 2 and {MAX_KNOTS} knots, got {n_knots}")
    min_spacing = _number(spec, "min_spacing_octaves", "force_spectrum", 1.0 / 3.0, positive=True)
    if "level" not in spec:
        raise VidaInputError("the model card needs force_spectrum.level (a prior on ln G_u at the lowest knot)")
    level_prior = parse_prior("force_level", spec["level"], "force_spectrum.level")
    if not level_prior.log_scale:
        raise VidaInputError("force_spectrum.level: the PSD level is positive; use loguniform or lognormal")
    step_sd = _number(spec, "step_sd", "force_spectrum", 1.5, positive=True)
    band_hz = spec.get("band_hz")
    if band_hz is not None:
        ok = isinstance(band_hz, list) and len(band_hz) == 2 and all(isinstance(v, (int, float)) for v in band_hz)
        if not ok or not 0 < band_hz[0] < band_hz[1]:
            raise VidaInputError(f"force_spectrum.band_hz: expected [LOW, HIGH] in Hz with 0 < LOW < HIGH, got {band_hz!r}")

    lik = raw.get("likelihood", {})
    _check_keys(lik, {"kind", "bin_weights", "curvature_adjustment", "sandwich_conditional_on"}, "likelihood")
    likelihood = lik.get("kind", "tapered_whittle")
    if likelihood not in LIKELIHOODS:
        raise VidaInputError(f"likelihood.kind: one of {', '.join(LIKELIHOODS)}, got {likelihood!r}")
    bin_weights = lik.get("bin_weights", "none")
    if bin_weights not in BIN_WEIGHTS:
        raise VidaInputError(f"likelihood.bin_weights: one of {', '.join(BIN_WEIGHTS)}, got {bin_weights!r}")
    curvature = lik.get("curvature_adjustment", "none")
    if curvature not in CURVATURES:
        raise VidaInputError(f"likelihood.curvature_adjustment: one of {', '.join(CURVATURES)}, got {curvature!r}")

    rest = raw.get("rest", {})
    _check_keys(rest, _REST_KEYS, "rest")
    rest_kind = rest.get("kind", "data_mean")
    if rest_kind not in ("data_mean", "offset", "absolute"):
        raise VidaInputError(f"rest.kind: must be 'data_mean', 'offset' or 'absolute', got {rest_kind!r}")
    rest_prior = None
    if rest_kind != "data_mean":
        if "prior" not in rest:
            raise VidaInputError(f"rest.kind = '{rest_kind}' needs a rest.prior table")
        rest_prior = parse_prior("x_rest", rest["prior"], "rest.prior")

    stab = raw.get("sampler", {})
    _check_keys(stab, set(_SAMPLER_DEFAULTS), "sampler")
    settings = {}
    for key, default in _SAMPLER_DEFAULTS.items():
        settings[key] = _number(stab, key, "sampler", default, positive=key != "screen_draws", integer=isinstance(default, int))
    if settings["screen_draws"] < 0:
        raise VidaInputError(f"sampler.screen_draws: must be >= 0, got {settings['screen_draws']}")
    sampler = SamplerSettings(**settings)
    phen = raw.get("phenomenon")
    phenomenon = parse_phenomenon(phen) if phen is not None else None
    held = _sandwich_held(lik, curvature, n_knots, phenomenon)
    # the most parameters a fit with this card can sample (wind: kappa and x_rest with a reference wind)
    n_extra = max(len(phenomenon.extra_names), 2) if phenomenon is not None else 0
    if sampler.n_walkers < 2 * (3 + n_knots + n_extra):
        raise VidaInputError(
            f"sampler.n_walkers: {sampler.n_walkers} is too few for up to {3 + n_knots + n_extra} parameters; "
            f"use at least {2 * (3 + n_knots + n_extra)}"
        )

    sim = raw.get("simulate", {})
    _check_keys(sim, _SIM_KEYS, "simulate")
    if "force_psd" in sim:
        _check_keys(sim["force_psd"], _SIM_PSD_KEYS, "simulate.force_psd")
    if "zeta" in sim and "gamma" in sim:
        raise VidaInputError("simulate: give zeta or gamma, not both")

    return Card(
        name=name,
        description=str(meta.get("description", "")),
        signal=signal,
        signal_units=units,
        priors=priors,
        damping=damping,
        n_knots=n_knots,
        min_spacing_octaves=min_spacing,
        level_prior=level_prior,
        step_sd=step_sd,
        rest_kind=rest_kind,
        rest_prior=rest_prior,
        sampler=sampler,
        simulate=sim,
        path=path,
        raw=raw,
        phenomenon=phenomenon,
        band_hz=band_hz,
        likelihood=likelihood,
        bin_weights=bin_weights,
        curvature_adjustment=curvature,
        sandwich_conditional_on=held,
    )
