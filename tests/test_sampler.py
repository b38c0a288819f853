"""The sampler's parts: the independence proposal, the autocorrelation time, the move mixture."""
import emcee
import numpy as np
import pytest

from vida_bayes.fit.sampler import (
    StudentTProposal,
    _autocorr_time,
    _moves,
    expected_acceptance,
    independence_weight,
)

MEAN = np.array([1.0, -2.0, 0.5])
COV = np.array([[1.0, 0.6, 0.0], [0.6, 2.0, -0.3], [0.0, -0.3, 0.25]])
PREC = np.linalg.inv(COV)


def gaussian_log_prob(x):
    d = np.atleast_2d(x) - MEAN
    return -0.5 * np.einsum("ij,jk,ik->i", d, PREC, d)


class _WrongRatio(StudentTProposal):
    """The Hastings ratio with the wrong sign: the chain then samples neither target nor proposal."""

    def __call__(self, coords, random):
        proposed, ratio = super().__call__(coords, random)
        return proposed, -ratio


def _sample(proposal, weight, seed=3, steps=3000, walkers=16):
    rng = np.random.default_rng(seed)
    p0 = MEAN + rng.standard_normal((walkers, 3)) @ np.linalg.cholesky(COV).T
    sampler = emcee.EnsembleSampler(walkers, 3, gaussian_log_prob, moves=_moves(proposal, weight), vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(p0, steps, progress=False)
    return sampler.get_chain(discard=200, flat=True), sampler.get_chain(discard=200)


def _proposal(cls=StudentTProposal):
    # fitted to a deliberately imperfect estimate (shifted, 30 % too wide): the MH step must correct it
    return cls(MEAN + 0.2, COV * 1.3)


def test_independence_moves_sample_the_target():
    flat, chain = _sample(_proposal(), weight=1.0)
    assert np.allclose(flat.mean(axis=0), MEAN, atol=0.06)
    assert np.allclose(np.cov(flat, rowvar=False), COV, atol=0.08)
    # one accepted jump decorrelates a walker: tau of a few steps, against tens for DE alone
    assert np.nanmax(_autocorr_time(chain)) < 5


def test_a_wrong_hastings_ratio_is_caught_by_the_same_check():
    flat, _ = _sample(_proposal(_WrongRatio), weight=1.0)
    ok_cov = np.allclose(np.cov(flat, rowvar=False), COV, atol=0.08)
    ok_mean = np.allclose(flat.mean(axis=0), MEAN, atol=0.06)
    assert not (ok_cov and ok_mean)


def test_mixture_with_differential_evolution_samples_the_target():
    flat, _ = _sample(_proposal(), weight=independence_weight(0.5))
    assert np.allclose(flat.mean(axis=0), MEAN, atol=0.06)
    assert np.allclose(np.cov(flat, rowvar=False), COV, atol=0.08)


def test_expected_acceptance_and_weights():
    rng = np.random.default_rng(0)
    draws = MEAN + rng.standard_normal((400, 3)) @ np.linalg.cholesky(COV).T
    good = StudentTProposal(MEAN, COV)
    bad = StudentTProposal(MEAN + 6.0, COV * 0.01)
    r = np.random.RandomState(1)
    a_good = expected_acceptance(good, gaussian_log_prob, draws, gaussian_log_prob(draws), r)
    a_bad = expected_acceptance(bad, gaussian_log_prob, draws, None, r)
    assert 0.5 < a_good < 1.0
    assert a_bad < 1e-3
    assert independence_weight(a_good) == pytest.approx(0.7)
    assert independence_weight(a_bad) == 0.0
    # proposals fitted to the same posterior agree; to a shifted one they do not
    assert good.agrees_with(StudentTProposal(MEAN + 0.05, COV * 1.1))
    assert not good.agrees_with(StudentTProposal(MEAN + 1.0, COV))
    assert np.allclose(good.sd(), np.sqrt(np.diag(COV)))


def test_vectorised_autocorrelation_time_equals_emcee():
    rng = np.random.default_rng(0)
    x = np.zeros((2000, 12, 4))
    phi = np.array([0.5, 0.8, 0.9, 0.95])
    for t in range(1, len(x)):
        x[t] = phi * x[t - 1] + rng.standard_normal((12, 4))
    ours = _autocorr_time(x)
    theirs = emcee.autocorr.integrated_time(x, c=5, tol=0, quiet=True)
    assert np.allclose(ours, theirs, rtol=1e-10)
    # AR(1): tau = (1 + phi) / (1 - phi)
    assert np.allclose(ours, (1 + phi) / (1 - phi), rtol=0.2)
    # a walker that never moved is left out rather than turning tau into nan
    x[:, 0, :] = 1.0
    assert np.all(np.isfinite(_autocorr_time(x)))


class _SkewedFloor:
    """A NoiseFloorProposal whose noise shift is 20 % too large: no longer symmetric."""

    def __init__(self, inner):
        self.inner = inner

    def __call__(self, coords, random):
        proposed, ratio = self.inner(coords, random)
        col = self.inner.sigma_index
        proposed[:, col] += 0.2 * (proposed[:, col] - coords[:, col])
        return proposed, ratio


@pytest.mark.parametrize("skewed", [False, True])
def test_noise_floor_move_keeps_the_target(skewed):
    """The floor move (half the steps, with DE) on a correlated 5-D Gaussian: the moments hold;
    the same check fails for a version whose map is not its own inverse."""
    from vida_bayes.fit.sampler import NoiseFloorProposal

    rng = np.random.default_rng(0)
    a = rng.normal(size=(5, 5))
    cov = a @ a.T / 5 + 0.3 * np.eye(5)
    mean = rng.normal(size=5)
    prec = np.linalg.inv(cov)

    def log_prob(x):
        d = x - mean
        return -0.5 * np.einsum("ij,jk,ik->i", d, prec, d)

    # ln a depends on the unmoved columns 0 and 1 only, as omega0 and gamma do in the model
    move = NoiseFloorProposal(lambda th: np.sin(th[:, 0]) + 0.5 * th[:, 1], 2, [4], dt=0.1)
    if skewed:
        move = _SkewedFloor(move)
    sampler = emcee.EnsembleSampler(32, 5, log_prob, moves=[(emcee.moves.MHMove(move), 0.5), (emcee.moves.DEMove(), 0.5)],
                                    vectorize=True)
    sampler.random_state = np.random.RandomState(1).get_state()
    sampler.run_mcmc(mean + 0.1 * rng.normal(size=(32, 5)), 20000, progress=False)
    flat = sampler.get_chain(discard=1000, flat=True)
    err = np.abs(flat.mean(axis=0) - mean) / np.sqrt(np.diag(cov))
    # measured: at most 0.015 sd for the move, 0.054 for the skewed one
    assert (err.max() < 0.03) != skewed, err
