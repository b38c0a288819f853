"""The batch executor: the same outcomes serially, on local processes and on Dask; failures; resuming."""
from __future__ import annotations

import gzip
import json
import os

import numpy as np
import pytest

from vida_bayes._errors import VidaInputError
from vida_bayes.batch import (Failure, Task, append_record, check_executor_args, compact, read_records, record_outcomes,
                              run_tasks, start_run_folder)


def seeded_work(index: int, seed: int, fail_on: int = -1) -> dict:
    """A pure task: what it returns depends only on its seed (and it fails on request)."""
    if index == fail_on:
        raise ValueError(f"task {index} fails on purpose")
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    x = rng.normal(size=2000)
    return {"index": index, "mean": float(x.mean()), "q90": float(np.quantile(x, 0.9))}


def _tasks(n=6, seed=5, fail_on=-1):
    return [Task(i, [seed, i], (i, seed, fail_on)) for i in range(n)]


def _collect(it) -> dict:
    return {t.index: (o if not isinstance(o, Failure) else "failed") for t, o in it}


def test_serial_two_processes_and_dask_give_identical_outcomes():
    serial = _collect(run_tasks(seeded_work, _tasks(), jobs=1))
    pool = _collect(run_tasks(seeded_work, _tasks(), jobs=2))
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster, set_as_default=False) as client:
            dask = _collect(run_tasks(seeded_work, _tasks(), client=client, key_prefix="test-executor"))
    assert sorted(serial) == list(range(6))
    assert serial == pool == dask
    assert len({v["mean"] for v in serial.values()}) == 6  # the seeds differ: so do the outcomes


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_task_is_reported_with_its_traceback_and_the_rest_run(jobs):
    by_index = {t.index: (t, o) for t, o in run_tasks(seeded_work, _tasks(fail_on=3), jobs=jobs)}
    task, failure = by_index[3]
    assert isinstance(failure, Failure) and "fails on purpose" in failure.error and task.seed == [5, 3]
    assert all(not isinstance(o, Failure) for i, (t, o) in by_index.items() if i != 3)
    assert len(by_index) == 6


def test_resuming_from_the_records_runs_only_the_rest_and_equals_one_run(tmp_path):
    whole = _collect(run_tasks(seeded_work, _tasks(), jobs=1))
    # an interrupted run: the generator is abandoned after two tasks (as Ctrl-C or a kill leaves it)
    it = run_tasks(seeded_work, _tasks(), jobs=1)
    for _ in range(2):
        task, outcome = next(it)
        append_record(tmp_path, outcome)
    it.close()
    done = {r["index"] for r in read_records(tmp_path)}
    rest = [t for t in _tasks() if t.index not in done]
    assert len(rest) == 4
    for task, outcome in run_tasks(seeded_work, rest, jobs=2):
        append_record(tmp_path, outcome)
    compact(tmp_path)
    assert {r["index"]: r for r in read_records(tmp_path)} == whole


def test_jobs_and_dask_together_or_jobs_below_one_are_refused():
    with pytest.raises(VidaInputError, match="not both"):
        check_executor_args(2, "tcp://127.0.0.1:1")
    with pytest.raises(VidaInputError, match=">= 1"):
        check_executor_args(0, None)


def test_vida_fit_over_a_folder_writes_the_single_fits_and_an_index(tmp_path, capsys):
    """Two tracks files in a folder, on two workers: each folder is what ``vida fit FILE`` writes alone."""
    import json
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_series import CARD, F0_BEFORE, F0_AFTER, _record

    from vida_bayes.cli import main

    card = tmp_path / "card.toml"
    card.write_text(CARD)
    (tmp_path / "records").mkdir()
    _record(tmp_path / "records" / "a.csv", [F0_BEFORE])
    _record(tmp_path / "records" / "b.csv", [F0_AFTER])
    common = ["--model", str(card), "--force-draws", "0", "--no-progress"]
    assert main(["fit", str(tmp_path / "records"), *common, "--jobs", "2", "--out", str(tmp_path / "batch")]) == 0
    assert main(["fit", str(tmp_path / "records" / "b.csv"), *common, "--out", str(tmp_path / "single")]) == 0
    capsys.readouterr()
    lines = (tmp_path / "batch" / "index.csv").read_text().splitlines()
    assert [ln.split(",")[:3] for ln in lines[1:]] == [["a.csv", "a", "ok"], ["b.csv", "b", "ok"]]
    batch, single = (json.loads((d / "summary.json").read_text()) for d in (tmp_path / "batch" / "b", tmp_path / "single"))
    assert batch["parameters"] == single["parameters"]
    # a rerun has nothing left to do
    assert main(["fit", str(tmp_path / "records"), *common, "--out", str(tmp_path / "batch")]) == 0
    assert "(0 now)" in capsys.readouterr().out


