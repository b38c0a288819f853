"""The sampler's parts: the independence proposal, the autocorrelation time, the move mixture."""
import emcee
import numpy as np
import pytest

from vida_bayes.fit.sampler import (
    SplitSlabProposal,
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


def _arm_log_prob(x):
    """A split-like target: ``l`` (column 1) in a bulk plus a long flat arm out to a bound (the noise's
    prior bound), the other two coordinates shifting with ``l`` until the arm's far part, where they settle."""
    x = np.atleast_2d(x)
    l = x[:, 1]
    bulk = np.log(0.85) - 0.5 * ((l + 2.0) / 0.7) ** 2 - np.log(0.7 * np.sqrt(2 * np.pi))
    arm = np.where((l > -1.0) & (l < 4.0), np.log(0.15 / 5.0), -np.inf)
    rest = np.column_stack([x[:, 0] - 0.5 * np.minimum(l, 1.0), x[:, 2] + np.minimum(l, 1.0)])
    return np.logaddexp(bulk, arm) - 0.5 * np.sum(rest**2, axis=1) / 0.3**2


def _arm_draws(rng, n):
    l = np.where(rng.random(n) < 0.85, -2.0 + 0.7 * rng.standard_normal(n), rng.uniform(-1.0, 4.0, n))
    return np.column_stack([0.5 * np.minimum(l, 1.0) + 0.3 * rng.standard_normal(n), l, -np.minimum(l, 1.0) + 0.3 * rng.standard_normal(n)])


class _SlabsWithoutDefensiveTerm(SplitSlabProposal):
    """Draws from the full mixture but reports the slab density alone: a wrong Hastings ratio."""

    def log_density(self, x):
        return self._log_parts(x)[0]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the wrong ratio's -inf - -inf
@pytest.mark.parametrize("cls, ok", [(SplitSlabProposal, True), (_SlabsWithoutDefensiveTerm, False)])
def test_split_slab_proposal_samples_a_target_with_a_long_arm(cls, ok):
    rng = np.random.default_rng(5)
    # fitted to a short, truncated "warm-up" (the tail beyond l = 2 unseen), as in a fit
    warm = _arm_draws(rng, 3000)
    warm = warm[warm[:, 1] < 1.5]
    q = cls(warm, split_index=1)
    walkers = 16
    p0 = _arm_draws(rng, walkers)
    sampler = emcee.EnsembleSampler(walkers, 3, _arm_log_prob, moves=[(emcee.moves.MHMove(q), 1.0)], vectorize=True)
    sampler.random_state = np.random.RandomState(2).get_state()
    sampler.run_mcmc(p0, 4000, progress=False)
    flat = sampler.get_chain(discard=200, flat=True)
    exact = _arm_draws(np.random.default_rng(9), 200_000)
    close = (np.allclose(flat.mean(axis=0), exact.mean(axis=0), atol=0.05)
             and np.allclose(flat.std(axis=0), exact.std(axis=0), rtol=0.05)
             and abs(np.mean(flat[:, 1] > 2.0) - np.mean(exact[:, 1] > 2.0)) < 0.01)  # the arm's unseen part is reached
    assert close == ok, (flat.mean(axis=0), exact.mean(axis=0), flat.std(axis=0), exact.std(axis=0))
    if ok:
        # one accepted jump decorrelates a walker, along the arm too (measured: tau 2.6-3.0 steps) ...
        tau = _autocorr_time(sampler.get_chain(discard=200))
        assert np.nanmax(tau) < 5, tau
        # ... where one ellipsoid fitted to the same warm-up sticks (measured: tau(l) 52, and the arm's
        # unseen part held 2.9 % of the draws against 5.9 %)
        t = StudentTProposal(warm.mean(axis=0), np.cov(warm, rowvar=False))
        ref = emcee.EnsembleSampler(walkers, 3, _arm_log_prob, moves=[(emcee.moves.MHMove(t), 1.0)], vectorize=True)
        ref.random_state = np.random.RandomState(2).get_state()
        ref.run_mcmc(p0, 4000, progress=False)
        assert _autocorr_time(ref.get_chain(discard=200))[1] > 3 * tau[1]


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


class _GaussianWithFloor:
    """A correlated 5-D Gaussian in ``theta`` that offers floor coordinates, as the model does."""

    def __init__(self, coords_cls):
        rng = np.random.default_rng(0)
        a = rng.normal(size=(5, 5))
        self.cov = a @ a.T / 5 + 0.3 * np.eye(5)
        self.mean = rng.normal(size=5)
        self.prec = np.linalg.inv(self.cov)
        self.coords_cls = coords_cls

    def __call__(self, x):
        d = x - self.mean
        return -0.5 * np.einsum("ij,jk,ik->i", d, self.prec, d)

    def floor_coordinates(self):
        # ln a depends on the unmapped columns 0 and 1 only, as on omega0 and gamma in the model
        return self.coords_cls(lambda th: np.sin(th[:, 0]) + 0.5 * th[:, 1], 2, 4, dt=0.1)


def _floor_coordinates_with_a_wrong_noise_share():
    """``ln B = ln F - ln(1 + e^{l/2})`` (half the split): the Jacobian varies from 1/2 to 1/4."""
    from vida_bayes.fit.sampler import FloorCoordinates

    class Broken(FloorCoordinates):
        def from_sampling(self, z):
            theta = super().from_sampling(z)
            flat = theta.reshape(-1, theta.shape[-1])
            zf = z.reshape(flat.shape)
            log_b = zf[:, self.knot_index] - np.logaddexp(0.0, 0.5 * zf[:, self.sigma_index])
            flat[:, self.sigma_index] = 0.5 * (log_b - self.log_2dt)
            return theta

    return Broken


def test_floor_coordinates_are_inverse_maps_with_a_constant_jacobian():
    from vida_bayes.fit.sampler import FloorCoordinates

    coords = _GaussianWithFloor(FloorCoordinates).floor_coordinates()
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(50, 5)) * 2
    z = coords.to_sampling(theta)
    assert np.allclose(coords.from_sampling(z), theta, atol=1e-10)
    assert np.allclose(coords.from_sampling(z[None]), theta[None], atol=1e-10)  # any leading shape
    # |det d(ln F, l) / d(k_top, ln sigma)| = 2 everywhere (central differences)
    h = 1e-6
    for x in theta[:10]:
        jac = np.empty((5, 5))
        for j in range(5):
            e = np.zeros(5)
            e[j] = h
            jac[:, j] = (coords.to_sampling((x + e)[None])[0] - coords.to_sampling((x - e)[None])[0]) / (2 * h)
        assert abs(abs(np.linalg.det(jac)) - 2.0) < 1e-5


