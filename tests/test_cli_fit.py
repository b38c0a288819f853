"""``vida simulate`` and ``vida fit`` from the command line, and every bad input."""
import json

import numpy as np
import pytest

from vida_bayes.cli import main

BASE = None


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _bad(capsys, argv, out_path, match):
    code, _, err = _run(capsys, argv)
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in err, err
    assert match.lower() in lines[0].lower(), lines[0]
    assert not out_path.exists()


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--out", str(d / "s"), "--seed", "3"]) == 0
    return d / "s"


def _csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_simulate_writes_contract_files(sim_dir):
    truth = json.loads((sim_dir / "truth.json").read_text())
    for k in ("omega0", "gamma", "zeta", "f0", "sigma_noise"):
        assert k in truth["parameters"]
    header = (sim_dir / "tracks.csv").read_text().splitlines()[0]
    assert header == "t,x0,y0,ok0,quality0"
    assert (sim_dir / "truth_force.csv").is_file()


def test_fit_paper_method_writes_summary(sim_dir, tmp_path, capsys):
    out = tmp_path / "fit"
    code, stdout, _ = _run(capsys, ["fit", str(sim_dir / "tracks.csv"), "--method", "paper", "--out", str(out)])
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    # the paper's numbers as point estimates (its peak picking is often fooled by a red force: no accuracy claim here)
    assert s["method"] == "paper" and s["parameters"]["f0"]["q50"] == pytest.approx(s["paper"]["omega0"] / (2 * np.pi))
    assert s["parameters"]["f0"]["sd"] is None and 0.4 < s["paper"]["f0"] < 1.6
    assert (out / "paper_spectrum.csv").is_file() and (out / "paper_force.csv").is_file()


def test_fit_bayes_cli_end_to_end(sim_dir, tmp_path, capsys):
    card = tmp_path / "quick.toml"
    from pathlib import Path

    base = (Path(__file__).resolve().parents[1] / "models" / "generic_oscillator.toml").read_text()
    card.write_text(base.replace("max_steps = 30000", "max_steps = 250"))  # below min_steps: the cap is hit
    out = tmp_path / "fit"
    code, stdout, _ = _run(capsys, ["fit", str(sim_dir / "tracks.csv"), "--model", str(card), "--out", str(out),
                                    "--force-draws", "20", "--seed", "5"])
    assert code == 0, stdout
    s = json.loads((out / "summary.json").read_text())
    for name in ("omega0", "gamma", "zeta", "f0", "sigma_noise"):
        assert set(s["parameters"][name]) == {"mean", "sd", "q05", "q50", "q95", "r_hat", "ess_bulk"}
    assert s["paper"]["omega0"] > 0 and "comparison" in s and "sampler" in s
    assert s["sampler"]["cap_hit"] is True and any("cap" in w for w in s["warnings"])
    import arviz as az
    import xarray as xr

    idata = az.from_netcdf(str(out / "posterior.nc"))
    assert "y" in idata.observed_data and "lp" in idata.sample_stats
    with xr.open_dataset(out / "force_draws.nc", engine="h5netcdf") as ds:
        assert ds["u"].shape == (20, 1800)


