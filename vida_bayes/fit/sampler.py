"""Finding the mode and sampling the posterior with emcee.

* :func:`find_map` — several L-BFGS-B starts (the paper's estimates and
  perturbations of them), keeping the best: the Whittle surface has spurious
  optima at ``gamma -> 0`` that a single start can fall into.
* :func:`run_emcee` (:func:`warm_up`, then :func:`sample`) — an ``EnsembleSampler`` started in the Laplace ellipse
  around the mode.  An adaptive, discarded warm-up fits a
  :class:`~.proposals.StudentTProposal` to the ensemble (in floor coordinates also a
  :class:`~.proposals.SplitSlabProposal`, kept where it is accepted more); the main run mixes its
  independence Metropolis–Hastings proposals (as many as their measured
  acceptance justifies, :func:`independence_weight`) with differential-evolution
  moves (``DEMove``, ``DESnookerMove``; DE alone gave τ of 40–50 steps on 11
  parameters, the mixture 5–15).  It runs in chunks of ``check_every`` steps
  until the draws it would return reach the targets the summary reports:
  every reported parameter's R-hat ≤ 1.01 and every coordinate's bulk ESS ≥
  ``ESS_MARGIN × ess_target`` (and the integrated autocorrelation time is
  stable, the chain ≥ ``tau_multiple`` τ), up to a cap.  Burn-in and thinning
  come from ``tau``.  Where the model offers :class:`~.proposals.FloorCoordinates` it samples
  in them (a straight line where the noise floor's split is an L in ``theta``)
  and returns the chain in ``theta``.
* :func:`find_stuck_walkers` — walkers whose mean log-probability stays far
  below the others' or that hardly ever move are reported and left out.

emcee, ArviZ and tqdm are imported inside the functions that use them, so that
``import vida_bayes`` does not load them.
"""
from __future__ import annotations

import signal
import threading
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from .._progress import progress_bar
from .proposals import (  # noqa: F401  (the proposals are the sampler's parts; importable from here too)
    FLOOR_WEIGHT,
    FloorCoordinates,
    SplitSlabProposal,
    StudentTProposal,
    _InSamplingCoordinates,
    expected_acceptance,
    independence_weight,
)


@dataclass
class SamplerRun:
    """Output of :func:`run_emcee`.

    Attributes
    ----------
    chain : ndarray, shape (steps, walkers, D)
    log_prob : ndarray, shape (steps, walkers)
    tau : ndarray, shape (D,)
        Integrated autocorrelation time per coordinate (steps).
    burn_in, thin : int
    n_steps : int
    converged : bool
        Whether the stopping rule was met before the cap.
    cap_hit : bool
    acceptance : ndarray, shape (walkers,)
    tau_history : list of (steps, max tau)
    n_reset : int
        Walkers re-seeded from the others during the (discarded) warm-up.
    independence_proposal : str
        Which independence proposal the main run used (``"Student-t"`` or ``"split slabs + Student-t"``).
    floor_coordinates : bool
        Whether the sampler worked in :class:`FloorCoordinates` (``chain`` is always in ``theta``).
    """

    chain: np.ndarray
    log_prob: np.ndarray
    tau: np.ndarray
    burn_in: int
    thin: int
    n_steps: int
    converged: bool
    cap_hit: bool
    acceptance: np.ndarray
    tau_history: list = field(default_factory=list)
    n_reset: int = 0
    independence_acceptance: float = 0.0
    independence_weight: float = 0.0
    independence_proposal: str = "Student-t"
    floor_coordinates: bool = False


class _InterruptsBetweenSteps:
    """Hold Ctrl-C and SIGTERM while emcee evaluates the walkers; act on them between steps.

    emcee's likelihood wrapper catches every exception, ``KeyboardInterrupt``
    included, and prints the walkers' parameters and a traceback before
    re-raising.  A signal that lands inside a likelihood call would put that
    dump on the user's terminal.  Here the signal is only recorded; after the
    step in progress (milliseconds) the handler that was installed before is
    called, so Ctrl-C still raises ``KeyboardInterrupt``, from this frame.
    Signals whose handler is not a Python function (ignored, default) and
    threads other than the main one are left as they are.
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self._previous = {}
        self._pending = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for signum in self._SIGNALS:
                handler = signal.getsignal(signum)
                if callable(handler):
                    self._previous[signum] = handler
                    signal.signal(signum, self._record)
        return self

    def _record(self, signum, frame):
        if self._pending is None:
            self._pending = (signum, frame)

    def check(self):
        """Run the handler the recorded signal had before (Ctrl-C's raises ``KeyboardInterrupt``)."""
        if self._pending is not None:
            signum, frame = self._pending
            self._pending = None
            self._previous[signum](signum, frame)

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}
        return False


