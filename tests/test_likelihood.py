"""The Whittle likelihood against the time-domain simulator (not circular) and its own reference."""
import dataclasses

import numpy as np
import pytest

from vida_bayes.fit.likelihood import (
    CorrelationWeighted,
    DebiasedWhittle,
    TaperedWhittle,
    correlation_at,
    make_likelihood,
    model_spectrum,
    taper,
    tapered_power,
    whittle_loglike,
)
from vida_bayes.fit.model import OscillatorModel
from vida_bayes.fit.spectrum import interpolation_matrix, knot_frequencies
from vida_bayes.oscillator import transfer_power
from vida_bayes.simulate import red_psd, simulate_oscillator, white_psd

FPS, N = 30.0, 1800


def _averaged_ratio(psd, sigma, n_sims=120, taper=True):
    omega0, gamma = 5.0, 0.4
    acc = 0.0
    for s in range(n_sims):
        r = simulate_oscillator(omega0, gamma, psd, N / FPS, FPS, sigma, rng=1000 + s)
        acc = acc + (tapered_power(r.y) if taper else tapered_power(r.y, fraction=0.0)) / n_sims
    nu = np.arange(1, N // 2)
    omega = 2 * np.pi * nu * FPS / N
    log_psd = np.log(psd(omega / (2 * np.pi)))[None, :]
    lam, _ = model_spectrum(omega, omega0, gamma, sigma, log_psd, np.log(psd(FPS / 2)), 1 / FPS, N)
    return acc / lam[0]


@pytest.mark.parametrize("psd,sigma", [(white_psd(100.0), 0.02), (red_psd(2000.0, 0.3, 5 / 3), 0.01)])
def test_expected_periodogram_matches_simulations(psd, sigma):
    ratio = _averaged_ratio(psd, sigma)
    # 120 exponential draws per bin: the mean over >= 100 bins has sd ~1 %; allow 5 %
    for lo, hi in [(0, 100), (100, 300), (300, 600), (600, N // 2 - 1)]:
        assert abs(ratio[lo:hi].mean() - 1) < 0.05, (lo, hi, ratio[lo:hi].mean())
    peak = slice(40, 56)  # around omega0 = 5 rad/s (bin 47.7)
    assert abs(ratio[peak].mean() - 1) < 0.1


def _high_band_response_ratio(n_sims=200):
    """Force-only records (white force to the fine grid's Nyquist frequency, no noise): averaged
    tapered periodogram over 9-15 Hz against every alias of the continuous-time response."""
    omega0, gamma, level, oversample = 5.0, 0.4, 100.0, 8
    acc = 0.0
    for s in range(n_sims):
        r = simulate_oscillator(omega0, gamma, white_psd(level), N / FPS, FPS, 0.0, rng=5000 + s, oversample=oversample)
        acc = acc + tapered_power(r.y) / n_sims
    f = np.arange(1, N // 2) * FPS / N
    grid_nyquist = 0.5 * FPS * oversample
    alias_sum = sum(transfer_power(2 * np.pi * (f + k * FPS), omega0, gamma) * (np.abs(f + k * FPS) < grid_nyquist)
                    for k in range(-oversample // 2, oversample // 2 + 1))
    expected = alias_sum * level / (2 * N / FPS)  # G |H|^2 / (2 N T) (the taper is normalised to unit power)
    band = f >= 9.0
    return float(np.mean(acc[band] / expected[band]))


@pytest.mark.parametrize("compensated", [True, False])
def test_simulated_force_keeps_its_spectrum_between_the_integrator_s_steps(compensated, monkeypatch):
    """The integrator interpolates the fine-grid force linearly (power x sinc^4(f h)): without the
    pre-emphasis the response over 9-15 Hz averaged 0.979 of the continuous-time one (2 % short at the
    frame Nyquist frequency); with it 0.9995, and applied twice 1.021.  200 records x 360 bins: the mean
    has sd 0.4 %."""
    import vida_bayes.integrator as integrator

    if not compensated:
        monkeypatch.setattr(integrator, "interpolation_compensated", lambda u: u)
    ratio = _high_band_response_ratio()
    if compensated:
        assert abs(ratio - 1.0) < 0.009, ratio
    else:
        assert ratio < 0.99, ratio


def test_untapered_periodogram_leaks_and_would_fail():
    # the reason for the taper: without it, leakage of a red spectrum swamps the high bins
    ratio = _averaged_ratio(red_psd(2000.0, 0.3, 5 / 3), 0.01, n_sims=30, taper=False)
    assert ratio[600:].mean() > 1.5


def test_periodogram_bins_are_exponential_and_uncorrelated():
    psd = red_psd(2000.0, 0.3, 5 / 3)
    ps = np.array([tapered_power(simulate_oscillator(5.0, 0.4, psd, N / FPS, FPS, 0.02, rng=s).y) for s in range(100)])
    nu = np.arange(1, N // 2)
    omega = 2 * np.pi * nu * FPS / N
    lam, _ = model_spectrum(omega, 5.0, 0.4, 0.02, np.log(psd(omega / 2 / np.pi))[None], np.log(psd(15.0)), 1 / FPS, N)
    z = ps / lam
    assert abs(np.mean(z**2) - 2.0) < 0.1  # E[Exp(1)^2] = 2
    corr = np.mean([np.corrcoef(z[:, i], z[:, i + 1])[0, 1] for i in range(60, 800)])
    assert abs(corr) < 0.03


# -- the dense, slow, obviously-correct references of each likelihood kind -------------------------------

def _h2(w, omega0, gamma):
    return 1.0 / ((omega0**2 - w**2) ** 2 + gamma**2 * w**2)


def _tapered_reference(model, theta, gain=None, gain_nyq=None):
    """Per walker and per bin: lambda = (|H|² G + aliases + 2 T sigma²) / (2 N T), the Whittle sum over bins."""
    out = []
    ws = 2 * np.pi / model.dt
    for i, th in enumerate(np.atleast_2d(theta)):
        omega0, gamma, sigma = np.exp(th[:3])
        knots = th[3 : 3 + model.n_knots]
        total = 0.0
        for k, w in enumerate(model.omega):
            log_g = model.B[k] @ knots + (0.0 if gain is None else gain[i, k])
            log_nyq = knots[-1] + (0.0 if gain_nyq is None else gain_nyq[i])
            s_x = _h2(w, omega0, gamma) * np.exp(log_g) + (_h2(w - ws, omega0, gamma) + _h2(w + ws, omega0, gamma)) * np.exp(log_nyq)
            lam = (s_x + 2 * model.dt * sigma**2) / (2 * model.n * model.dt)
            total -= np.log(lam) + model.power[k] / lam
        out.append(total)
    return np.array(out)


def _debiased_reference(record, fine, theta):
    """E|Z(nu)|² from the dense covariance: the autocovariance as the trapezoid sum of the one-sided
    spectrum S (aliases included) on the fine grid ``fine`` (Hz, 0..Nyquist), c(tau) = int_0^fN S(f)
    cos(2 pi f tau T) df, then g^H C g with g_t = (w_t e_t - W/N)/N (the mean removed, the taper)."""
    n, dt = record.n, record.dt
    ws = 2 * np.pi / dt
    w_fine = 2 * np.pi * fine
    B_fine = np.array([np.interp(np.log(fine), np.log(record.knots_hz), row) for row in np.eye(record.n_knots)]).T
    t = np.arange(n)
    wt = taper(n)
    df = np.full(n + 1, 1.0 / (2 * n * dt))
    df[[0, -1]] *= 0.5  # the trapezoid's end weights
    grid = np.arange(n + 1) / (2 * n * dt)  # the exact grid (the spectrum is sampled at ``fine``, DC at half a step)
    out = []
    for th in np.atleast_2d(theta):
        omega0, gamma, sigma = np.exp(th[:3])
        knots = th[3 : 3 + record.n_knots]
        s = (_h2(w_fine, omega0, gamma) * np.exp(B_fine @ knots)
             + (_h2(w_fine - ws, omega0, gamma) + _h2(w_fine + ws, omega0, gamma)) * np.exp(knots[-1]))
        lags = np.arange(n)
        c = (np.cos(2 * np.pi * np.outer(lags, grid) * dt) * (s * df)).sum(axis=1)
        C = c[np.abs(np.subtract.outer(lags, lags))] + sigma**2 * np.eye(n)
        row = []
        for nu in range(1, n // 2):
            e = np.exp(-2j * np.pi * nu * t / n)
            g = (wt * e - np.sum(wt * e) / n) / n
            row.append(np.real(np.conj(g) @ C @ g))
        out.append(row)
    return np.array(out)


def test_tapered_kind_equals_its_dense_reference_and_a_scalar_loop(generic_card):
    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), 20, FPS, 0.05, rng=3)
    model = OscillatorModel(r.y, 1 / FPS, dataclasses.replace(generic_card, likelihood="tapered_whittle"))
    assert isinstance(model.likelihood, TaperedWhittle)
    theta = model.sample_prior(np.random.default_rng(0), 16)
    fast = model.log_likelihood(theta)
    assert np.allclose(fast, _tapered_reference(model, theta), rtol=1e-10, atol=1e-6)
    loop = np.array([model.log_likelihood(th[None])[0] for th in theta])
    assert np.allclose(fast, loop, rtol=1e-12, atol=1e-8)
    gain = np.random.default_rng(1).normal(0, 1, (16, len(model.omega)))
    gain_nyq = np.random.default_rng(2).normal(0, 1, 16)
    with_gain = model.likelihood.log_likelihood(theta, lambda th, omega=None: (gain, gain_nyq))
    assert np.allclose(with_gain, _tapered_reference(model, theta, gain, gain_nyq), rtol=1e-10, atol=1e-6)


@pytest.mark.parametrize("n", [64, 65])  # even N folds the second DCT, odd N does not
def test_debiased_kind_equals_its_dense_reference(n, generic_card):
    """Both paths (the fast one, and the plain one a quality factor of 1000 takes) against the dense
    covariance, and the log-likelihood against the Whittle sum of that reference."""
    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), n / 10.0, 10.0, 0.05, rng=3)
    card = dataclasses.replace(generic_card, likelihood="debiased_whittle")
    model = OscillatorModel(r.y[:n], 0.1, card)
    lik = model.likelihood
    assert isinstance(lik, DebiasedWhittle)
    theta = model.sample_prior(np.random.default_rng(7), 4)
    theta[1, :2] = np.log(5.0), np.log(5e-3)  # quality factor 1000: the plain path
    ref = _debiased_reference(model.record, lik.freq_fine, theta)
    lam = lik.expected(theta)
    assert np.allclose(lam, ref, rtol=1e-9, atol=0)
    assert np.allclose(model.log_likelihood(theta), whittle_loglike(model.power, ref), rtol=1e-9, atol=0)
    lam2, force = model.expected_power(theta)
    assert np.array_equal(lam2, lam) and np.allclose(lam - force, (np.exp(theta[:, 2]) ** 2 / n)[:, None])
    bad = theta[:2].copy()
    bad[:, 0] = np.nan
    with np.errstate(all="ignore"):
        assert np.all(lik.log_likelihood(bad) == -np.inf)


def test_correlation_weighting_is_the_weighted_whittle_sum_on_either_kind(generic_card):
    """The wrapper: - sum_k w_k (log lambda_k + I_k / lambda_k) with lambda the base kind's, weights
    1 / (row sums of the bins' correlation), the base kind's expected periodogram unchanged."""
    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), 20, FPS, 0.05, rng=3)
    model = OscillatorModel(r.y, 1 / FPS, generic_card)
    theta = model.pack(5.0, 0.4, 0.05, np.log(red_psd(2000.0, 0.3, 5 / 3)(model.knots_hz)))
    corr = correlation_at(DebiasedWhittle(model.record), theta)
    others = theta + 0.05 * np.random.default_rng(2).standard_normal((5, len(theta)))
    for base in (TaperedWhittle(model.record), DebiasedWhittle(model.record)):
        weighted = CorrelationWeighted(base, corr)
        w = 1.0 / corr.sum(axis=1)
        assert np.array_equal(weighted.weights, w) and weighted.weights.min() < 0.9
        lam = base.expected(others)
        expect = -np.sum(w * (np.log(lam) + model.power / lam), axis=1)
        assert np.allclose(weighted.log_likelihood(others), expect, rtol=1e-12, atol=0)
        assert np.array_equal(weighted.expected_parts(others)[0], lam)
        assert weighted.name == base.name + ", bins weighted by their correlation"


def test_the_factory_gives_each_card_choice_its_kind(generic_card):
    r = simulate_oscillator(5.0, 0.4, white_psd(100.0), 20, FPS, 0.05, rng=3)
    record = OscillatorModel(r.y, 1 / FPS, generic_card).record
    assert type(make_likelihood("tapered_whittle", record)) is TaperedWhittle
    assert type(make_likelihood("debiased_whittle", record)) is DebiasedWhittle
    assert type(make_likelihood("auto", record)) is TaperedWhittle  # before a mode is known
    assert type(make_likelihood("auto", record, narrow=True)) is DebiasedWhittle
    assert type(make_likelihood("tapered_whittle", record, narrow=True)) is TaperedWhittle
    corr = np.eye(len(record.omega))
    weighted = make_likelihood("tapered_whittle", record, corr=corr)  # bin weights imply the debiased kind
    assert type(weighted) is CorrelationWeighted and type(weighted.base) is DebiasedWhittle


def test_log_prob_maps_non_finite_to_minus_inf(generic_card):
    r = simulate_oscillator(5.0, 0.4, white_psd(100.0), 60, FPS, 0.05, rng=3)
    model = OscillatorModel(r.y, 1 / FPS, generic_card)
    theta = model.sample_prior(np.random.default_rng(1), 4)
    theta[0, 0] = np.nan
    theta[1, 0] = np.log(1e6)  # outside the prior on omega0
    theta[2, 3:] = 800.0  # exp overflows
    out = model(theta)
    assert out[0] == -np.inf and out[1] == -np.inf and out[2] == -np.inf
    assert np.isfinite(out[3])
    assert not np.any(np.isnan(out)) and not np.any(out == np.inf)


def test_whittle_loglike_formula():
    p = np.array([1.0, 2.0, 0.5])
    lam = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 0.5]])
    ll = whittle_loglike(p, lam)
    assert np.allclose(ll, [-(0 + 1 + 0 + 2 + 0 + 0.5), -(np.log(2) * 2 + np.log(0.5) + 0.5 + 1 + 1)])


