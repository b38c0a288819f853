"""The von Kármán wind spectrum for the tree card (``phenomenon.spectrum = "von_karman"``).

* the drag-linearised force spectrum ``(2 kappa V̄)² S_v(f)`` against averaged
  periodograms of ``kappa V(t)²`` from the wind simulator (level and shape);
* the variance of a record's mean gust against long simulated gust series;
* recovery of the wind on a simulated tree through ``vida simulate`` / ``vida fit``;
* bad input, each a one-line error naming the key.
"""
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate
from scipy.signal.windows import hann

from vida_bayes import VidaInputError
from vida_bayes.cards import card_from_dict, load_card
from vida_bayes.cli import main
from vida_bayes.fit.model import OscillatorModel
from vida_bayes.fit.run import RestSpec
from vida_bayes.phenomena.wind import (
    kaimal_mean_variance,
    kaimal_psd,
    linearised_force_psd,
    von_karman_mean_variance,
    von_karman_psd,
)

ROOT = Path(__file__).resolve().parents[1]
CARD = ROOT / "models" / "cantilever_tree_vonkarman.toml"


def _raw():
    import tomllib

    return tomllib.loads(CARD.read_text())


def _band_log_ratios(freq, record_psd, model, edges):
    """Per band: ``ln(mean observed / mean model)`` and its standard error from the scatter between records."""
    ratio, se = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (freq >= lo) & (freq < hi)
        per_record = record_psd[:, sel].mean(axis=1) / model[sel].mean()
        ratio.append(np.log(per_record.mean()))
        se.append(per_record.std(ddof=1) / np.sqrt(len(per_record)) / per_record.mean())
    return np.array(ratio), np.array(se)


@pytest.mark.parametrize("kind", ["von_karman", "kaimal"])
def test_linearised_spectrum_matches_the_simulated_drag_force(kind):
    """Level and shape of G_u = (2 kappa V̄)² S_v against the simulator's kappa V(t)² (Hann periodograms, 100 records)."""
    raw = _raw()
    raw["phenomenon"]["spectrum"] = kind
    # a short length scale puts the von Kármán corner (V/(8.4 L) = 0.036 Hz) well inside the band
    raw["phenomenon"]["simulate"].update({"mean_speed": 6.0, "turbulence_intensity": 0.2, "length_scale": 20.0})
    card = card_from_dict(raw)
    ph = card.phenomenon
    fps, duration, n_rec = 10.0, 400.0, 100
    rng = np.random.default_rng(2024)
    n = int(duration * fps)
    w = hann(n, sym=False)
    w /= np.sqrt(np.mean(w**2))
    freq = np.fft.rfftfreq(n, 1 / fps)
    psd, means = [], []
    for _ in range(n_rec):
        rec = ph.simulate(card, duration, fps, rng)
        u = rec.u_bandlimited  # kappa V(t)², mean included, low-passed to the frame Nyquist (no aliasing)
        means.append(u.mean())
        psd.append(np.abs(np.fft.rfft((u - u.mean()) * w)) ** 2 * 2 / (n * fps))  # one-sided PSD estimate
    psd = np.array(psd)
    kappa = rec.params["kappa"]
    g_model = linearised_force_psd(kappa, 6.0, 0.2, 20.0, kind)(freq)
    other = "kaimal" if kind == "von_karman" else "von_karman"
    # from below the corner into the f^(-5/3) range (Nyquist is 5 Hz); bin 1 is spoilt by the taper and the mean
    edges = np.array([0.01, 0.02, 0.04, 0.08, 0.16, 0.4, 1.0, 2.5])
    ratio, se = _band_log_ratios(freq, psd, g_model, edges)
    assert se.max() < 0.1, se  # the check can see a factor of two (ln 2 = 0.69)
    # the linearisation drops kappa v'^2: ~I^2 = 4 % more power; allow 10 % model error plus 4 standard errors
    assert np.all(np.abs(ratio) < 0.1 + 4 * se), (ratio, se)
    for wrong in (linearised_force_psd(kappa, 6.0, 0.2 / np.sqrt(2), 20.0, kind),
                  linearised_force_psd(kappa, 6.0, 0.2 * np.sqrt(2), 20.0, kind)):
        bad, _ = _band_log_ratios(freq, psd, wrong(freq), edges)
        assert np.all(np.abs(bad) > 0.1 + 4 * se), bad  # a factor of two in the level fails in every band
    # L four times too long (the same tail level, the corner two octaves lower) fails below the corner
    bad, _ = _band_log_ratios(freq, psd, linearised_force_psd(kappa, 6.0, 0.2, 80.0, kind)(freq) * 4 ** (2 / 3), edges)
    assert np.any(np.abs(bad) > 0.1 + 4 * se), bad
    # the other spectrum's shape (same variance and length scale) fails somewhere in the band
    bad, _ = _band_log_ratios(freq, psd, linearised_force_psd(kappa, 6.0, 0.2, 20.0, other)(freq), edges)
    assert np.any(np.abs(bad) > 0.1 + 4 * se), bad
    # the mean force is kappa E[V²] = kappa V̄² (1 + I²) (the I² term is 4 %, here 40 standard errors), within the
    # scatter of the record means and 0.5 % for the simulator's periodic synthesis (no gusts slower than its period)
    expected = kappa * 36.0 * (1 + 0.2**2)
    assert np.mean(means) == pytest.approx(expected, abs=4 * np.std(means) / np.sqrt(n_rec) + 0.005 * expected)
    assert abs(np.mean(means) - kappa * 36.0) > 10 * np.std(means) / np.sqrt(n_rec)


