"""Sea-state spectra: normalisation (m0 = H_s²/16), peak location, and the limits that reduce to PM/JONSWAP."""
import numpy as np
import pytest
from scipy.integrate import quad

from vida_bayes.phenomena import seas
from vida_bayes.phenomena.waves import jonswap_psd

#: A grid wide enough for every spectrum below to hold its m0 to 1e-6 (f in Hz).
F = np.linspace(1e-3, 3.0, 300001)


def m0(psd, r=5.0):
    """m0 on the grid F plus the tail beyond it, where S ~ f^-r (r = 5: PM, JONSWAP, the lambda = 1 component)."""
    return seas.spectral_moment(psd, F) + psd[-1] * F[-1] / (r - 1)


@pytest.mark.parametrize("r,s", [(5.0, 4.0), (5.0, 12.0), (3.5, 8.0), (9.0, 4.0), (4.0, 25.0)])
def test_generalised_pm_holds_hs_and_peaks_at_tp(r, s):
    hs, tp = 1.7, 9.0
    S = seas.generalised_pm(F, hs, tp, r, s)
    assert m0(S, r) == pytest.approx(hs**2 / 16, rel=1e-5)
    assert seas.peak_frequency(S, F) == pytest.approx(1 / tp, rel=1e-4)


def test_generalised_pm_normalisation_by_adaptive_quadrature():
    # independent of the grid: scipy's adaptive quadrature of the closed form
    hs, tp, r, s = 0.8, 17.0, 6.0, 14.0
    S = lambda f: float(seas.generalised_pm(f, hs, tp, r, s))  # noqa: E731
    val = quad(S, 0.0, 1 / tp, limit=200)[0] + quad(S, 1 / tp, np.inf, limit=200)[0]
    assert val == pytest.approx(hs**2 / 16, rel=1e-8)


def test_pierson_moskowitz_is_the_closed_form():
    hs, tp = 2.0, 8.0
    fp = 1 / tp
    f = np.linspace(0.02, 1.0, 500)
    expected = 5 / 16 * hs**2 * fp**4 * f**-5 * np.exp(-1.25 * (fp / f) ** 4)
    np.testing.assert_allclose(seas.pierson_moskowitz(f, hs, tp), expected, rtol=1e-12)


def test_a_steeper_cut_off_falls_faster_below_the_peak():
    hs, tp = 1.0, 10.0
    f = 0.7 / tp  # 30 % below the peak frequency
    assert seas.generalised_pm(f, hs, tp, 5.0, 12.0) < 1e-2 * seas.generalised_pm(f, hs, tp, 5.0, 4.0)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_exact_normalisation_and_dnv_factor(gamma):
    hs, tp = 1.3, 6.0
    S = seas.jonswap(F, hs, tp, gamma)
    assert m0(S) == pytest.approx(hs**2 / 16, rel=1e-5)
    assert seas.peak_frequency(S, F) == pytest.approx(1 / tp, rel=1e-3)
    # DNV-RP-C205's A_gamma = 1 - 0.287 ln gamma is within 2 % of the exact factor (1.8 % at gamma = 7)
    assert seas.jonswap_normalisation(gamma, exact=False) == pytest.approx(seas.jonswap_normalisation(gamma), rel=0.02)


def test_jonswap_gamma_one_is_pierson_moskowitz_and_matches_the_wave_card():
    f = np.linspace(0.03, 1.5, 400)
    np.testing.assert_allclose(seas.jonswap(f, 1.1, 7.0, 1.0), seas.pierson_moskowitz(f, 1.1, 7.0), rtol=1e-9)
    # with DNV's factor, the same function as the wave card's JONSWAP
    np.testing.assert_allclose(seas.jonswap(f, 1.1, 7.0, 3.3, exact=False), jonswap_psd(1.1, 7.0, 3.3)(f), rtol=1e-10)


def test_jonswap_sum_adds_energies():
    comps = [(1.0, 18.0, 5.0), (0.7, 7.0, 2.0)]
    S = seas.jonswap_sum(F, comps)
    assert m0(S) == pytest.approx((1.0**2 + 0.7**2) / 16, rel=1e-5)
    assert seas.significant_height(S, F) == pytest.approx(np.hypot(1.0, 0.7), rel=1e-5)  # the tail: < 1e-6
    # the swell peak is the larger and stands at 1/18 Hz
    assert seas.peak_frequency(S, F) == pytest.approx(1 / 18, rel=1e-3)