def test_knots_refuse_spacing_finer_than_the_identifiability_rule():
    from vida_bayes import VidaInputError

    with pytest.raises(VidaInputError, match="octaves apart"):
        knot_frequencies(1800, 1 / 30, 40, 1 / 3)
    k = knot_frequencies(1800, 1 / 30, 8, 1 / 3)
    B = interpolation_matrix(k, k)
    assert np.allclose(B, np.eye(8))
    assert np.allclose(interpolation_matrix(k, np.array([1e-9, 1e9])).sum(axis=1), 1.0)


def test_debiased_likelihood_follows_leakage_where_the_plain_one_cannot():
    """A JONSWAP sea seen through a hull: the spectrum drops by >50 decades below the peak."""
    import copy

    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import RestSpec

    card = load_card("sailboat_pitch")  # debiased_whittle
    ph = card.phenomenon
    acc = 0.0
    for s in range(30):
        rec = ph.simulate(card, 120, 10, np.random.default_rng(100 + s))
        acc = acc + tapered_power(rec.y) / 30
    p = rec.params
    model = OscillatorModel(rec.y, 0.1, card, phenomenon=copy.copy(ph).bind(rec.y, 0.1, RestSpec(), {}))
    theta = model.pack(p["omega0"], p["gamma"], p["sigma_noise"], np.zeros(model.n_knots),
                       extra=[np.log(8.0), np.log(1.0), np.log(1.0), np.log(6.0)])[None]
    debiased, _ = model.expected_power(theta)
    plain, _ = model.with_likelihood(TaperedWhittle(model.record)).expected_power(theta)  # the plain tapered Whittle
    f = model.spectrum.freq
    low = (f > 0.02) & (f < 0.08)  # below the sea's cut-off: only leaked power
    assert 0.7 < np.mean(acc[low] / debiased[0][low]) < 1.4
    assert np.mean(acc[low] / plain[0][low]) > 10
    band = (f > 0.1) & (f < 0.5)
    assert 0.8 < np.mean(acc[band] / debiased[0][band]) < 1.25