@pytest.mark.parametrize("broken", [False, True])
def test_sampling_in_floor_coordinates_keeps_the_target(broken):
    """``run_emcee`` in floor coordinates (the model's path) on a correlated 5-D Gaussian in ``theta``:
    the moments hold; with a map whose Jacobian is not constant the same check fails."""
    from vida_bayes.cards import SamplerSettings
    from vida_bayes.fit.sampler import FloorCoordinates, run_emcee

    target = _GaussianWithFloor(_floor_coordinates_with_a_wrong_noise_share() if broken else FloorCoordinates)
    rng = np.random.default_rng(2)
    p0 = target.mean + 0.1 * rng.normal(size=(24, 5))
    settings = SamplerSettings(min_steps=6000, max_steps=6000, check_every=500)
    run = run_emcee(target, p0, settings, seed=3, progress=False)
    assert run.floor_coordinates
    flat = run.chain[run.burn_in :].reshape(-1, 5)
    err = np.abs(flat.mean(axis=0) - target.mean) / np.sqrt(np.diag(target.cov))
    sd_err = np.abs(np.log(flat.std(axis=0) / np.sqrt(np.diag(target.cov))))
    worst = max(err.max(), sd_err.max())
    # measured over seeds 3-6: 0.006-0.014 sd (or log-sd) for the map, 0.10-0.12 for the broken one
    assert (worst < 0.05) != broken, (err, sd_err)


