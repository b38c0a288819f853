"""The paper's estimator, the Bayesian fit and the force posterior on simulated data."""
import numpy as np
import pytest

from vida_bayes.fit.force import force_draws
from vida_bayes.fit.paper import paper_estimate
from vida_bayes.fit.run import fit_signal
from vida_bayes.fit.sampler import find_stuck_walkers
from vida_bayes.fit.sandwich import held_coordinates
from vida_bayes.fit.starts import candidate_starts, screened_starts, staged_map
from vida_bayes.simulate import red_psd, simulate_oscillator, white_psd

FPS = 30.0


def test_paper_estimator_on_a_clean_sinusoid():
    n, dt = 1800, 1 / FPS
    t = np.arange(n) * dt
    k = 48  # an exact bin: f = 48 / 60 s = 0.8 Hz
    y = 3.0 * np.sin(2 * np.pi * k * t / (n * dt)) + 1e-4 * np.random.default_rng(0).standard_normal(n)
    est = paper_estimate(y, dt)
    assert abs(est.omega0 - 2 * np.pi * k / (n * dt)) < 1e-12
    # a pure line falls to ~0 in the next bins: the interpolated half-power width is one bin
    assert est.gamma <= 2 * np.pi / (n * dt) + 1e-9
    assert abs(est.sigma_noise - 1e-4) / 1e-4 < 0.2
    # amplitude x_i = 2|X(i)| recovers the sinusoid's amplitude
    assert abs(2 * np.sqrt(est.power[k - 1]) - 3.0) < 1e-3
    # the rebuilt force (Fig. 6) is the sinusoid times 1/H: check it against u = x'' + gamma x' + w0^2 x
    assert est.band_mask[k - 1]


def test_paper_estimator_recovers_a_lightly_damped_resonance():
    omega0, gamma = 2 * np.pi * 1.0, 0.15
    r = simulate_oscillator(omega0, gamma, white_psd(50.0), 240, FPS, 0.01, rng=2)
    est = paper_estimate(r.y, 1 / FPS)
    # the raw periodogram's highest bin lies within the resonance's half-power band
    assert abs(est.omega0 - omega0) < gamma
    # its half-power width brackets the peak but is noisy (one periodogram spike can be
    # narrower than the resonance: DESIGN.md measured ~96 % relative RMSE on gamma)
    lo, hi = est.half_power_edges
    assert lo <= est.omega0 <= hi and est.gamma == pytest.approx(hi - lo)
    assert est.band_omega_max > omega0


def test_stuck_walker_detection():
    rng = np.random.default_rng(0)
    lp = rng.normal(0, 1.5, (400, 24))
    lp[:, 5] -= 6.0  # a walker parked in a mode 6 nats worse
    acc = np.full(24, 0.25)
    acc[9] = 0.01  # a walker that never moves
    stuck, _ = find_stuck_walkers(lp, acc)
    assert set(stuck.tolist()) == {5, 9}
    stuck, _ = find_stuck_walkers(rng.normal(0, 1.5, (400, 24)), np.full(24, 0.25))
    assert len(stuck) == 0


# The white case's tracking noise is light (0.05 px): the force-driven floor at Nyquist is only e^3.8
# below the noise, the top knot can carry it, and the posterior of sigma_noise has an L-shaped arm
# down to the prior's bound (about 20 % of the draws), which the sampler crosses only in its floor
# coordinates (before them these fits ran into the cap).
@pytest.mark.parametrize(
    "name,psd,omega0,zeta,sigma_noise,seed",
    [("white", white_psd(300.0), 2 * np.pi * 1.2, 0.03, 0.05, 11), ("red", red_psd(2000.0, 0.3, 5 / 3), 2 * np.pi * 0.8, 0.05, 0.05, 12)],
)
def test_bayesian_fit_recovers_omega0_and_gamma(generic_card, name, psd, omega0, zeta, sigma_noise, seed):
    gamma = 2 * zeta * omega0
    r = simulate_oscillator(omega0, gamma, psd, 60, FPS, sigma_noise, rng=seed)
    res = fit_signal(r.y, 1 / FPS, generic_card, seed=seed)
    p = res.physical()
    # one record, three parameters: 98 % intervals (a 90 % one misses one in ten records by design;
    # coverage rates are the calibration runs' job)
    for key, truth in (("omega0", omega0), ("gamma", gamma), ("sigma_noise", sigma_noise)):
        q01, q99 = np.percentile(p[key], [1, 99])
        assert q01 <= truth <= q99, (name, key, truth, q01, q99)
    # the posterior is sharper than the prior and the omega0 interval is tight
    q05, q95 = np.percentile(p["omega0"], [5, 95])
    assert (q95 - q05) / omega0 < 0.1
    assert res.run.converged and not res.run.cap_hit
    assert res.walkers_excluded.size <= 2