def _kernel_case(fps=FPS, n=N):
    from vida_bayes.cards import load_card

    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), n / fps, fps, 0.05, rng=3)
    return OscillatorModel(r.y[:n], 1 / fps, load_card("generic_oscillator"))


def test_whittle_kernel_fallback_walkers_equal_the_reference():
    """Walkers outside the fast path's accuracy bound go through the plain functions."""
    from vida_bayes.fit.likelihood.tapered import FAST_Q2_MAX

    model = _kernel_case()
    theta = model.sample_prior(np.random.default_rng(5), 8)
    o0, g, s, L = np.exp(theta[:, 0]), np.exp(theta[:, 1]), np.exp(theta[:, 2]), theta[:, 3 : 3 + model.n_knots]
    o0[1], g[1] = 5.0, 5.0 / (2 * np.sqrt(FAST_Q2_MAX))  # quality factor 1000: slow walker
    o0[2] = 1.2 * np.pi * FPS  # omega0 above Nyquist: slow walker
    g[3] = np.nan  # NaN -> -inf
    L[4] = 800.0  # exp overflows -> -inf, as the reference
    s[5] = 0.0  # no noise: still finite
    gain = np.random.default_rng(1).normal(0, 2, (8, len(model.omega)))
    gain_nyq = np.random.default_rng(2).normal(0, 2, 8)
    for aliases in (True, False):
        k = TaperedWhittle(model.record, aliases=aliases)
        for gn in ((None, None), (gain, gain_nyq)):
            ll = k.loglike(o0, g, s, L, *gn)
            log_psd = L @ model.B.T + (0 if gn[0] is None else gn[0])
            log_nyq = L[:, -1] + (0 if gn[1] is None else gn[1])
            with np.errstate(all="ignore"):
                lam, _ = model_spectrum(model.omega, o0, g, s, log_psd, log_nyq, model.dt, model.n, aliases=aliases)
                ref = whittle_loglike(model.power, lam)
            assert ll[3] == -np.inf and ll[4] == -np.inf and ref[3] == -np.inf
            fin = np.isfinite(ref)
            assert np.array_equal(fin, np.isfinite(ll))
            assert np.allclose(ll[fin], ref[fin], rtol=1e-10, atol=0)
            assert np.allclose(ll[[1, 2]], ref[[1, 2]], rtol=1e-13, atol=0)  # computed by the reference itself
            single = np.array([k.loglike(o0[i : i + 1], g[i : i + 1], s[i : i + 1], L[i : i + 1],
                                         *(None if a is None else a[i : i + 1] for a in gn))[0] for i in range(8)])
            assert np.allclose(single[fin], ll[fin], rtol=1e-12, atol=0)


