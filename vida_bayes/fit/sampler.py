"""Finding the mode and sampling the posterior with emcee.

* :func:`find_map` — several L-BFGS-B starts (the paper's estimates and
  perturbations of them), keeping the best: the Whittle surface has spurious
  optima at ``gamma -> 0`` that a single start can fall into.
* :func:`run_emcee` — an ``EnsembleSampler`` started in the Laplace ellipse
  around the mode.  An adaptive, discarded warm-up fits a
  :class:`StudentTProposal` to the ensemble (in floor coordinates also a
  :class:`SplitSlabProposal`, kept where it is accepted more); the main run mixes its
  independence Metropolis–Hastings proposals (as many as their measured
  acceptance justifies, :func:`independence_weight`) with differential-evolution
  moves (``DEMove``, ``DESnookerMove``; DE alone gave τ of 40–50 steps on 11
  parameters, the mixture 5–15).  It runs in chunks until the integrated
  autocorrelation time is stable and the chain is ``tau_multiple`` times
  longer than it (and R-hat ≤ 1.01), up to a cap.  Burn-in and thinning come
  from ``tau``.  Where the model offers :class:`FloorCoordinates` it samples
  in them (a straight line where the noise floor's split is an L in ``theta``)
  and returns the chain in ``theta``.
* :func:`find_stuck_walkers` — walkers whose mean log-probability stays far
  below the others' or that hardly ever move are reported and left out.
"""
from __future__ import annotations

import signal
import sys
import threading
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy.special import gammaln, logsumexp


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


class StudentTProposal:
    """Independence Metropolis–Hastings proposal: a multivariate Student-t fitted to the posterior.

    Proposals ``x' ~ t_nu(mean, S)`` do not depend on the walker's position,
    so where the posterior is close to its Gaussian approximation (the usual
    case for a well-identified oscillator) a walker jumps across the whole
    posterior in one accepted step and the autocorrelation time falls to a
    few steps.  Heavy tails (``nu = 5``) and a scale ``scale ×`` the
    posterior's keep ``posterior / proposal`` bounded, which keeps the
    chain uniformly ergodic; where the posterior is not Gaussian proposals are
    simply rejected and the ensemble's differential-evolution moves carry on.
    The proposal is fitted during the discarded warm-up and then fixed, so the
    chain stays a Markov chain with the posterior as its stationary law.

    Parameters
    ----------
    mean : ndarray, shape (D,)
    cov : ndarray, shape (D, D)
        Posterior mean and covariance (from the warm-up ensemble).
    nu : float
        Degrees of freedom.
    scale : float
        Proposal standard deviations relative to the posterior's.
    """

    def __init__(self, mean, cov, nu: float = 5.0, scale: float = 1.25):
        self.mean = np.asarray(mean, dtype=float)
        self.nu = float(nu)
        self.scale = float(scale)
        d = len(self.mean)
        shape = np.asarray(cov, dtype=float) * scale**2 * (nu - 2.0) / nu  # t covariance = scale² cov
        jitter = 1e-12 * max(float(np.trace(shape)) / d, 1e-300)
        for _ in range(8):
            try:
                self.chol = np.linalg.cholesky(shape + jitter * np.eye(d))
                break
            except np.linalg.LinAlgError:
                jitter *= 100.0
        else:
            self.chol = np.diag(np.sqrt(np.maximum(np.diag(shape), 1e-12)))
        self._inv_chol = np.linalg.inv(self.chol)

    def log_density(self, x) -> np.ndarray:
        """``ln q(x)`` up to a constant, for ``x`` of shape (W, D)."""
        z = (np.asarray(x) - self.mean) @ self._inv_chol.T
        return -0.5 * (self.nu + len(self.mean)) * np.log1p(np.einsum("ij,ij->i", z, z) / self.nu)

    def __call__(self, coords, random):
        """emcee ``MHMove`` proposal: ``(proposed, ln q(old) - ln q(new))``."""
        n, d = coords.shape
        g = random.standard_normal((n, d)) @ self.chol.T
        w = np.sqrt(self.nu / random.chisquare(self.nu, n))
        proposed = self.mean + g * w[:, None]
        return proposed, self.log_density(coords) - self.log_density(proposed)

    def sd(self) -> np.ndarray:
        """Standard deviations of the posterior the proposal was fitted to."""
        return np.sqrt(np.sum(self.chol**2, axis=1) * self.nu / (self.nu - 2.0)) / self.scale

    def agrees_with(self, other: "StudentTProposal", sd_rtol: float = 0.25, mean_tol: float = 0.3) -> bool:
        """Whether two fits describe the same posterior (each sd within ``sd_rtol``, means within ``mean_tol`` sd)."""
        sd_a, sd_b = self.sd(), other.sd()
        return bool(np.all(np.abs(np.log(sd_b / sd_a)) <= np.log1p(sd_rtol))
                    and np.all(np.abs(other.mean - self.mean) <= mean_tol * sd_a))

    @classmethod
    def from_chain(cls, chain, walkers=None, **kwargs) -> "StudentTProposal":
        """Fit to the draws of ``chain`` (steps, walkers, D), optionally only some walkers."""
        if walkers is not None:
            chain = chain[:, walkers]
        flat = chain.reshape(-1, chain.shape[-1])
        return cls(flat.mean(axis=0), np.cov(flat, rowvar=False), **kwargs)


