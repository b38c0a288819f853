"""The executor every batch runs on: this process, a local process pool, or a Dask cluster.

A batch is a list of :class:`Task` (an ``index``, the ``seed`` that makes it
reproducible, and the arguments of a module-level function).  :func:`run_tasks`
yields ``(task, outcome)`` pairs as tasks finish, in whatever order they
finish; an outcome is the function's return value, or a :class:`Failure` with
the traceback when the function raised or its worker died.  Every random
choice of a task must come from its own seed, so the outcomes do not depend on
the executor, on the number of workers, nor on which tasks ran beside it.

The caller keeps what is done (:mod:`.records`) and gives only the tasks left
on a rerun: that is what makes a batch resumable.

* ``jobs == 1``: in this process, one task after another.
* ``jobs > 1``: a local pool of spawned processes, kept alive across the tasks, one thread
  each: ``OMP_NUM_THREADS=1`` and friends (as Dask's nanny sets them) are in each worker's
  environment from its start, before it imports NumPy, so ``jobs`` workers use ``jobs`` cores
  and not ``jobs`` times the BLAS pool's threads.  A worker that dies (killed, out of memory)
  breaks the whole pool; the pool is restarted and the unfinished tasks submitted
  again, so only a task caught in :data:`MAX_POOL_BREAKS` breaks fails.
* a ``dask.distributed.Client`` (:func:`connect_dask`): ``client.map`` over the tasks,
  one Dask key per task.  Tasks that write files need a file system the workers share.  Dask's
  nanny fixes glibc's heap thresholds small (``MALLOC_TRIM_THRESHOLD_``), which doubles a fit's
  CPU; each task runs with them raised (:mod:`._heap`) and the worker's put back afterwards.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from .._errors import VidaInputError
from ._heap import task_heap

#: Seconds to wait for a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT_S = 5.0
#: Thread-count variables set to 1 in local workers (as Dask's nanny does): one core per task.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
               "NUMEXPR_NUM_THREADS")
#: Longest the main thread waits for a task before it checks for a pending signal (s).
WAIT_POLL_S = 0.5
#: A task in flight when a worker process died this many times is reported as failed.
MAX_POOL_BREAKS = 2


@dataclass(frozen=True, eq=False)
class Task:
    """One unit of a batch: ``func(*args)`` with ``index`` (its key in the batch) and ``seed`` (JSON-able).

    Tasks compare and hash by identity: a batch may hold equal arguments twice.
    """

    index: int
    seed: Any
    args: tuple


@dataclass(frozen=True)
class Failure:
    """A task that raised (``error`` is the traceback text) or whose worker died."""

    error: str

    @classmethod
    def from_exception(cls, exc: BaseException) -> "Failure":
        return cls("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))


def default_jobs() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def check_executor_args(jobs: int | None, dask: str | None, client=None) -> None:
    """Refuse ``--jobs`` with ``--dask`` and ``--jobs < 1`` (one-line :class:`VidaInputError`)."""
    if jobs is not None and (dask is not None or client is not None):
        raise VidaInputError("give --jobs or --dask, not both")
    if jobs is not None and jobs < 1:
        raise VidaInputError(f"--jobs must be >= 1, got {jobs}")


def connect_dask(address: str, timeout: float = DASK_CONNECT_TIMEOUT_S):
    """A ``dask.distributed.Client`` for ``address``, or a one-line :class:`VidaInputError`."""
    try:
        from dask.distributed import Client  # optional, and slow to import: only for --dask
    except ImportError:
        raise VidaInputError("--dask needs dask.distributed: pip install 'dask[distributed]'") from None
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise VidaInputError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({type(exc).__name__}: {exc})") from None


def describe(jobs: int, client=None) -> str:
    """The executor in words, for provenance."""
    if client is not None:
        return f"dask {getattr(client.scheduler, 'address', '?')}"
    return f"local pool, {jobs} process(es)" if jobs > 1 else "serial (this process)"


def run_tasks(func: Callable, tasks, jobs: int | None = None, client=None, key_prefix: str = "vida") -> Iterator[tuple]:
    """Run ``func(*task.args)`` for every task; yield ``(task, outcome)`` as each finishes.

    Parameters
    ----------
    func : callable
        A module-level function (it is pickled to the workers).
    tasks : sequence of Task
    jobs : int, optional
        Local processes (default :func:`default_jobs`); 1 runs in this process.  Ignored with ``client``.
    client : dask.distributed.Client, optional
        Run on this Dask cluster instead.
    key_prefix : str
        Dask key prefix (``<prefix>-<index>``).

    Yields
    ------
    (Task, object)
        The task and ``func``'s return value, or a :class:`Failure`.
    """
    tasks = list(tasks)
    if not tasks:
        return iter(())
    if client is not None:
        return _iter_dask(func, tasks, client, key_prefix)
    jobs = min(jobs or default_jobs(), len(tasks))
    return _iter_pool(func, tasks, jobs) if jobs > 1 else _iter_serial(func, tasks)


def _call(func, task):
    try:
        with task_heap():
            return func(*task.args)
    except Exception as exc:
        return Failure.from_exception(exc)


def _iter_serial(func, tasks):
    for t in tasks:
        yield t, _call(func, t)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool


class _OneThreadProcess(mp.context.SpawnProcess):
    """A spawned process started with :data:`THREAD_VARS` at 1 in its environment.

    The pool starts its workers when tasks are submitted, not when it is made, and a spawned
    child reads its environment (and imports NumPy, with the BLAS pool's size) as it starts:
    so the variables are set around each start, and this process's own are left as they were.
    """

    @staticmethod
    def _Popen(process_obj):
        saved = {v: os.environ.get(v) for v in THREAD_VARS}
        os.environ.update({v: "1" for v in THREAD_VARS})
        try:
            return mp.context.SpawnProcess._Popen(process_obj)
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old


class _OneThreadContext(mp.context.SpawnContext):
    Process = _OneThreadProcess


def _new_pool(jobs: int):
    return ProcessPoolExecutor(max_workers=jobs, mp_context=_OneThreadContext(), initializer=_worker_init)


def _stop_pool(ex) -> None:
    procs = list(getattr(ex, "_processes", {}).values() or [])
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:  # stop tasks in flight at once (Ctrl-C); finished ones are the caller's
        if p.is_alive():
            p.terminate()
    for p in procs:  # and make sure they are gone before the caller goes on (or exits)
        p.join(timeout=2.0)
        if p.is_alive():
            p.kill()
            p.join(timeout=2.0)


def _iter_pool(func, tasks, jobs: int):
    pending = list(tasks)
    breaks: dict = {}
    failed_starts = 0
    while pending:
        ex = _new_pool(jobs)
        broken = False
        try:
            try:
                futures = {ex.submit(_call, func, t): t for t in pending}
            except (BrokenProcessPool, OSError):  # a worker died before any task was handed out; OSError:
                # the pool found it dead while replacing it (its call queue's pipe already closed)
                failed_starts += 1
                if failed_starts >= 3:
                    raise RuntimeError("the local process pool broke three times before it could start a task")
                continue
            todo = set(futures)
            while todo:
                # a timed wait: a signal (Ctrl-C, kill) can be delivered to one of the pool's threads,
                # and the main thread handles it only when it runs again
                done, todo = wait(todo, timeout=WAIT_POLL_S, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = futures[fut]
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as exc:  # pragma: no cover - _call catches the task's own errors
                        outcome = Failure.from_exception(exc)
                    pending.remove(task)
                    yield task, outcome
                if broken:
                    break
        finally:
            _stop_pool(ex)
        if broken:
            # the pool hands work out in submission order (one call ahead per worker): only the first
            # ``jobs + 1`` unfinished tasks can have been in a worker when it died
            for task in list(pending[: jobs + 1]):
                breaks[task.index] = breaks.get(task.index, 0) + 1
                if breaks[task.index] >= MAX_POOL_BREAKS:
                    pending.remove(task)
                    yield task, Failure(f"a worker process died {MAX_POOL_BREAKS} times while this task was running")


def _iter_dask(func, tasks, client, key_prefix):
    from dask.distributed import as_completed  # as connect_dask

    futures = client.map(_call, [func] * len(tasks), tasks, pure=False, key=[f"{key_prefix}-{t.index}" for t in tasks])
    by_key = {f.key: t for f, t in zip(futures, tasks)}
    try:
        for fut in as_completed(futures, loop=client.loop):
            task = by_key[fut.key]
            try:
                yield task, fut.result()
            except Exception as exc:  # e.g. KilledWorker
                yield task, Failure.from_exception(exc)
    finally:
        client.cancel([f for f in futures if not f.done()])
