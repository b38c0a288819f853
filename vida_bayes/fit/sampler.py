"""Finding the mode and sampling the posterior with emcee.

* :func:`find_map` — several L-BFGS-B starts (the paper's estimates and
  perturbations of them), keeping the best: the Whittle surface has spurious
  optima at ``gamma -> 0`` (DESIGN.md) that a single start can fall into.
* :func:`run_emcee` — an ``EnsembleSampler`` with differential-evolution moves
  (``DEMove`` 0.8, ``DESnookerMove`` 0.2; about 4× the effective samples of the
  default stretch move on this problem), walkers started in the Laplace
  ellipse around the mode, run in chunks until the integrated autocorrelation
  time is stable and the chain is ``tau_multiple`` times longer than it, up
  to a cap.  Burn-in and thinning come from ``tau``.
* :func:`find_stuck_walkers` — walkers whose mean log-probability stays far
  below the others' or that hardly ever move are reported and left out.
"""
from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize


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


def _scalar(fn):
    def f(z):
        v = fn(z[None, :])[0]
        return -v if np.isfinite(v) else 1e300

    return f


def find_map(log_prob, starts, bounds=None, maxiter: int = 400):
    """Maximise ``log_prob`` from each start; return ``(best_theta, best_value, all_results)``."""
    results = []
    f = _scalar(log_prob)
    for x0 in starts:
        x0 = np.asarray(x0, dtype=float)
        if not np.isfinite(log_prob(x0[None, :])[0]):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = optimize.minimize(f, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": maxiter})
            # a derivative-free polish: L-BFGS-B with numerical gradients can stop early on ridges
            res2 = optimize.minimize(f, res.x, method="Powell", options={"maxiter": 2000, "xtol": 1e-4, "ftol": 1e-8})
        x = res2.x if res2.fun <= res.fun else res.x
        results.append((float(-min(res.fun, res2.fun)), x))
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


def run_emcee(log_prob, p0, settings, seed: int, progress: bool = True, label: str = "vida fit") -> SamplerRun:
    """Sample until the autocorrelation time is stable and the chain ≥ ``tau_multiple`` τ, or the cap.

    Parameters
    ----------
    log_prob : callable
        Vectorised log posterior, ``(W, D) -> (W,)``.
    p0 : ndarray, shape (W, D)
        Initial walker positions.
    settings : SamplerSettings
        ``min_steps``, ``max_steps``, ``check_every``, ``tau_multiple``, ``tau_rtol``.
    seed : int
        Seed for emcee's random state (reproducible runs).
    """
    import emcee

    n_walkers, ndim = p0.shape
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    sampler = emcee.EnsembleSampler(n_walkers, ndim, log_prob, moves=moves, vectorize=True)
    state = emcee.State(p0, random_state=np.random.RandomState(seed % (2**32)).get_state())
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=settings.max_steps, desc=label, unit="step", file=sys.stderr, leave=False, dynamic_ncols=True)
    history = []
    tau_prev = None
    converged = False
    n = 0
    tau = np.full(ndim, np.nan)
    try:
        while n < settings.max_steps:
            chunk = min(settings.check_every, settings.max_steps - n)
            state = sampler.run_mcmc(state, chunk, progress=False)
            n += chunk
            if bar is not None:
                bar.update(chunk)
            # estimate tau on the chain after its first quarter (start-up transient)
            chain = sampler.get_chain(discard=n // 4)
            tau = _autocorr_time(chain)
            tmax = float(np.nanmax(tau)) if np.all(np.isfinite(tau)) else np.inf
            history.append((n, tmax))
            if bar is not None:
                bar.set_postfix(tau=f"{tmax:.0f}", need=f"{settings.tau_multiple * tmax:.0f}")
            stable = tau_prev is not None and np.all(np.abs(tau - tau_prev) <= settings.tau_rtol * tau)
            if n >= settings.min_steps and np.isfinite(tmax) and n >= settings.tau_multiple * tmax and stable:
                converged = True
                break
            tau_prev = tau
    finally:
        if bar is not None:
            bar.close()
    chain = sampler.get_chain()
    lp = sampler.get_log_prob()
    tmax = float(np.nanmax(tau)) if np.all(np.isfinite(tau)) else n / 10.0
    tmin = float(np.nanmin(tau)) if np.all(np.isfinite(tau)) else 1.0
    burn = int(min(max(3 * tmax, n // 10), n // 2))
    thin = max(1, int(tmin / 2))
    moved = np.any(chain[burn + 1 :] != chain[burn:-1], axis=2)
    acceptance = moved.mean(axis=0) if moved.size else np.zeros(n_walkers)
    return SamplerRun(
        chain=chain,
        log_prob=lp,
        tau=tau,
        burn_in=burn,
        thin=thin,
        n_steps=n,
        converged=converged,
        cap_hit=not converged,
        acceptance=acceptance,
        tau_history=history,
    )


def _autocorr_time(chain) -> np.ndarray:
    """Integrated autocorrelation time per coordinate (emcee's estimator, averaged over walkers)."""
    import emcee

    try:
        return emcee.autocorr.integrated_time(chain, c=5, tol=0, quiet=True)
    except Exception:  # too short a chain: report unknown
        return np.full(chain.shape[-1], np.nan)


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
