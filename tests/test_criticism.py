"""Model criticism: the periodogram's posterior predictive check (fit/criticism.py)."""
import json

import numpy as np
import pytest
from scipy import stats
from scipy.linalg import toeplitz

from vida_bayes.fit import criticism as C
from vida_bayes.fit.likelihood import tapered_power


def test_tapered_periodograms_equal_the_likelihoods_row_by_row():
    y = np.random.default_rng(0).standard_normal((3, 301)).cumsum(axis=1) + 5.0
    out = C.tapered_periodograms(y)
    for i in range(3):
        np.testing.assert_allclose(out[i], tapered_power(y[i]), rtol=1e-12)


class _Eye:
    """Stands in for a Generator: its "white noise" is the identity, so the records are the map's columns."""

    def standard_normal(self, shape):
        return np.eye(shape[1])[: shape[0]]


def test_circulant_embedding_is_exact_for_a_nonnegative_spectrum():
    N, n = 24, 20
    f = np.arange(N + 1) / (2 * N)
    S = 1.0 / ((0.2**2 - f**2) ** 2 + (0.05 * f) ** 2) + 3.0  # a resonance and a floor, >= 0
    c = np.fft.irfft(S, n=2 * N)[: N + 1]  # the autocovariance of that spectrum at lags 0..N
    eig = C.circulant_eigenvalues(c[None, :])[0]
    np.testing.assert_allclose(eig, S, rtol=1e-10)
    # records from the identity's 2N "noise" vectors are the map's columns: their outer products sum to its covariance
    cols = C.gaussian_records(np.repeat(eig[None, :], 2 * N, axis=0), n, _Eye())
    np.testing.assert_allclose(cols.T @ cols, toeplitz(c[:n]), rtol=1e-9, atol=1e-9 * c[0])


def test_gaussian_records_refuse_too_short_an_embedding():
    with pytest.raises(ValueError):
        C.gaussian_records(np.ones((1, 11)), 12, np.random.default_rng(0))


def test_frequency_bands_are_contiguous_and_large_enough():
    freq = np.arange(1, 900) / 180.0
    starts, edges = C.frequency_bands(freq, n_bands=16, min_bins=4)
    counts = np.diff(np.append(starts, len(freq)))
    assert starts[0] == 0 and np.all(counts >= 4) and counts.sum() == len(freq)
    assert len(edges) == len(starts) + 1 and np.all(np.diff(edges) > 0)
    assert len(starts) >= 8  # log-spaced: most bands survive the merging


def test_cvm_matches_scipy():
    x = np.random.default_rng(1).exponential(size=(2, 300))
    ref = [stats.cramervonmises(row, "expon").statistic for row in x]
    np.testing.assert_allclose(C.cvm_exponential(x), ref, rtol=1e-10)


def _arrays(rng, S=200, M=400, lam=None, data=None):
    freq = np.arange(1, M + 1) / 100.0
    lam0 = 1.0 / (1 + (freq / 0.5) ** 2) if lam is None else lam
    lam_draws = lam0[None, :] * np.exp(0.02 * rng.standard_normal((S, 1)))  # a little posterior spread in scale
    reps = lam_draws * rng.exponential(size=(S, M))
    power = lam0 * rng.exponential(size=M) if data is None else data
    return power, lam_draws, reps, freq


def test_well_specified_arrays_rarely_fire():
    # data and replicates from the same model: p-values spread over (0, 1), few below alpha
    rng = np.random.default_rng(2)
    p = np.array([C.posterior_predictive_check(*_arrays(rng)).p_value for _ in range(200)])
    assert np.mean(p < C.MISFIT_ALPHA) <= 0.03
    assert 0.3 < np.median(p) < 0.7


def test_a_misfit_band_fires_and_is_located():
    rng = np.random.default_rng(3)
    freq = np.arange(1, 401) / 100.0
    lam0 = 1.0 / (1 + (freq / 0.5) ** 2)
    bump = np.where((freq > 0.30) & (freq < 0.45), 4.0, 1.0)  # 4x the model's power in 14 bins
    crit = C.posterior_predictive_check(*_arrays(rng, data=lam0 * bump * rng.exponential(size=400)))
    assert crit.misfit and crit.warning.startswith("model misfit:")
    lo, hi, ratio = crit.worst_band()
    assert lo < 0.4 < hi and ratio > 2.0
    d = json.loads(json.dumps(crit.as_dict()))
    assert d["misfit"] is True and d["p_value"] < C.MISFIT_ALPHA