@pytest.mark.parametrize("m", [899, 900, 9, 2, 1])
def test_sum_log_bins_equals_the_direct_sum_and_falls_back_where_products_leave_the_normal_range(m):
    from vida_bayes.fit.likelihood._fast import sum_log_bins

    rng = np.random.default_rng(m)
    x = np.exp(rng.normal(0.0, 8.0, (m, 12)))  # powers over ~7 decades either way
    with np.errstate(all="ignore"):
        x[0, 1] = 0.0
        x[-1, 2] = np.nan
        x[:, 3] = 1e-60  # products of eight underflow
        x[:, 4] = 1e60  # and overflow
        x[0, 5] = -1.0
        if m > 1:
            x[1, 5] = -2.0  # a positive product of two negative powers: must not pass as finite
        x[:, 6] = 0.3
        x[0, 6] = 1e-315  # its products are subnormal, rounded to a few digits: summed directly
        direct = np.log(x).sum(axis=0)
    before = x.copy()
    got = sum_log_bins(x, np.empty_like(x))
    assert np.array_equal(x, before, equal_nan=True)
    fin = np.isfinite(direct)
    assert np.array_equal(fin, np.isfinite(got))
    assert np.array_equal(np.isnan(direct), np.isnan(got))
    assert np.allclose(got[fin], direct[fin], rtol=1e-13, atol=1e-12)
    assert np.array_equal(got[~fin & ~np.isnan(direct)], direct[~fin & ~np.isnan(direct)])


