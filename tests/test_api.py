"""The Python API on arrays (``vida_bayes.fit_signal``, ``open_fit``), progress lines and quiet imports."""
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import vida_bayes
from vida_bayes._errors import VidaInputError
from vida_bayes._progress import LineProgress, progress_bar
from vida_bayes.cli import main

QUICK = {"sampler.max_steps": 250, "sampler.n_starts": 2}


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    d = tmp_path_factory.mktemp("apitree")
    assert main(["simulate", "--model", "cantilever_tree", "--duration", "40", "--fps", "10", "--seed", "2",
                 "--out", str(d / "sim")]) == 0
    tracks = np.genfromtxt(d / "sim" / "tracks.csv", delimiter=",", names=True)
    t = tracks["t"]
    return d, tracks["x0"], float((t[-1] - t[0]) / (len(t) - 1))  # the mean step, as `vida fit` reads it


def test_fit_signal_matches_the_cli_and_reloads_as_the_same_object(tree, capsys):
    d, y, dt = tree
    fit = vida_bayes.fit_signal(y, dt, card="cantilever_tree", rest=(100.0, 1.0), set=QUICK, seed=3, force_draws=10)
    assert main(["fit", str(d / "sim" / "tracks.csv"), "--model", "cantilever_tree", "--rest", "100,1", "--seed", "3",
                 "--force-draws", "10", "--out", str(d / "cli"), "--no-progress",
                 *(a for k, v in QUICK.items() for a in ("--set", f"{k}={v}"))]) == 0
    capsys.readouterr()
    cli = json.loads((d / "cli" / "summary.json").read_text())
    assert fit.summary_dict["parameters"] == cli["parameters"]  # arrays in, same numbers out
    table = fit.summary()
    assert {"f0", "omega0", "gamma", "zeta", "sigma_noise", "wind_mean_speed"} <= set(table.index)
    assert list(table.columns) == ["mean", "sd", "q05", "q50", "q95", "r_hat", "ess_bulk", "units"]
    assert table.loc["f0", "units"] == "Hz" and table.loc["sigma_noise", "units"] == "px"
    assert table.loc["f0", "q05"] < table.loc["f0", "q50"] < table.loc["f0", "q95"]
    assert fit.force_draws(4)["u"].shape == (4, len(y)) and fit.force_draws()["u"].shape[0] == 200  # a phenomenon keeps >= 200
    assert fit.phenomenon_draws(5)["wind_speed"].shape == (5, len(y))
    with pytest.raises(VidaInputError, match="between 1 and"):
        fit.force_draws(201)
    idata = fit.to_inference_data()
    assert idata.posterior["omega0"].ndim == 2 and "y" in idata.observed_data
    fit.save(d / "saved")
    again = vida_bayes.open_fit(d / "saved")
    assert again.summary().equals(table) and np.array_equal(again.theta, fit.theta)
    assert sorted(p.name for p in (d / "saved").iterdir()) == sorted(p.name for p in (d / "cli").iterdir())
    again_cli = vida_bayes.open_fit(d / "cli")
    assert again_cli.summary().equals(table)


def test_fit_signal_bad_inputs():
    with pytest.raises(VidaInputError, match="one-dimensional"):
        vida_bayes.fit_signal(np.zeros((3, 3)), 0.1)
    with pytest.raises(VidaInputError, match="dt"):
        vida_bayes.fit_signal(np.zeros(600), -1.0)
    with pytest.raises(VidaInputError, match="rest"):
        vida_bayes.fit_signal(np.random.default_rng(0).normal(size=600), 0.1, rest=(1.0, -1.0), method="paper")
    with pytest.raises(VidaInputError, match="sampler.n_wlkers"):
        vida_bayes.fit_signal(np.zeros(600), 0.1, set={"sampler.n_wlkers": 3})
    with pytest.raises(VidaInputError, match="phenomenon"):
        vida_bayes.fit_signal(np.random.default_rng(0).normal(size=600), 0.05, method="paper").phenomenon_draws()


def test_line_progress_every_tenth_and_every_interval():
    now = [0.0]
    buf = io.StringIO()
    p = LineProgress(total=100, desc="vida fit", unit="step", file=buf, clock=lambda: now[0], interval_s=30.0)
    for _ in range(25):
        now[0] += 0.1
        p.update(1)
    p.set_postfix(tau=12)
    now[0] += 31.0
    p.update(1)
    p.close()
    lines = buf.getvalue().splitlines()
    assert lines == ["vida fit: 10/100 steps (10 %), 1 s", "vida fit: 20/100 steps (20 %), 2 s",
                     "vida fit: 26/100 steps (26 %), 34 s, tau=12"]
    quiet = io.StringIO()
    for _ in progress_bar(range(50), desc="x", enabled=False, file=quiet):
        pass
    assert quiet.getvalue() == ""
    logged = io.StringIO()  # not a terminal: plain lines, one per tenth
    assert sum(1 for _ in progress_bar(range(50), desc="synth", unit="frame", file=logged)) == 50
    assert logged.getvalue().splitlines()[-1].startswith("synth: 50/50 frames (100 %)")


def test_no_arviz_banner_on_import(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}  # ArviZ's once-a-day stamp: a fresh day
    code = "import vida_bayes, arviz; print(arviz.__version__)"
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    other_day = tmp_path / "other"
    bare = subprocess.run([sys.executable, "-c", "import arviz"], env={**env, "XDG_CACHE_HOME": str(other_day)},
                          capture_output=True, text=True, cwd=tmp_path)
    assert "FutureWarning" in bare.stderr  # without vida_bayes the banner shows: the check above can fail


def test_a_reloaded_boat_fit_has_the_fit_s_model(tmp_path):
    """A fit folder reloaded (what `vida report` draws from) rebuilds the fit's model, the boat's hull and sea
    included: its expected periodogram at the posterior draws explains the data (mean I / lambda near 1; the
    model without the wave gain, which load_fit rebuilt before, gave a mean ratio far from 1), and the
    draws carry the phenomenon's coordinates."""
    from vida_bayes.simulate import simulate_card

    rec, _ = simulate_card("sailboat_pitch", duration=70.0, fps=4.0, seed=14)
    quick = {"sampler.min_steps": 200, "sampler.max_steps": 200, "sampler.check_every": 200, "sampler.n_starts": 3,
             "sampler.screen_draws": 200}
    fit = vida_bayes.fit_signal(rec.y, 0.25, card="sailboat_pitch", set=quick, seed=6, force_draws=0)
    model = fit.model
    assert type(model.phenomenon).__name__ == "WavePhenomenon"
    assert fit.theta.shape[1] == len(model.names) and model.names[-4:] == ["log_hull_along", "log_draft", "log_hs", "log_tp"]
    lam, _ = model.expected_power(fit.theta[:: max(1, len(fit.theta) // 50)])
    ratio = (model.power / lam).mean(axis=1)
    assert np.all((ratio > 0.5) & (ratio < 2)) and abs(np.median(ratio) - 1) < 0.1, (ratio.min(), ratio.max())
    without_gain = vida_bayes.fit.model.OscillatorModel(model.y, model.dt, model.card)
    lam0, _ = without_gain.expected_power(fit.theta[:5, : without_gain.ndim])
    wrong = (model.power / lam0).mean(axis=1)
    assert np.all((wrong < 0.5) | (wrong > 2)), wrong  # the failure this test catches