def test_find_map_reaches_the_mode_of_a_large_log_posterior_near_its_support_edge():
    """A boat's log posterior is ~1.7e4 nats (an angle in rad) and its prior is bounded. L-BFGS-B's first
    step is one unit long; it left the support, the wall of 1e300 shrank the line search to nothing, and
    the relative-reduction test (2.2e-9 of |f|: 4e-5 nats) stopped the run at its start, 16 nats below
    the mode (sailboat_roll calibration simulation 19)."""
    from vida_bayes.fit.sampler import find_map

    mode = np.array([0.2, -0.1, 0.3])
    sd = np.array([0.02, 0.05, 0.1])

    def log_prob(x):
        x = np.atleast_2d(x)
        lp = 17000.0 - 0.5 * np.sum(((x - mode) / sd) ** 2, axis=1)
        return np.where(np.all(np.abs(x) < 0.5, axis=1), lp, -np.inf)

    start = np.array([0.0, 0.1, 0.0])
    assert log_prob(start)[0] < 17000.0 - 50  # far below the mode
    best, best_lp, _ = find_map(log_prob, [start])
    assert np.allclose(best, mode, atol=1e-4), best
    assert best_lp == pytest.approx(17000.0, abs=1e-6)



@pytest.mark.parametrize("broken", [False, True])
def test_a_signal_inside_the_likelihood_stops_the_sampler_between_steps_without_emcee_s_dump(capfd, monkeypatch, broken):
    """`kill` (SIGTERM, which `vida calibrate` turns into KeyboardInterrupt) landing inside a likelihood
    call: the sampler stops with KeyboardInterrupt and emcee's wrapper prints nothing.  Holding no
    signal (the broken variant) lets the exception out of the likelihood, and emcee prints the walkers'
    parameters and a traceback."""
    import os
    import signal

    from vida_bayes.cards import SamplerSettings
    from vida_bayes.fit import sampler as sampler_mod

    if broken:
        monkeypatch.setattr(sampler_mod._InterruptsBetweenSteps, "_SIGNALS", ())
    calls = {"n": 0}

    def log_prob(x):
        calls["n"] += 1
        if calls["n"] == 150:  # in the main run, after the warm-up
            os.kill(os.getpid(), signal.SIGTERM)
            sum(range(10_000))  # the handler runs here, inside the likelihood
        return gaussian_log_prob(x)

    def terminate(signum, frame):
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGTERM, terminate)
    try:
        p0 = MEAN + 0.1 * np.random.default_rng(1).standard_normal((16, 3))
        with pytest.raises(KeyboardInterrupt):
            sampler_mod.run_emcee(log_prob, p0, SamplerSettings(min_steps=2000, max_steps=2000, check_every=500), seed=1, progress=False)
        assert signal.getsignal(signal.SIGTERM) is terminate  # the sampler put the handler back
    finally:
        signal.signal(signal.SIGTERM, before)
    out, err = capfd.readouterr()
    assert ("emcee: Exception" in out + err) == broken, (out, err)
    assert calls["n"] < 160  # stopped within a few evaluations of the signal


def test_a_reseeded_walker_does_not_mark_the_run_as_sampled_in_floor_coordinates(monkeypatch):
    """A walker re-seeded in the warm-up, on a target without floor coordinates: the run says it
    sampled in ``theta``.  (The re-seeding once overwrote the coordinates object, and the summary then
    described the noise-floor move for a boat's fit.)"""
    from vida_bayes.cards import SamplerSettings
    from vida_bayes.fit import sampler as sampler_mod

    found = sampler_mod.find_stuck_walkers
    calls = {"n": 0}

    def walker_0_stuck_in_the_first_stage(log_prob_post, acceptance, **kw):
        calls["n"] += 1
        stuck, info = found(log_prob_post, acceptance, **kw)
        return (np.union1d(stuck, [0]) if calls["n"] == 1 else stuck), info

    monkeypatch.setattr(sampler_mod, "find_stuck_walkers", walker_0_stuck_in_the_first_stage)
    p0 = MEAN + 0.3 * np.random.default_rng(4).standard_normal((16, 3))
    run = sampler_mod.run_emcee(gaussian_log_prob, p0, SamplerSettings(min_steps=400, max_steps=400, check_every=200), seed=4, progress=False)
    assert run.n_reset >= 1
    assert not run.floor_coordinates


