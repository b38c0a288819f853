"""Running a fit on an array: the paper's estimator, the mode, emcee, the draws.

This layer takes numbers and returns numbers (:class:`FitResult`); reading
the tracks file and writing the fit folder live in :mod:`vida_bayes.fit.api`
and :mod:`vida_bayes.fit.results`.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from .._errors import VidaInputError
from ..cards import Card
from ..priors import Prior
from .model import OscillatorModel
from .paper import PaperEstimate, paper_estimate
from .sampler import SamplerRun, find_map, find_stuck_walkers, initial_ball, laplace_covariance, run_emcee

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
    paper : PaperEstimate
    run : SamplerRun or None
        ``None`` for ``method = "paper"``.
    theta : ndarray, shape (chains, draws, D)
        Posterior draws of the sampled coordinates (good walkers, after
        burn-in and thinning).
    walkers_used, walkers_excluded : ndarray of int
    x_rest, force_mean : ndarray, shape (chains, draws)
    lp : ndarray, shape (chains, draws)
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
    #: the Whittle terms' weights (``[likelihood] bin_weights = "correlation"``), one per bin, else ``None``
    bin_weights: np.ndarray | None = None
    #: information ratios of the Godambe curvature adjustment, one per informed direction, else ``None``
    curvature_ratios: np.ndarray | None = None
    #: the draws before the sandwich map (``curvature_adjustment = "sandwich"``), shaped as ``theta``, else
    #: ``None`` (also when the map was not applied: see :data:`SANDWICH_MAX_OUTSIDE`)
    theta_unadjusted: np.ndarray | None = None
    #: the draws' variance along each direction the sandwich acts on, over the mode's (1: its Gaussian), else ``None``
    sandwich_spread: np.ndarray | None = None
    #: the fraction of the sandwich-mapped draws outside the prior's support (see :data:`SANDWICH_MAX_OUTSIDE`), else ``None``
    sandwich_outside: float | None = None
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
#: is then under ~5 DFT bins); measured on calibration runs of ``generic_oscillator``.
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


def check_record(card: Card, n: int, dt: float) -> None:
    """Refuse records too short for the prior's lowest frequency."""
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


def _peaks(values, k):
    """Indices of the ``k`` highest local maxima of ``values`` (3-bin smoothed)."""
    sm = np.convolve(values, np.ones(3) / 3, mode="same")
    idx = [i for i in range(1, len(sm) - 1) if sm[i] >= sm[i - 1] and sm[i] >= sm[i + 1]]
    return sorted(idx, key=lambda i: -sm[i])[:k]


def whitened_log_power(omega, power, cells: int = 60, half_width: int = 3):
    """``ln`` periodogram minus its smooth trend in log-frequency (a red background removed).

    On a red force spectrum the highest bins of the raw periodogram sit at the
    low-frequency end (which fools the paper's peak picking); the
    resonance stands out once the trend is taken away.
    """
    lp = np.log(power + 1e-300)
    lf = np.log(omega)
    edges = np.linspace(lf[0], lf[-1] + 1e-12, cells + 1)
    cell = np.clip(np.searchsorted(edges, lf, side="right") - 1, 0, cells - 1)
    med = np.array([np.median(lp[cell == c]) if np.any(cell == c) else np.nan for c in range(cells)])
    centres = 0.5 * (edges[1:] + edges[:-1])
    ok = np.isfinite(med)
    med = np.interp(centres, centres[ok], med[ok])
    kernel = np.ones(2 * half_width + 1) / (2 * half_width + 1)
    trend = np.convolve(np.pad(med, half_width, mode="edge"), kernel, mode="valid")
    return lp - np.interp(lf, centres, trend)


