"""Every fault and bad input of the reliability issue, through the command line.

Each bad case must exit with status 2 and print one line (no traceback, no
FFmpeg noise), before any work starts, and leave nothing behind: no output,
no staging folder, no lock file, an existing output untouched.  The valid
``--force-draws 0`` fit must report.  Fault injection checks that output
folders are units: a kill during the write, two writers, a refit with fewer
outputs, SIGTERM and Ctrl-C in the middle of a command.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vida_bayes.cards import load_card
from vida_bayes.cli import main

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
QUICK = {"max_steps = 30000": "max_steps = 100", "min_steps = 250": "min_steps = 100",
         "check_every = 100": "check_every = 100", "n_starts = 12": "n_starts = 2"}


def _quick_card(tmp: Path, name="generic_oscillator") -> Path:
    text = (ROOT / "models" / f"{name}.toml").read_text()
    if "min_steps" not in text:
        text = text.replace("[sampler]\n", "[sampler]\nmin_steps = 250\ncheck_every = 100\nn_starts = 12\n", 1)
    for a, b in QUICK.items():
        text = text.replace(a, b)
    p = tmp / f"{name}_quick.toml"
    p.write_text(text)
    return p


def _run(capfd, argv):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capfd.readouterr()
    return code, out, err


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(out: Path) -> list:
    """Hidden staging folders, partial files or lock files beside ``out``."""
    return sorted(q.name for q in out.parent.glob(f".{out.name}*"))


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """A simulated record, a quick card, a fit folder (5 force draws) and a set of bad files."""
    d = tmp_path_factory.mktemp("faults")
    card = _quick_card(d)
    assert main(["simulate", "--duration", "60", "--fps", "15", "--seed", "4", "--out", str(d / "sim")]) == 0
    tracks = d / "sim" / "tracks.csv"
    assert main(["fit", str(tracks), "--model", str(card), "--force-draws", "5", "--no-progress",
                 "--out", str(d / "fit")]) == 0
    lines = tracks.read_text().splitlines()
    for power in (150, 300):
        rows = [lines[0]]
        for ln in lines[1:]:
            t, x, *rest = ln.split(",")
            rows.append(",".join([t, repr(float(x) * 10.0 ** power), *rest]))
        (d / f"times1e{power}.csv").write_text("\n".join(rows) + "\n")
    (d / "dup.csv").write_text("t,x0,x0,ok0\n" + "".join(f"{i / 15},{i % 7},{i % 5},1\n" for i in range(900)))
    (d / "alternating.csv").write_text("t,x0,ok0\n" + "".join(f"{i / 15},{i % 7},{i % 2}\n" for i in range(900)))
    (d / "folder.csv").mkdir()
    (d / "one_row.csv").write_text("t,x0\n0,1\n")
    (d / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (d / "notvideo.mp4").write_bytes(os.urandom(4000))
    (d / "a_file").write_text("not a folder\n")
    (d / "photos").mkdir()
    (d / "photos" / "holiday.jpg").write_bytes(b"\xff\xd8 a user's file")
    return {"d": d, "card": card, "tracks": tracks, "fit": d / "fit"}


@pytest.fixture
def no_fit(monkeypatch):
    """Make any fit that starts fail the test: bad inputs must be refused before the work."""
    import vida_bayes.fit.api as api

    def _fit_ran(*a, **k):
        raise AssertionError("the fit ran before the bad input was found")

    monkeypatch.setattr(api, "fit_signal", _fit_ran)


def _fit(env, *extra, tracks=None, out=None):
    return ["fit", str(tracks or env["tracks"]), "--model", str(env["card"]), "--no-progress",
            "--out", str(out or env["d"] / "never"), *extra]


# (id, argv(env), what the one line must say); every case: exit 2, one line, nothing written
FIT_CASES = [
    ("rest-nan", lambda e: _fit(e, "--rest", "nan"), "--rest"),
    ("rest-inf", lambda e: _fit(e, "--rest", "inf,1"), "--rest"),
    ("seed-negative", lambda e: _fit(e, "--seed=-1"), "--seed"),
    ("fps-abc", lambda e: _fit(e, "--fps", "abc"), "--fps"),
    ("fps-nan", lambda e: _fit(e, "--fps", "nan"), "--fps"),
    ("force-draws-negative", lambda e: _fit(e, "--force-draws=-3"), "--force-draws"),
    ("f0-range-negative", lambda e: _fit(e, "--f0-range", "-1,3"), "--f0-range=VALUE"),
    ("f0-range-negative-eq", lambda e: _fit(e, "--f0-range=-1,3"), "0 < LOW < HIGH"),
    ("reference-wind-inf", lambda e: _fit(e, "--reference-wind", "inf,1"), "--reference-wind"),
    ("tracks-times-1e150", lambda e: _fit(e, tracks=e["d"] / "times1e150.csv"), "rescale the column"),
    ("tracks-times-1e300", lambda e: _fit(e, tracks=e["d"] / "times1e300.csv"), "rescale the column"),
    ("tracks-duplicated-column", lambda e: _fit(e, tracks=e["d"] / "dup.csv"), "names column 'x0' twice"),
    ("tracks-is-an-empty-folder", lambda e: _fit(e, tracks=e["d"] / "folder.csv"), "holds no *.csv tracks files"),
    ("tracks-alternating-ok", lambda e: _fit(e, tracks=e["d"] / "alternating.csv"), "alternate"),
    ("tracks-missing", lambda e: _fit(e, tracks=e["d"] / "missing.csv"), "not found"),
    ("tracks-binary", lambda e: _fit(e, tracks=e["d"] / "notvideo.mp4"), "not a text CSV"),
    ("tracks-one-row", lambda e: _fit(e, tracks=e["d"] / "one_row.csv"), "has 1 data row"),
    ("signal-t", lambda e: _fit(e, "--signal", "t"), "time stamps"),
    ("signal-empty", lambda e: _fit(e, "--signal", ""), "--signal"),
    ("model-binary", lambda e: ["fit", str(e["tracks"]), "--model", str(e["d"] / "binary.toml"),
                                "--out", str(e["d"] / "never")], "not a text file"),
    ("out-empty", lambda e: ["fit", str(e["tracks"]), "--out", ""], "--out"),
    ("out-existing-file", lambda e: _fit(e, out=e["d"] / "a_file"), "existing file"),
    ("out-below-a-file", lambda e: _fit(e, out=e["d"] / "a_file" / "fit"), "is a file"),
    ("out-unwritable", lambda e: _fit(e, out=Path("/proc/vida_fit")), "cannot write"),
    ("out-holds-the-input", lambda e: _fit(e, out=e["d"] / "sim"), "holds the input"),
    ("out-someone-elses-folder", lambda e: _fit(e, out=e["d"] / "photos"), "folder of other files"),
]


@pytest.mark.parametrize("case", FIT_CASES, ids=[c[0] for c in FIT_CASES])
def test_fit_bad_input_one_line_before_the_work(case, env, capfd, no_fit):
    _, argv, match = case
    argv = argv(env)
    before = _snapshot(env["d"])
    code, out, err = _run(capfd, argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("vida fit: error:") and match in lines[0], lines[0]
    assert _snapshot(env["d"]) == before, "a bad input changed files"
    assert not (env["d"] / "never").exists() and not _leftovers(env["d"] / "never")


def test_fit_refuses_a_record_too_long_for_its_bin_correlation(env, capfd, no_fit, monkeypatch):
    """A boat card's bins' correlation is an M x M matrix (M = N/2 - 1): a record whose matrix would take more
    than half the machine's memory is refused before the work, in one line saying what to do; the generic card
    (no correlation weights) is not.  The machine's memory is set to 2 MB here (the record's matrix: 1.6 MB)."""
    import vida_bayes.fit.run as run

    monkeypatch.setattr(run, "physical_memory_bytes", lambda: 2_000_000)
    before = _snapshot(env["d"])
    code, _, err = _run(capfd, ["fit", str(env["tracks"]), "--model", "sailboat_pitch", "--no-progress",
                                "--out", str(env["d"] / "never")])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert "needs 0.0 GB" not in lines[0] and "bin_weights" in lines[0] and "vida series --window" in lines[0], lines[0]
    assert _snapshot(env["d"]) == before and not (env["d"] / "never").exists()
    monkeypatch.setattr(run, "physical_memory_bytes", lambda: 3_300_000)  # the matrix is under half of it: allowed
    run.check_record_memory(load_card("sailboat_pitch"), 900)
    monkeypatch.setattr(run, "physical_memory_bytes", lambda: 2_000_000)
    run.check_record_memory(load_card("generic_oscillator"), 900)


OTHER_CASES = [
    ("calibrate-seed-negative", lambda e: ["calibrate", "--model", "generic_oscillator", "--sims", "2", "--seed=-1",
                                           "--out", str(e["d"] / "never")], "--seed"),
    ("calibrate-sims-zero", lambda e: ["calibrate", "--model", "generic_oscillator", "--sims", "0",
                                       "--out", str(e["d"] / "never")], "--sims"),
    ("simulate-seed-negative", lambda e: ["simulate", "--seed=-2", "--out", str(e["d"] / "never")], "--seed"),
    ("simulate-duration-inf", lambda e: ["simulate", "--duration", "inf", "--out", str(e["d"] / "never")], "--duration"),
    ("simulate-binary-card", lambda e: ["simulate", "--model", str(e["d"] / "binary.toml"),
                                        "--out", str(e["d"] / "never")], "not a text file"),
    ("synth-unknown-scene", lambda e: ["synth", str(e["fit"]), "--scene", "castle", "--out", str(e["d"] / "never")],
     "--scene"),
    ("synth-binary-scene-card", lambda e: ["synth", str(e["fit"]), "--scene", "shrub", "--scene-card",
                                           str(e["d"] / "binary.toml"), "--out", str(e["d"] / "never")],
     "not a text file"),
    ("synth-seed-negative", lambda e: ["synth", str(e["fit"]), "--scene", "shrub", "--seed=-1",
                                       "--out", str(e["d"] / "never")], "--seed"),
    ("synth-out-is-the-fit", lambda e: ["synth", str(e["fit"]), "--scene", "shrub", "--out", str(e["fit"])],
     "holds the input"),
    ("report-out-is-the-fit", lambda e: ["report", str(e["fit"]), "--out", str(e["fit"])], "holds the input"),
    ("report-out-existing-file", lambda e: ["report", str(e["fit"]), "--out", str(e["d"] / "a_file")], "existing file"),
    ("report-not-a-fit-folder", lambda e: ["report", str(e["d"] / "sim"), "--out", str(e["d"] / "never")],
     "not a fit folder"),
    ("track-out-existing-folder", lambda e: ["track", str(e["d"] / "notvideo.mp4"), "--point", "1,1",
                                             "--out", str(e["d"] / "sim")], "existing folder"),
    ("track-video-is-a-folder", lambda e: ["track", str(e["d"] / "folder.csv"), "--point", "1,1",
                                           "--out", str(e["d"] / "never.csv")], "is a folder"),
    ("track-patch-abc", lambda e: ["track", "v.mp4", "--point", "1,1", "--patch", "abc", "--out", "t.csv"], "--patch"),
    ("demo-seed-negative", lambda e: ["demo", "--seed=-1", "--out", str(e["d"] / "never")], "--seed"),
    ("demo-out-existing-file", lambda e: ["demo", "--out", str(e["d"] / "a_file")], "existing file"),
    ("demo-draws-beyond-the-fits", lambda e: ["demo", "--draws", "500", "--out", str(e["d"] / "never")], "at most 200"),
    ("calibrate-sims-huge", lambda e: ["calibrate", "--model", "generic_oscillator", "--sims", "1000000000",
                                       "--out", str(e["d"] / "never")], "at most 100000"),
]


@pytest.mark.parametrize("case", OTHER_CASES, ids=[c[0] for c in OTHER_CASES])
def test_other_commands_bad_input_one_line(case, env, capfd):
    _, argv, match = case
    argv = argv(env)
    before = _snapshot(env["d"])
    code, out, err = _run(capfd, argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"vida {argv[0]}: error:") and match in lines[0], lines[0]
    assert _snapshot(env["d"]) == before, "a bad input changed files"
    assert not list(env["d"].glob(".never*")) and not list(env["d"].glob("never*"))


def test_argparse_errors_are_one_line_naming_the_option(capfd):
    for argv, option in ((["fit", "x.csv", "--out", "o", "--fps", "abc"], "--fps"),
                         (["synth", "f", "--scene", "castle", "--out", "o"], "--scene"),
                         (["track", "v.mp4", "--patch", "x"], "--patch"),
                         (["calibrate", "--model", "m", "--sims", "two", "--out", "o"], "--sims"),
                         (["report"], "required"),
                         (["nosuch"], "invalid choice")):
        code, _, err = _run(capfd, argv)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and option in lines[0] and "--help" in lines[0], err


def test_one_parser_class_for_every_subcommand():
    from vida_bayes._args import OneLineArgumentParser
    from vida_bayes.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) >= {"simulate", "track", "fit", "report", "synth", "calibrate", "demo"}
    assert all(type(p) is OneLineArgumentParser for p in sub.choices.values())


@pytest.mark.parametrize("argv", [
    ["fit", "missing.csv", "--out", "o"],
    ["fit", "x.csv", "--out", "o", "--seed=-1"],
    ["report", "missing_fit", "--out", "o"],
    ["synth", "missing_fit", "--scene", "shrub", "--out", "o"],
    ["track", "missing.mp4", "--point", "1,1", "--out", "t.csv"],
    ["simulate", "--out", "/proc/vida_sim"],
    ["calibrate", "--model", "generic_oscillator", "--sims", "1", "--out", "/proc/vida_cal"],
    ["demo", "--out", "/proc/vida_demo"],
], ids=lambda a: " ".join(a[:2]))
def test_argument_and_path_errors_come_before_heavy_imports(argv, tmp_path):
    code = ("import sys; from vida_bayes.cli import main\n"
            f"rc = main({argv!r})\n"
            "heavy = [m for m in ('numpy', 'scipy', 'arviz', 'cv2', 'xarray', 'matplotlib') if m in sys.modules]\n"
            "print(rc, heavy)")
    res = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.stdout.strip() == "2 []", res.stdout + res.stderr
    assert res.stderr.count("\n") == 1 and "error:" in res.stderr, res.stderr
    assert not list(tmp_path.iterdir())


# -- the fit folder's readers --------------------------------------------------------------------
def _damaged(env, tmp_path, fn):
    d = tmp_path / "damaged"
    shutil.copytree(env["fit"], d)
    fn(d)
    return d


def _summary_edit(edit):
    def fn(d):
        s = json.loads((d / "summary.json").read_text())
        edit(s)
        (d / "summary.json").write_text(json.dumps(s))
    return fn


def _truncate(name, keep=0.5):
    def fn(d):
        data = (d / name).read_bytes()
        (d / name).write_bytes(data[: int(len(data) * keep)])
    return fn


DAMAGE = [
    ("summary-truncated", _truncate("summary.json"), "summary.json' is not valid JSON"),
    ("summary-binary", lambda d: (d / "summary.json").write_bytes(b"\xff\xfe\x00garbage"), "summary.json"),
    ("summary-not-an-object", lambda d: (d / "summary.json").write_text("[1, 2]"), "summary.json"),
    ("summary-lacks-parameters", _summary_edit(lambda s: s.pop("parameters")), "lacks 'parameters'"),
    ("summary-lacks-input", _summary_edit(lambda s: s.pop("input")), "lacks 'input'"),
    ("summary-lacks-paper-f0", _summary_edit(lambda s: s["paper"].pop("f0")), "summary.json' lacks 'paper.f0'"),
    ("posterior-truncated", _truncate("posterior.nc"), "posterior.nc' cannot be read"),
    ("posterior-random", lambda d: (d / "posterior.nc").write_bytes(os.urandom(3000)), "posterior.nc' cannot be read"),
    ("posterior-missing", lambda d: (d / "posterior.nc").unlink(), "no posterior.nc"),
    ("force-draws-truncated", _truncate("force_draws.nc"), "force_draws.nc' cannot be read"),
    ("force-draws-missing", lambda d: (d / "force_draws.nc").unlink(), "force_draws.nc' is missing"),
    ("paper-force-missing", lambda d: (d / "paper_force.csv").unlink(), "paper_force.csv' is missing"),
]


@pytest.mark.parametrize("case", DAMAGE, ids=[c[0] for c in DAMAGE])
def test_report_on_a_damaged_fit_folder_names_the_file(case, env, tmp_path, capfd):
    _, damage, match = case
    fit = _damaged(env, tmp_path, damage)
    out = tmp_path / "report"
    code, _, err = _run(capfd, ["report", str(fit), "--out", str(out)])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert match in lines[0], lines[0]
    assert not out.exists() and not _leftovers(out)


def _as_wind_fit(phenomenon_bytes):
    """A fit folder that claims a wind phenomenon, with ``phenomenon.nc`` holding ``phenomenon_bytes``."""
    def fn(d):
        _summary_edit(lambda s: s.update(phenomenon={"kind": "wind", "file": "phenomenon.nc"}))(d)
        (d / "phenomenon.nc").write_bytes(phenomenon_bytes(d))
    return fn


SYNTH_DAMAGE = [
    ("phenomenon-truncated", _as_wind_fit(lambda d: (d / "force_draws.nc").read_bytes()[:2000]), "phenomenon.nc' cannot be read"),
    ("phenomenon-random", _as_wind_fit(lambda d: os.urandom(5000)), "phenomenon.nc' cannot be read"),
    ("phenomenon-wrong-variables", _as_wind_fit(lambda d: (d / "force_draws.nc").read_bytes()), "has no wind_speed(draw, time)"),
    ("summary-truncated", _truncate("summary.json", 0.3), "summary.json' is not valid JSON"),
]


@pytest.mark.parametrize("case", SYNTH_DAMAGE, ids=[c[0] for c in SYNTH_DAMAGE])
def test_synth_on_a_damaged_fit_folder_names_the_file(case, env, tmp_path, capfd):
    _, damage, match = case
    fit = _damaged(env, tmp_path, damage)
    out = tmp_path / "synth"
    code, _, err = _run(capfd, ["synth", str(fit), "--scene", "shrub", "--no-progress", "--out", str(out)])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert match in lines[0], lines[0]
    assert not out.exists() and not _leftovers(out)


# -- the valid --force-draws 0 case, and a refit with fewer outputs --------------------------------
def test_refit_without_force_draws_leaves_no_stale_file_and_reports(env, tmp_path, capfd):
    fit = tmp_path / "fit"
    shutil.copytree(env["fit"], fit)
    assert (fit / "force_draws.nc").is_file()
    code, _, err = _run(capfd, _fit(env, "--force-draws", "0", out=fit))
    assert code == 0, err
    assert not (fit / "force_draws.nc").exists(), "the earlier fit's force draws survived the refit"
    s = json.loads((fit / "summary.json").read_text())
    assert "force_draws" not in s and not _leftovers(fit)
    code, _, err = _run(capfd, ["report", str(fit), "--out", str(tmp_path / "report")])
    assert code == 0, err
    html = (tmp_path / "report" / "index.html").read_text()
    assert "--force-draws 0" in html and "from None posterior draws" not in html
    assert not (tmp_path / "report" / "figures" / "force.png").exists()


# -- fault injection: the output folder as a unit --------------------------------------------------
# the command runs as usual, but pauses when its output is staged complete, just before the swap (which runs with
# SIGINT/SIGTERM held: here they are let through, as if they had arrived a moment earlier)
_SLOW_SWAP = """
import signal, sys, time
import vida_bayes._outputs as io
real = io._swap_in
def slow(stage, out):
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    print("staged", flush=True)
    time.sleep(60)
    real(stage, out)