def test_debiased_expectation_models_the_mean_removal_at_the_lowest_bins():
    """A sailboat_pitch prior draw (calibration seed 2025, simulation 12) whose lowest bins hold only
    leaked power: 100 simulated records' averaged periodogram against the model.  Without the mean
    terms the first eight bins averaged 1.3-4.7x the model (the mean of a narrow-band record leaks
    through the taper's transform)."""
    import copy

    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import RestSpec
    from vida_bayes.simulate import truth_from_prior

    card = load_card("sailboat_pitch")
    sim_rng, _, _ = simulation_seeds(2025, 12)
    kwargs, theta = truth_from_prior(card, 180.0, 10.0, sim_rng)
    acc = 0.0
    for k in range(100):
        y = simulate_oscillator(duration=180.0, fps=10.0, rng=np.random.default_rng(1000 + k), **kwargs).y
        acc = acc + tapered_power(y) / 100
    model = OscillatorModel(y, 0.1, card, phenomenon=copy.copy(card.phenomenon).bind(y, 0.1, RestSpec(), {}))
    lam, _ = model.expected_power(theta[None])
    ratio = acc[:8] / lam[0, :8]
    assert 0.8 < ratio.mean() < 1.25, ratio


@pytest.mark.parametrize("n", [96, 97])
def test_bin_correlation_equals_the_dense_covariance_of_the_tapered_dft(n, monkeypatch):
    """cov(Z_j, Z_k) = g_j^H C g_k and E[Z_j Z_k] = g_j^T C g_k (g as above); cov(I_j, I_k) =
    |cov|² + |pseudo|² for Gaussian Z: the correlation against that, built directly for n = 96 and 97,
    and the same when the rows are computed five at a time."""
    from scipy.linalg import toeplitz

    from vida_bayes.fit.likelihood import bin_correlation, bin_correlation_weights
    from vida_bayes.fit.likelihood import weighted

    sigma = 0.2
    lags = np.arange(n)
    autocov = np.exp(-0.05 * lags) * np.cos(0.9 * lags)  # a narrow-band record: correlated bins
    C = toeplitz(autocov) + sigma**2 * np.eye(n)
    w, t = taper(n), np.arange(n)
    bins = np.arange(1, n // 2)
    G = []
    for nu in bins:
        e = np.exp(-2j * np.pi * nu * t / n)
        G.append((w * e - np.sum(w * e) / n) / n)
    G = np.array(G)
    cov = np.conj(G) @ C @ G.T
    pseudo = G @ C @ G.T
    c2 = np.abs(cov) ** 2 + np.abs(pseudo) ** 2
    expected = c2 / np.sqrt(np.outer(np.diag(c2), np.diag(c2)))
    corr = bin_correlation(autocov, sigma, n, bins)
    assert np.allclose(corr, expected, rtol=1e-9, atol=1e-14)
    weights = bin_correlation_weights(corr)
    assert weights.min() < 0.7 < weights.max() <= 1.0  # the record does have correlated bins
    monkeypatch.setattr(weighted, "CORRELATION_BLOCK_BYTES", 16 * 2 * n * 5)
    assert np.allclose(bin_correlation(autocov, sigma, n, bins), expected, rtol=1e-9, atol=1e-14)


def test_bin_correlation_of_a_boat_matches_simulated_records():
    """sailboat_pitch simulation 21 (calibration seed 2025), whose bins below 0.1 Hz hold mostly leaked
    power: the model's correlation of the periodogram values, averaged over bands, against 200 simulated
    records' sample correlation (measured: 0.656 against 0.653 below 0.05 Hz, 0.064 against
    0.062 at 0.6-1 Hz); and the weights there far below 1, near 1 above 2 Hz."""
    import copy

    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.likelihood import bin_correlation_weights
    from vida_bayes.fit.run import RestSpec
    from vida_bayes.simulate import truth_from_prior

    card = load_card("sailboat_pitch")
    sim_rng, _, _ = simulation_seeds(2025, 21)
    kwargs, theta = truth_from_prior(card, 180.0, 10.0, sim_rng)
    P = np.array([tapered_power(simulate_oscillator(duration=180.0, fps=10.0, rng=np.random.default_rng(5000 + k),
                                                    **kwargs).y) for k in range(200)])
    y = simulate_oscillator(duration=180.0, fps=10.0, rng=np.random.default_rng(1), **kwargs).y
    model = OscillatorModel(y, 0.1, card, phenomenon=copy.copy(card.phenomenon).bind(y, 0.1, RestSpec(), {}))
    corr = correlation_at(DebiasedWhittle(model.record), theta, model.log_gain)
    mc = np.corrcoef(P.T)
    f = np.arange(1, P.shape[1] + 1) / 180.0
    for lo, hi, tol in ((0.0, 0.05, 0.08), (0.05, 0.1, 0.08), (0.6, 1.0, 0.03), (1.0, 2.0, 0.02)):
        band = np.flatnonzero((f >= lo) & (f < hi))
        off = ~np.eye(len(band), dtype=bool)
        m, e = corr[np.ix_(band, band)][off].mean(), mc[np.ix_(band, band)][off].mean()
        assert abs(m - e) < tol, (lo, hi, m, e)
    weights = bin_correlation_weights(corr)
    assert weights[f < 0.05].max() < 0.3 and weights[f > 2].min() > 0.85


def test_weighted_score_variability_is_j_not_h():
    """The Godambe ingredients on sailboat_pitch simulation 21: over 200 time-domain records at the truth,
    the weighted Whittle score's variance matches ``J = G'W R W G`` (measured 0.95-1.05 of it along the
    resonance, the hull and the sea state), while ``H = G'W G``, what the weighted likelihood's curvature
    claims, overstates it by 1.4-2.3 there: the reason for the sandwich map."""
    import copy

    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.likelihood import bin_correlation_weights
    from vida_bayes.fit.run import RestSpec
    from vida_bayes.fit.sandwich import log_expected_jacobian
    from vida_bayes.simulate import truth_from_prior

    card = load_card("sailboat_pitch")
    sim_rng, _, _ = simulation_seeds(2025, 21)
    kwargs, theta = truth_from_prior(card, 180.0, 10.0, sim_rng)
    P = np.array([tapered_power(simulate_oscillator(duration=180.0, fps=10.0, rng=np.random.default_rng(5000 + k),
                                                    **kwargs).y) for k in range(200)])
    y = simulate_oscillator(duration=180.0, fps=10.0, rng=np.random.default_rng(1), **kwargs).y
    model = OscillatorModel(y, 0.1, card, phenomenon=copy.copy(card.phenomenon).bind(y, 0.1, RestSpec(), {}))
    debiased = DebiasedWhittle(model.record)
    corr = correlation_at(debiased, theta, model.log_gain)
    w = bin_correlation_weights(corr)
    G = log_expected_jacobian(debiased, model.log_gain, theta)
    lam = debiased.expected(theta[None], model.log_gain)[0]
    scores = ((P / lam - 1) * w) @ G
    mc = np.diag(np.cov(scores.T))
    H = np.diag(G.T @ (w[:, None] * G))
    J = np.diag((w[:, None] * G).T @ corr @ (w[:, None] * G))
    for name in ("log_omega0", "log_hull_along", "log_draft", "log_hs", "log_tp"):
        j = model.names.index(name)
        assert 0.8 < mc[j] / J[j] < 1.25, (name, mc[j] / J[j])  # 200 records: the ratio's sd is 0.1
    for name in ("log_omega0", "log_hull_along", "log_tp"):
        j = model.names.index(name)
        assert mc[j] / H[j] < 0.8, (name, mc[j] / H[j])


def test_sandwich_draw_map_gives_the_draws_the_godambe_spread():
    from vida_bayes.fit.sandwich import sandwich_draw_map

    rng = np.random.default_rng(3)
    m, d = 300, 4
    G = rng.standard_normal((m, d))
    lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
    R = np.where(lag == 0, 1.0, 0.4 * np.exp(-lag / 4.0))
    w = 1.0 / R.sum(axis=1)
    P = np.diag([0.0, 0.0, 5.0, 50.0])  # flat priors on two coordinates, informative on two
    H = G.T @ (w[:, None] * G)
    J = (w[:, None] * G).T @ R @ (w[:, None] * G)
    Om, ratios = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0)
    assert np.all(ratios > 1)
    target = np.linalg.inv(P + H @ np.linalg.solve(J, H))
    assert np.allclose(Om @ np.linalg.inv(H + P) @ Om.T, target, rtol=1e-6, atol=1e-12)
    # draws of the unadjusted Gaussian posterior, mapped about their mean: the target's covariance
    draws = rng.multivariate_normal(np.zeros(d), np.linalg.inv(H + P), size=20000)
    mapped = draws.mean(axis=0) + (draws - draws.mean(axis=0)) @ Om.T
    assert np.allclose(np.cov(mapped.T), target, rtol=0.05, atol=0.02 * np.sqrt(np.outer(np.diag(target), np.diag(target))).max())
    # independent bins: the identity
    Om0, _ = sandwich_draw_map(G, None, np.eye(m), P)
    assert np.allclose(Om0, np.eye(d))
    # whitened by the draws' own covariance: the same map when that is the mode's Gaussian
    Om_d, _ = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, draws_cov=np.linalg.inv(H + P))
    assert np.allclose(Om_d, Om, rtol=1e-6, atol=1e-9)