def test_force_draws_cover_the_true_force(generic_card):
    omega0, gamma = 2 * np.pi * 0.8, 0.5
    r = simulate_oscillator(omega0, gamma, red_psd(2000.0, 0.3, 5 / 3), 60, FPS, 0.05, rng=21)
    res = fit_signal(r.y, 1 / FPS, generic_card, seed=21)
    theta = res.flat_theta()[::20][:200]
    u = force_draws(res.model, theta, rng=0)
    truth = r.u_bandlimited - r.u_bandlimited.mean()
    lo, hi = np.percentile(u, [5, 95], axis=0)
    inside = np.mean((truth >= lo) & (truth <= hi))
    # the high-frequency knots are prior-dominated and wide (conservative)
    assert 0.85 <= inside <= 1.0, inside
    # from 0.4 to 3 Hz (around the resonance, where the data speak and the phase matters) the
    # posterior mean follows the truth, up to the record's ends: the conditional is the exact
    # finite-record one, not the circular DFT's (whose wrap-around corrupts about 2 s at each end)
    f = np.fft.rfftfreq(len(truth), 1 / FPS)

    def lowpass(x):
        X = np.fft.rfft(x)
        X[(f > 3.0) | (f < 0.4)] = 0
        return np.fft.irfft(X, n=len(truth))

    e = int(2 * FPS)
    parts = {"first 2 s": slice(0, e), "inner": slice(e, -e), "last 2 s": slice(-e, None)}
    ref = lowpass(truth)

    def corr(mean):
        return {k: np.corrcoef(mean[s], ref[s])[0, 1] for k, s in parts.items()}

    good = corr(lowpass(force_draws(res.model, theta[:50], mean_only=True).mean(axis=0)))
    assert good["inner"] > 0.95 and good["first 2 s"] > 0.9 and good["last 2 s"] > 0.9, good
    # the old circular Wiener filter, computed inline, fails the same check at the ends
    from vida_bayes.fit import force as F

    g_u, H, g_e = F.wiener_terms(res.model, theta[:50])
    Z = g_u * np.conj(H) * res.model.spectrum.Y / (np.abs(H) ** 2 * g_u + g_e)
    half = np.zeros((50, res.model.n // 2 + 1), complex)
    half[:, res.model.spectrum.nu] = Z
    old = corr(lowpass(np.fft.irfft(half * res.model.n, n=res.model.n, axis=1).mean(axis=0)))
    assert old["inner"] > 0.95 and min(old["first 2 s"], old["last 2 s"]) < 0.6, old
    # a broken conditional (the conjugate dropped: the phase delay applied the wrong way) does worse
    def wrong(th, omega):
        g, h, _ = F.wiener_terms(res.model, th, omega=omega)
        return g, np.conj(h)

    # (the same 50 draws as the good one: one draw's mean is a noisier yardstick)
    bad = corr(lowpass(F.latent_draws(res.model, theta[:50], wrong, mean_only=True).mean(axis=0)))
    assert bad["inner"] < good["inner"] - 0.1, (bad, good)


def test_same_seed_same_posterior_different_seed_different(quick_card):
    r = simulate_oscillator(5.0, 0.4, white_psd(200.0), 60, FPS, 0.05, rng=4)
    a = fit_signal(r.y, 1 / FPS, quick_card, seed=7).theta
    b = fit_signal(r.y, 1 / FPS, quick_card, seed=7).theta
    c = fit_signal(r.y, 1 / FPS, quick_card, seed=8).theta
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_sandwich_conditional_on_leaves_the_held_coordinate_s_draws_as_sampled(quick_card):
    """``[likelihood] sandwich_conditional_on``: the held coordinate's draws are the sampled ones, bitwise,
    the others are still mapped (narrowed), and ``summary.json``'s block names what was held."""
    import dataclasses

    from vida_bayes.fit.results import _curvature_summary

    card = dataclasses.replace(quick_card, likelihood="debiased_whittle", bin_weights="correlation",
                               curvature_adjustment="sandwich", sandwich_conditional_on=("log_omega0",))
    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), 60, FPS, 0.05, rng=4)
    res = fit_signal(r.y, 1 / FPS, card, seed=3)
    assert res.sandwich.applied
    assert np.array_equal(res.theta[..., 0], res.sandwich.theta_unadjusted[..., 0])
    assert not np.array_equal(res.theta[..., 1:], res.sandwich.theta_unadjusted[..., 1:])
    assert _curvature_summary(res)["conditional_on"] == ["log_omega0"]
    joint = fit_signal(r.y, 1 / FPS, dataclasses.replace(card, sandwich_conditional_on=()), seed=3)
    assert np.array_equal(joint.sandwich.theta_unadjusted, res.sandwich.theta_unadjusted)  # the same chain; only the map differs
    assert not np.array_equal(joint.theta[..., 0], joint.sandwich.theta_unadjusted[..., 0])