def test_mean_variance_function():
    """phi(r): the exact spectral integral, its two asymptotes, and the scatter of record means of long gust series."""
    for r in (0.01, 0.7, 12.0, 500.0):
        psd = von_karman_psd(1.0, 1.0, 1.0)  # sigma = 1, L/V = 1 s: r is the record length in seconds
        edges = np.concatenate([[0.0], np.arange(1, 3000) / r])
        val = sum(integrate.quad(lambda f: psd(f) * np.sinc(f * r) ** 2, a, b)[0] for a, b in zip(edges[:-1], edges[1:]))
        val += integrate.quad(lambda f: psd(f) / (2 * (np.pi * f * r) ** 2), edges[-1], np.inf)[0]
        assert von_karman_mean_variance(r) == pytest.approx(val, rel=2e-3), r
    assert von_karman_mean_variance(1e-6) == pytest.approx(1.0, rel=1e-3)
    assert von_karman_mean_variance(1e9) == pytest.approx(2e-9, rel=1e-3)
    # time-domain check: means over T = 3 L/V of a long series (spectral synthesis, 2^20 samples)
    rng = np.random.default_rng(7)
    dt, m, vbar, ti, ls = 0.05, 2**20, 5.0, 0.2, 5.0
    f = np.fft.rfftfreq(m, dt)
    W = np.fft.rfft(rng.standard_normal(m)) * np.sqrt(von_karman_psd(vbar, ti, ls)(f) / (2 * dt))
    W[0] = 0
    v = np.fft.irfft(W, n=m)
    seg = int(round(3.0 * ls / vbar / dt))
    means = v[: (m // seg) * seg].reshape(-1, seg).mean(axis=1)
    expected = (ti * vbar) ** 2 * von_karman_mean_variance(3.0)
    # ~17000 segment means: the variance is known to ~2 %, and the 2/r asymptote is 30 % off here
    assert np.var(means) == pytest.approx(expected, rel=0.06)
    assert abs(np.var(means) / ((ti * vbar) ** 2 * 2 / 3.0) - 1) > 0.15


def test_kaimal_spectrum_and_mean_variance():
    """Kaimal's S_v: unit-normalised with S(0) = 4 sigma² L/V; phi(r) against the spectral integral and simulated means."""
    psd = kaimal_psd(1.0, 1.0, 1.0)
    assert integrate.quad(psd, 0, np.inf, limit=200)[0] == pytest.approx(1.0, rel=1e-6)
    assert psd(0.0) == pytest.approx(4.0)
    for r in (0.01, 0.7, 12.0, 500.0):
        edges = np.concatenate([[0.0], np.arange(1, 3000) / r])
        val = sum(integrate.quad(lambda f: psd(f) * np.sinc(f * r) ** 2, a, b)[0] for a, b in zip(edges[:-1], edges[1:]))
        val += integrate.quad(lambda f: psd(f) / (2 * (np.pi * f * r) ** 2), edges[-1], np.inf)[0]
        assert kaimal_mean_variance(r) == pytest.approx(val, rel=2e-3), r
    assert kaimal_mean_variance(1e-6) == pytest.approx(1.0, rel=1e-3)
    assert kaimal_mean_variance(1e9) == pytest.approx(2e-9, rel=1e-3)
    assert kaimal_mean_variance(3e3) == pytest.approx(2 / 3e3, rel=5e-3)  # joins the asymptote smoothly
    # the broader knee: at one length scale the mean scatters less than von Karman's
    assert kaimal_mean_variance(1.0) < 0.85 * von_karman_mean_variance(1.0)
    rng = np.random.default_rng(8)
    dt, m, vbar, ti, ls = 0.05, 2**20, 6.0, 0.2, 30.0
    f = np.fft.rfftfreq(m, dt)
    W = np.fft.rfft(rng.standard_normal(m)) * np.sqrt(kaimal_psd(vbar, ti, ls)(f) / (2 * dt))
    W[0] = 0
    v = np.fft.irfft(W, n=m)
    seg = int(round(2.0 * ls / vbar / dt))
    means = v[: (m // seg) * seg].reshape(-1, seg).mean(axis=1)
    assert np.var(means) == pytest.approx((ti * vbar) ** 2 * kaimal_mean_variance(2.0), rel=0.06)
    assert abs(np.var(means) / ((ti * vbar) ** 2 * von_karman_mean_variance(2.0)) - 1) > 0.1


def test_recovery_on_a_simulated_kaimal_tree(tmp_path, capsys):
    """``spectrum = "kaimal"``: the simulator draws Kaimal gusts, the fit samples V̄, I, L under them."""
    card = tmp_path / "kaimal.toml"
    card.write_text(CARD.read_text().replace('spectrum = "von_karman"', 'spectrum = "kaimal"'))
    assert load_card(card).phenomenon.spectrum == "kaimal"
    sim, fit = tmp_path / "sim", tmp_path / "fit"
    assert main(["simulate", "--model", str(card), "--duration", "120", "--fps", "10", "--seed", "6", "--out", str(sim)]) == 0
    tp = json.loads((sim / "truth.json").read_text())["parameters"]
    assert main(["fit", str(sim / "tracks.csv"), "--model", str(card), "--rest", f"{tp['x_rest']:g}", "--seed", "6",
                 "--force-draws", "50", "--no-progress", "--out", str(fit)]) == 0
    p = json.loads((fit / "summary.json").read_text())["parameters"]
    for name in ("wind_mean_speed", "wind_turbulence_intensity", "omega0"):  # (the damping: tests of the fit)
        q = p[name]
        assert q["q05"] <= tp[name] <= q["q95"], (name, q, tp[name])
        assert q["r_hat"] < 1.02 and q["ess_bulk"] > 400, (name, q)
    import xarray as xr

    with xr.open_dataset(fit / "phenomenon.nc", engine="h5netcdf") as ds:
        assert "kaimal" in ds["gust_psd_model"].attrs["long_name"]


def test_model_plumbing():
    """The fit's force spectrum is the linearised one times the knots' correction; the DC term sits on the data mean."""
    card = load_card(CARD)
    n, dt = 1200, 0.1
    y = 120.0 + np.random.default_rng(0).standard_normal(n)
    ph = card.phenomenon.__class__(card.raw["phenomenon"]).bind(y, dt, RestSpec("fixed", 100.0), {})
    model = OscillatorModel(y, dt, card, phenomenon=ph)
    assert model.names[model.n_base :] == ["log_kappa", "log_wind_mean_speed", "log_wind_turbulence_intensity",
                                          "log_wind_length_scale"]
    kappa, vbar, ti, ls = 4.0, 6.0, 0.2, 60.0
    knots = np.array([0.1, 0.0, -0.1])
    theta = model.pack(6.0, 0.7, 0.05, knots, np.log([kappa, vbar, ti, ls]))
    gain, gain_nyq = model.log_gain(theta[None])
    g_u = np.exp(knots @ model.B.T + gain[0])
    expected = linearised_force_psd(kappa, vbar, ti, ls)(model.spectrum.freq) * np.exp(model.B @ knots)
    np.testing.assert_allclose(g_u, expected, rtol=1e-12)
    assert gain_nyq[0] == pytest.approx(np.log(linearised_force_psd(kappa, vbar, ti, ls)(5.0)))
    mean, var = ph.mean_position_terms(model, theta[None])
    assert mean[0] == pytest.approx(100.0 + kappa * vbar**2 * (1 + ti**2) / 36.0)
    var_u = (2 * kappa * vbar * ti * vbar) ** 2 * von_karman_mean_variance(n * dt * vbar / ls) * np.exp(0.1)
    assert var[0] == pytest.approx(var_u / 36.0**2 + 0.05**2 / n)
    # the start is inside the prior and matches the mean force
    assert np.isfinite(model(model.pack(6.0, 0.7, 0.05, np.zeros(3))[None]))[0]


def _simulate_and_fit(tmp_path, capsys, seed, extra=()):
    sim, fit = tmp_path / "sim", tmp_path / "fit"
    assert main(["simulate", "--model", str(CARD), "--duration", "120", "--fps", "10", "--seed", str(seed), "--out", str(sim)]) == 0
    truth = json.loads((sim / "truth.json").read_text())
    rest = f"{truth['parameters']['x_rest']:g}"
    code = main(["fit", str(sim / "tracks.csv"), "--model", str(CARD), "--rest", rest, "--seed", str(seed), "--out", str(fit), *extra])
    _, err = capsys.readouterr()
    assert code == 0, err
    return truth, json.loads((fit / "summary.json").read_text()), sim, fit


def test_recovery_on_a_simulated_tree(tmp_path, capsys):
    truth, s, sim, fit = _simulate_and_fit(tmp_path / "a", capsys, seed=5)
    tp, p = truth["parameters"], s["parameters"]
    assert tp["wind_mean_speed"] == 6.0 and tp["wind_turbulence_intensity"] == 0.2 and tp["wind_length_scale"] == 60.0
    for name in ("wind_mean_speed", "wind_turbulence_intensity", "wind_length_scale", "kappa"):
        q = p[name]
        assert q["r_hat"] is not None and q["r_hat"] < 1.02 and q["ess_bulk"] > 400, (name, q)
    w = p["wind_mean_speed"]
    assert w["q05"] <= tp["wind_mean_speed"] <= w["q95"], w
    # the intensity is measured (spectrum level against the mean force): clearly narrower than its prior
    ti = p["wind_turbulence_intensity"]
    assert ti["q05"] <= tp["wind_turbulence_intensity"] <= ti["q95"], ti
    prior_width = 2 * 1.645 * 0.5  # lognormal sigma 0.5 in the card: 90 % width of ln I
    assert np.log(ti["q95"] / ti["q05"]) < 0.75 * prior_width, ti
    for name in ("omega0", "zeta"):
        assert p[name]["q05"] <= tp[name] <= p[name]["q95"], (name, p[name])
    # the record's own statistics, from the V(t) draws
    r = p["wind_record_mean_speed"]
    assert r["q05"] <= tp["wind_record_mean_speed"] <= r["q95"], r
    assert s["phenomenon"]["kind"] == "wind" and s["phenomenon"]["units"]["wind_length_scale"] == "m"
    import xarray as xr

    with xr.open_dataset(fit / "phenomenon.nc", engine="h5netcdf") as ds:
        speed = ds["wind_speed"].values
        assert ds["wind_length_scale"].shape == (speed.shape[0],)
        assert ds["gust_psd_model"].shape[1] == ds["freq"].shape[0]
    v_true = np.loadtxt(sim / "truth_force.csv", delimiter=",", skiprows=1)[:, 4]
    assert speed.shape[1] == len(v_true)
    lo, hi = np.percentile(speed, [5, 95], axis=0)
    assert 0.8 <= np.mean((v_true >= lo) & (v_true <= hi)) <= 1.0
    # a reference wind of +-10 % acts on the sampled mean speed: narrower, still covering
    _, s2, _, _ = _simulate_and_fit(tmp_path / "b", capsys, seed=5, extra=["--reference-wind", "6.0,0.6"])
    w2 = s2["parameters"]["wind_mean_speed"]
    assert w2["q05"] <= 6.0 <= w2["q95"] and (w2["q95"] - w2["q05"]) < 0.6 * (w["q95"] - w["q05"]), (w, w2)


@pytest.mark.parametrize(
    "key, table, match",
    [
        ("wind_mean_speed", {"dist": "loguniform", "lower": -1.0, "upper": 30.0}, "phenomenon.wind_mean_speed"),
        ("wind_mean_speed", {"dist": "loguniform", "lower": 0.0, "upper": 30.0}, "phenomenon.wind_mean_speed"),
        ("wind_mean_speed", {"dist": "uniform", "lower": 0.0, "upper": 30.0}, "phenomenon.wind_mean_speed"),
        ("wind_mean_speed", {"dist": "lognormal", "median": -6.0, "sigma": 0.5}, "phenomenon.wind_mean_speed"),
        ("wind_length_scale", {"dist": "loguniform", "lower": 50.0, "upper": 10.0}, "phenomenon.wind_length_scale"),
        ("wind_turbulence_intensity", {"dist": "loguniform", "lower": 0.05, "upper": 2.0}, "phenomenon.wind_turbulence_intensity"),
        ("spectrum", "davenport", "phenomenon.spectrum"),
    ],
)
def test_bad_card_input(key, table, match):
    raw = _raw()
    raw["phenomenon"][key] = table
    with pytest.raises(VidaInputError, match=match) as exc:
        card_from_dict(raw)
    assert "\n" not in str(exc.value)


def test_bad_input_through_the_cli(tmp_path, capsys):
    # a missing wind prior, a free-spectrum card given a von Kármán key, a zero bound in a card file
    raw = _raw()
    del raw["phenomenon"]["wind_length_scale"]
    with pytest.raises(VidaInputError, match=r"\[phenomenon.wind_length_scale\]"):
        card_from_dict(raw)
    import tomllib

    free = tomllib.loads((ROOT / "models" / "cantilever_tree.toml").read_text())
    free["phenomenon"]["wind_mean_speed"] = {"dist": "loguniform", "lower": 1.0, "upper": 20.0}
    with pytest.raises(VidaInputError, match="phenomenon.wind_mean_speed: only used with"):
        card_from_dict(free)
    bad = tmp_path / "bad.toml"
    bad.write_text(CARD.read_text().replace("lower = 0.5", "lower = 0.0", 1))
    assert "lower = 0.0" in bad.read_text()
    out = tmp_path / "never"
    code = main(["simulate", "--model", str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "phenomenon.wind_mean_speed" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    # --from-prior draws the wind process from the card's priors (for calibration)
    prior_sim = tmp_path / "prior_sim"
    assert main(["simulate", "--model", str(CARD), "--duration", "60", "--fps", "10", "--seed", "3", "--from-prior",
                 "--out", str(prior_sim)]) == 0
    drawn = json.loads((prior_sim / "truth.json").read_text())["parameters"]
    assert 0.5 <= drawn["wind_mean_speed"] <= 30.0 and drawn["wind_mean_speed"] != 6.0 and drawn["wind_length_scale"] != 60.0
    # the rest position upwind of the mean: the drag cannot pull
    sim = tmp_path / "sim"
    assert main(["simulate", "--model", str(CARD), "--duration", "60", "--fps", "10", "--out", str(sim)]) == 0
    capsys.readouterr()
    code = main(["fit", str(sim / "tracks.csv"), "--model", str(CARD), "--rest", "1000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--rest" in err and "downwind" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
