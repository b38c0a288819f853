"""Running a fit on an array: the paper's estimator, the mode, emcee, the draws, as named steps.

This layer takes numbers and returns numbers (:class:`FitResult`); reading
the tracks file and writing the fit folder live in :mod:`vida_bayes.fit.api`
and :mod:`vida_bayes.fit.results`.
"""
from __future__ import annotations

import copy
import dataclasses
import os
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from .._errors import VidaInputError
from ..cards import Card
from ..priors import Prior
from .likelihood import TaperedWhittle, correlation_at, debiased_kind, make_likelihood
from .model import OscillatorModel
from .paper import PaperEstimate, paper_estimate
from .phenomenon import NoPhenomenon
from .sampler import SamplerRun, find_stuck_walkers, initial_ball, laplace_covariance, sample, warm_up
from .sandwich import SandwichResult, apply_sandwich
from .starts import Mode, find_mode

#: Minimum number of natural periods of the prior's lowest frequency in a record.
MIN_CYCLES = 8.0
#: Relative slack on ``MIN_CYCLES``: a card's bound written to four digits (0.2 Hz as 1.2566 rad/s) still counts.
CYCLES_RTOL = 1e-3


@dataclass
class RestSpec:
    """How the rest position ``x_rest`` is known (paper §4.3).

    ``kind``: ``data_mean`` (x_rest = mean of the signal, no mean force),
    ``fixed`` (``value``), ``normal`` (``value`` ± ``sd``), ``offset``
    (mean of the signal + ``value`` ± ``sd``).
    """

    kind: str = "data_mean"
    value: float = 0.0
    sd: float = 0.0

    @classmethod
    def from_card(cls, card: Card) -> "RestSpec":
        if card.rest_kind == "data_mean":
            return cls()
        p = card.rest_prior
        if p.dist != "normal":
            raise VidaInputError("rest.prior: use a normal prior (mean, sd) for the rest position")
        return cls(kind="offset" if card.rest_kind == "offset" else "normal", value=p.a, sd=p.b)

    def draw(self, mean_y: float, rng: np.random.Generator, size: int) -> np.ndarray:
        if self.kind == "data_mean":
            return np.full(size, mean_y)
        if self.kind == "fixed":
            return np.full(size, self.value)
        base = mean_y + self.value if self.kind == "offset" else self.value
        return base + self.sd * rng.standard_normal(size)


@dataclass
class FitResult:
    """Everything a fit produced.

    Attributes
    ----------
    model : OscillatorModel
        The model the draws are from (its likelihood is the one sampled).
    paper : PaperEstimate
    run : SamplerRun or None
        ``None`` for ``method = "paper"``.
    theta : ndarray, shape (chains, draws, D)
        Posterior draws of the sampled coordinates (good walkers, after
        burn-in and thinning).
    walkers_used, walkers_excluded : ndarray of int
    x_rest, force_mean : ndarray, shape (chains, draws)
    lp : ndarray, shape (chains, draws)
        Log posterior of the sampled draws (before any sandwich map).
    map_theta : ndarray
    warnings : list of str
    """

    model: OscillatorModel
    paper: PaperEstimate
    method: str
    seed: int
    run: SamplerRun | None = None
    theta: np.ndarray | None = None
    lp: np.ndarray | None = None
    walkers_used: np.ndarray | None = None
    walkers_excluded: np.ndarray | None = None
    x_rest: np.ndarray | None = None
    force_mean: np.ndarray | None = None
    map_theta: np.ndarray | None = None
    map_log_prob: float | None = None
    n_starts: int = 0
    #: what the sandwich map did (``[likelihood] curvature_adjustment = "sandwich"``), else ``None``
    sandwich: SandwichResult | None = None
    elapsed_s: float = 0.0
    rest: RestSpec = field(default_factory=RestSpec)
    warnings: list = field(default_factory=list)

    def physical(self) -> dict:
        """Posterior draws of the physical parameters, each (chains, draws)."""
        p = self.model.unpack(self.theta)
        p["force_mean"] = self.force_mean
        p["x_rest"] = self.x_rest
        return p

    def flat_theta(self) -> np.ndarray:
        return self.theta.reshape(-1, self.theta.shape[-1])