def test_a_held_coordinate_the_fit_does_not_sample_is_a_clear_error(quick_card):
    """A name the card's check could not see (a phenomenon may drop a coordinate when bound): an input error."""
    import dataclasses

    from vida_bayes import VidaInputError
    from vida_bayes.fit.model import OscillatorModel

    card = dataclasses.replace(quick_card, curvature_adjustment="sandwich", sandwich_conditional_on=("x_rest",))
    r = simulate_oscillator(5.0, 0.4, white_psd(200.0), 60, FPS, 0.05, rng=4)
    model = OscillatorModel(r.y, 1 / FPS, card)
    with pytest.raises(VidaInputError, match="sandwich_conditional_on: this fit samples no coordinate 'x_rest'"):
        held_coordinates(model.names, card.sandwich_conditional_on)
    assert held_coordinates(model.names, ("log_gamma",)) == [1]


def test_cap_is_reported(quick_card):
    r = simulate_oscillator(5.0, 0.4, white_psd(200.0), 60, FPS, 0.05, rng=4)
    res = fit_signal(r.y, 1 / FPS, quick_card, seed=1)
    assert res.run.cap_hit
    assert any("cap" in w for w in res.warnings)


def test_screened_staged_search_finds_a_boat_resonance_the_peaks_miss():
    """A sailboat_pitch prior draw (calibration seed 2025, simulation 55: f0 0.69 Hz, above the hull's first zero)
    on which the periodogram-peak starts end in a mode hundreds of nats below the truth;
    the screened, staged search reaches the truth's log posterior and its resonance."""
    import copy

    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit import run as fit_run
    from vida_bayes.fit.model import OscillatorModel
    from vida_bayes.fit.paper import paper_estimate
    from vida_bayes.fit.sampler import find_map
    from vida_bayes.simulate import simulate_oscillator
    from vida_bayes.simulate import calibration_rest, truth_from_prior

    card = load_card("sailboat_pitch")
    sim_rng, fit_seed, _ = simulation_seeds(2025, 55)
    kwargs, theta_true = truth_from_prior(card, 180.0, 10.0, sim_rng)
    y = simulate_oscillator(duration=180.0, fps=10.0, rng=sim_rng, **kwargs).y
    rest = calibration_rest(card) or fit_run.RestSpec.from_card(card)
    model = OscillatorModel(y, 0.1, card, phenomenon=copy.copy(card.phenomenon).bind(y, 0.1, rest, {}))
    paper = paper_estimate(y, 0.1)
    rng = np.random.default_rng(fit_seed)
    lp_true = model(theta_true[None])[0]
    starts = candidate_starts(model, paper, card.sampler.n_starts)
    _, lp_peaks, _ = find_map(model, starts)
    assert lp_peaks < lp_true - 100  # the hard case this search exists for
    starts += screened_starts(model, paper, card.sampler.screen_draws, rng)
    best, lp_best, _ = staged_map(model, starts)
    assert lp_best >= lp_true - 2
    assert abs(best[0] - theta_true[0]) < 0.05  # ln omega0 within 5 %