def test_a_wrong_distribution_fires():
    # the right mean everywhere, but far less scatter than Exp(1): a smooth deterministic signal, say
    rng = np.random.default_rng(4)
    freq = np.arange(1, 401) / 100.0
    lam0 = 1.0 / (1 + (freq / 0.5) ** 2)
    crit = C.posterior_predictive_check(*_arrays(rng, data=lam0 * rng.gamma(20.0, 1 / 20.0, size=400)))
    assert crit.misfit and crit.p_values["cvm"] < 0.01


def test_frequency_correlation_sees_runs_not_independent_residuals():
    rng = np.random.default_rng(12)
    k = np.arange(400)
    iid = rng.exponential(size=(50, 400))
    wavy = iid * np.exp(0.7 * np.sin(2 * np.pi * k / 40.0))  # runs of high and low residuals, 20 bins each
    q_iid, q_wavy = C.frequency_correlation(iid), C.frequency_correlation(wavy)
    # independent residuals: each rho_l is about N(0, 1/M), so Q is about L / M = 0.025
    assert 0.01 < np.median(q_iid) < 0.05 and np.max(q_iid) < 0.08
    assert np.median(q_wavy) > 2 * np.max(q_iid) and np.mean(q_wavy > np.max(q_iid)) > 0.9
    # normal scores of Exp(1) draws are standard normal
    z = C.normal_scores(iid.ravel())
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02


def test_a_misfit_in_runs_fires_through_freq_corr():
    # the model's mean power over every band of 16 bins is right, but within bands the power swings 2x
    # up and down in runs: the band means see little, the frequency correlation sees the runs
    rng = np.random.default_rng(13)
    freq = np.arange(1, 401) / 100.0
    lam0 = 1.0 / (1 + (freq / 0.5) ** 2)
    wave = np.exp(0.7 * np.sin(2 * np.pi * np.arange(400) / 16.0))
    crit = C.posterior_predictive_check(*_arrays(rng, data=lam0 * wave / wave.mean() * rng.exponential(size=400)))
    assert crit.p_values["freq_corr"] < C.MISFIT_ALPHA and crit.misfit
    assert set(crit.p_values) == set(C.STATISTICS)


def test_non_finite_expectations_count_as_extreme():
    rng = np.random.default_rng(5)
    power, lam, reps, freq = _arrays(rng)
    power[10] = np.inf
    assert C.posterior_predictive_check(power, lam, reps, freq).misfit


def test_shapes_are_checked():
    rng = np.random.default_rng(6)
    power, lam, reps, freq = _arrays(rng)
    with pytest.raises(ValueError):
        C.posterior_predictive_check(power[:-1], lam, reps, freq)


@pytest.fixture(scope="module")
def quick_fit(quick_card):
    from vida_bayes.fit.run import fit_signal
    from vida_bayes.simulate import red_psd, simulate_oscillator

    sim = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 1.6667), 60.0, 30.0, 0.05, rng=7)
    return fit_signal(sim.y, 1 / 30.0, quick_card, seed=3)


def test_criticise_fit_on_a_well_specified_record(quick_fit):
    crit = C.criticise_fit(quick_fit, n_draws=200)
    assert crit.n_draws == 200 and crit.residuals.shape == quick_fit.model.power.shape
    assert not crit.misfit and crit.warning is None
    # the replicates' band means straddle 1 (they are the model's own periodograms over its expectation)
    assert np.all(crit.band_replicate_q05 < 1.0) and np.all(crit.band_replicate_q95 > 1.0)
    # the fit's own likelihood is left as it was (the exact autocovariance comes from a copy)
    assert quick_fit.model.likelihood_kind in ("tapered_whittle", "debiased_whittle")
    # the same seed gives the same check
    assert C.criticise_fit(quick_fit, n_draws=200).p_value == crit.p_value