def _starts(model: OscillatorModel, paper: PaperEstimate, n_starts: int, rng: np.random.Generator):
    """Starting points: the paper's estimate, the peaks of the whitened and of the raw
    periodogram, each with two damping guesses; every candidate frequency gets a start
    before any gets a second one."""
    omegas = [paper.omega0]
    omegas += [float(paper.omega[i]) for i in _peaks(whitened_log_power(paper.omega, paper.power), 3)]
    omegas += [float(paper.omega[i]) for i in _peaks(paper.power, 2)]
    d_omega = 2 * np.pi / (model.n * model.dt)
    cands = [(w, max(paper.gamma, d_omega)) for w in omegas] + [(w, 0.1 * w) for w in omegas]
    seen, starts = set(), []
    for w, g in cands:
        key = (round(np.log(w), 2), round(np.log(g), 1))
        if key in seen:
            continue
        seen.add(key)
        w_c, g_c, s_c = model.clip_to_prior(w, g, max(paper.sigma_noise, 1e-12))
        knots = model.knots_from_data(w_c, g_c, s_c)
        starts.append(model.pack(w_c, g_c, s_c, knots))
        if len(starts) >= n_starts:
            break
    return starts


#: Screened prior draws kept as optimiser starts (distinct in ``ln omega0`` by :data:`SCREEN_SEPARATION`).
SCREEN_KEEP = 6
SCREEN_SEPARATION = 0.1
#: Iterations of the first, ``(omega0, gamma)``-fixed stage of a staged start, and how many starts go on.
STAGE_ITER = 60
STAGE_KEEP = 8