def test_bad_inputs(sim_dir, tmp_path, capsys):
    out = tmp_path / "never"
    good = sim_dir / "tracks.csv"
    _bad(capsys, ["fit", str(tmp_path / "missing.csv"), "--out", str(out)], out, "not found")
    _bad(capsys, ["fit", str(_csv(tmp_path / "a.csv", "time,x0", [(0, 1), (1, 2)])), "--out", str(out)], out, "first column must be 't'")
    _bad(capsys, ["fit", str(good), "--signal", "x7", "--out", str(out)], out, "no column 'x7'")
    rows = [(i / 30, np.sin(i / 5.0)) for i in range(1800)]
    rows[100] = (rows[100][0], "nan")
    _bad(capsys, ["fit", str(_csv(tmp_path / "n.csv", "t,x0", rows)), "--out", str(out)], out, "NaN")
    rows = [(i / 30, np.sin(i / 5.0)) for i in range(1800)]
    rows[50] = (rows[48][0], rows[50][1])
    _bad(capsys, ["fit", str(_csv(tmp_path / "d.csv", "t,x0", rows)), "--out", str(out)], out, "not increasing")
    rows = [(i / 30 + (0.01 if i > 900 else 0), np.sin(i / 5.0)) for i in range(1800)]
    _bad(capsys, ["fit", str(_csv(tmp_path / "u.csv", "t,x0", rows)), "--out", str(out)], out, "unevenly spaced")
    rows = [(i / 30, np.sin(i / 5.0)) for i in range(300)]  # 10 s: the card's prior is raised to fit it, but an
    _bad(capsys, ["fit", str(_csv(tmp_path / "s.csv", "t,x0", rows)), "--f0-range", "0.2,3", "--out", str(out)], out,
         "cycles")  # explicit --f0-range is used as given
    rows = [(i / 30, 2.0) for i in range(1800)]
    _bad(capsys, ["fit", str(_csv(tmp_path / "c.csv", "t,x0", rows)), "--out", str(out)], out, "constant")
    from pathlib import Path

    base = (Path(__file__).resolve().parents[1] / "models" / "generic_oscillator.toml").read_text()
    (tmp_path / "typo.toml").write_text(base.replace("n_knots = 8", "n_knot = 8"))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "typo.toml"), "--out", str(out)], out, "force_spectrum.n_knot")
    (tmp_path / "empty.toml").write_text(base.replace("lower = 0.01\nupper = 0.3", "lower = 0.3\nupper = 0.01"))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "empty.toml"), "--out", str(out)], out, "empty")
    (tmp_path / "improper.toml").write_text(base + "\n[rest]\n" if False else base.replace('kind = "data_mean"', 'kind = "absolute"\nprior = {dist = "normal", mean = 0, sd = 0}'))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "improper.toml"), "--out", str(out)], out, "improper")
    (tmp_path / "screen.toml").write_text(base.replace("screen_draws = 0 ", "screen_draws = -5 "))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "screen.toml"), "--out", str(out)], out, "sampler.screen_draws")
    assert 'curvature_adjustment = "none"' in base
    (tmp_path / "curv.toml").write_text(base.replace('curvature_adjustment = "none"', 'curvature_adjustment = "sandwhich"'))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "curv.toml"), "--out", str(out)], out,
         "likelihood.curvature_adjustment")
    (tmp_path / "held.toml").write_text(base.replace('curvature_adjustment = "none"', 'curvature_adjustment = "sandwich"\n'
                                                      'sandwich_conditional_on = ["log_hull"]'))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "held.toml"), "--out", str(out)], out,
         "likelihood.sandwich_conditional_on: unknown coordinate 'log_hull'")
    (tmp_path / "held2.toml").write_text(base.replace('curvature_adjustment = "none"', 'curvature_adjustment = "none"\n'
                                                       'sandwich_conditional_on = ["log_omega0"]'))
    _bad(capsys, ["fit", str(good), "--model", str(tmp_path / "held2.toml"), "--out", str(out)], out,
         'needs curvature_adjustment = "sandwich"')
    _bad(capsys, ["fit", str(good), "--model", "no_such_card", "--out", str(out)], out, "not found")
    _bad(capsys, ["simulate", "--duration", "-1", "--out", str(out)], out, "--duration: must be a number > 0")


def test_fps_override_rebuilds_uneven_time_stamps(tmp_path, capsys):
    rows = [(i / 30 + (0.01 if i > 900 else 0), v) for i, v in enumerate(np.random.default_rng(0).standard_normal(1800))]
    path = _csv(tmp_path / "u.csv", "t,x0", rows)
    code, _, err = _run(capsys, ["fit", str(path), "--fps", "30", "--method", "paper", "--out", str(tmp_path / "f")])
    assert code == 0, err


def test_invalid_rows_use_the_longest_valid_run(tmp_path):
    from vida_bayes.tracks_io import read_signal

    ok = np.ones(2000, int)
    ok[300:320] = 0
    rows = [(i / 30, np.sin(i / 4.0), 0, ok[i], 1.0) for i in range(2000)]
    sig = read_signal(_csv(tmp_path / "k.csv", "t,x0,y0,ok0,quality0", rows))
    assert sig.segment == (320, 2000) and sig.n_invalid == 20
