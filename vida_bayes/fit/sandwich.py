"""The sandwich map: posterior draws given the spread of the Whittle estimator (a post-processing step).

The (weighted) Whittle log-likelihood ``l(theta) = - sum_k w_k [log lambda_k + I_k / lambda_k]``
treats the periodogram's bins as independent.  Its score
``sum_k w_k (I_k / lambda_k - 1) g_k`` (``g_k = d log lambda_k / d theta``) has
sensitivity ``H = G' W G`` but, when the bins are correlated (``corr``, a
steep spectrum's leakage), variability ``J = G' W R W G``: the estimator's
variance is ``H^-1 J H^-1``, not ``H^-1``.  The bins' correlation weights
(:mod:`vida_bayes.fit.likelihood.weighted`) make ``J = H`` only where ``g`` is
flat over a block of correlated bins; a peak's position (``g`` changes sign
across it) stays too wide.  :func:`apply_sandwich` maps the draws, after
sampling, so that their covariance becomes ``(prior_precision + H J^-1 H)^-1``
(the Godambe information), in the directions the record informs and where the
draws are close to the mode's Gaussian; ``[likelihood] curvature_adjustment =
"sandwich"`` in a card asks for it.  Its diagnostics are a :class:`SandwichResult`.

The map is built in coordinates whitened by the posterior precision
``Q = H + prior_precision`` (``Q = L L'``), and only in the directions where
the record gives at least :data:`CURVATURE_MIN_SHARE` of ``Q``: in raw
coordinates, directions that ``H`` knows 10⁵ times better than others would
be mixed by factors of hundreds, far outside the range where the quadratic
picture holds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .._errors import VidaInputError
from .likelihood import CorrelationWeighted, DebiasedWhittle, correlation_at, debiased_kind

#: the sandwich map is not applied where more than this fraction of the mapped draws would leave the
#: prior's support: a linear map about the mean cannot represent such a posterior (below it, those
#: draws are left unmapped)
SANDWICH_MAX_OUTSIDE = 0.01

#: A direction is adjusted only where the record gives at least this share of the posterior precision.
CURVATURE_MIN_SHARE = 0.1
#: Largest change of information the sandwich map may make in one direction (a factor on
#: the precision, so the posterior sd changes by at most its square root, 2).
CURVATURE_MAX_RATIO = 4.0
#: The sandwich map leaves alone a direction where the draws' variance exceeds the mode's Gaussian's by
#: more than this factor (:func:`informed_spread`): there the posterior is not in the asymptotic regime
#: the Godambe correction assumes, and a precision increase sized for the mode's curvature narrows a
#: wide posterior far more than the at most 2x in sd it allows for a Gaussian one (a wide interval of a
#: resonance frequency would shrink to a narrow one that misses the truth).
SANDWICH_MAX_SPREAD = 2.0


def _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, max_ratio, draws_cov=None,
                      max_spread: float = np.inf) -> dict:
    """The pieces the map and its diagnostics share: ``Q = L L'``, the adjusted subspace ``U`` of ``L^-1 H L^-T`` (its
    eigenvalues ``share``), and the eigen-decomposition ``V mu V'`` of ``H^1/2 J^-1 H^1/2`` there.

    With ``draws_cov``, ``spread`` is :func:`informed_spread` over the directions the record informs, and
    those where it exceeds ``max_spread`` are left out of ``U`` (``acted`` marks the ones kept)."""
    G = np.asarray(jacobian, dtype=float)
    D = G.shape[1]
    w = np.ones(G.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    WG = w[:, None] * G
    H = G.T @ WG
    J = WG.T @ (np.asarray(corr, dtype=float) @ WG)
    Q = H + np.asarray(prior_precision, dtype=float)
    Q = 0.5 * (Q + Q.T) + 1e-10 * max(np.trace(Q) / D, 1e-300) * np.eye(D)  # a flat, unseen direction
    L = np.linalg.cholesky(Q)
    Li = np.linalg.inv(L)
    Hz = Li @ H @ Li.T
    Jz = Li @ J @ Li.T
    share, U = np.linalg.eigh(0.5 * (Hz + Hz.T))
    keep = share > min_share
    out = {"L": L, "Li": Li, "U": None, "mu": np.ones(0)}
    if not np.any(keep):
        return out
    U, share = U[:, keep], share[keep]
    if draws_cov is not None:
        A = L @ U  # the subspace's components of z = L' x are (L U)' x
        out["spread"] = spread = np.einsum("ij,ik,kj->j", A, np.asarray(draws_cov, dtype=float), A)
        out["acted"] = acted = spread <= max_spread
        if not np.any(acted):
            return out
        U, share = U[:, acted], share[acted]
    root = np.sqrt(share)
    Jr = U.T @ Jz @ U
    # H^1/2 J^-1 H^1/2 in the adjusted subspace, symmetric
    M = root[:, None] * np.linalg.solve(0.5 * (Jr + Jr.T), np.diag(root))
    mu, V = np.linalg.eigh(0.5 * (M + M.T))
    out.update(U=U, share=share, root=root, V=V, mu=mu, clipped=np.clip(mu, 1.0 / max_ratio, max_ratio))
    return out


def sandwich_draw_map(jacobian, weights, corr, prior_precision, min_share: float = CURVATURE_MIN_SHARE,
                      max_ratio: float = CURVATURE_MAX_RATIO, draws_cov=None,
                      max_spread: float = SANDWICH_MAX_SPREAD, held=None):
    """The linear map of posterior draws that gives them the Godambe spread (the open-faced sandwich).

    Following Ribatet, Cooley & Davison (2012) and Shaby (2014), applied to the
    draws of the unadjusted (weighted) posterior: ``theta -> mean + Omega (theta - mean)``.  In the
    coordinates whitened by ``Q = H + prior_precision`` the posterior
    precision ``I`` becomes ``I + U (H_adj - diag(share)) U'`` with
    ``H_adj = H^1/2 V mu V' H^1/2`` (the Godambe information in the adjusted
    subspace), and ``Omega_z`` is its inverse square root, so the draws'
    covariance goes from ``Q^-1`` to ``(prior_precision + H J^-1 H)^-1``; the
    sampler keeps the unadjusted posterior's geometry.  Only narrowing is
    applied (``mu`` below 1 is taken as 1): the draws only move towards the mean.

    With ``draws_cov`` (the draws' own covariance) the same precision increment
    ``Delta = Q^1/2 U (H_adj - diag(share)) U' Q^1/2`` is applied in coordinates
    whitened by it instead: the covariance goes from ``draws_cov`` to
    ``(draws_cov^-1 + Delta)^-1``.  The two agree for draws from ``N(mean, Q^-1)``;
    they differ where a flat prior's bounds, not ``Q``, hold the draws (``Q``
    then claims a spread of hundreds in that direction, and a ``Q``-whitened
    map would move such a coordinate by orders of magnitude more than the
    others, out of the prior's support).  It then
    also acts only in the directions where the draws' variance is at most
    ``max_spread`` times the mode's Gaussian's (:data:`SANDWICH_MAX_SPREAD`):
    elsewhere the posterior is not the local Gaussian the correction is for.

    With ``held`` (coordinate indices) the map leaves those coordinates as they are and acts on the
    others' distribution given them: writing the others as ``B x_held + r`` (``r`` uncorrelated with
    ``x_held``), only ``r`` is mapped, by this same map computed for the sub-model with ``x_held``
    fixed (the Jacobian's other columns, the prior precision's block, and ``r``'s covariance, the
    conditional one).  Used for a transfer function's geometry (a hull's length), whose information
    comes from the position of the response's zeros, where the linearised correction narrowed
    well-calibrated draws (``[likelihood] sandwich_conditional_on``).

    Returns ``(Omega (D, D), ratios)``: the map and the information ratios before clipping, one per
    adjusted direction.
    """
    if held is not None and len(held):
        return _map_given_held(jacobian, weights, corr, prior_precision, min_share, max_ratio, draws_cov, max_spread, held)
    W = _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, max_ratio,
                          draws_cov=draws_cov, max_spread=max_spread)
    D = W["L"].shape[0]
    if W["U"] is None:
        return np.eye(D), np.ones(0)
    U, root, V = W["U"], W["root"], W["V"]
    narrow = np.clip(W["mu"], 1.0, max_ratio)
    h_adj = (root[:, None] * ((V * narrow) @ V.T)) * root[None, :]
    inc = U @ (h_adj - np.diag(W["share"])) @ U.T  # the precision's increase, whitened by Q: z = L'(x - mean)
    if draws_cov is None:
        to_x, from_x = W["Li"].T, W["L"].T
    else:
        # whitened by the draws instead, x - mean = C u: the increase L inc L' seen from u is (L'C)' inc (L'C)
        C = np.linalg.cholesky(_regularised(draws_cov))
        inc = (W["L"].T @ C).T @ inc @ (W["L"].T @ C)
        to_x, from_x = C, np.linalg.inv(C)
    e, E = np.linalg.eigh(np.eye(D) + 0.5 * (inc + inc.T))
    return to_x @ ((E / np.sqrt(e)) @ E.T) @ from_x, W["mu"]


def _map_given_held(jacobian, weights, corr, prior_precision, min_share, max_ratio, draws_cov, max_spread, held):
    """:func:`sandwich_draw_map` with the ``held`` coordinates fixed: the others' part uncorrelated with them mapped."""
    sub = _held_split(jacobian, weights, prior_precision, draws_cov, held)
    Om_r, ratios = sandwich_draw_map(sub["jacobian"], weights, corr, sub["prior_precision"], min_share, max_ratio,
                                     draws_cov=sub["draws_cov"], max_spread=max_spread)
    A, F = sub["free"], sub["held"]
    Omega = np.eye(len(A) + len(F))
    Omega[np.ix_(A, A)] = Om_r
    # x_A - m_A = B d_F + r  ->  B d_F + Om_r r = Om_r d_A + (I - Om_r) B d_F
    Omega[np.ix_(A, F)] = (np.eye(len(A)) - Om_r) @ sub["B"]
    return Omega, ratios