class SplitSlabProposal:
    """Independence proposal for sampling in :class:`FloorCoordinates`: slabs along the noise-floor split.

    ``q(l, rest) = (1 - defensive) h(l) N(rest | mu(l), s² Σ) + defensive t(l, rest)``:

    * ``h``: a histogram of the warm-up's split ``l = ln(A/B)`` over ``bins``
      equal bins from ``0.1 R`` below its smallest value to ``extension R``
      above its largest (``R`` their range), a share ``flat`` of it spread
      evenly.  The extension is on the arm's side: there the noise lies far
      below the floor, the likelihood no longer depends on it, and the
      posterior follows the noise's log-uniform prior out towards its bound,
      further than a short warm-up reaches.
    * ``mu(l)``: the mean of the other coordinates among the warm-up draws in
      ``l``'s bin (bins with fewer than ``min_count`` draws take the nearest
      filled bin's: beyond the warm-up's reach the arm's conditional is its
      noise-free limit); ``Σ`` the pooled within-bin covariance, ``s = scale``.
    * ``t``: :class:`StudentTProposal` fitted to the same draws, which keeps
      ``posterior / proposal`` bounded in every direction.

    One ellipsoid cannot follow the split's marginal, which is skewed with a
    long flat arm, nor the other coordinates' shift along it; the slabs do,
    which raises the independence acceptance and shortens the autocorrelation
    time of ``σ_noise`` (the fit benchmark, ``reports/bench_fit_fit.md``).

    Parameters
    ----------
    draws : ndarray, shape (S, D)
        Warm-up draws in the sampling coordinates.
    split_index : int
        Column of ``l``.
    """

    def __init__(self, draws, split_index: int, bins: int = 12, flat: float = 0.2, extension: float = 0.5,
                 defensive: float = 0.2, scale: float = 1.1, min_count: int = 20):
        x = np.asarray(draws, dtype=float)
        self.index = int(split_index)
        self.defensive = float(defensive)
        self.t = StudentTProposal(x.mean(axis=0), np.cov(x, rowvar=False))
        split = x[:, self.index]
        rest = np.delete(x, self.index, axis=1)
        lo, hi = float(split.min()), float(split.max())
        span = max(hi - lo, 1e-6)
        self.edges = np.linspace(lo - 0.1 * span, hi + extension * span, bins + 1)
        self.width = self.edges[1] - self.edges[0]
        k = self._bin(split)
        counts = np.bincount(k, minlength=bins).astype(float)
        self.p_bin = (1.0 - flat) * counts / counts.sum() + flat / bins
        filled = np.flatnonzero(counts >= min_count)
        if len(filled) == 0:
            filled = np.array([int(np.argmax(counts))])
        own = np.array([filled[np.argmin(np.abs(filled - b))] for b in range(bins)])
        self.mu = np.array([rest[k == own[b]].mean(axis=0) for b in range(bins)])
        cov = np.cov(rest - self.mu[k], rowvar=False) * scale**2
        cov += 1e-12 * max(float(np.trace(cov)) / len(cov), 1e-300) * np.eye(len(cov))
        self.chol = np.linalg.cholesky(cov)
        self._inv_chol = np.linalg.inv(self.chol)
        d = x.shape[1]
        nu = self.t.nu
        self._t_norm = (gammaln((nu + d) / 2) - gammaln(nu / 2) - 0.5 * d * np.log(nu * np.pi)
                        - float(np.sum(np.log(np.diag(self.t.chol)))))
        g_norm = -0.5 * (d - 1) * np.log(2 * np.pi) - float(np.sum(np.log(np.diag(self.chol))))
        # the mixture's weights folded into the constants: ln((1 - defensive) h_k) + ln N's, ln(defensive) + ln t's
        self._log_h = np.log1p(-self.defensive) + np.log(self.p_bin / self.width) + g_norm
        self._t_norm += np.log(self.defensive)
        self._rest = np.delete(np.arange(d), self.index)
        self._cdf = np.cumsum(self.p_bin) / self.p_bin.sum()
        self._memo = ()

    @classmethod
    def from_chain(cls, chain, split_index: int, walkers=None, **kwargs) -> "SplitSlabProposal":
        """Fit to the draws of ``chain`` (steps, walkers, D), optionally only some walkers."""
        if walkers is not None:
            chain = chain[:, walkers]
        return cls(chain.reshape(-1, chain.shape[-1]), split_index, **kwargs)

    def _bin(self, split):
        return np.searchsorted(self.edges[1:-1], split)  # 0 .. bins-1, the end bins open

    def _log_parts(self, x):
        """``(ln (1 - defensive) h N, ln defensive t)`` at ``x`` (W, D)."""
        x = np.asarray(x, dtype=float)
        split = x[:, self.index]
        k = self._bin(split)
        z = (x[:, self._rest] - self.mu[k]) @ self._inv_chol.T
        slab = self._log_h[k] - 0.5 * np.einsum("ij,ij->i", z, z)
        slab[(split < self.edges[0]) | (split > self.edges[-1])] = -np.inf
        return slab, self.t.log_density(x) + self._t_norm

    def log_density(self, x) -> np.ndarray:
        """``ln q(x)`` (normalised), for ``x`` of shape (W, D)."""
        return np.logaddexp(*self._log_parts(x))

    def _log_density_memo(self, x):
        """:meth:`log_density`, reusing the values of the last call's rows that ``x`` repeats exactly
        (an MH step's walkers are where the last one left them: at its proposals or its starts)."""
        out = np.empty(len(x))
        todo = np.ones(len(x), dtype=bool)
        for rows, values in self._memo:
            if rows.shape == x.shape:
                hit = todo & np.all(x == rows, axis=1)
                out[hit] = values[hit]
                todo &= ~hit
        if todo.any():
            out[todo] = self.log_density(x[todo])
        return out

    def __call__(self, coords, random):
        """emcee ``MHMove`` proposal: ``(proposed, ln q(old) - ln q(new))``."""
        n, d = coords.shape
        k = np.minimum(np.searchsorted(self._cdf, random.uniform(size=n)), len(self.p_bin) - 1)
        proposed = np.empty((n, d))
        proposed[:, self.index] = self.edges[k] + self.width * random.uniform(size=n)
        proposed[:, self._rest] = self.mu[k] + random.standard_normal((n, d - 1)) @ self.chol.T
        heavy = random.uniform(size=n) < self.defensive
        if heavy.any():
            m = int(heavy.sum())
            g = random.standard_normal((m, d)) @ self.t.chol.T
            proposed[heavy] = self.t.mean + g * np.sqrt(self.t.nu / random.chisquare(self.t.nu, m))[:, None]
        log_old, log_new = self._log_density_memo(coords), self.log_density(proposed)
        self._memo = ((proposed.copy(), log_new), (np.array(coords, dtype=float), log_old))
        return proposed, log_old - log_new


