"""``--set KEY=VALUE``, ``vida card`` and the short-record rule."""
import json
from pathlib import Path

import numpy as np
import pytest

from vida_bayes._errors import VidaInputError
from vida_bayes.card_set import apply_overrides, load_card_with, parse_assignments
from vida_bayes.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _one_line_error(capsys, argv, match):
    code = main(argv)
    _, err = capsys.readouterr()
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert match in lines[0], lines[0]


def test_parse_assignments_reads_toml_values_and_bare_strings():
    got = parse_assignments(["a.b=600", "a.c=0.08", "k=auto", 'q="x"', "r=[0.1, 2.0]",
                             "t={dist = \"lognormal\", median = 1.0, sigma = 0.1}", "a.b=700"])
    assert got == {"a.b": 700, "a.c": 0.08, "k": "auto", "q": "x", "r": [0.1, 2.0],
                   "t": {"dist": "lognormal", "median": 1.0, "sigma": 0.1}}
    for bad in ("novalue", "=3", "a..b=1"):
        with pytest.raises(VidaInputError, match="KEY=VALUE"):
            parse_assignments([bad])


def test_apply_overrides_is_pure_and_refuses_keys_through_values():
    raw = {"phenomenon": {"branch_length_px": 400, "diameter": {"median": 0.05}}}
    new = apply_overrides(raw, {"phenomenon.diameter.median": 0.08, "sampler.n_starts": 2})
    assert raw["phenomenon"]["diameter"]["median"] == 0.05 and "sampler" not in raw
    assert new["phenomenon"]["diameter"]["median"] == 0.08 and new["sampler"] == {"n_starts": 2}
    with pytest.raises(VidaInputError, match="not a table"):
        apply_overrides(raw, {"phenomenon.branch_length_px.x": 1})


def test_overrides_are_validated_like_card_keys():
    card = load_card_with("cantilever_tree", {"phenomenon.branch_length_px": 600, "sampler.n_starts": 2})
    assert card.raw["phenomenon"]["branch_length_px"] == 600 and card.sampler.n_starts == 2
    assert card.overrides == {"phenomenon.branch_length_px": 600, "sampler.n_starts": 2}
    with pytest.raises(VidaInputError, match="sampler.n_start"):
        load_card_with("cantilever_tree", {"sampler.n_start": 2})
    with pytest.raises(VidaInputError, match="must be"):
        load_card_with("generic_oscillator", {"sampler.n_walkers": "many"})


def test_cli_set_errors_are_one_line(capsys, tmp_path):
    (tmp_path / "t.csv").write_text("t,x0\n" + "".join(f"{i / 10},{np.sin(i / 3)}\n" for i in range(600)))
    out = tmp_path / "fit"
    _one_line_error(capsys, ["fit", str(tmp_path / "t.csv"), "--out", str(out), "--set", "prior.omega0.lowr=1"],
                    "prior.omega0")
    _one_line_error(capsys, ["fit", str(tmp_path / "t.csv"), "--out", str(out), "--set", "sampler"], "KEY=VALUE")
    _one_line_error(capsys, ["simulate", "--out", str(out), "--set", "simulate.zeta=0.1", "--set", "simulate.gamma=1"],
                    "zeta or gamma")
    _one_line_error(capsys, ["calibrate", "--model", "generic_oscillator", "--sims", "2", "--no-progress",
                             "--out", str(out), "--set", "sampler.n_walkers=4"], "sampler.n_walkers")
    assert not out.exists()


@pytest.fixture(scope="module")
def tree_record(tmp_path_factory):
    d = tmp_path_factory.mktemp("tree")
    assert main(["simulate", "--model", "cantilever_tree", "--duration", "40", "--fps", "10", "--seed", "4",
                 "--out", str(d / "sim")]) == 0
    return d / "sim" / "tracks.csv"