def _held_split(jacobian, weights, prior_precision, draws_cov, held) -> dict:
    """The sub-model with the ``held`` coordinates fixed: the other columns of the Jacobian, the prior
    precision's block, the others' covariance given the held ones and their regression ``B`` on them.

    Without ``draws_cov`` the covariance is the mode's Gaussian's, ``(H + prior_precision)^-1``."""
    G = np.asarray(jacobian, dtype=float)
    D = G.shape[1]
    F = np.unique(np.asarray(held, dtype=int))
    if F.min() < 0 or F.max() >= D:
        raise ValueError(f"held coordinates {F.tolist()} outside 0..{D - 1}")
    A = np.setdiff1d(np.arange(D), F)
    P = np.asarray(prior_precision, dtype=float)
    if draws_cov is None:
        w = np.ones(G.shape[0]) if weights is None else np.asarray(weights, dtype=float)
        draws_cov = np.linalg.inv(G.T @ (w[:, None] * G) + P)
    S = _regularised(draws_cov)
    B = np.linalg.solve(S[np.ix_(F, F)], S[np.ix_(F, A)]).T
    return {"free": A, "held": F, "jacobian": G[:, A], "prior_precision": P[np.ix_(A, A)], "B": B,
            "draws_cov": S[np.ix_(A, A)] - B @ S[np.ix_(F, A)]}