def test_ochi_hubble_holds_both_heights_and_reduces_to_pm():
    S = seas.ochi_hubble(F, 1.0, 18.0, 3.0, 0.8, 8.0, 1.0)
    assert m0(S) == pytest.approx((1.0**2 + 0.8**2) / 16, rel=1e-5)
    # two peaks: one at each T_p (the swell's lambda = 3 is narrow enough to stand clear of the wind sea)
    low = F < 0.09
    assert seas.peak_frequency(S[low], F[low]) == pytest.approx(1 / 18, rel=2e-3)
    high = F > 0.1
    assert seas.peak_frequency(S[high], F[high]) == pytest.approx(1 / 8, rel=2e-2)
    # lambda = 1 and no second component: Pierson-Moskowitz
    f = np.linspace(0.03, 1.5, 400)
    np.testing.assert_allclose(seas.ochi_hubble(f, 1.2, 9.0, 1.0, 0.0, 5.0, 1.0), seas.pierson_moskowitz(f, 1.2, 9.0),
                               rtol=1e-12)


def test_ochi_hubble_matches_the_omega_form_of_dnv():
    # DNV-RP-C205 Eq. 3.5.6 in omega (rad/s): S(w) = 1/4 sum ((4l+1)/4 wp^4)^l / Gamma(l) Hs^2 / w^(4l+1) exp(-(4l+1)/4 (wp/w)^4)
    from scipy.special import gamma as G

    def dnv(w, hs, tp, lam):
        wp = 2 * np.pi / tp
        return 0.25 * ((4 * lam + 1) / 4 * wp**4) ** lam / G(lam) * hs**2 / w ** (4 * lam + 1) * np.exp(
            -(4 * lam + 1) / 4 * (wp / w) ** 4)

    f = np.linspace(0.02, 1.0, 300)
    w = 2 * np.pi * f
    expected = 2 * np.pi * (dnv(w, 1.0, 16.0, 2.5) + dnv(w, 0.6, 6.0, 1.3))  # S_f = 2 pi S_w
    np.testing.assert_allclose(seas.ochi_hubble(f, 1.0, 16.0, 2.5, 0.6, 6.0, 1.3), expected, rtol=1e-10)


def test_log_spectrum_is_minus_infinity_at_zero_frequency():
    out = seas.log_generalised_pm(np.array([0.0, 0.1]), 1.0, 5.0)
    assert out[0] == -np.inf and np.isfinite(out[1])


def test_gaussian_sea_record_has_the_spectrum_height():
    rng = np.random.default_rng(3)
    psd = lambda f: seas.ochi_hubble(f, 1.0, 18.0, 3.0, 0.8, 8.0, 1.0)  # noqa: E731
    t, eta = seas.gaussian_sea_record(psd, 20000.0, 0.25, rng)
    assert t[1] - t[0] == pytest.approx(0.25)
    # 4 std of a long record within 3 % of H_s = sqrt(1 + 0.64) (sampling sd of the std ~ 1 % here)
    assert 4 * eta.std() == pytest.approx(np.hypot(1.0, 0.8), rel=0.03)


def test_jonswap_rejects_gamma_below_one():
    with pytest.raises(ValueError):
        seas.jonswap_normalisation(0.5)


LOGN = lambda median, sigma=0.5: {"dist": "lognormal", "median": median, "sigma": sigma}  # noqa: E731


def test_sea_models_evaluate_their_spectra_per_walker():
    f = np.linspace(0.02, 1.0, 200)
    table = {"hs": LOGN(1.0), "tp": LOGN(6.0), "hs_swell": LOGN(0.8), "tp_swell": LOGN(16.0), "shape": LOGN(1.5),
             "shape_swell": LOGN(3.0), "tail": LOGN(5.0, 0.1), "cutoff": LOGN(8.0), "peak_enhancement": 2.0}
    cases = {
        "jonswap": ([1.2, 7.0], lambda v: seas.jonswap(f, v[0], v[1], 2.0)),
        "jonswap_sum": ([1.2, 7.0, 0.9, 15.0], lambda v: seas.jonswap_sum(f, [(v[0], v[1], 2.0), (v[2], v[3], 5.0)])),
        "ochi_hubble": ([1.2, 7.0, 1.4, 0.9, 15.0, 2.5], lambda v: seas.ochi_hubble(f, v[3], v[4], v[5], v[0], v[1], v[2])),
        "generalised": ([1.2, 7.0, 5.5, 9.0], lambda v: seas.generalised_pm(f, *v)),
    }
    for kind, (values, reference) in cases.items():
        model, priors = seas.sea_model_from_table(kind, table)
        assert model.names == tuple("log_" + k for k in seas.SEA_KINDS[kind]) and len(priors) == len(values)
        z = np.log([values, values])
        out = model.log_psd(f, z)
        assert out.shape == (2, len(f))
        np.testing.assert_allclose(np.exp(out[1]), reference(values), rtol=1e-10)
    hs = seas.sea_model_from_table("ochi_hubble", table)[0].total_hs(np.log([[1.2, 7.0, 1.4, 0.9, 15.0, 2.5]]))
    assert hs[0] == pytest.approx(np.hypot(1.2, 0.9))