def test_set_reproduces_the_hand_edited_card_exactly(tree_record, tmp_path, capsys):
    """The done-when criterion: ``--set`` and the equivalent hand-edited card give the same fit, bit for bit."""
    import arviz as az
    import xarray as xr

    text = (ROOT / "models" / "cantilever_tree.toml").read_text()
    edited = (text.replace("branch_length_px = 400", "branch_length_px = 600", 1)
                  .replace("median = 0.05\n", "median = 0.08\n", 1)
                  .replace("max_steps = 30000", "max_steps = 250\nn_starts = 2", 1))
    assert edited.count("= 600") == 1 and "median = 0.08" in edited
    card = tmp_path / "my_tree.toml"
    card.write_text(edited)
    common = [str(tree_record), "--rest", "100,1", "--seed", "3", "--force-draws", "10", "--no-progress"]
    assert main(["fit", *common, "--model", str(card), "--out", str(tmp_path / "a")]) == 0
    assert main(["fit", *common, "--model", "cantilever_tree", "--out", str(tmp_path / "b"),
                 "--set", "phenomenon.branch_length_px=600", "--set", "phenomenon.diameter.median=0.08",
                 "--set", "sampler.max_steps=250", "--set", "sampler.n_starts=2"]) == 0
    capsys.readouterr()
    sa, sb = (json.loads((tmp_path / k / "summary.json").read_text()) for k in "ab")
    assert sa["parameters"] == sb["parameters"] and "wind_mean_speed" in sa["parameters"]
    assert sa["provenance"]["card_set"] == {} and sb["provenance"]["card_set"] == {
        "phenomenon.branch_length_px": 600, "phenomenon.diameter.median": 0.08,
        "sampler.max_steps": 250, "sampler.n_starts": 2}
    pa, pb = (az.from_netcdf(str(tmp_path / k / "posterior.nc")) for k in "ab")
    for name in pa.posterior.data_vars:
        np.testing.assert_array_equal(pa.posterior[name].values, pb.posterior[name].values)
    with xr.open_dataset(tmp_path / "a" / "phenomenon.nc", engine="h5netcdf") as da, \
            xr.open_dataset(tmp_path / "b" / "phenomenon.nc", engine="h5netcdf") as db:
        for name in da.data_vars:
            np.testing.assert_array_equal(da[name].values, db[name].values)
    # the reloaded fit carries the overrides (report and synth read the branch's 600 px)
    from vida_bayes.fit.load import load_fit

    assert load_fit(tmp_path / "b").model.card.raw["phenomenon"]["branch_length_px"] == 600


def test_card_list_show_copy(tmp_path, capsys):
    assert main(["card", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("cantilever_tree", "generic_oscillator", "sailboat_pitch", "shrub", "boats", "snow"):
        assert name in out
    assert main(["card", "show", "scene/shrub"]) == 0
    assert capsys.readouterr().out == (ROOT / "models" / "scenes" / "shrub.toml").read_text()
    dst = tmp_path / "mine.toml"
    assert main(["card", "copy", "cantilever_tree", "--out", str(dst)]) == 0
    assert dst.read_text() == (ROOT / "models" / "cantilever_tree.toml").read_text()
    capsys.readouterr()
    _one_line_error(capsys, ["card", "copy", "cantilever_tree", "--out", str(dst)], "exists")
    _one_line_error(capsys, ["card", "show", "no_such_card"], "not found")


def test_short_record_raises_the_prior_lower_bound(tmp_path, capsys):
    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import MIN_CYCLES, fit_prior_to_record

    card = load_card("generic_oscillator")  # 0.15 Hz: needs 53 s
    same, notes = fit_prior_to_record(card, 1800, 1 / 30)
    assert same is card and notes == []
    short, notes = fit_prior_to_record(card, 768, 1 / 30)  # 25.6 s
    lo, hi = short.priors["omega0"].a, short.priors["omega0"].b
    assert lo / (2 * np.pi) * 25.6 == pytest.approx(MIN_CYCLES) and hi == card.priors["omega0"].b
    assert len(notes) == 1 and "25.6 s" in notes[0]
    t = np.arange(768) / 30
    (tmp_path / "t.csv").write_text("t,x0\n" + "".join(f"{a:.6f},{np.sin(2 * np.pi * a):.6f}\n" for a in t))
    assert main(["fit", str(tmp_path / "t.csv"), "--method", "paper", "--out", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert any("prior on f0 starts at 0.312 Hz" in w for w in s["warnings"]) and "0.312 Hz" in out
    # an explicit --f0-range is used as given: too low for the record, it is refused
    _one_line_error(capsys, ["fit", str(tmp_path / "t.csv"), "--method", "paper", "--f0-range", "0.1,3",
                             "--out", str(tmp_path / "g")], "cycles")
    assert not (tmp_path / "g").exists()