def test_vida_fit_over_files_with_a_bad_one_is_refused_before_any_fit(tmp_path, capsys):
    from vida_bayes.cli import main

    (tmp_path / "records").mkdir()
    (tmp_path / "records" / "good.csv").write_text("t,x0,y0,ok0\n" + "".join(f"{k / 10},{np.sin(k)},0,1\n" for k in range(200)))
    (tmp_path / "records" / "bad.csv").write_text("t,x0\n0,1\n0.1,oops\n")
    rc = main(["fit", str(tmp_path / "records"), "--out", str(tmp_path / "batch")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "bad.csv" in err and "not a number" in err
    assert not (tmp_path / "batch").exists()


def worker_threads(index: int) -> dict:
    """What a worker runs with: its pid, its thread-count variables, its BLAS pool's size (if threadpoolctl is there)."""
    from vida_bayes.batch.executor import THREAD_VARS

    try:
        from threadpoolctl import threadpool_info

        blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    except ImportError:
        blas = None
    return {"pid": os.getpid(), "env": {v: os.environ.get(v) for v in THREAD_VARS}, "blas": blas}


def test_local_workers_run_one_thread_each_and_live_across_tasks():
    from vida_bayes.batch.executor import THREAD_VARS

    before = {v: os.environ.get(v) for v in THREAD_VARS}
    out = [o for _, o in run_tasks(worker_threads, [Task(i, i, (i,)) for i in range(6)], jobs=2)]
    assert all(o["env"] == {v: "1" for v in THREAD_VARS} for o in out)
    if out[0]["blas"] is not None:
        assert all(o["blas"] and set(o["blas"]) == {1} for o in out)  # NumPy's BLAS pool was sized with the variables set
    assert len({o["pid"] for o in out}) <= 2  # six tasks, two processes: the workers are kept, not started per task
    assert {v: os.environ.get(v) for v in THREAD_VARS} == before  # this process's own environment is untouched


class _Outcomes:
    """``run_tasks``' stand-in: five finished tasks, and whether the batch was closed."""

    def __init__(self, fail_at=None):
        self._items = iter([(Task(i, [7, i], ()), Failure("boom") if i == fail_at else {"value": i}) for i in range(5)])
        self.closed = False

    def __iter__(self):
        return self

    def __next__(self):
        return next(self._items)

    def close(self):
        self.closed = True


def _record(task, outcome):
    if isinstance(outcome, Failure):
        return {"index": task.index, "status": "failed", "error": outcome.error}
    return {"index": task.index, "status": "ok", **outcome}


def test_recorded_outcomes_are_kept_when_the_batch_is_stopped(tmp_path):
    start_run_folder(tmp_path / "run", {"format_version": 1})
    out = tmp_path / "run"
    results = _Outcomes(fail_at=1)
    seen = []
    n_new, interrupted = record_outcomes(results, out, _record, on_record=seen.append,
                                         should_stop=lambda: len(seen) == 3)
    assert (n_new, interrupted) == (3, True) and results.closed
    assert [(r["index"], r["status"]) for r in read_records(out)] == [(0, "ok"), (1, "failed"), (2, "ok")]
    assert seen == read_records(out)
    with gzip.open(out / "records.jsonl.gz", "rb") as fh:  # compacted: one member, still every record
        assert len(fh.read().splitlines()) == 3


def test_recorded_outcomes_run_to_the_end_and_a_rerun_keeps_run_json(tmp_path):
    out = tmp_path / "run"
    start_run_folder(out, {"a": 1})
    start_run_folder(out, {"a": 2})  # a rerun continues the folder: its run.json is the first one
    assert json.loads((out / "run.json").read_text()) == {"a": 1}
    results = _Outcomes()
    assert record_outcomes(results, out, _record) == (5, False) and results.closed
    assert [r["value"] for r in read_records(out)] == [0, 1, 2, 3, 4]


def test_vida_fit_over_files_refuses_another_commands_output(tmp_path, capsys):
    """A fit folder (or any vida output without a batch's run.json) is not continued as a batch."""
    import json

    from vida_bayes.cli import main

    (tmp_path / "records").mkdir()
    for name in ("a.csv", "b.csv"):
        (tmp_path / "records" / name).write_text("t,x0\n" + "".join(f"{k / 10},{k % 7}\n" for k in range(300)))
    fit_folder = tmp_path / "fit"
    fit_folder.mkdir()
    (fit_folder / "summary.json").write_text(json.dumps({"format_version": 1}))
    before = sorted(p.name for p in fit_folder.iterdir())
    code = main(["fit", str(tmp_path / "records"), "--no-progress", "--out", str(fit_folder)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not a batch of fits" in err[0], err
    assert sorted(p.name for p in fit_folder.iterdir()) == before


_FAULTS_SCRIPT = """
import resource, sys
import numpy as np
from vida_bayes.batch._heap import task_heap

def faults_per_array(n=200):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        a = np.ones(1 << 17)  # 1 MiB: above glibc's fixed 128 KiB mmap threshold
        del a
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / n

outside = faults_per_array()
with task_heap():
    faults_per_array(5)  # the first arrays grow the heap
    inside = faults_per_array()
after = faults_per_array()
print(outside, inside, after)
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="glibc heap thresholds: Linux only")
def test_a_task_runs_with_glibc_heap_thresholds_raised_where_dask_fixed_them_small():
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_: each 1 MiB array is then mapped afresh (its pages
    fault in, 256 of them) -- inside a task the heap keeps them, and the worker's setting is back after."""
    import subprocess
    import sys

    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    out = subprocess.run([sys.executable, "-c", _FAULTS_SCRIPT], env=env, capture_output=True, text=True, check=True)
    outside, inside, after = map(float, out.stdout.split())
    assert outside > 200 and after > 200, (outside, after)  # the small fixed thresholds: every array faults in
    assert inside < 5, inside
    env.pop("MALLOC_TRIM_THRESHOLD_")
    out = subprocess.run([sys.executable, "-c", _FAULTS_SCRIPT], env=env, capture_output=True, text=True, check=True)
    outside, inside, after = map(float, out.stdout.split())
    assert inside < 5 and after < 5, (inside, after)  # glibc's sliding threshold, left alone where nothing fixed it


def test_a_run_folder_is_continued_only_by_the_same_run(tmp_path):
    from vida_bayes.batch import check_run_folder

    cfg = {"card": "tree", "card_sha256": "a" * 64, "seed": 1, "note": "not part of the identity"}
    out = tmp_path / "run"
    check_run_folder(out, cfg, ("card_sha256", "seed"), "series")  # absent: a new run
    start_run_folder(out, cfg)
    check_run_folder(out, dict(cfg, note="other"), ("card_sha256", "seed"), "series")  # the same run
    with pytest.raises(VidaInputError, match=r"different series \(seed 1 there vs 2 now\)"):
        check_run_folder(out, dict(cfg, seed=2), ("card_sha256", "seed"), "series")
    with pytest.raises(VidaInputError, match=r"card 'tree' \(other content\) there vs 'boat' now"):
        check_run_folder(out, dict(cfg, card="boat", card_sha256="b" * 64), ("card_sha256", "seed"), "series")
    (out / "run.json").write_text("{not json")
    with pytest.raises(VidaInputError, match="cannot read run.json"):
        check_run_folder(out, cfg, ("seed",), "series")
    other = tmp_path / "fit"
    other.mkdir()
    (other / "summary.json").write_text("{}")
    with pytest.raises(VidaInputError, match=r"holds another vida output, not a series \(no run.json\)"):
        check_run_folder(other, cfg, ("seed",), "series")
    (tmp_path / "file").write_text("")
    with pytest.raises(VidaInputError, match="exists and is not a folder"):
        check_run_folder(tmp_path / "file", cfg, ("seed",), "series")
