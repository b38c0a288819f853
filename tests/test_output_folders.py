"""The output folder as a unit (:mod:`vida_bayes._io`): staged, swapped in whole, one writer at a time."""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import vida_bayes._outputs as io
from vida_bayes._errors import VidaInputError


def _write(folder: Path, files: dict) -> None:
    for name, text in files.items():
        (folder / name).write_text(text)


def _leftovers(out: Path) -> list:
    return sorted(q.name for q in out.parent.glob(f".{out.name}*"))


@pytest.fixture(params=["exchange", "two-renames"])
def swap_mode(request, monkeypatch):
    """Both ways of swapping: the atomic exchange (Linux) and the fallback of two renames."""
    if request.param == "two-renames":
        monkeypatch.setattr(io, "_exchange", lambda a, b: False)
    return request.param


def test_a_rerun_with_fewer_files_leaves_no_stale_file(tmp_path, swap_mode):
    out = tmp_path / "fit"
    with io.staged_output_dir(out) as stage:
        _write(stage, {"summary.json": "{}", "force_draws.nc": "old"})
    with io.staged_output_dir(out) as stage:
        _write(stage, {"summary.json": '{"new": 1}'})
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert (out / "summary.json").read_text() == '{"new": 1}' and not _leftovers(out)


def test_an_error_while_staging_leaves_the_old_folder(tmp_path, swap_mode):
    out = tmp_path / "fit"
    with io.staged_output_dir(out) as stage:
        _write(stage, {"summary.json": "old"})
    with pytest.raises(KeyboardInterrupt):
        with io.staged_output_dir(out) as stage:
            _write(stage, {"summary.json": "new", "extra": "x"})
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert (out / "summary.json").read_text() == "old" and not _leftovers(out)


def test_a_reader_sees_the_old_folder_or_the_new_one_never_a_mixture(tmp_path, swap_mode):
    """A reader of two files, slow between them, while writers swap versions in: both files from one version."""
    out = tmp_path / "fit"
    with io.staged_output_dir(out) as stage:
        _write(stage, {"summary.json": "0", "force_draws.nc": "0"})
    seen, stop = [], threading.Event()

    def reader():
        while not stop.is_set():
            with io.reading_folder(out):
                try:
                    first = (out / "summary.json").read_text()
                    time.sleep(0.002)
                    second = (out / "force_draws.nc").read_text()
                except FileNotFoundError:  # the two-renames fallback leaves the folder briefly absent
                    continue
            seen.append((first, second))
            time.sleep(0.005)  # a reader between two reads (back-to-back readers could starve the writer)

    t = threading.Thread(target=reader)
    t.start()
    try:
        for k in range(1, 41):
            with io.staged_output_dir(out) as stage:
                _write(stage, {"summary.json": str(k), "force_draws.nc": str(k)})
            time.sleep(0.003)
    finally:
        stop.set()
        t.join()
    mixed = [pair for pair in seen if pair[0] != pair[1]]
    assert len(seen) > 20 and not mixed, mixed[:5]
    assert len({pair[0] for pair in seen}) > 3, "the reader should have seen several versions"


def test_someone_elses_folder_and_inputs_inside_are_refused(tmp_path):
    mine = tmp_path / "photos"
    mine.mkdir()
    (mine / "holiday.jpg").write_text("x")
    with pytest.raises(VidaInputError, match="folder of other files"):
        with io.staged_output_dir(mine):
            pass
    assert (mine / "holiday.jpg").is_file()
    sim = tmp_path / "sim"
    sim.mkdir()
    (sim / "truth.json").write_text("{}")
    (sim / "tracks.csv").write_text("t,x0\n")
    with pytest.raises(VidaInputError, match="holds the input"):
        io.check_output_folder(sim, inputs=[sim / "tracks.csv"])
    with pytest.raises(VidaInputError, match="holds the input"):
        io.check_output_folder(tmp_path, inputs=[sim])
    io.check_output_folder(sim, inputs=[tmp_path / "elsewhere.csv"])  # an earlier output is fine to replace


def test_folders_made_for_an_output_go_when_nothing_was_written(tmp_path):
    out = tmp_path / "a" / "b" / "fit"
    with pytest.raises(RuntimeError):
        with io.staged_output_dir(out):
            raise RuntimeError("bad input found late")
    assert list(tmp_path.iterdir()) == []
    with io.staged_output_dir(out) as stage:
        _write(stage, {"summary.json": "{}"})
    assert (out / "summary.json").is_file() and not _leftovers(out)


_HOLD = """
import sys, time
from vida_bayes._outputs import output_lock
with output_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_the_lock_refuses_another_process_and_is_reentrant_in_one(tmp_path):
    out = tmp_path / "fit"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(VidaInputError, match=f"another vida command \\(process {holder.pid}\\)"):
            with io.output_lock(out):
                pass
    finally:
        holder.kill()
        holder.wait()
    with io.output_lock(out):  # the killed holder's lock is not stuck
        with io.output_lock(out):  # the same process may take it again (the CLI, then the writer)
            pass
        assert io.lock_path(out).is_file()
    assert not io.lock_path(out).exists()


def test_output_files_replace_the_old_pair_together(tmp_path):
    csv, side = tmp_path / "t.csv", tmp_path / "t.json"
    csv.write_text("old")
    side.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with io.staged_output_files(csv, side) as (a, b):
            a.write_text("new")
            raise KeyboardInterrupt
    assert csv.read_text() == side.read_text() == "old"
    with io.staged_output_files(csv, side) as (a, b):
        a.write_text("new")
        b.write_text("new")
    assert csv.read_text() == side.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.json"]


def test_a_folder_built_in_place_is_all_or_nothing(tmp_path):
    out = tmp_path / "demo_output"
    out.mkdir()
    _write(out, {"demo_summary.json": "old", "tree.avi": "old"})
    with pytest.raises(KeyboardInterrupt):
        with io.built_in_place(out) as d:
            assert list(d.iterdir()) == []  # the earlier run is out of the way: no mixture while building
            _write(d, {"tree.avi": "new, half written"})
            raise KeyboardInterrupt
    assert _snapshot_names(out) == {"demo_summary.json": "old", "tree.avi": "old"} and not _leftovers(out)
    with io.built_in_place(out) as d:
        _write(d, {"demo_summary.json": "new"})
    assert _snapshot_names(out) == {"demo_summary.json": "new"} and not _leftovers(out)


def _snapshot_names(folder: Path) -> dict:
    return {p.name: p.read_text() for p in folder.iterdir()}