def _advance(sampler, state, steps: int, interrupts: _InterruptsBetweenSteps):
    """``sampler.run_mcmc(state, steps)``, one step at a time so that a signal stops it between steps."""
    for state in sampler.sample(state, iterations=steps):
        interrupts.check()
    return state


#: the optimiser's objective outside the prior's support (nats above the start)
OUTSIDE_SUPPORT_NATS = 1e3


def _objective(fn, offset: float = 0.0):
    """``offset - log_prob`` and its central-difference gradient, from one vectorised call."""

    def f(z):
        d = len(z)
        h = 1e-5 * np.maximum(1.0, np.abs(z))
        pts = np.empty((2 * d + 1, d))
        pts[:] = z
        pts[1 : d + 1][np.arange(d), np.arange(d)] += h
        pts[d + 1 :][np.arange(d), np.arange(d)] -= h
        v = fn(pts)
        if not np.isfinite(v[0]):
            # outside the prior's support: a finite wall above the start, so that the line search's
            # interpolation shortens the step (from 1e300 it shrank to nothing and stopped at the start)
            return OUTSIDE_SUPPORT_NATS, np.zeros(d)
        grad = (v[1 : d + 1] - v[d + 1 :]) / (2 * h)
        grad = np.where(np.isfinite(grad), grad, 0.0)
        return offset - v[0], -grad

    return f


def find_map(log_prob, starts, bounds=None, maxiter: int = 500):
    """Maximise ``log_prob`` from each start; return ``(best_theta, best_value, all_results)``.

    L-BFGS-B with gradients from one vectorised batch of central differences.
    The objective is the log posterior's rise above its value at the start:
    L-BFGS-B stops when a step lowers ``f`` by less than ``2.2e-9 max(|f|, 1)``,
    and with ``|log p|`` ~ 1e4 (an angle in rad) that tolerance, 4e-5 nats, ended
    runs after one step, tens of nats below the mode.
    """
    results = []
    for x0 in starts:
        x0 = np.asarray(x0, dtype=float)
        lp0 = float(log_prob(x0[None, :])[0])
        if not np.isfinite(lp0):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = optimize.minimize(_objective(log_prob, lp0), x0, jac=True, method="L-BFGS-B", bounds=bounds,
                                    options={"maxiter": maxiter})
        results.append((lp0 - float(res.fun), res.x))
    if not results:
        raise RuntimeError("no finite starting point for the optimiser")
    results.sort(key=lambda r: -r[0])
    return results[0][1], results[0][0], results


def laplace_covariance(log_prob, theta, step: float = 1e-3) -> np.ndarray:
    """Inverse of the negative Hessian of ``log_prob`` at ``theta`` (finite differences, vectorised)."""
    d = len(theta)
    h = step * np.maximum(1.0, np.abs(theta))
    pts = [theta]
    for i in range(d):
        for j in range(i, d):
            for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                p = theta.copy()
                p[i] += si * h[i]
                p[j] += sj * h[j]
                pts.append(p)
    vals = log_prob(np.array(pts))
    with np.errstate(invalid="ignore", over="ignore"):
        return _covariance_from_hessian(vals, h, d)


def _covariance_from_hessian(vals, h, d):
    """Central-difference Hessian from :func:`laplace_covariance`'s points, inverted (diagonal fallback)."""
    H = np.zeros((d, d))
    k = 1
    for i in range(d):
        for j in range(i, d):
            fpp, fpm, fmp, fmm = vals[k : k + 4]
            k += 4
            H[i, j] = H[j, i] = (fpp - fpm - fmp + fmm) / (4 * h[i] * h[j])
    if not np.all(np.isfinite(H)):
        return np.diag(np.full(d, 1e-4))
    try:
        cov = np.linalg.inv(-H)
        np.linalg.cholesky(cov)
        return cov
    except np.linalg.LinAlgError:
        diag = -np.diag(H)
        diag = np.where(diag > 0, 1.0 / np.where(diag > 0, diag, 1.0), 1e-4)
        return np.diag(diag)