#: ``likelihood = "auto"`` uses the debiased Whittle likelihood when the record holds fewer than
#: this many amplitude decay times ``2 / gamma`` at the tapered fit's mode (the half-power width
#: is then under ~5 DFT bins), the point below which the calibration of ``generic_oscillator`` needs it.
AUTO_DEBIAS_DECAYS = 15.0


def fit_prior_to_record(card: Card, n: int, dt: float) -> tuple[Card, list]:
    """Raise a log-uniform prior's lowest ``f0`` to what the record supports (``MIN_CYCLES`` cycles).

    A record of duration ``T`` holds ``T f`` cycles of a frequency ``f``; below ``MIN_CYCLES``
    cycles a resonance is not resolved from the force spectrum's slope.  When the card's prior
    reaches lower, its lower bound becomes ``MIN_CYCLES / T`` (the upper bound stays), and a
    warning says so.  Cards whose prior is not log-uniform, or whose upper bound is below the new
    lower one, are returned unchanged (:func:`check_record` then refuses the record).

    Returns
    -------
    (Card, list of str)
        The card to fit with, and the warnings (empty when nothing changed).
    """
    duration = n * dt
    prior = card.priors["omega0"]
    f_lo = card.lowest_frequency_hz()
    if duration * f_lo >= MIN_CYCLES * (1 - CYCLES_RTOL) or prior.dist != "loguniform":
        return card, []
    new_lo = 2 * np.pi * MIN_CYCLES / duration
    if new_lo >= prior.b:
        return card, []
    priors = {**card.priors, "omega0": Prior("omega0", "loguniform", new_lo, prior.b)}
    note = (f"the record ({duration:.3g} s) is short for the prior's lowest frequency {f_lo:.3g} Hz: the prior on f0 "
            f"starts at {new_lo / (2 * np.pi):.3g} Hz instead ({MIN_CYCLES:g} cycles in the record); "
            "--f0-range LOW,HIGH chooses the range")
    return dataclasses.replace(card, priors=priors), [note]


#: Share of the machine's memory the bins' correlation matrix may take (``bin_weights = "correlation"``).
CORRELATION_MEMORY_SHARE = 0.5