class FloorCoordinates:
    """Sampling coordinates that straighten the ridge where the high-frequency floor is split.

    Above the resonance the observed spectrum is a flat floor that either white
    tracking noise (``B = 2 T sigma_noise²``) or a force spectrum rising as
    ``f⁴`` through ``|H|²`` (``A = a(omega0, gamma) e^{k_top}``, aliases
    included) can explain.  With a log-uniform prior on the noise this makes
    an L-shaped ridge in ``(ln sigma_noise, k_top)``: walkers in its far arm
    (the noise well below the floor, the top knot carrying it) are reached and
    left only through its corner.  Measured on a white-force record (f0
    1.2 Hz, sigma_noise 0.05 px, generic card) the arm holds 17 % of the
    posterior and reaches the prior's bound; differential evolution alone left
    walkers unmoved for 300-480 steps there.

    The sampler therefore works in ``z``: ``theta`` with ``ln sigma_noise``
    replaced by the split ``l = ln(A / B)`` and ``k_top`` by the floor's level
    ``ln F = ln(A + B)``, in which the L is a straight line along ``l`` at
    fixed ``ln F``.  ``a`` depends only on coordinates the map leaves alone,
    so the Jacobian of ``(k_top, ln sigma_noise) -> (ln F, l)`` is the
    constant ``det [[rho, 2(1 - rho)], [1, -2]] = -2`` (``rho = A / F``): the
    target density is the same function in ``z`` and no correction enters.

    Parameters
    ----------
    log_force_coefficient : callable
        ``theta (W, D) -> ln a (W,)``; must not depend on the two coordinates mapped.
    sigma_index, knot_index : int
        Columns of ``ln sigma_noise`` and of the top knot.
    dt : float
        Sampling period (s).
    """

    def __init__(self, log_force_coefficient, sigma_index: int, knot_index: int, dt: float):
        self.log_force_coefficient = log_force_coefficient
        self.sigma_index = int(sigma_index)
        self.knot_index = int(knot_index)
        self.log_2dt = float(np.log(2.0 * dt))

    def to_sampling(self, theta) -> np.ndarray:
        """``z`` from ``theta`` (..., D)."""
        theta = np.asarray(theta, dtype=float)
        flat = theta.reshape(-1, theta.shape[-1])
        log_a = self.log_force_coefficient(flat) + flat[:, self.knot_index]
        log_b = self.log_2dt + 2.0 * flat[:, self.sigma_index]
        z = flat.copy()
        z[:, self.sigma_index] = log_a - log_b
        z[:, self.knot_index] = np.logaddexp(log_a, log_b)
        return z.reshape(theta.shape)

    def from_sampling(self, z) -> np.ndarray:
        """``theta`` from ``z`` (..., D) (inverse of :meth:`to_sampling`)."""
        z = np.asarray(z, dtype=float)
        flat = z.reshape(-1, z.shape[-1])
        split, log_f = flat[:, self.sigma_index], flat[:, self.knot_index]
        theta = flat.copy()
        # ln A = ln F + ln rho, ln rho = -ln(1 + e^{-l});  ln B = ln F + ln(1 - rho) = ln F - ln(1 + e^{l})
        theta[:, self.knot_index] = log_f - np.logaddexp(0.0, -split) - self.log_force_coefficient(flat)
        theta[:, self.sigma_index] = 0.5 * (log_f - np.logaddexp(0.0, split) - self.log_2dt)
        return theta.reshape(z.shape)

    def split_move(self, ndim: int, step: float = 2.0):
        """A Gaussian random walk of the split alone (``emcee.moves.GaussianMove``), level kept."""
        import emcee

        cov = np.zeros(ndim)
        cov[self.sigma_index] = step**2
        return emcee.moves.GaussianMove(cov)