def test_informed_spread_is_one_for_the_modes_gaussian_and_grows_with_a_wider_posterior():
    from vida_bayes.fit.sandwich import informed_spread

    rng = np.random.default_rng(8)
    m, d = 300, 4
    G = rng.standard_normal((m, d))
    lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
    R = np.where(lag == 0, 1.0, 0.4 * np.exp(-lag / 4.0))
    w = 1.0 / R.sum(axis=1)
    P = np.diag([0.0, 0.0, 5.0, 50.0])
    cov = np.linalg.inv(G.T @ (w[:, None] * G) + P)
    v = informed_spread(G, w, R, P, cov)
    assert len(v) > 0 and np.allclose(v, 1.0)
    assert np.allclose(informed_spread(G, w, R, P, 9.0 * cov), 9.0)  # three times wider in sd
    assert len(informed_spread(G, None, np.eye(m), 1e9 * np.eye(d), cov)) == 0  # the prior rules: nothing adjusted


def test_sandwich_leaves_alone_a_direction_where_the_draws_are_wider_than_the_modes_gaussian():
    """Draws three times wider (in sd) than the mode's curvature says along one informed direction: the
    map keeps that direction's spread and still narrows the others; without the gate it narrows it too."""
    from vida_bayes.fit.sandwich import SANDWICH_MAX_SPREAD, informed_spread, sandwich_draw_map

    rng = np.random.default_rng(3)
    m, d = 300, 4
    G = rng.standard_normal((m, d))
    lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
    R = np.where(lag == 0, 1.0, 0.4 * np.exp(-lag / 4.0))
    w = 1.0 / R.sum(axis=1)
    P = np.diag([1.0, 2.0, 5.0, 50.0])  # distinct shares, so the widened direction is an eigenvector
    H = G.T @ (w[:, None] * G)
    L = np.linalg.cholesky(H + P)
    Li = np.linalg.inv(L)
    _, U = np.linalg.eigh(Li @ H @ Li.T)
    wide = U[:, -1]  # the best-informed direction, in coordinates z = L' x
    cov = Li.T @ (np.eye(d) + 8.0 * np.outer(wide, wide)) @ Li  # its variance 9, the others' 1
    spread = informed_spread(G, w, R, P, cov, min_share=0.0)
    assert np.isclose(spread.max(), 9.0) and np.allclose(np.sort(spread)[:-1], 1.0)
    var_z = lambda Om, u: float(u @ L.T @ Om @ cov @ Om.T @ L @ u)  # noqa: E731
    Om, ratios = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, draws_cov=cov)
    assert SANDWICH_MAX_SPREAD < 9.0 and len(ratios) == d - 1
    assert np.isclose(var_z(Om, wide), 9.0, rtol=1e-9)  # left alone
    assert np.all(ratios > 3) and all(var_z(Om, U[:, j]) < 0.5 for j in range(d - 1))  # the rest narrowed (0.28-0.35)
    Om_all, ratios_all = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, draws_cov=cov, max_spread=np.inf)
    # ungated, the precision sized for the mode narrows the wide direction 27-fold in variance (9 to 0.34)
    assert len(ratios_all) == d and var_z(Om_all, wide) < 1.0