def test_two_component_seas_keep_the_swell_below_the_wind_sea_in_frequency():
    table = {"hs": LOGN(1.0), "tp": LOGN(6.0), "hs_swell": LOGN(0.8), "tp_swell": LOGN(16.0)}
    model, _ = seas.sea_model_from_table("jonswap_sum", table)
    lp = model.log_prior_extra(np.log([[1.0, 6.0, 1.0, 16.0], [1.0, 16.0, 1.0, 6.0]]))
    assert lp[0] == 0.0 and lp[1] == -np.inf


def test_sea_model_tables_are_validated():
    from vida_bayes._errors import VidaInputError

    good = {"hs": LOGN(1.0), "tp": LOGN(6.0)}
    with pytest.raises(VidaInputError, match="one of free, jonswap"):
        seas.sea_model_from_table("bretschneider", good)
    with pytest.raises(VidaInputError, match=r"needs a \[phenomenon.hs_swell\] prior"):
        seas.sea_model_from_table("jonswap_sum", good)
    with pytest.raises(VidaInputError, match="phenomenon.tp: positive"):
        seas.sea_model_from_table("jonswap", {"hs": LOGN(1.0), "tp": {"dist": "normal", "mean": 6.0, "sd": 1.0}})
    with pytest.raises(VidaInputError, match="tail exponent must exceed 1"):
        seas.sea_model_from_table("generalised", {**good, "tail": LOGN(2.0, 0.5), "cutoff": LOGN(8.0)})
    with pytest.raises(VidaInputError, match="peak_enhancement"):
        seas.sea_model_from_table("jonswap", {**good, "peak_enhancement": 0.5})


def _pitch_card_with(spectrum, **tables):
    import tomllib
    from pathlib import Path

    from vida_bayes.cards import card_from_dict

    raw = tomllib.loads((Path(__file__).resolve().parents[1] / "models" / "sailboat_pitch.toml").read_text())
    raw["phenomenon"]["spectrum"] = spectrum
    raw["phenomenon"].update(tables)
    raw["sampler"]["n_walkers"] = 40  # at least twice the parameters (17 with the six-parameter sea)
    return card_from_dict(raw)


def test_a_wave_card_samples_an_ochi_hubble_sea():
    from vida_bayes.simulate._card import prior_model

    card = _pitch_card_with("ochi_hubble", hs_swell=LOGN(0.8), tp_swell=LOGN(16.0, 0.3), shape=LOGN(1.5),
                            shape_swell=LOGN(3.0))
    model = prior_model(card, 1800, 0.1)
    names = model.names[model.n_base :]
    assert names == ["log_hull_along", "log_draft", "log_hs", "log_tp", "log_shape", "log_hs_swell", "log_tp_swell",
                     "log_shape_swell"]
    theta = model.sample_prior(np.random.default_rng(0), 4)
    gain, _ = model.phenomenon.log_gain(model, theta)
    ph = model.phenomenon
    from vida_bayes.phenomena.waves import hull_transfer

    for w in range(4):
        v = np.exp(theta[w, model.n_base :])
        hull = hull_transfer(model.omega, v[0], v[1], ph.median("hull_height"), ph.median("added_inertia"))
        sea = seas.ochi_hubble(model.spectrum.freq, v[5], v[6], v[7], v[2], v[3], v[4])
        np.testing.assert_allclose(np.exp(gain[w]), hull**2 * sea + 1e-300 * sea, rtol=1e-8)
    # the prior keeps the swell's period above the wind sea's
    bad = theta[:1].copy()
    bad[0, model.n_base + 3], bad[0, model.n_base + 6] = np.log(16.0), np.log(6.0)
    assert model.log_prior(bad)[0] == -np.inf and np.all(np.isfinite(model.log_prior(theta)))


def test_a_wave_card_refuses_an_unknown_sea_or_a_missing_prior():
    from vida_bayes._errors import VidaInputError

    with pytest.raises(VidaInputError, match="phenomenon.spectrum: one of free, jonswap"):
        _pitch_card_with("torsethaugen")
    with pytest.raises(VidaInputError, match=r"needs a \[phenomenon.hs_swell\] prior"):
        _pitch_card_with("jonswap_sum")
