"""Wind from a tree and waves from a boat: recovery on simulated data, and bad input."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from vida_bayes import VidaInputError
from vida_bayes.cards import card_from_dict, load_card
from vida_bayes.cli import main
from vida_bayes.oscillator import C_SHAPE
from vida_bayes.phenomena.waves import G, hull_transfer, jonswap_psd, pressure_attenuation, smooth_peak_period, wavenumber

ROOT = Path(__file__).resolve().parents[1]


def test_kappa_prior_is_the_product_of_the_card_factors():
    card = load_card("cantilever_tree")
    ph = card.phenomenon
    s_px = 3.0 / 400
    expected = C_SHAPE * 2 * 1.2 * 1.2 * 0.9 / (np.pi * 750 * 0.05 * s_px)
    assert ph.kappa_prior.a == pytest.approx(expected)
    assert ph.kappa_prior.b == pytest.approx(np.sqrt(0.15**2 + 0.25**2 + 0.03**2 + 0.3**2 + 0.1**2 + 0.2**2))


def test_hull_transfer_vanishes_at_the_bracket_zero_and_for_long_waves():
    L, d, H = 8.0, 1.0, 2.5
    z0 = 4.4934094579  # first positive root of tan z = z
    k0 = 2 * z0 / L
    w0 = np.sqrt(9.81 * k0)
    assert abs(hull_transfer(w0, L, d, H)) < 1e-9 * np.max(np.abs(hull_transfer(np.linspace(0.1, 5, 500), L, d, H)))
    assert abs(hull_transfer(0.02, L, d, H)) < 1e-3 * abs(hull_transfer(1.5, L, d, H))


def _log_jonswap_direct(f, hs, tp, gamma=3.3):
    """DESIGN's JONSWAP formula, written plainly (the reference for the vectorised one)."""
    fp = 1.0 / tp
    width = np.where(f <= fp, 0.07, 0.09)
    r = np.exp(-((f - fp) ** 2) / (2 * width**2 * fp**2))
    return (np.log(5 / 16) + 2 * np.log(hs) + 4 * np.log(fp) - 5 * np.log(f) - 1.25 * (fp / f) ** 4
            + r * np.log(gamma) + np.log(1 - 0.287 * np.log(gamma)))


@pytest.mark.parametrize("depth", [None, 6.0])
def test_the_wave_gain_equals_the_squared_transfer_times_jonswap(depth):
    """The fit's gain ln(T² G_eta shape), summed from logarithms, against T and JONSWAP written plainly."""
    from vida_bayes.phenomena.waves import T2_FLOOR, log_hull_transfer2, log_jonswap

    rng = np.random.default_rng(4)
    f = np.linspace(0.0, 5.0, 1801)
    omega = 2 * np.pi * f
    la, d = np.exp(rng.normal(np.log(8), 0.4, (16, 1))), np.exp(rng.normal(0.0, 0.4, (16, 1)))
    with np.errstate(all="ignore"):
        t = hull_transfer(omega[None, :], la, d, 3.0, 1.2, depth)
        ref = np.log(t * t + T2_FLOOR)
        got = log_hull_transfer2(wavenumber(omega, depth), la, d, 3.0, 1.2, depth)
    assert got.shape == ref.shape and np.all(got[:, 0] == np.log(T2_FLOOR))  # k = 0: no moment
    above = ref > np.log(T2_FLOOR) + 1.0
    assert above[:, 1:].mean() > 0.99
    assert np.allclose(got[above], ref[above], rtol=1e-13, atol=1e-12)
    assert np.all(np.abs(got[~above] - ref[~above]) <= 1.0)  # at the floor
    # JONSWAP, whose peak enhancement is cut below e^-40
    hs, tp = np.exp(rng.normal(0.0, 0.5, (16, 1))), np.exp(rng.normal(2.0, 0.3, (16, 1)))
    fpos = f[1:][None, :]
    with np.errstate(all="ignore"):
        js = log_jonswap(fpos, hs, tp, 3.3)
    assert np.allclose(js, _log_jonswap_direct(fpos, hs, tp), rtol=1e-13, atol=1e-12)
    assert log_jonswap(0.1, 2.0, 8.0) == pytest.approx(_log_jonswap_direct(0.1, 2.0, 8.0), rel=1e-14)