def test_sandwich_whitened_by_the_draws_keeps_a_bounded_flat_direction_in_place():
    """A damping the record barely sees, with a flat prior (zero precision) whose bounds hold the draws:
    whitened by H + P, the map claimed a spread of hundreds there and threw it far out (97 % of a pitch
    record's mapped draws left the prior); whitened by the draws, it moves every coordinate by at most a
    few of its own sd, and the covariance becomes (draws_cov^-1 + Delta)^-1.  The draws are the mode's
    Gaussian given the bounded coordinate, which is uniform on (-1, 1)."""
    from vida_bayes.fit.sandwich import informed_spread, sandwich_draw_map

    rng = np.random.default_rng(5)
    m, d = 300, 4
    G = rng.standard_normal((m, d))
    G[:, 1] = 1e-4 * G[:, 1] + 2e-3 * G[:, 0]  # nearly flat, and tied to a sharp direction
    lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
    R = np.where(lag == 0, 1.0, 0.4 * np.exp(-lag / 4.0))
    w = 1.0 / R.sum(axis=1)
    P = np.diag([0.0, 0.0, 5.0, 50.0])
    Q = G.T @ (w[:, None] * G) + P
    rest = [0, 2, 3]
    Qr = Q[np.ix_(rest, rest)]
    draws = np.empty((4000, d))
    draws[:, 1] = rng.uniform(-1.0, 1.0, size=4000)
    draws[:, rest] = -np.outer(draws[:, 1], np.linalg.solve(Qr, Q[rest, 1]))
    draws[:, rest] += rng.multivariate_normal(np.zeros(3), np.linalg.inv(Qr), size=4000)
    sd = draws.std(axis=0)
    draws_cov = np.cov(draws.T)
    assert np.all(informed_spread(G, w, R, P, draws_cov) < 1.1)  # measured 0.03-1.04: the gate does not act
    for cov, worst in ((None, None), (draws_cov, 4.0)):
        Om, _ = sandwich_draw_map(G, w, R, P, max_ratio=4.0, draws_cov=cov)
        moved = np.abs((draws - draws.mean(axis=0)) @ (Om - np.eye(d)).T) / sd
        if worst is None:
            assert moved[:, 1].max() > 30  # the H + P whitening: the flat coordinate thrown far out (measured 81 sd)
        else:
            assert moved.max() < worst, moved.max(axis=0)  # measured: 0.03 sd for the flat one, 2.1 at most
            assert moved[:, 1].max() < 0.1
            assert np.all(np.diag(Om @ draws_cov @ Om.T) <= np.diag(draws_cov) * (1 + 1e-9))  # only narrows
            assert np.diag(Om @ draws_cov @ Om.T)[0] < 0.8 * draws_cov[0, 0]  # the sharp directions still narrowed