def test_each_step_of_the_fit_is_callable_alone_and_builds_new_models(quick_card):
    """build_model -> find_mode -> refine_likelihood: ``auto`` on a record holding few decay times swaps
    in the debiased kind by building a new model; the first one is left as it was."""
    import dataclasses

    from vida_bayes.fit.likelihood import CorrelationWeighted, DebiasedWhittle, TaperedWhittle
    from vida_bayes.fit.paper import paper_estimate
    from vida_bayes.fit.run import AUTO_DEBIAS_DECAYS, RestSpec, build_model, refine_likelihood, resonance_decays
    from vida_bayes.fit.starts import find_mode

    r = simulate_oscillator(5.0, 0.1, white_psd(200.0), 60, FPS, 0.05, rng=4)  # 3 decay times
    card = dataclasses.replace(quick_card, likelihood="auto")
    model = build_model(r.y, 1 / FPS, card, RestSpec())
    assert isinstance(model.likelihood, TaperedWhittle) and model.phenomenon.kind == "none"
    mode = find_mode(model, paper_estimate(r.y, 1 / FPS), card.sampler, np.random.default_rng(0))
    assert resonance_decays(np.exp(mode.theta[1]), model.n, model.dt) < AUTO_DEBIAS_DECAYS
    refined, mode2 = refine_likelihood(model, mode, card)
    assert isinstance(refined.likelihood, DebiasedWhittle) and isinstance(model.likelihood, TaperedWhittle)
    assert len(mode2.results) > len(mode.results) and refined(mode2.theta[None])[0] == pytest.approx(mode2.log_prob, abs=1e-6)
    weighted, _ = refine_likelihood(model, mode, dataclasses.replace(card, bin_weights="correlation"))
    assert isinstance(weighted.likelihood, CorrelationWeighted) and weighted.likelihood.name.startswith("debiased_whittle")
    plain, same = refine_likelihood(model, mode, dataclasses.replace(card, likelihood="tapered_whittle"))
    assert plain is model and same is mode


def test_the_generic_card_goes_through_the_phenomenon_hooks(quick_card):
    """NoPhenomenon: no extra coordinates, no gain, zero extra terms, the floor coordinates allowed; a
    reference wind on a card without wind is a one-line input error."""
    from vida_bayes._errors import VidaInputError
    from vida_bayes.fit.phenomenon import NoPhenomenon
    from vida_bayes.fit.run import RestSpec, build_model

    r = simulate_oscillator(5.0, 0.4, white_psd(200.0), 60, FPS, 0.05, rng=4)
    model = build_model(r.y, 1 / FPS, quick_card, RestSpec())
    assert isinstance(model.phenomenon, NoPhenomenon) and model.ndim == 3 + model.n_knots
    theta = model.sample_prior(np.random.default_rng(1), 5)
    assert model.log_gain(theta) == (None, None)
    assert np.array_equal(model.phenomenon.extra_loglike(model, theta), np.zeros(5))
    assert model.floor_coordinates() is not None
    with pytest.raises(VidaInputError, match="--reference-wind needs a wind card"):
        build_model(r.y, 1 / FPS, quick_card, RestSpec(), {"reference_wind": (3.0, 0.5)})


def test_the_godambe_curvature_option_is_gone():
    from vida_bayes._errors import VidaInputError
    from vida_bayes.cards import card_from_dict, load_card

    raw = dict(load_card("generic_oscillator").raw)
    raw["likelihood"] = dict(raw.get("likelihood", {}), curvature_adjustment="godambe")
    with pytest.raises(VidaInputError, match="likelihood.curvature_adjustment: one of none, sandwich"):
        card_from_dict(raw)