class _PriorOnly:
    """The generic card's log-prior as the target, with the model's floor coordinates (no data)."""

    def __init__(self, model, step_penalty: float = 1.0):
        self.model, self.step_penalty = model, step_penalty

    def __call__(self, theta):
        theta = np.atleast_2d(theta)
        lp = self.model.log_prior(theta)
        if self.step_penalty != 1.0:  # the broken variant: a smoothness prior stiffer than the one drawn from
            steps = np.diff(theta[:, 3 : 3 + self.model.n_knots], axis=1)
            lp = lp - (self.step_penalty - 1.0) * (0.5 / self.model.step_sd**2) * np.einsum("ij,ij->i", steps, steps)
        lp[~np.all(np.isfinite(theta), axis=1)] = -np.inf
        return lp

    def floor_coordinates(self):
        return self.model.floor_coordinates()


@pytest.mark.parametrize("broken", [False, True])
def test_the_fit_s_sampler_on_the_prior_alone_returns_the_prior_the_calibration_draws_from(broken):
    """The generic card's prior as the target of ``run_emcee`` (floor coordinates, the split's walk, the
    independence proposal, started from ``sample_prior``): ln sigma_noise comes back uniform over its range and the
    knots' steps with the sd ``sample_prior`` draws them with.  A smoothness penalty 1.3 times too stiff fails."""
    from vida_bayes.cards import SamplerSettings, load_card
    from vida_bayes.fit.sampler import run_emcee
    from vida_bayes.simulate import prior_model

    model = prior_model(load_card("generic_oscillator"), 1800, 1 / 30)
    target = _PriorOnly(model, 1.3 if broken else 1.0)
    p0 = model.sample_prior(np.random.default_rng(0), 24)
    run = run_emcee(target, p0, SamplerSettings(min_steps=6000, max_steps=6000, check_every=1000), seed=1, progress=False)
    assert run.floor_coordinates
    post = run.chain[run.burn_in :]
    lo, hi = np.log(0.003), np.log(3.0)
    u = (post[..., 2].ravel() - lo) / (hi - lo)
    step_sd = np.diff(post[..., 3:], axis=-1).reshape(-1, model.n_knots - 1).std(axis=0)
    ratio = step_sd / model.step_sd
    # measured (20 000 steps): mean u 0.498, quantiles 0.103 / 0.496 / 0.895, step sd 0.99-1.01 of the prior's;
    # the broken penalty gives sd ratios near 1/sqrt(1.3) = 0.88
    ok = abs(u.mean() - 0.5) < 0.04 and abs(np.quantile(u, 0.9) - 0.9) < 0.04 and np.all(np.abs(ratio - 1.0) < 0.05)
    assert ok != broken, (u.mean(), np.quantile(u, 0.9), ratio)