def initial_ball(log_prob, center, cov, n_walkers: int, rng: np.random.Generator, scale: float = 1.0):
    """Walker positions drawn from ``N(center, scale² cov)``, each with finite ``log_prob``."""
    out = []
    chol = np.linalg.cholesky(cov)
    tries = 0
    while len(out) < n_walkers and tries < 200:
        tries += 1
        z = center + scale * (rng.standard_normal((n_walkers, len(center))) @ chol.T)
        lp = log_prob(z)
        out.extend(z[np.isfinite(lp)])
        if tries > 5:
            scale *= 0.5
    if len(out) < n_walkers:
        out.extend(center + 1e-6 * rng.standard_normal((n_walkers - len(out), len(center))))
    return np.array(out[:n_walkers])


#: Longest warm-up, in stages of ``min(max_steps, WARMUP_STAGE_STEPS)`` steps (it usually ends after two).
MAX_WARMUP_STAGES = 8
WARMUP_STAGE_STEPS = 250


def _moves(proposal=None, weight: float = 0.0, floor=None):
    import emcee

    rest = 1.0 - weight if proposal is not None else 1.0
    moves = [(emcee.moves.DEMove(), 0.8 * rest), (emcee.moves.DESnookerMove(), 0.2 * rest)]
    if proposal is not None and weight > 0:
        moves.insert(0, (emcee.moves.MHMove(proposal), weight))
    if floor is not None:
        moves = [(m, w * (1.0 - FLOOR_WEIGHT)) for m, w in moves] + [(floor, FLOOR_WEIGHT)]
    return moves


@dataclass
class WarmUp:
    """Where the discarded warm-up left the ensemble: the state and the independence proposal to use.

    ``log_prob`` is the target the sampler works with (in :class:`FloorCoordinates` where the model has
    them, ``coords``; ``floor`` is then their split move); ``state`` is an ``emcee.State`` in those coordinates.
    """

    log_prob: object
    state: object
    coords: FloorCoordinates | None
    floor: object
    proposal: object
    weight: float
    accept: float
    n_reset: int
    #: the Student-t fitted to the last stage's ensemble (the next stage compares its own with it)
    proposal_fit: object = None
    #: ``(steps, walkers, D) -> (steps, walkers, k)``: the quantities whose R-hat the stopping rule checks
    #: (the model's ``reported_scalars``; ``None``: the coordinates and ``ln gamma - ln omega0``)
    reported: object = None


def warm_up(log_prob, p0, settings, seed: int) -> WarmUp:
    """The discarded warm-up of :func:`run_emcee`: stages until two agree on the posterior (see there).

    Walkers that start in a poorly identified corner (e.g. a high-frequency force knot standing in for
    tracking noise) can stay stranded; each stage re-seeds them from the others and fits the independence
    proposal to the ensemble.
    """
    import emcee

    n_walkers, ndim = p0.shape
    reported = log_prob.reported_scalars if hasattr(log_prob, "reported_scalars") else None
    # where the model has them, sample in coordinates that straighten the noise-floor ridge
    coords = log_prob.floor_coordinates() if hasattr(log_prob, "floor_coordinates") else None
    floor = None
    if coords is not None:
        log_prob = _InSamplingCoordinates(log_prob, coords)
        p0 = coords.to_sampling(p0)
        floor = coords.split_move(ndim)
    state = emcee.State(p0, random_state=np.random.RandomState(seed % (2**32)).get_state())
    warm = WarmUp(log_prob, state, coords, floor, None, 0.0, 0.0, 0, reported=reported)
    stage_steps = min(settings.max_steps, WARMUP_STAGE_STEPS)
    with _InterruptsBetweenSteps() as interrupts:
        for stage in range(MAX_WARMUP_STAGES):
            previous, fitted, n_stuck = _warm_up_stage(warm, stage, stage_steps, seed, interrupts)
            # the warm-up ends once the ensemble has settled: two stages that agree on the posterior's
            # location and spread (a slowly spreading ensemble would fit too narrow a proposal)
            if stage >= 1 and not n_stuck and previous.agrees_with(fitted):
                break
    return warm


