"""Why did a Dask worker take twice the CPU of a local worker for the same fits?

**Question.** ``bench_series.py --parts throughput`` (1 h at 30 fps, 6 windows) ran on a 2-worker
Dask ``LocalCluster`` no faster than on one local worker, with twice the CPU.  Where does the
extra CPU go?

**Answer.** Into page faults.  Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``
(``distributed.nanny.pre-spawn-environ``), which also fixes glibc's mmap threshold at 128 KiB, so
every larger array is mapped afresh.  Two 10-min windows of a 20-min tree record at 30 fps, one
Dask worker (machine shared with a calibration, so CPU seconds; the task thread's CPU):

* ``local``: the same two fits in this process, 58.9 CPU s in all;
* ``dask`` before the fix: 102.1 s in the task thread, of the process's 43 s of system time;
* ``dask_notrim`` (the variable left out of the nanny's environment): 55.4 s;
* ``dask`` with ``vida_bayes/batch/_heap.py`` (thresholds raised per task): 58.7 s, 2.6 s system;
* ``dask_noprof`` (also the worker's profiler off): 56.3 s, and the event-loop thread 7.0 s
  instead of 14.6 s.

Run (each mode is one process, from the repository root)::

    python benchmarks/investigations/dask_worker_cpu.py local|dask|dask_notrim|dask_noprof
"""
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_series as B  # noqa: E402
import psutil  # noqa: E402


def thread_cpu():
    """CPU seconds of this process's busiest threads, by name."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    cpu = ((names.get(t.id, str(t.id)), round(t.user_time + t.system_time, 1)) for t in psutil.Process().threads())
    return sorted(cpu, key=lambda x: -x[1])[:4]


def main(mode: str) -> None:
    import dask
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        slow, fast = B._card_with(tmp, "wind4", mean_speed=4.0), B._card_with(tmp, "wind7", mean_speed=7.0)
        tracks = B.two_halves(tmp, slow, fast, 1200, 30, 1)
        if mode == "local":
            c0 = os.times()
            B._series(tracks, tmp / mode, 600, jobs=1)
            c1 = os.times()
            print("local: CPU s", round(c1.user + c1.system - c0.user - c0.system, 1))
            return
        if mode == "dask_noprof":
            dask.config.set({"distributed.worker.profile.enabled": False})
        if mode == "dask_notrim":
            dask.config.set({"distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                                     "OPENBLAS_NUM_THREADS": 1}})
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl, Client(cl) as client:
            t0 = time.time()
            B._series(tracks, tmp / mode, 600, client=client)
            print(mode, "wall", round(time.time() - t0, 1))
            print("threads' CPU s", client.run(thread_cpu))
            print("process CPU", client.run(lambda: psutil.Process().cpu_times()))


if __name__ == "__main__":
    main(sys.argv[1])