def test_sandwich_given_held_coordinates_leaves_them_and_narrows_the_others_given_them():
    """``held``: the held coordinates' draws are untouched, and the others' distribution given them gets
    the Godambe spread of the sub-model with the held ones fixed, (P_AA + H_AA J_AA^-1 H_AA)^-1; the
    joint map instead moves the held coordinate too."""
    from vida_bayes.fit.sandwich import informed_spread, sandwich_draw_map

    rng = np.random.default_rng(11)
    m, d = 300, 4
    G = rng.standard_normal((m, d))
    lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
    R = np.where(lag == 0, 1.0, 0.4 * np.exp(-lag / 4.0))
    w = 1.0 / R.sum(axis=1)
    P = np.diag([0.0, 1.0, 5.0, 50.0])
    H = G.T @ (w[:, None] * G)
    J = (w[:, None] * G).T @ R @ (w[:, None] * G)
    cov = np.linalg.inv(H + P)
    F, A = [2], [0, 1, 3]
    Om, ratios = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, draws_cov=cov, held=F)
    assert len(ratios) == len(A) and np.all(ratios > 1)
    assert np.array_equal(Om[F], np.eye(d)[F])  # the held row: the identity, bitwise
    mapped = Om @ cov @ Om.T
    assert np.allclose(mapped[np.ix_(F, F)], cov[np.ix_(F, F)], rtol=1e-12)  # its marginal unchanged
    cond = mapped[np.ix_(A, A)] - mapped[np.ix_(A, F)] @ np.linalg.solve(mapped[np.ix_(F, F)], mapped[np.ix_(F, A)])
    HA, JA = H[np.ix_(A, A)], J[np.ix_(A, A)]
    target = np.linalg.inv(P[np.ix_(A, A)] + HA @ np.linalg.solve(JA, HA))
    assert np.allclose(cond, target, rtol=1e-6, atol=1e-12)
    # the regression on the held coordinate is kept: E[x_A | x_F] has the same slope after the map
    slope = lambda S: np.linalg.solve(S[np.ix_(F, F)], S[np.ix_(F, A)])  # noqa: E731
    assert np.allclose(slope(mapped), slope(cov), rtol=1e-6, atol=1e-12)
    # without draws_cov: the mode's Gaussian, the same map
    Om_q, _ = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, held=F)
    assert np.allclose(Om_q, Om, rtol=1e-6, atol=1e-9)
    # the joint map (nothing held) moves the held coordinate
    Om_joint, _ = sandwich_draw_map(G, w, R, P, min_share=0.0, max_ratio=100.0, draws_cov=cov, held=[])
    assert np.abs(Om_joint[F] - np.eye(d)[F]).max() > 0.01
    assert np.allclose(informed_spread(G, w, R, P, cov, min_share=0.0, held=F), 1.0)


@pytest.mark.parametrize("n", [2, 11, 1800, 1801])
@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.33, 1.0])
def test_tukey_window_equals_scipys(n, fraction):
    from scipy.signal.windows import tukey

    from vida_bayes.fit.likelihood import tukey_window

    assert np.allclose(tukey_window(n, fraction), tukey(n, fraction), rtol=0, atol=1e-12)