def _warm_up_stage(warm: WarmUp, stage: int, stage_steps: int, seed: int, interrupts):
    """One warm-up stage, updating ``warm``; returns ``(previous fit, this fit, walkers re-seeded)``."""
    import emcee

    n_walkers, ndim = warm.state.coords.shape
    sampler = emcee.EnsembleSampler(n_walkers, ndim, warm.log_prob, moves=_moves(warm.proposal, warm.weight, warm.floor),
                                    vectorize=True)
    state = _advance(sampler, warm.state, stage_steps, interrupts)
    warm_chain = sampler.get_chain(discard=stage_steps // 2)
    moved = np.any(np.diff(warm_chain, axis=0) != 0, axis=2).mean(axis=0)
    stuck, _ = find_stuck_walkers(sampler.get_log_prob(discard=stage_steps // 2), moved)
    good = np.setdiff1d(np.arange(n_walkers), stuck)
    previous = warm.proposal_fit if stage else None
    fitted = StudentTProposal.from_chain(warm_chain, good)
    if len(stuck):
        donors = np.random.RandomState(seed % (2**32) + 1 + stage).choice(good, size=len(stuck))
        reseeded = state.coords.copy()
        reseeded[stuck] = reseeded[donors] + 1e-6 * np.random.RandomState(seed % (2**32) + 2 + stage).standard_normal((len(stuck), ndim))
        state = emcee.State(reseeded, random_state=state.random_state)
        warm.n_reset += len(stuck)
    rng_acc = np.random.RandomState(seed % (2**32) + 10 + stage)
    proposal, accept = fitted, expected_acceptance(fitted, warm.log_prob, state.coords[good], None, rng_acc)
    if warm.coords is not None:
        # the slabs where they fit the posterior better (the split's arm); either is a valid fixed kernel
        slabs = SplitSlabProposal.from_chain(warm_chain, warm.coords.sigma_index, good)
        accept_slabs = expected_acceptance(slabs, warm.log_prob, state.coords[good], None, rng_acc)
        if accept_slabs > accept:
            proposal, accept = slabs, accept_slabs
    warm.state, warm.proposal, warm.accept, warm.proposal_fit = state, proposal, accept, fitted
    warm.weight = independence_weight(accept)
    return previous, fitted, len(stuck)


def run_emcee(
    log_prob, p0, settings, seed: int, progress: bool = True, label: str = "vida fit", rhat_target: float = 1.01
) -> SamplerRun:
    """Sample until the kept draws reach R-hat ≤ ``rhat_target`` and the ESS target (:func:`sample`), or the cap.

    :func:`warm_up`, then :func:`sample`.  A discarded warm-up in stages of
    ``min(max_steps, WARMUP_STAGE_STEPS)`` steps (differential evolution
    first, then the mixture) re-seeds stranded walkers and refits the
    :class:`StudentTProposal` to the ensemble until two stages agree (at most
    :data:`MAX_WARMUP_STAGES`); the main run then mixes its independence
    proposals (:func:`independence_weight` of their measured acceptance) with
    ``DEMove`` and ``DESnookerMove``.

    Parameters
    ----------
    log_prob : callable
        Vectorised log posterior, ``(W, D) -> (W,)``.
    p0 : ndarray, shape (W, D)
        Initial walker positions.
    settings : SamplerSettings
        ``min_steps``, ``max_steps``, ``check_every``, ``tau_multiple``, ``tau_rtol``, ``ess_target``.
    seed : int
        Seed for emcee's random state (reproducible runs).
    rhat_target : float
        The R-hat (ArviZ's, walkers as chains) every reported parameter must
        reach (see :func:`_converged`).
    """
    return sample(warm_up(log_prob, p0, settings, seed), settings, progress, label, rhat_target)


def sample(warm: WarmUp, settings, progress: bool = False, label: str = "vida fit", rhat_target: float = 1.01) -> SamplerRun:
    """The main run from a :func:`warm_up`, in chunks of ``check_every`` steps until :func:`_converged` or the cap.

    The rule aims at the targets rather than far past them: after each chunk the draws that
    :func:`vida_bayes.fit.run.posterior_draws` would keep are checked, and the run stops as soon as
    every reported parameter's R-hat ≤ ``rhat_target`` and every coordinate's bulk ESS ≥
    ``ESS_MARGIN * settings.ess_target`` (after ``min_steps``, with the chain ≥ ``tau_multiple`` τ and
    τ stable).  With walkers as
    chains R-hat ≤ 1.01 is the harder of the two: its scatter is about ``1 / (2 ESS per half-walker)``,
    so 24 walkers need a total bulk ESS near 2,000 for it, far above the ESS target of 400.
    """
    import emcee

    n_walkers, ndim = warm.state.coords.shape
    to_theta = warm.coords.from_sampling if warm.coords is not None else np.asarray
    sampler = emcee.EnsembleSampler(n_walkers, ndim, warm.log_prob, moves=_moves(warm.proposal, warm.weight, warm.floor),
                                    vectorize=True)
    bar = _progress_bar(settings, label) if progress else None
    history, tau_prev, converged, n, state = [], None, False, 0, warm.state
    tau = np.full(ndim, np.nan)
    with _InterruptsBetweenSteps() as interrupts:
        try:
            while n < settings.max_steps:
                chunk = min(settings.check_every, settings.max_steps - n)
                state = _advance(sampler, state, chunk, interrupts)
                n += chunk
                # estimate tau on the chain after its first quarter (start-up transient)
                tau = _autocorr_time(to_theta(sampler.get_chain(discard=n // 4)))
                tmax = float(np.nanmax(tau)) if np.all(np.isfinite(tau)) else np.inf
                history.append((n, tmax))
                if bar is not None:
                    bar.update(chunk)
                    bar.set_postfix(tau=f"{tmax:.0f}", need=f"{settings.tau_multiple * tmax:.0f}")
                if _converged(sampler, to_theta, n, tau, tmax, tau_prev, settings, rhat_target, bar, warm.reported):
                    converged = True
                    break
                tau_prev = tmax
        finally:
            if bar is not None:
                bar.close()
    return _sampler_run(sampler, to_theta, warm, tau, n, converged, history)


def _progress_bar(settings, label):
    """A bar on a terminal, a line every tenth or 30 s in a log (:mod:`vida_bayes._progress`)."""
    return progress_bar(total=settings.max_steps, desc=label, unit="step")


#: the rule's bulk ESS is ``ESS_MARGIN`` times ``SamplerSettings.ess_target``: the checked draws are the
#: reported ones, and the margin covers quantities the summary derives from several coordinates (a
#: phenomenon's, the sandwich map's linear mix) and the estimator's own scatter between checks
ESS_MARGIN = 1.25


def _converged(sampler, to_theta, n, tau, tmax, tau_prev, settings, rhat_target, bar, reported=None) -> bool:
    """The stopping rule: long enough, ``tau`` stable, then R-hat and bulk ESS of the draws that are kept.

    The draws are those :func:`vida_bayes.fit.run.posterior_draws` keeps (burn-in and thinning of
    :func:`burn_and_thin`, the good walkers).  The R-hat of each ``reported(draws)`` quantity (the
    summary's parameters as it computes them; ``None``: every coordinate and ``ln gamma - ln omega0``)
    must be at most ``rhat_target``, and the bulk ESS of every coordinate and of ``ln zeta`` (``ln gamma -
    ln omega0``) at least ``ESS_MARGIN * settings.ess_target`` (bulk ESS is rank-normalised: the same
    for any monotone transform, so the coordinates stand for the summary's parameters).
    """
    # stability of the largest tau, which sets the length (per-coordinate estimates of a
    # short tau fluctuate by more than 5 % at any length)
    stable = tau_prev is not None and abs(tmax - tau_prev) <= settings.tau_rtol * tmax
    if not (n >= settings.min_steps and np.isfinite(tmax) and n >= settings.tau_multiple * tmax and stable):
        return False
    burn, thin = burn_and_thin(tau, n)
    post = to_theta(sampler.get_chain(discard=burn))
    moved = np.any(post[1:] != post[:-1], axis=2).mean(axis=0)
    stuck, _ = find_stuck_walkers(sampler.get_log_prob(discard=burn), moved)
    keep = np.setdiff1d(np.arange(post.shape[1]), stuck)
    draws = post[::thin, keep]
    draws = np.concatenate([draws, draws[..., 1:2] - draws[..., 0:1]], axis=2)
    rhat = _max_rhat(draws if reported is None else reported(draws[..., :-1]), stop_above=rhat_target)
    if bar is not None:
        bar.set_postfix(tau=f"{tmax:.0f}", rhat=f"{rhat:.3f}")
    return rhat <= rhat_target and _min_ess(draws, stop_below=ESS_MARGIN * settings.ess_target) >= ESS_MARGIN * settings.ess_target


def burn_and_thin(tau, n: int) -> tuple[int, int]:
    """Burn-in ``min(max(3 tau_max, n/10), n/2)`` and thinning ``max(1, tau_min/2)`` of an ``n``-step chain."""
    finite = np.all(np.isfinite(tau))
    tmax = float(np.nanmax(tau)) if finite else n / 10.0
    tmin = float(np.nanmin(tau)) if finite else 1.0
    return int(min(max(3 * tmax, n // 10), n // 2)), max(1, int(tmin / 2))


def _sampler_run(sampler, to_theta, warm: WarmUp, tau, n: int, converged: bool, history) -> SamplerRun:
    """The :class:`SamplerRun` of a finished main run: burn-in and thinning from ``tau``."""
    chain = to_theta(sampler.get_chain())
    lp = sampler.get_log_prob()
    burn, thin = burn_and_thin(tau, n)
    moved = np.any(chain[burn + 1 :] != chain[burn:-1], axis=2)
    acceptance = moved.mean(axis=0) if moved.size else np.zeros(chain.shape[1])
    return SamplerRun(
        chain=chain, log_prob=lp, tau=tau, burn_in=burn, thin=thin, n_steps=n, converged=converged,
        cap_hit=not converged, acceptance=acceptance, tau_history=history, n_reset=warm.n_reset,
        independence_acceptance=warm.accept, independence_weight=warm.weight,
        independence_proposal="split slabs + Student-t" if isinstance(warm.proposal, SplitSlabProposal) else "Student-t",
        floor_coordinates=warm.coords is not None,
    )


def _max_rhat(chain, stop_above: float = np.inf) -> float:
    """Largest ArviZ R-hat over coordinates, walkers as chains; ``chain`` is (steps, walkers, d).

    Stops at the first coordinate above ``stop_above`` (the stopping rule needs no more).
    """
    import arviz as az

    worst = -np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(chain.shape[2]):
            value = float(az.rhat(np.swapaxes(chain[:, :, i], 0, 1)))
            worst = value if not value <= worst else worst  # nan (a coordinate that never moved) wins
            if not worst <= stop_above:
                break
    return worst if chain.shape[2] else np.inf


def _min_ess(chain, stop_below: float = -np.inf) -> float:
    """Smallest ArviZ bulk ESS over coordinates, walkers as chains (stops at the first below ``stop_below``)."""
    import arviz as az

    worst = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(chain.shape[2]):
            value = float(az.ess(np.swapaxes(chain[:, :, i], 0, 1), method="bulk"))
            worst = value if not value >= worst else worst  # nan wins
            if not worst >= stop_below:
                break
    return worst


def _autocorr_time(chain, c: float = 5.0) -> np.ndarray:
    """Integrated autocorrelation time per coordinate (steps), shape (D,).

    emcee's estimator (``emcee.autocorr.integrated_time`` with ``c = 5``: the
    normalised autocorrelation averaged over walkers, Sokal's automatic window)
    computed for all walkers and coordinates in one FFT; walkers that never
    moved are left out of the average.  ``nan`` where it cannot be estimated.
    """
    steps = chain.shape[0]
    if steps < 4:
        return np.full(chain.shape[-1], np.nan)
    x = chain - chain.mean(axis=0)
    nfft = 1 << int(np.ceil(np.log2(2 * steps)))
    spec = np.fft.rfft(x, n=nfft, axis=0)
    acf = np.fft.irfft(spec.real**2 + spec.imag**2, n=nfft, axis=0)[:steps]
    var = acf[0]
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        acf = np.where(var > 0, acf / np.where(var > 0, var, 1.0), np.nan)
        f = np.nanmean(acf, axis=1) if np.any(var > 0) else np.full(acf.shape[::2], np.nan)
    taus = 2.0 * np.cumsum(f, axis=0) - 1.0
    ok = np.arange(steps)[:, None] >= c * taus
    window = np.where(ok.any(axis=0), ok.argmax(axis=0), steps - 1)
    return taus[window, np.arange(taus.shape[1])]


def find_stuck_walkers(log_prob_post, acceptance, min_gap: float = 3.0):
    """Indices of walkers that did not mix with the rest.

    A walker is stuck when its mean log-probability after burn-in is more than
    ``max(min_gap, 4 × robust spread of the walkers' means)`` nats below the
    median walker's (it sits in a worse mode, e.g. the ``gamma -> 0`` optimum),
    or when its acceptance fraction is below a fifth of the median.

    Parameters
    ----------
    log_prob_post : ndarray, shape (steps, walkers)
        Log-probability after burn-in.
    acceptance : ndarray, shape (walkers,)
    """
    means = log_prob_post.mean(axis=0)
    med = np.median(means)
    mad = 1.4826 * np.median(np.abs(means - med))
    gap = max(min_gap, 4.0 * mad)
    low_lp = means < med - gap
    low_acc = acceptance < 0.2 * np.median(acceptance)
    return np.nonzero(low_lp | low_acc)[0], {"median_mean_lp": float(med), "gap": float(gap)}