class _InSamplingCoordinates:
    """``log_prob`` evaluated at ``coords.from_sampling(z)`` (the Jacobian is constant)."""

    def __init__(self, log_prob, coords):
        self.log_prob, self.coords = log_prob, coords

    def __call__(self, z):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            theta = self.coords.from_sampling(z)
        return self.log_prob(theta)


#: Share of the steps given to the split's random walk (:meth:`FloorCoordinates.split_move`) where the model has
#: them. On the fit benchmark's record (7 seeds, under load) 0.2 gave a median 300 ESS/s, 0.1 about 180 (3 seeds)
#: and 0.3 no better.
FLOOR_WEIGHT = 0.2


def expected_acceptance(proposal, log_prob, coords, log_probs, rng, per_walker: int = 4) -> float:
    """Acceptance rate of independence proposals from walkers at ``coords``: ``E min(1, r)``.

    With ``coords`` roughly posterior draws this is the stationary acceptance
    rate of the independence sampler, which decides how much of the main run
    is given to it (:func:`independence_weight`).
    """
    if log_probs is None:
        log_probs = log_prob(coords)
    x = np.repeat(coords, per_walker, axis=0)
    lp_x = np.repeat(log_probs, per_walker)
    y, log_ratio = proposal(x, rng)
    with np.errstate(invalid="ignore", over="ignore"):
        r = log_prob(y) - lp_x + log_ratio
    r = np.where(np.isfinite(r), r, -np.inf)
    return float(np.mean(np.exp(np.minimum(r, 0.0))))