def informed_spread(jacobian, weights, corr, prior_precision, draws_cov, min_share: float = CURVATURE_MIN_SHARE,
                    held=None) -> np.ndarray:
    """The draws' variance along each direction the curvature adjustment acts on, in units of the mode's.

    In coordinates whitened by ``Q = H + prior_precision`` the mode's Gaussian has unit variance; this
    is ``diag(U' L' draws_cov L U)`` over the adjusted subspace ``U`` (empty if there is none).  About 1
    where the posterior is the local Gaussian the adjustment assumes (below 1 where a bound truncates
    it); well above 1 where it is wider than the mode's curvature says (several modes, a long ridge):
    there the adjustment's precision increase, sized for the mode, narrows the draws too much, and
    :func:`sandwich_draw_map` leaves a direction alone whose spread is above :data:`SANDWICH_MAX_SPREAD`.
    """
    if held is not None and len(held):
        sub = _held_split(jacobian, weights, prior_precision, draws_cov, held)
        jacobian, prior_precision, draws_cov = sub["jacobian"], sub["prior_precision"], sub["draws_cov"]
    W = _whitened_godambe(jacobian, weights, corr, prior_precision, min_share, CURVATURE_MAX_RATIO, draws_cov=draws_cov)
    return W.get("spread", np.ones(0))


def _regularised(cov):
    """``cov`` symmetrised, with a relative jitter of 1e-12 on the diagonal (a Cholesky factor exists)."""
    cov = np.asarray(cov, dtype=float)
    cov = 0.5 * (cov + cov.T)
    return cov + 1e-12 * np.diag(np.maximum(np.diag(cov), 1e-300))


@dataclass
class SandwichResult:
    """What the sandwich map did to a fit's draws.

    Attributes
    ----------
    theta : ndarray, shape (chains, draws, D)
        The draws after the step (the mapped ones, or the sampled ones where the map was not applied).
    theta_unadjusted : ndarray or None
        The sampled draws, where the map was applied.
    ratios : ndarray
        The information ratios, one per informed direction (1: the Whittle curvature was right there).
    spread : ndarray
        The draws' variance along each direction the map may act on, over the mode's Gaussian's.
    outside : float
        The fraction of the mapped draws outside the prior's support (above
        :data:`SANDWICH_MAX_OUTSIDE` the map is not applied).
    warning : str or None
    """

    theta: np.ndarray
    theta_unadjusted: np.ndarray | None
    ratios: np.ndarray
    spread: np.ndarray
    outside: float
    warning: str | None = None

    @property
    def applied(self) -> bool:
        return self.theta_unadjusted is not None