io._swap_in = slow
from vida_bayes.cards import load_card
from vida_bayes.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _start(args, **kw):
    return subprocess.Popen([PY, "-c", _SLOW_SWAP, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def _wait_for_staged(proc):
    line = proc.stdout.readline()
    assert line.strip() == "staged", line + proc.stderr.read()


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_signal_during_the_write_keeps_the_old_folder_and_cleans_up(signum, status, env, tmp_path, terminal_signals):
    out = tmp_path / "sim"
    shutil.copytree(env["d"] / "sim", out)
    before = _snapshot(out)
    proc = _start(["simulate", "--duration", "30", "--fps", "15", "--seed", "9", "--out", str(out)],
                  preexec_fn=terminal_signals)
    _wait_for_staged(proc)
    assert _leftovers(out), "the staging folder and the lock should exist while writing"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == status and len(lines) == 1 and "interrupted" in lines[0], err
    assert _snapshot(out) == before and not _leftovers(out)


def test_kill_during_the_write_keeps_the_old_folder_and_the_next_writer_recovers(env, tmp_path):
    out = tmp_path / "sim"
    shutil.copytree(env["d"] / "sim", out)
    before = _snapshot(out)
    proc = _start(["simulate", "--duration", "30", "--fps", "15", "--seed", "9", "--out", str(out)])
    _wait_for_staged(proc)
    proc.kill()  # SIGKILL: no clean-up at all
    proc.communicate(timeout=60)
    assert _snapshot(out) == before, "a killed writer changed the folder"
    assert _leftovers(out), "SIGKILL cannot clean up: the staging folder is left for the next writer"
    res = subprocess.run([PY, "-m", "vida_bayes.cli", "simulate", "--duration", "30", "--fps", "15", "--seed", "9",
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr  # the dead writer's lock is not stuck
    assert not _leftovers(out), "the next writer removes what the killed one left"
    truth = json.loads((out / "truth.json").read_text())
    assert truth["seed"] == 9 and truth["n_samples"] == 450


def test_a_second_writer_is_refused_while_the_first_runs(env, tmp_path):
    out = tmp_path / "sim"
    first = _start(["simulate", "--duration", "30", "--fps", "15", "--seed", "1", "--out", str(out)])
    try:
        _wait_for_staged(first)
        t0 = time.perf_counter()
        res = subprocess.run([PY, "-m", "vida_bayes.cli", "fit", str(env["tracks"]), "--model", str(env["card"]),
                              "--out", str(out)], capture_output=True, text=True, timeout=120)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert res.returncode == 2 and len(lines) == 1 and "being written by another vida command" in lines[0], res.stderr
        assert f"process {first.pid}" in lines[0]
        assert time.perf_counter() - t0 < 60
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert first.returncode == 143 and not out.exists() and not _leftovers(out)


def test_sigterm_while_fitting_stops_with_one_line(env, tmp_path):
    card = tmp_path / "slow.toml"
    card.write_text(env["card"].read_text().replace("max_steps = 100", "max_steps = 100000")
                    .replace("min_steps = 100", "min_steps = 100000"))
    out = tmp_path / "fit"
    proc = subprocess.Popen([PY, "-m", "vida_bayes.cli", "fit", str(env["tracks"]), "--model", str(card),
                             "--no-progress", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lock = out.parent / f".{out.name}.lock"
    deadline = time.monotonic() + 60
    while not lock.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(3.0)  # well into the imports, the optimiser or the sampler
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 143 and len(lines) == 1 and lines[0] == \
        "vida fit: interrupted (SIGTERM); no partial output left", err
    assert not out.exists() and not _leftovers(out)


@pytest.mark.parametrize("command", ["track", "synth"])
def test_video_that_is_not_a_video_gives_one_line_without_ffmpeg_noise(command, env, tmp_path):
    video = tmp_path.parent / "not_a_video.mp4"  # FFmpeg probes it as MP4 and complains ("moov atom not found")
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(4000))
    argv = (["track", str(video), "--point", "5,5", "--out", str(tmp_path / "t.csv")] if command == "track" else
            ["synth", str(env["fit"]), "--scene", "shrub", "--video", str(video), "--out", str(tmp_path / "s")])
    res = subprocess.run([PY, "-m", "vida_bayes.cli", *argv], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "moov" not in res.stderr, res.stderr
    assert "--video" in res.stderr or "OpenCV" in res.stderr
    assert not list(tmp_path.iterdir())


def test_track_out_an_existing_folder_leaves_no_sidecar(env, tmp_path, capfd):
    d = tmp_path / "tracks_dir"
    d.mkdir()
    code, _, err = _run(capfd, ["track", str(env["d"] / "notvideo.mp4"), "--point", "1,1", "--out", str(d)])
    assert code == 2 and "existing folder" in err and not (tmp_path / "tracks_dir.json").exists()
