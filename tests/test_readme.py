"""The README's walk-through and its Python example, run as written on small inputs.

What is substituted, and only that: the walk-through's ``pendulum.mp4`` is a short rendered video
of a textured disc moved by a simulated oscillator (at the README's point), ``demo_output/tree/``
is a short simulation of the tree card (``vida demo`` itself is tested in ``test_demo.py``), every
fit runs a short sampler (``--set sampler.max_steps=250 --set sampler.n_starts=2``) and the
animation batch has 2 draws instead of 8.  Everything else is the README's text.
"""
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from vida_bayes.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
QUICK = ["--set", "sampler.max_steps=250", "--set", "sampler.n_starts=2", "--no-progress"]


def _section(title: str) -> str:
    start = README.index(f"## {title}")
    end = README.find("\n## ", start + 1)
    return README[start:end if end > 0 else None]


def _blocks(text: str, lang: str) -> list:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _commands(text: str) -> list:
    lines = []
    for block in _blocks(text, "sh"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                lines.append(line)
    return lines


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder with a small pendulum.mp4 and a small demo_output/tree/tracks.csv."""
    try:
        from vida_bayes.track.synthetic import render_translation
    except ImportError:  # the module's name before the track package was split
        from vida_bayes.track._synthetic import render_translation

    d = tmp_path_factory.mktemp("readme")
    assert main(["simulate", "--duration", "26", "--fps", "15", "--seed", "1", "--out", str(d / "pend_sim")]) == 0
    x = np.genfromtxt(d / "pend_sim" / "tracks.csv", delimiter=",", names=True)["x0"]
    shifts = np.column_stack([4 * (x - x.mean()) / np.abs(x - x.mean()).max(), np.zeros_like(x)])
    render_translation(d / "pendulum.mp4", shifts, shape=(240, 320), centre=(215, 113), radius=40, fps=15.0,
                       fourcc="mp4v")
    assert main(["simulate", "--model", "cantilever_tree", "--duration", "40", "--fps", "10", "--seed", "2",
                 "--set", "simulate.x_rest=240", "--out", str(d / "demo_output" / "tree")]) == 0
    return d


@pytest.mark.slow
def test_walk_through_runs_as_written(workdir, monkeypatch, capsys):
    monkeypatch.chdir(workdir)
    commands = _commands(_section("Walk-through"))
    assert [c.split()[1] for c in commands] == ["track", "track", "fit", "report", "card", "fit", "report", "synth"]
    for line in commands:
        argv = shlex.split(line)
        assert argv[0] == "vida", line
        argv = argv[1:]
        if argv[0] == "fit":
            argv += QUICK
        if argv[0] == "synth":
            argv[argv.index("--draws") + 1] = "2"
        assert main(argv) == 0, (line, capsys.readouterr().err)
    out = capsys.readouterr().out
    assert "prior on f0 starts at" in out  # the pendulum record is short: the README says the bound is raised
    for f in ("pend/fit/summary.json", "pend/report/index.html", "tree/fit/phenomenon.nc", "tree/report/index.html",
              "tree/shrub/ensemble.mp4", "tree/shrub/draw_0.mp4", "check.png"):
        assert (workdir / f).is_file(), f


@pytest.mark.slow
def test_python_example_runs_as_written(workdir, monkeypatch, capsys):
    import vida_bayes

    (code,) = _blocks(_section("The Python API"), "python")
    real = vida_bayes.fit_signal

    def quick(*args, **kw):  # a short sampler: plumbing, not convergence
        kw["set"] = {**(kw.get("set") or {}), "sampler.max_steps": 250, "sampler.n_starts": 2}
        return real(*args, **kw)

    monkeypatch.setattr(vida_bayes, "fit_signal", quick, raising=False)
    monkeypatch.chdir(workdir)
    env = {}
    exec(compile(code, "README.md", "exec"), env)
    assert "wind_mean_speed" in capsys.readouterr().out
    assert env["wind"].dims == ("draw", "time") and env["wind"].shape[0] == 50
    assert env["force"].shape == (50, 400) and env["same"].summary().equals(env["table"])
    assert (workdir / "tree_fit_py" / "summary.json").is_file()