def held_coordinates(names, conditional_on) -> list:
    """Indices in ``names`` of ``[likelihood] sandwich_conditional_on``; a clear error for a name the fit lacks."""
    missing = [name for name in conditional_on if name not in names]
    if missing:
        # the card checks the names it can see; a phenomenon can drop a coordinate when bound to a record
        raise VidaInputError(f"likelihood.sandwich_conditional_on: this fit samples no coordinate {missing[0]!r}; "
                             f"it samples {', '.join(names)}")
    return [list(names).index(name) for name in conditional_on]


def prior_precision(log_prior, theta, step: float = 1e-4) -> np.ndarray:
    """Minus the Hessian of ``log_prior`` at ``theta`` (D,), by central differences; 0 where it is not finite."""
    theta = np.asarray(theta, dtype=float)
    ndim = theta.shape[0]
    eye = step * np.eye(ndim)
    i, j = np.triu_indices(ndim)
    rows = [theta + eye[i] + eye[j], theta + eye[i] - eye[j], theta - eye[i] + eye[j], theta - eye[i] - eye[j]]
    lp = log_prior(np.concatenate(rows)).reshape(4, -1)
    with np.errstate(invalid="ignore"):
        h = -(lp[0] - lp[1] - lp[2] + lp[3]) / (4 * step * step)
    P = np.zeros((ndim, ndim))
    P[i, j] = np.where(np.isfinite(h), h, 0.0)
    P[j, i] = P[i, j]
    return P


def log_expected_jacobian(debiased: DebiasedWhittle, log_gain, theta, step: float = 1e-4) -> np.ndarray:
    """``d log lambda_k / d theta_j`` of the debiased expected periodogram at ``theta`` (D,), shape (M, D).

    Central differences of ``step`` in each coordinate (all are logs or log-PSD knots, so one step fits all).
    """
    theta = np.asarray(theta, dtype=float)
    ndim = theta.shape[0]
    shifted = np.concatenate([theta + step * np.eye(ndim), theta - step * np.eye(ndim)])
    with np.errstate(divide="ignore", invalid="ignore"):
        log_lam = np.log(debiased.expected(shifted, log_gain))
    return ((log_lam[:ndim] - log_lam[ndim:]) / (2 * step)).T


def godambe_inputs(model, mode) -> tuple:
    """``(jacobian, weights, corr, prior_precision)`` at the mode for :func:`sandwich_draw_map`.

    The Jacobian comes from the debiased expected periodogram (the model's own where it uses it); the
    correlation is the one the model's weights came from, else the bins' correlation at ``mode``.
    """
    lik = model.likelihood
    debiased = debiased_kind(lik)
    corr = lik.corr if isinstance(lik, CorrelationWeighted) else correlation_at(debiased, mode, model.log_gain)
    jac = log_expected_jacobian(debiased, model.log_gain, mode)
    return jac, lik.weights, corr, prior_precision(model.log_prior, mode)


def apply_sandwich(model, mode, theta, conditional_on=()) -> SandwichResult:
    """Map the draws ``theta`` (chains, draws, D) about their mean to the Whittle estimator's spread at ``mode``.

    ``lp`` is left to the caller: it stays the unadjusted posterior's.  The map is whitened by the draws'
    own covariance; a draw it would take out of the prior's support stays where it was, and where more
    than :data:`SANDWICH_MAX_OUTSIDE` would, the draws are returned unmapped, with a warning.
    """
    flat = theta.reshape(-1, theta.shape[-1])
    center = flat.mean(axis=0)
    draws_cov = np.cov(flat.T)
    held = held_coordinates(model.names, conditional_on)
    # the arrays are (bins, D) and (D, D): BLAS threads only contend for the cores
    with threadpool_limits(limits=1, user_api="blas"):
        inputs = godambe_inputs(model, mode)
        sandwich, ratios = sandwich_draw_map(*inputs, draws_cov=draws_cov, held=held)
        # how far the draws are from the mode's Gaussian where the map may act (it skips the wide directions)
        spread = informed_spread(*inputs, draws_cov, held=held)
    mapped = center + (theta - center) @ sandwich.T
    out_of_support = ~np.isfinite(model.log_prior(mapped.reshape(flat.shape))).reshape(theta.shape[:2])
    outside = float(np.mean(out_of_support))
    mapped[out_of_support] = theta[out_of_support]
    if outside > SANDWICH_MAX_OUTSIDE:
        warning = (f"the curvature adjustment was not applied: mapped, {outside:.1%} of the draws would leave the prior's "
                   "support (a posterior far from the Gaussian about its mode that the adjustment corrects); the draws are "
                   "the weighted likelihood's, which may be too wide")
        return SandwichResult(theta, None, ratios, spread, outside, warning)
    return SandwichResult(mapped, theta, ratios, spread, outside)