def screened_starts(model: OscillatorModel, paper: PaperEstimate, n_draws: int, rng: np.random.Generator, keep: int = SCREEN_KEEP):
    """The best of ``n_draws`` prior draws, each rescaled to the data's variance, as optimiser starts.

    A boat's posterior has modes in which the resonance and the wave peak trade
    places; the periodogram's peaks alone miss a resonance the hull barely
    drives (measured on ``sailboat_pitch`` prior draws: the optimiser ended 68–890
    nats below the truth in 3 of 10 simulations).  Each draw gets the data's
    noise level and knots at zero, and its force scale (the phenomenon's
    :meth:`scale_coordinate`, else the knots) set so that the expected
    periodogram sums to the observed one; draws are ranked by log posterior
    and kept when their ``ln omega0`` differ by at least :data:`SCREEN_SEPARATION`.
    """
    theta = model.sample_prior(rng, n_draws)
    theta[:, 3 : 3 + model.n_knots] = 0.0 if model.phenomenon is not None else model.card.level_prior.a
    _, _, s_c = model.clip_to_prior(paper.omega0, paper.gamma, max(paper.sigma_noise, 1e-12))
    theta[:, 2] = np.log(s_c)
    lam, force_part = model.expected_power(theta)
    noise = (lam - force_part).sum(axis=1)
    total = float(model.power.sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        log_c = np.log(np.maximum(total - noise, 0.05 * total) / force_part.sum(axis=1))
    log_c = np.where(np.isfinite(log_c), log_c, 0.0)
    scale = model.phenomenon.scale_coordinate(model) if model.phenomenon is not None else None
    if scale is None:
        theta[:, 3 : 3 + model.n_knots] += log_c[:, None]
    else:
        theta[:, scale[0]] += log_c / scale[1]
    lp = model(theta)
    picked = []
    for j in np.argsort(-lp):
        if not np.isfinite(lp[j]) or len(picked) >= keep:
            break
        if all(abs(theta[j, 0] - theta[k, 0]) >= SCREEN_SEPARATION for k in picked):
            picked.append(j)
    return [theta[j] for j in picked]


#: the sandwich map is not applied where more than this fraction of the mapped draws would leave the
#: prior's support: a linear map about the mean cannot represent such a posterior (below it, those
#: draws are left unmapped)
SANDWICH_MAX_OUTSIDE = 0.01


def staged_map(model: OscillatorModel, starts):
    """:func:`find_map` after a first stage that holds ``(omega0, gamma)`` at each start's values.

    Started at a candidate resonance with the spectrum's and hull's parameters
    at their prior medians, a free optimiser drifts to the nearest mode that
    explains the periodogram's biggest features, often with the resonance
    moved onto the wave peak; fitting the rest first keeps each candidate
    resonance in the race.  The :data:`STAGE_KEEP` best after the stage are
    optimised freely.
    """
    held = model.phenomenon.staged_hold(model) if model.phenomenon is not None else []
    first = []
    for x0 in starts:
        bounds = [(None, None)] * model.ndim
        for col in [0, 1, *held]:
            bounds[col] = (x0[col], x0[col])
        try:
            x1, lp1, _ = find_map(model, [x0], bounds=bounds, maxiter=STAGE_ITER)
        except RuntimeError:  # no finite start
            continue
        first.append((lp1, x1))
    first.sort(key=lambda r: -r[0])
    best, best_lp, results = find_map(model, [x for _, x in first[:STAGE_KEEP]])
    return best, best_lp, results + [(lp, x) for lp, x in first[STAGE_KEEP:]]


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
    n = len(y)
    card, prior_notes = fit_prior_to_record(card, n, dt)
    check_record(card, n, dt)
    rest = rest or RestSpec.from_card(card)
    phenomenon = None
    if card.phenomenon is not None:
        import copy

        phenomenon = copy.copy(card.phenomenon).bind(y, dt, rest, options or {})
    elif options and options.get("reference_wind") is not None:
        raise VidaInputError(f"--reference-wind needs a wind card; '{card.name}' has no wind phenomenon")
    model = OscillatorModel(y, dt, card, phenomenon=phenomenon)
    paper = paper_estimate(y, dt)
    result = FitResult(model=model, paper=paper, method=method, seed=seed, rest=rest, warnings=list(prior_notes))
    if method == "paper":
        result.elapsed_s = time.perf_counter() - t_start
        return result
    if method != "bayes":
        raise VidaInputError(f"--method must be 'bayes' or 'paper', got {method!r}")

    rng = np.random.default_rng(seed)
    settings = card.sampler
    # the arrays are (walkers, bins) and (11, 11): BLAS threads only contend for the cores
    with threadpool_limits(limits=1, user_api="blas"):
        starts = _starts(model, paper, settings.n_starts, rng)
        if settings.screen_draws > 0:
            starts += screened_starts(model, paper, settings.screen_draws, rng)
            best, best_lp, all_results = staged_map(model, starts)
        else:
            best, best_lp, all_results = find_map(model, starts)
        if card.likelihood == "auto" and np.exp(best[1]) * n * dt / 2 < AUTO_DEBIAS_DECAYS:
            # a resonance narrow for the record: the taper's window blurs it, which the plain
            # Whittle likelihood reads as extra damping; the debiased one models the blur
            model.use_debiased()
            best, best_lp, more = find_map(model, [r[1] for r in all_results[:3]])
            all_results = all_results + more
        if card.bin_weights == "correlation":
            # bins whose periodogram values move together (a steep spectrum's leakage) count once
            # as a block: weights from the bins' correlation at the mode, then the mode again
            result.bin_weights = model.use_bin_weights(best)
            best, best_lp, more = find_map(model, [best] + [r[1] for r in all_results[:2]])
            all_results = all_results + more
        if card.curvature_adjustment == "godambe":
            # the weights leave a peak's position too wide (its g_k changes sign inside a correlated
            # block): the curvature of the estimator's spread, about the mode, then the mode again
            result.curvature_ratios = model.use_curvature_adjustment(best)
            best, best_lp, more = find_map(model, [best])
            all_results = all_results + more
        result.map_theta, result.map_log_prob, result.n_starts = best, best_lp, len(all_results)
        cov = laplace_covariance(model, best)
        p0 = initial_ball(model, best, cov, settings.n_walkers, rng)
        run = run_emcee(model, p0, settings, seed=int(rng.integers(2**31)), progress=progress)
    result.run = run
    post_lp = run.log_prob[run.burn_in :]
    stuck, info = find_stuck_walkers(post_lp, run.acceptance)
    good = np.setdiff1d(np.arange(settings.n_walkers), stuck)
    if len(stuck):
        result.warnings.append(
            f"{len(stuck)} of {settings.n_walkers} walkers did not mix (mean log-probability more than "
            f"{info['gap']:.1f} nats below the others, or hardly moving) and were left out: {stuck.tolist()}"
        )
    if len(good) < settings.n_walkers // 2:
        result.warnings.append("most walkers were stuck: the posterior is probably multimodal; treat the result with care")
    if run.cap_hit:
        tmax = float(np.nanmax(run.tau))
        result.warnings.append(
            f"sampler stopped at the cap of {run.n_steps} steps before the chain was {settings.tau_multiple:g} "
            f"autocorrelation times long (tau = {tmax:.0f} steps); raise sampler.max_steps for a reliable posterior"
        )
    decays = float(np.median(np.exp(run.chain[run.burn_in :, :, 1]))) * n * dt / 2
    if decays < AUTO_DEBIAS_DECAYS and model.likelihood_kind == "tapered_whittle":
        result.warnings.append(
            f"the record holds only {decays:.1f} amplitude decay times 2/gamma (fewer than {AUTO_DEBIAS_DECAYS:g}): the "
            "taper's window blurs so narrow a resonance, which the tapered Whittle likelihood reads as damping; "
            "use [likelihood] kind = \"auto\" or \"debiased_whittle\" in the card"
        )
    sl = slice(run.burn_in, None, run.thin)
    theta = np.swapaxes(run.chain[sl][:, good], 0, 1)  # (chains, draws, D)
    lp = np.swapaxes(run.log_prob[sl][:, good], 0, 1)
    if card.curvature_adjustment == "sandwich":
        # the open-faced sandwich: the draws' spread becomes the Whittle estimator's (lp stays the
        # unadjusted posterior's); the precision's increase at the mode, whitened by the draws themselves
        flat = theta.reshape(-1, theta.shape[-1])
        center = flat.mean(axis=0)
        draws_cov = np.cov(flat.T)
        with threadpool_limits(limits=1, user_api="blas"):
            sandwich, result.curvature_ratios = model.sandwich_map(best, draws_cov=draws_cov)
            # how far the draws are from the mode's Gaussian where the map may act (it skips the wide directions)
            result.sandwich_spread = model.sandwich_spread(best, draws_cov)
        mapped = center + (theta - center) @ sandwich.T
        out_of_support = ~np.isfinite(model.log_prior(mapped.reshape(flat.shape))).reshape(theta.shape[:2])
        result.sandwich_outside = outside = float(np.mean(out_of_support))
        # a draw the map would take out of the prior's support stays where it was
        mapped[out_of_support] = theta[out_of_support]
        if outside > SANDWICH_MAX_OUTSIDE:
            result.warnings.append(
                f"the curvature adjustment was not applied: mapped, {outside:.1%} of the draws would leave the prior's "
                "support (a posterior far from the Gaussian about its mode that the adjustment corrects); the draws are "
                "the weighted likelihood's, which may be too wide"
            )
        else:
            result.theta_unadjusted = theta
            theta = mapped
    result.theta, result.lp = theta, lp
    result.walkers_used, result.walkers_excluded = good, stuck
    n_chain, n_draw = theta.shape[:2]
    if "x_rest" in model.names:
        x_rest = theta[..., model.names.index("x_rest")]
    else:
        x_rest = rest.draw(float(np.mean(y)), rng, n_chain * n_draw).reshape(n_chain, n_draw)
    omega0 = np.exp(theta[..., 0])
    result.x_rest = x_rest
    result.force_mean = omega0**2 * (np.mean(y) - x_rest)
    result.elapsed_s = time.perf_counter() - t_start
    return result