def _fit(tmp_path, capsys, card, extra=(), duration="60", seed="1", fps="30"):
    sim, fit = tmp_path / "sim", tmp_path / "fit"
    assert main(["simulate", "--model", str(card), "--duration", duration, "--fps", fps, "--seed", seed, "--out", str(sim)]) == 0
    truth = json.loads((sim / "truth.json").read_text())
    code = main(["fit", str(sim / "tracks.csv"), "--model", str(card), "--out", str(fit), "--seed", seed, *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    return truth, json.loads((fit / "summary.json").read_text()), sim, fit


def test_finite_depth_dispersion_and_pressure():
    omega = np.linspace(0.05, 6.0, 400)
    for depth in (0.5, 5.0, 40.0):
        k = wavenumber(omega, depth)
        assert np.allclose(G * k * np.tanh(k * depth), omega**2, rtol=1e-12)
    assert np.array_equal(wavenumber(omega, None), omega**2 / G)
    fast = omega > 0.3  # k h > 90 in 10 km of water: deep (a 125 s wave at 0.05 rad/s is not)
    assert np.allclose(wavenumber(omega[fast], 1e4), omega[fast] ** 2 / G, rtol=1e-12)
    # shallow water: non-dispersive, c = sqrt(g h)
    k = wavenumber(np.array([0.01]), 2.0)
    assert omega[0] > 0 and (0.01 / k[0]) == pytest.approx(np.sqrt(G * 2.0), rel=1e-4)
    assert wavenumber(np.array([0.0]), 5.0)[0] == 0.0
    # the bottom pressure: cosh(k(h-d))/cosh(kh); 1 at the surface; deep water's exp(-kd) for large h
    k = wavenumber(omega, 8.0)
    assert np.allclose(pressure_attenuation(k, 2.0, 8.0), np.cosh(k * 6.0) / np.cosh(k * 8.0), rtol=1e-12)
    assert np.allclose(pressure_attenuation(k, 0.0, 8.0), 1.0)
    assert np.allclose(pressure_attenuation(k[fast], 2.0, 1e4), np.exp(-2.0 * k[fast]))
    assert np.all(np.isfinite(pressure_attenuation(np.array([1e4]), 2.0, 8.0)))
    # the hull: deep water is the limit; in 3 m of water a long wave (12 s) moves an 8 m hull more
    # (its bottom pressure decays less and its wavelength is shorter)
    w = 2 * np.pi / np.array([3.0, 6.0, 12.0])
    assert np.allclose(hull_transfer(w, 8.0, 1.0, 3.0, 1.2, depth=1e4), hull_transfer(w, 8.0, 1.0, 3.0, 1.2), rtol=1e-10)
    assert abs(hull_transfer(w[2], 8.0, 1.0, 3.0, 1.2, depth=3.0)) > 2 * abs(hull_transfer(w[2], 8.0, 1.0, 3.0, 1.2))


def test_finite_depth_card_fits_and_refuses_a_grounded_boat(tmp_path, capsys):
    base = (ROOT / "models" / "sailboat_pitch.toml").read_text()
    card = tmp_path / "shallow.toml"
    card.write_text(base.replace("# water_depth = 6.0 ", "water_depth = 3.0  "))
    assert load_card(card).phenomenon.water_depth == 3.0
    sim, fit = tmp_path / "sim", tmp_path / "fit"
    assert main(["simulate", "--model", str(card), "--duration", "120", "--fps", "10", "--seed", "4", "--out", str(sim)]) == 0
    assert main(["fit", str(sim / "tracks.csv"), "--model", str(card), "--seed", "0", "--no-progress", "--force-draws", "50",
                 "--out", str(fit)]) == 0
    s = json.loads((fit / "summary.json").read_text())
    truth = json.loads((sim / "truth.json").read_text())["parameters"]
    assert s["phenomenon"]["water_depth_m"] == 3.0
    for name in ("omega0", "jonswap_tp", "hull_along"):
        q = s["parameters"][name]
        assert q["q05"] <= truth[name] <= q["q95"], (name, q, truth[name])
    # the wavelength at the peak period is the finite-depth one (shorter than deep water's g T²/2 pi)
    tp, length = s["parameters"]["wave_period_peak"]["q50"], s["parameters"]["wave_length_peak"]["q50"]
    assert length == pytest.approx(2 * np.pi / wavenumber(2 * np.pi / tp, 3.0)[()], rel=0.02)
    assert length < 0.8 * G * tp**2 / (2 * np.pi)
    capsys.readouterr()
    for text, msg in (("water_depth = 0.8  ", "aground"), ('water_depth = "shallow"  ', "water_depth")):
        card.write_text(base.replace("# water_depth = 6.0 ", text))
        assert main(["fit", str(sim / "tracks.csv"), "--model", str(card), "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "no").exists()


def test_smooth_peak_period_lies_between_bins():
    """The parabola places the peak between the record's bins; the argmax cannot."""
    df = 1 / 120.0
    freq = np.arange(1, 600) * df
    periods = np.linspace(5.8, 6.2, 9)  # the peak moves through two bins (0.1667 Hz +- 0.0056)
    got = np.array([smooth_peak_period(jonswap_psd(1.0, tp)(freq), freq) for tp in periods])
    argmax = np.array([1 / freq[np.argmax(jonswap_psd(1.0, tp)(freq))] for tp in periods])
    assert np.all(np.diff(got) > 0)  # continuous and monotone in the true period
    # the error no longer jumps with the bins: a steady offset (the 5-bin mean of JONSWAP's skewed peak
    # leans to high frequency, 1.5 %) with a small ripple, where the argmax's error swings by a bin
    err, err_argmax = got - periods, argmax - periods
    assert np.ptp(err) < 0.1 * np.ptp(err_argmax)
    assert np.all(np.abs(err) < 0.02 * periods)
    # a batch of spectra gives the same as one at a time; a peak at the edge keeps its bin
    batch = np.stack([jonswap_psd(1.0, tp)(freq) for tp in periods])
    assert np.allclose(smooth_peak_period(batch, freq), got)
    falling = np.exp(-freq)
    assert smooth_peak_period(falling, freq) == pytest.approx(1 / freq[0])


def test_wind_recovery_and_reference_wind_narrows(tmp_path, capsys):
    truth, s, sim, fit = _fit(tmp_path / "a", capsys, "cantilever_tree", ["--rest", "100"])
    tp = truth["parameters"]
    w = s["parameters"]["wind_mean_speed"]
    assert w["q05"] <= tp["wind_mean_speed"] <= w["q95"]
    assert s["phenomenon"]["kind"] == "wind"
    import xarray as xr

    with xr.open_dataset(fit / "phenomenon.nc", engine="h5netcdf") as ds:
        speed = ds["wind_speed"].values
    v_true = np.loadtxt(sim / "truth_force.csv", delimiter=",", skiprows=1)[:, 4]
    lo, hi = np.percentile(speed, [5, 95], axis=0)
    inside = np.mean((v_true >= lo) & (v_true <= hi))
    assert 0.8 <= inside <= 1.0, inside
    # a reference wind of +-10 % narrows the mean-speed interval and still covers
    _, s2, _, _ = _fit(tmp_path / "b", capsys, "cantilever_tree",
                       ["--rest", "100,0.5", "--reference-wind", f"{tp['wind_mean_speed']:.3f},{0.1 * tp['wind_mean_speed']:.3f}"])
    w2 = s2["parameters"]["wind_mean_speed"]
    assert w2["q05"] <= tp["wind_mean_speed"] <= w2["q95"]
    assert (w2["q95"] - w2["q05"]) < 0.6 * (w["q95"] - w["q05"])
    k = s2["parameters"]["kappa"]
    assert k["q05"] <= tp["kappa"] <= k["q95"]
    # the report shows the wind section
    assert main(["report", str(fit), "--out", str(tmp_path / "report")]) == 0
    html = (tmp_path / "report" / "index.html").read_text()
    assert "The wind" in html and "figures/wind.png" in html and (tmp_path / "report" / "figures" / "wind.png").is_file()


def test_wave_recovery(tmp_path, capsys):
    truth, s, sim, fit = _fit(tmp_path, capsys, "sailboat_pitch", duration="120", fps="10", seed="3")
    tp = truth["parameters"]
    for name in ("omega0", "zeta"):
        q = s["parameters"][name]
        assert q["q05"] <= tp[name] <= q["q95"], name
    lo, hi = s["phenomenon"]["visible_band_hz"]
    data = np.loadtxt(sim / "truth_force.csv", delimiter=",", skiprows=1)
    eta = data[:, 4]
    E = np.fft.rfft(eta)
    f = np.fft.rfftfreq(len(eta), 1 / 10)
    E[(f < lo) | (f > hi)] = 0
    hs_visible = 4 * np.fft.irfft(E, n=len(eta)).std()
    q = s["parameters"]["wave_height_significant"]
    assert q["q05"] <= hs_visible <= q["q95"], (q, hs_visible)
    # the record's peak period lies between its frequency bins (0.0083 Hz apart, 0.3 s at 6 s): the interval is
    # narrow where the hull sees the peak, but not one bin repeated
    q = s["parameters"]["wave_period_peak"]
    assert q["q05"] <= tp["wave_period_peak"] <= q["q95"], (q, tp["wave_period_peak"])
    assert q["q05"] < q["q95"]
    # the JONSWAP card's own sea-state parameters cover the simulated sea (H_s = 1 m, T_p = 6 s)
    assert (tp["jonswap_hs"], tp["jonswap_tp"]) == (1.0, 6.0)
    for name in ("jonswap_hs", "jonswap_tp"):
        q = s["parameters"][name]
        assert q["q05"] <= tp[name] <= q["q95"], (name, q)


def test_phenomenon_bad_inputs(tmp_path, capsys):
    import tomllib

    raw = tomllib.loads((ROOT / "models" / "cantilever_tree.toml").read_text())
    bad = json.loads(json.dumps(raw))
    bad["phenomenon"]["diameter"]["median"] = -0.05
    with pytest.raises(VidaInputError, match="median must be > 0"):
        card_from_dict(bad)
    bad = json.loads(json.dumps(raw))
    bad["phenomenon"]["diametre"] = bad["phenomenon"].pop("diameter")
    with pytest.raises(VidaInputError, match="phenomenon.diametre"):
        card_from_dict(bad)
    raw_b = tomllib.loads((ROOT / "models" / "sailboat_pitch.toml").read_text())
    raw_b["phenomenon"]["draft"]["median"] = 3.0
    with pytest.raises(VidaInputError, match="draft must be smaller"):
        card_from_dict(raw_b)
    # CLI: a negative reference wind; the wind card without a rest position; angle from one point
    sim = tmp_path / "sim"
    assert main(["simulate", "--model", "cantilever_tree", "--out", str(sim)]) == 0
    capsys.readouterr()
    for argv, match in [
        (["--rest", "100", "--reference-wind=-3,1"], "must be positive"),
        ([], "needs the rest position"),
        (["--signal", "angle", "--rest", "100"], "no column 'angle'"),
    ]:
        out = tmp_path / "never"
        code = main(["fit", str(sim / "tracks.csv"), "--model", "cantilever_tree", "--out", str(out), *argv])
        err = capsys.readouterr().err
        assert code == 2 and match in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