def physical_memory_bytes() -> int | None:
    """The machine's physical memory (bytes), or ``None`` where the system does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _size(nbytes: float) -> str:
    return f"{nbytes / 1e9:.1f} GB" if nbytes >= 1e9 else f"{nbytes / 1e6:.1f} MB"


def check_record_memory(card: Card, n: int) -> None:
    """Refuse a record of ``n`` samples whose bins' correlation matrix (``bin_weights = "correlation"``)
    would take more than :data:`CORRELATION_MEMORY_SHARE` of the machine's memory."""
    memory = physical_memory_bytes()
    need = 8.0 * (n // 2 - 1) ** 2  # the bins' correlation matrix, float64 (likelihood/weighted.py)
    if card.bin_weights == "correlation" and memory and need > CORRELATION_MEMORY_SHARE * memory:
        raise VidaInputError(
            f"a record of {n:,} samples needs {_size(need)} for the correlation of its periodogram bins "
            f"(card {card.name}: [likelihood] bin_weights = \"correlation\"), more than "
            f"{CORRELATION_MEMORY_SHARE:.0%} of this machine's {_size(memory)}: fit it in shorter windows "
            "('vida series --window SECONDS')"
        )


def check_record(card: Card, n: int, dt: float) -> None:
    """Refuse records too short for the prior's lowest frequency, or too long for the card's bin weights."""
    duration = n * dt
    f_lo = card.lowest_frequency_hz()
    cycles = duration * f_lo
    if cycles < MIN_CYCLES * (1 - CYCLES_RTOL):
        raise VidaInputError(
            f"the record ({duration:.3g} s) holds only {cycles:.1f} cycles of the prior's lowest frequency "
            f"{f_lo:.3g} Hz; need >= {MIN_CYCLES:g}: use a longer record or a higher lower bound in --f0-range"
        )
    f_nyq = 0.5 / dt
    _, hi = card.priors["omega0"].bounds()
    if hi is not None and np.exp(hi) / (2 * np.pi) >= f_nyq:
        raise VidaInputError(
            f"the prior allows f0 up to {np.exp(hi) / (2 * np.pi):.3g} Hz, at or above the Nyquist frequency "
            f"{f_nyq:.3g} Hz of this record; lower the upper bound with --f0-range"
        )
    check_record_memory(card, n)


def fit_signal(
    y,
    dt: float,
    card: Card,
    method: str = "bayes",
    seed: int = 0,
    progress: bool = False,
    rest: RestSpec | None = None,
    options: dict | None = None,
) -> FitResult:
    """Fit one evenly sampled signal.

    The steps, each a function of its own: :func:`check_record`, the paper's
    estimate, :func:`build_model`, :func:`~vida_bayes.fit.starts.find_mode`,
    :func:`refine_likelihood`, :func:`~vida_bayes.fit.sampler.warm_up`,
    :func:`~vida_bayes.fit.sampler.sample`, :func:`posterior_draws`,
    :func:`~vida_bayes.fit.sandwich.apply_sandwich` (where the card asks) and
    :func:`rest_and_mean_force`.

    Parameters
    ----------
    y : array_like
        Signal samples (signal units).
    dt : float
        Sampling period (s).
    card : Card
        Model card (priors and sampler settings).
    method : {"bayes", "paper"}
    seed : int
        Seed for every random choice (optimiser starts, walkers, emcee, rest draws).
    progress : bool
        Show emcee's progress on stderr.
    rest : RestSpec, optional
        Overrides the card's rest-position rule.
    options : dict, optional
        Phenomenon options, e.g. ``{"reference_wind": (mean, sd)}`` (m/s).
    """
    t_start = time.perf_counter()
    y = np.asarray(y, dtype=float)
    card, prior_notes = fit_prior_to_record(card, len(y), dt)
    check_record(card, len(y), dt)
    rest = rest or RestSpec.from_card(card)
    model = build_model(y, dt, card, rest, options)
    result = FitResult(model=model, paper=paper_estimate(y, dt), method=method, seed=seed, rest=rest,
                       warnings=list(prior_notes))
    if method not in ("bayes", "paper"):
        raise VidaInputError(f"--method must be 'bayes' or 'paper', got {method!r}")
    if method == "bayes":
        _bayes(result, card, seed, progress)
    result.elapsed_s = time.perf_counter() - t_start
    return result


def _bayes(result: FitResult, card: Card, seed: int, progress: bool) -> None:
    """The Bayesian steps of :func:`fit_signal`, filling ``result``."""
    rng = np.random.default_rng(seed)
    settings = card.sampler
    # the arrays are (walkers, bins) and (11, 11): BLAS threads only contend for the cores
    with threadpool_limits(limits=1, user_api="blas"):
        mode = find_mode(result.model, result.paper, settings, rng)
        model, mode = refine_likelihood(result.model, mode, card)
        p0 = initial_ball(model, mode.theta, laplace_covariance(model, mode.theta), settings.n_walkers, rng)
        run = sample(warm_up(model, p0, settings, seed=int(rng.integers(2**31))), settings, progress=progress)
    theta, lp, good, stuck, warnings = posterior_draws(model, run, settings)
    if card.curvature_adjustment == "sandwich":
        result.sandwich = apply_sandwich(model, mode.theta, theta, card.sandwich_conditional_on)
        theta = result.sandwich.theta
        warnings += [result.sandwich.warning] if result.sandwich.warning else []
    result.model, result.run, result.warnings = model, run, result.warnings + warnings
    result.map_theta, result.map_log_prob, result.n_starts = mode.theta, mode.log_prob, len(mode.results)
    result.theta, result.lp, result.walkers_used, result.walkers_excluded = theta, lp, good, stuck
    result.x_rest, result.force_mean = rest_and_mean_force(model, theta, result.rest, rng)


def build_model(y, dt: float, card: Card, rest: RestSpec, options: dict | None = None) -> OscillatorModel:
    """The model of ``y`` under ``card`` with its phenomenon bound to the record, the card's first likelihood."""
    hooks = copy.copy(card.phenomenon) if card.phenomenon is not None else NoPhenomenon(card.name)
    return OscillatorModel(y, dt, card, phenomenon=hooks.bind(y, dt, rest, options or {}))


def resonance_decays(gamma, n: int, dt: float) -> float:
    """How many amplitude decay times ``2 / gamma`` (``gamma`` in 1/s) a record of ``n`` samples at ``dt`` holds."""
    return gamma * n * dt / 2


def refine_likelihood(model: OscillatorModel, mode: Mode, card: Card):
    """The card's likelihood once the mode is known, and the mode under it: ``(model, mode)``.

    ``kind = "auto"``: where the resonance is narrow for the record (fewer than
    :data:`AUTO_DEBIAS_DECAYS` decay times at the mode) the taper's window blurs
    it, which the tapered likelihood reads as extra damping; the debiased one
    models the blur.  ``bin_weights = "correlation"``: bins whose periodogram
    values move together (a steep spectrum's leakage) count once as a block,
    with weights from the bins' correlation at the mode.  Each change builds a
    new model and finds the mode again from the best points so far.
    """
    if card.likelihood == "auto" and resonance_decays(np.exp(mode.theta[1]), model.n, model.dt) < AUTO_DEBIAS_DECAYS:
        model = model.with_likelihood(make_likelihood(card.likelihood, model.record, narrow=True))
        mode = mode.refit(model, [r[1] for r in mode.results[:3]])
    if card.bin_weights == "correlation":
        corr = correlation_at(debiased_kind(model.likelihood), mode.theta, model.log_gain)
        model = model.with_likelihood(make_likelihood(card.likelihood, model.record, corr=corr))
        mode = mode.refit(model, [mode.theta] + [r[1] for r in mode.results[:2]])
    return model, mode


def posterior_draws(model: OscillatorModel, run: SamplerRun, settings):
    """``(theta, lp, good, stuck, warnings)``: the good walkers' draws after burn-in and thinning, as
    (chains, draws, D) and (chains, draws), which walkers were kept and left out, and the run's warnings."""
    stuck, info = find_stuck_walkers(run.log_prob[run.burn_in :], run.acceptance)
    good = np.setdiff1d(np.arange(settings.n_walkers), stuck)
    warnings = []
    if len(stuck):
        warnings.append(
            f"{len(stuck)} of {settings.n_walkers} walkers did not mix (mean log-probability more than "
            f"{info['gap']:.1f} nats below the others, or hardly moving) and were left out: {stuck.tolist()}"
        )
    if len(good) < settings.n_walkers // 2:
        warnings.append("most walkers were stuck: the posterior is probably multimodal; treat the result with care")
    if run.cap_hit:
        warnings.append(
            f"sampler stopped at the cap of {run.n_steps} steps before every r_hat was <= 1.01 and every bulk ESS "
            f">= {settings.ess_target:g} (tau = {float(np.nanmax(run.tau)):.0f} steps); raise sampler.max_steps for a "
            "reliable posterior"
        )
    decays = resonance_decays(float(np.median(np.exp(run.chain[run.burn_in :, :, 1]))), model.n, model.dt)
    if decays < AUTO_DEBIAS_DECAYS and isinstance(model.likelihood, TaperedWhittle):
        warnings.append(
            f"the record holds only {decays:.1f} amplitude decay times 2/gamma (fewer than {AUTO_DEBIAS_DECAYS:g}): the "
            "taper's window blurs so narrow a resonance, which the tapered Whittle likelihood reads as damping; "
            "use [likelihood] kind = \"auto\" or \"debiased_whittle\" in the card"
        )
    sl = slice(run.burn_in, None, run.thin)
    theta = np.swapaxes(run.chain[sl][:, good], 0, 1)
    lp = np.swapaxes(run.log_prob[sl][:, good], 0, 1)
    return theta, lp, good, stuck, warnings


def rest_and_mean_force(model: OscillatorModel, theta, rest: RestSpec, rng: np.random.Generator):
    """``(x_rest, force_mean)`` per draw, each (chains, draws): the sampled rest position, else draws of
    ``rest``'s rule; the mean force ``omega0² (mean(y) - x_rest)`` (signal/s²)."""
    n_chain, n_draw = theta.shape[:2]
    if "x_rest" in model.names:
        x_rest = theta[..., model.names.index("x_rest")]
    else:
        x_rest = rest.draw(float(np.mean(model.y)), rng, n_chain * n_draw).reshape(n_chain, n_draw)
    omega0 = np.exp(theta[..., 0])
    return x_rest, omega0**2 * (np.mean(model.y) - x_rest)