def independence_weight(acceptance: float) -> float:
    """Share of independence moves for a measured acceptance rate.

    An accepted independence proposal decorrelates a walker at once, while
    differential evolution needs tens of steps (τ ≈ 40 on 11 parameters), so
    the independence move pays off down to a few per cent acceptance; DE keeps
    at least 30 % of the steps for what the Student-t misses.
    """
    if acceptance >= 0.15:
        return 0.7
    if acceptance >= 0.04:
        return 0.4
    return 0.0


#: Whether a warm-up in floor coordinates also fits a :class:`SplitSlabProposal` and keeps it where its
#: expected acceptance is higher than the Student-t's.
SPLIT_SLABS = True

#: Longest warm-up, in stages of ``min(check_every, WARMUP_STAGE_STEPS)`` steps (it usually ends after two).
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


def run_emcee(
    log_prob, p0, settings, seed: int, progress: bool = True, label: str = "vida fit", rhat_target: float = 1.01
) -> SamplerRun:
    """Sample until the autocorrelation time is stable and the chain ≥ ``tau_multiple`` τ, or the cap.

    A discarded warm-up in stages of ``min(check_every, WARMUP_STAGE_STEPS)``
    steps (differential evolution first, then the mixture) re-seeds stranded
    walkers and refits the :class:`StudentTProposal` to the ensemble until two
    stages agree (at most :data:`MAX_WARMUP_STAGES`); the main run then mixes
    its independence proposals (:func:`independence_weight` of their measured
    acceptance) with ``DEMove`` and ``DESnookerMove``.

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
    rhat_target : float
        Also require the rank-normalised split R-hat (ArviZ, walkers as chains)
        of the first three coordinates (``omega0``, ``gamma``, ``sigma_noise``)
        to be at most this.
    """
    import emcee

    n_walkers, ndim = p0.shape
    # where the model has them, sample in coordinates that straighten the noise-floor ridge
    coords = log_prob.floor_coordinates() if hasattr(log_prob, "floor_coordinates") else None
    floor = None
    if coords is not None:
        log_prob = _InSamplingCoordinates(log_prob, coords)
        p0 = coords.to_sampling(p0)
        floor = coords.split_move(ndim)
    to_theta = coords.from_sampling if coords is not None else np.asarray
    state = emcee.State(p0, random_state=np.random.RandomState(seed % (2**32)).get_state())
    with _InterruptsBetweenSteps() as interrupts:
        # warm-up, discarded: walkers that start in a poorly identified corner (e.g. a high-frequency
        # force knot standing in for tracking noise) can stay stranded; re-seed them from the others
        n_reset = 0
        proposal, fitted, weight, accept = None, None, 0.0, 0.0
        stage_steps = min(settings.check_every, WARMUP_STAGE_STEPS)
        for stage in range(MAX_WARMUP_STAGES):
            sampler = emcee.EnsembleSampler(n_walkers, ndim, log_prob, moves=_moves(proposal, weight, floor), vectorize=True)
            state = _advance(sampler, state, stage_steps, interrupts)
            warm_chain = sampler.get_chain(discard=stage_steps // 2)
            warm = sampler.get_log_prob(discard=stage_steps // 2)
            moved = np.any(np.diff(warm_chain, axis=0) != 0, axis=2).mean(axis=0)
            stuck, _ = find_stuck_walkers(warm, moved)
            good = np.setdiff1d(np.arange(n_walkers), stuck)
            previous, fitted = fitted, StudentTProposal.from_chain(warm_chain, good)
            if len(stuck):
                donors = np.random.RandomState(seed % (2**32) + 1 + stage).choice(good, size=len(stuck))
                reseeded = state.coords.copy()
                reseeded[stuck] = reseeded[donors] + 1e-6 * np.random.RandomState(seed % (2**32) + 2 + stage).standard_normal((len(stuck), ndim))
                state = emcee.State(reseeded, random_state=state.random_state)
                n_reset += len(stuck)
            rng_acc = np.random.RandomState(seed % (2**32) + 10 + stage)
            proposal, accept = fitted, expected_acceptance(fitted, log_prob, state.coords[good], None, rng_acc)
            if coords is not None and SPLIT_SLABS:
                # the slabs where they fit the posterior better (the split's arm); either is a valid fixed kernel
                slabs = SplitSlabProposal.from_chain(warm_chain, coords.sigma_index, good)
                accept_slabs = expected_acceptance(slabs, log_prob, state.coords[good], None, rng_acc)
                if accept_slabs > accept:
                    proposal, accept = slabs, accept_slabs
            weight = independence_weight(accept)
            # the warm-up ends once the ensemble has settled: two stages that agree on the posterior's
            # location and spread (a slowly spreading ensemble would fit too narrow a proposal)
            if stage >= 1 and not len(stuck) and previous.agrees_with(fitted):
                break
        sampler = emcee.EnsembleSampler(n_walkers, ndim, log_prob, moves=_moves(proposal, weight, floor), vectorize=True)
        bar = None
        if progress:
            from .._progress import progress_bar

            bar = progress_bar(total=settings.max_steps, desc=label, unit="step")
        history = []
        tau_prev = None
        converged = False
        n = 0
        tau = np.full(ndim, np.nan)
        try:
            while n < settings.max_steps:
                chunk = min(settings.check_every, settings.max_steps - n)
                state = _advance(sampler, state, chunk, interrupts)
                n += chunk
                if bar is not None:
                    bar.update(chunk)
                # estimate tau on the chain after its first quarter (start-up transient)
                chain = to_theta(sampler.get_chain(discard=n // 4))
                tau = _autocorr_time(chain)
                tmax = float(np.nanmax(tau)) if np.all(np.isfinite(tau)) else np.inf
                history.append((n, tmax))
                if bar is not None:
                    bar.set_postfix(tau=f"{tmax:.0f}", need=f"{settings.tau_multiple * tmax:.0f}")
                # stability of the largest tau, which sets the length (per-coordinate estimates of a
                # short tau fluctuate by more than 5 % at any length)
                stable = tau_prev is not None and abs(tmax - tau_prev) <= settings.tau_rtol * tmax
                if n >= settings.min_steps and np.isfinite(tmax) and n >= settings.tau_multiple * tmax and stable:
                    burn = int(min(max(3 * tmax, n // 10), n // 2))
                    post = to_theta(sampler.get_chain(discard=burn))
                    moved = np.any(np.diff(post, axis=0) != 0, axis=2).mean(axis=0)
                    stuck, _ = find_stuck_walkers(sampler.get_log_prob(discard=burn), moved)
                    keep = np.setdiff1d(np.arange(n_walkers), stuck)
                    rhat = _max_rhat(post[:, keep, :3])
                    if bar is not None:
                        bar.set_postfix(tau=f"{tmax:.0f}", rhat=f"{rhat:.3f}")
                    if rhat <= rhat_target:
                        converged = True
                        break
                tau_prev = tmax
        finally:
            if bar is not None:
                bar.close()
    chain = to_theta(sampler.get_chain())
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
        n_reset=n_reset,
        independence_acceptance=accept,
        independence_weight=weight,
        independence_proposal="split slabs + Student-t" if isinstance(proposal, SplitSlabProposal) else "Student-t",
        floor_coordinates=coords is not None,
    )


def _max_rhat(chain) -> float:
    """Largest ArviZ R-hat over coordinates, walkers as chains; ``chain`` is (steps, walkers, d)."""
    import arviz as az

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vals = [float(az.rhat(np.swapaxes(chain[:, :, i], 0, 1))) for i in range(chain.shape[2])]
    return max(vals) if vals else np.inf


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
