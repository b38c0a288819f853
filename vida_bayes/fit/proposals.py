"""The sampler's proposals and coordinates: the independence proposals and the noise floor's coordinates.

* :class:`StudentTProposal` — a multivariate Student-t fitted to the ensemble,
  used as an independence Metropolis–Hastings proposal.
* :class:`SplitSlabProposal` — slabs along the noise floor's split, where the
  Student-t fits the posterior's arm badly.
* :class:`FloorCoordinates` — coordinates in which the noise floor's split is a
  straight line; the sampler works in them where the model offers them.
* :func:`expected_acceptance`, :func:`independence_weight` — how much of the
  main run the independence proposal gets.
"""
from __future__ import annotations

import numpy as np
from scipy.special import gammaln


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
    left only through its corner.  On a white-force record with little noise
    the arm can hold a sizeable share of the posterior and reach the prior's
    bound, and differential evolution alone leaves walkers there unmoved for
    hundreds of steps.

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
#: them: on the fit benchmark's record a smaller share sampled the noise floor's arm more slowly, a larger one no
#: faster.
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