def _kept_draws(chain, n):
    """The draws of an ``n``-step main run that the fit keeps (burn-in, thinning), with ``ln zeta`` appended."""
    from vida_bayes.fit.sampler import burn_and_thin

    tau = _autocorr_time(chain[:n][n // 4 :])
    burn, thin = burn_and_thin(tau, n)
    draws = chain[burn:n:thin]
    return np.concatenate([draws, draws[..., 1:2] - draws[..., :1]], axis=2), tau


def banana_log_prob(x):
    """A curved ridge (x1 bends with x0²): the Student-t proposal fits it poorly, tau is 15-50 steps."""
    x = np.atleast_2d(x)
    bent = x[:, 1] - 1.5 * (x[:, 0] ** 2 - 1.0)
    return -0.5 * (x[:, 0] ** 2 + bent**2 / 0.25 + x[:, 2] ** 2)


def _run_to_the_rule(log_prob, seed):
    from vida_bayes.cards import SamplerSettings
    from vida_bayes.fit.sampler import run_emcee

    # tau_multiple = 5: the R-hat and ESS targets, not the chain's length in tau, decide here
    settings = SamplerSettings(min_steps=100, max_steps=20000, check_every=100, ess_target=400.0, tau_multiple=5.0)
    p0 = MEAN + 0.3 * np.random.default_rng(seed).standard_normal((16, 3))
    return run_emcee(log_prob, p0, settings, seed=seed, progress=False), settings


@pytest.mark.parametrize("target", ["gaussian", "banana"])
def test_the_stopping_rule_stops_at_the_first_check_that_meets_the_r_hat_and_ess_targets(target):
    """The run stops never before every R-hat ≤ 1.01 and bulk ESS ≥ 1.25 × ess_target on the kept
    draws, and one check earlier it had not met the rule (it aims at the target, not past it); the
    easy Gaussian stops long before the old 1,000-step minimum, the banana runs longer."""
    from vida_bayes.fit.sampler import ESS_MARGIN, _max_rhat, _min_ess

    run, settings = _run_to_the_rule({"gaussian": gaussian_log_prob, "banana": banana_log_prob}[target], seed=7)
    assert run.converged and not run.cap_hit
    assert run.n_steps < 1000 if target == "gaussian" else run.n_steps > 1000
    draws, _ = _kept_draws(run.chain, run.n_steps)
    assert _max_rhat(draws) <= 1.01
    assert _min_ess(draws) >= ESS_MARGIN * settings.ess_target
    # one check earlier: some part of the rule failed
    m = run.n_steps - settings.check_every
    earlier, tau = _kept_draws(run.chain, m)
    tau_prev = _autocorr_time(run.chain[: m - settings.check_every][(m - settings.check_every) // 4 :])
    stable = abs(np.max(tau) - np.max(tau_prev)) <= settings.tau_rtol * np.max(tau)
    met = (m >= settings.min_steps and m >= settings.tau_multiple * np.max(tau) and stable
           and _max_rhat(earlier) <= 1.01 and _min_ess(earlier) >= ESS_MARGIN * settings.ess_target)
    assert not met


def test_the_stopping_rule_respects_the_cap_when_the_ess_target_is_out_of_reach():
    from vida_bayes.cards import SamplerSettings
    from vida_bayes.fit.sampler import run_emcee

    settings = SamplerSettings(min_steps=100, max_steps=300, check_every=100, ess_target=1e6)
    p0 = MEAN + 0.3 * np.random.default_rng(6).standard_normal((16, 3))
    run = run_emcee(gaussian_log_prob, p0, settings, seed=6, progress=False)
    assert run.n_steps == 300 and run.chain.shape[0] == 300
    assert run.cap_hit and not run.converged


@pytest.mark.parametrize("card_name", ["generic_oscillator", "cantilever_tree"])
def test_the_rule_s_r_hat_is_the_summary_s_r_hat(card_name, tmp_path):
    """The stopping rule checks R-hat on the quantities summary.json reports, as it computes them
    (ArviZ's folded R-hat is not invariant under exp: a rule on ln gamma once passed at 1.0099 while the
    summary said 1.011 for gamma)."""
    import dataclasses

    from vida_bayes.cards import load_card
    from vida_bayes.fit.api import write_fit_folder
    from vida_bayes.fit.results import extra_names
    from vida_bayes.fit.run import fit_signal
    from vida_bayes.fit.sampler import _max_rhat
    from vida_bayes.simulate import calibration_rest, simulate_card

    card = load_card(card_name)
    card = dataclasses.replace(card, sampler=dataclasses.replace(card.sampler, min_steps=300, max_steps=300,
                                                                 check_every=300, n_starts=3))
    rec, _ = simulate_card(card, duration=45.0, fps=15.0, seed=12)
    result = fit_signal(rec.y, 1 / 15.0, card, seed=4, rest=calibration_rest(card))
    summary = write_fit_folder(result, tmp_path / "fit", n_force_draws=0, seed=4)
    model = result.model
    extras = iter(extra_names(model))
    names = ["omega0", "gamma", "sigma_noise", "zeta"] + [
        "x_rest" if n == "x_rest" else next(extras) for n in model.names[model.n_base :]]
    names += ["force_mean"] if "x_rest" in model.names else []
    want = [summary["parameters"][k]["r_hat"] for k in names]
    quantities = model.reported_scalars(np.swapaxes(result.theta, 0, 1))  # the kept draws, (steps, walkers, k)
    got = [_max_rhat(quantities[..., i : i + 1]) for i in range(quantities.shape[-1])]
    assert got == pytest.approx(want, rel=1e-12)
    assert _max_rhat(quantities) == pytest.approx(max(want), rel=1e-12)