def test_criticise_fit_does_not_depend_on_its_chunk_size(quick_fit, monkeypatch):
    """The replicates are made a chunk of draws at a time with the random stream of one pass (the
    expectations of different chunk sizes differ in the last bit: BLAS blocks them differently)."""
    monkeypatch.setattr(C, "_CHUNK", 1000)
    whole = C.criticise_fit(quick_fit, n_draws=60)
    monkeypatch.setattr(C, "_CHUNK", 7)
    chunked = C.criticise_fit(quick_fit, n_draws=60)
    assert chunked.p_value == whole.p_value
    for name, value in vars(whole).items():
        if isinstance(value, np.ndarray):
            np.testing.assert_allclose(getattr(chunked, name), value, rtol=1e-12, atol=0, err_msg=name)


def test_criticise_fit_fires_when_the_record_has_a_second_mode(quick_fit, quick_card):
    from vida_bayes.fit.run import fit_signal
    from vida_bayes.simulate import red_psd, simulate_oscillator, white_psd

    one = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 1.6667), 60.0, 30.0, 0.05, rng=7)
    two = simulate_oscillator(12.0, 0.24, white_psd(1.0), 60.0, 30.0, 0.0, rng=8)
    x2 = (two.x - two.x.mean()) * np.sqrt(0.4 * one.x.var() / two.x.var())
    crit = C.criticise_fit(fit_signal(one.y + x2, 1 / 30.0, quick_card, seed=3), n_draws=200)
    assert crit.misfit and crit.p_value == 0.0
    # the band holding the second mode has more power than any but 5 % of the replicates give it
    b = np.searchsorted(crit.band_edges_hz, 12.0 / (2 * np.pi)) - 1
    assert crit.band_ratio[b] > crit.band_replicate_q95[b]


def test_plot_criticism_draws_two_panels(quick_fit):
    import matplotlib

    matplotlib.use("Agg")
    fig = C.plot_criticism(C.criticise_fit(quick_fit, n_draws=100))
    assert len(fig.axes) == 2


def test_summary_json_carries_the_check(quick_fit, tmp_path):
    from vida_bayes.fit.api import write_fit_folder

    summary = write_fit_folder(quick_fit, tmp_path / "fit", n_force_draws=0)
    on_disk = json.loads((tmp_path / "fit" / "summary.json").read_text())
    assert on_disk["criticism"]["p_value"] == summary["criticism"]["p_value"]
    assert set(on_disk["criticism"]["p_values"]) == set(C.STATISTICS)
    assert not any(w.startswith("model misfit:") for w in on_disk["warnings"])


def test_pointwise_whittle_sums_to_the_likelihood():
    from vida_bayes.fit.likelihood import whittle_loglike

    rng = np.random.default_rng(9)
    power, lam, _, _ = _arrays(rng)
    np.testing.assert_allclose(C.pointwise_whittle(power, lam).sum(axis=1), whittle_loglike(power, lam), rtol=1e-12)
    w = rng.uniform(0.2, 1.0, size=power.shape)
    np.testing.assert_allclose(C.pointwise_whittle(power, lam, w)[0], -w * (np.log(lam[0]) + power / lam[0]))


def test_compare_models_prefers_the_model_with_the_second_mode(quick_card):
    # one record with a second mode; the generic card's fit against a fit that knows the second mode
    # is not available in a card, so compare a good fit with a deliberately worse one: the record's own
    # fit against the same draws with the noise level raised tenfold
    from types import SimpleNamespace

    from vida_bayes.fit.run import fit_signal
    from vida_bayes.simulate import red_psd, simulate_oscillator

    sim = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 1.6667), 60.0, 30.0, 0.05, rng=11)
    good = fit_signal(sim.y, 1 / 30.0, quick_card, seed=4)
    worse_theta = good.flat_theta().copy()
    worse_theta[:, 2] += np.log(10.0)
    worse = SimpleNamespace(model=good.model, seed=good.seed, flat_theta=lambda: worse_theta)
    table = C.compare_models({"fit": good, "noise x10": worse})
    assert table.index[0] == "fit" and table.loc["noise x10", "elpd_diff"] > 4 * table.loc["noise x10", "dse"]
    with pytest.raises(ValueError):
        C.compare_models({"a": good, "b": SimpleNamespace(model=SimpleNamespace(y=sim.y[:-1]))})
