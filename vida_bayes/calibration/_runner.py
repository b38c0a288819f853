"""Running a calibration: the run folder, resuming, and the executors (local pool or Dask).

Run folder layout (``--out DIR``)::

    DIR/run.json            what the run is (card, its checksum, seed, duration, fps): a rerun
                            with other settings is refused
    DIR/records.jsonl.gz    one record per finished simulation, appended as each finishes
                            (see :mod:`._records`; a folder of loose ``sims/*.json`` records
                            from an earlier version is moved into it on the next run)
    DIR/summary.json, index.html, *.png, ranks.csv   the report (rewritten after every run)

Simulation ``i`` is seeded by ``SeedSequence([seed, i])`` (see :mod:`._sim`), so
the records do not depend on the executor or the number of workers, and
rerunning with the same ``--out`` only runs the simulations that have no record.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from .._errors import VidaInputError
from .._io import write_json_atomic
from ..cards import Card, load_card
from ..fit.run import check_record
from ._records import append_record, compact, has_legacy_records, import_json_records, read_records, records_path
from ._report import write_report
from ._sim import N_RANK_DRAWS, run_simulation

#: Format of ``run.json`` and of each record (the JSON object; how the records are stored is :mod:`._records`).
FORMAT_VERSION = 1
#: Seconds to wait for a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT_S = 5.0
#: Thread-count variables set to 1 in local workers (as Dask's nanny does): one core per simulation.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def card_checksum(card: Card) -> str:
    """SHA-256 of the card's parsed content (so a reformatted but equal card still matches)."""
    text = json.dumps(card.raw, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def run_config(card: Card, seed: int, duration: float, fps: float) -> dict:
    """What identifies a run, as ``run.json`` stores it: a rerun must match it."""
    return {
        "format_version": FORMAT_VERSION,
        "card": card.name,
        "card_path": str(card.path) if card.path else None,
        "card_sha256": card_checksum(card),
        "seed": int(seed),
        "duration": float(duration),
        "fps": float(fps),
        "n_rank_draws": N_RANK_DRAWS,
    }


#: Keys of ``run.json`` that must match for a rerun to continue a run.  A run made with the test
#: hook of earlier versions (``miscalibrate_noise_variance`` in its run.json) is not continued.
_IDENTITY = ("format_version", "card_sha256", "seed", "duration", "fps", "n_rank_draws", "miscalibrate_noise_variance")


def check_run_dir(out: Path, cfg: dict) -> None:
    """Refuse an ``--out`` that holds another run (other card, seed, duration or fps)."""
    path = out / "run.json"
    if out.exists() and not out.is_dir():
        raise VidaInputError(f"--out {out} exists and is not a folder")
    if not path.is_file():
        if records_path(out).is_file() or has_legacy_records(out):
            raise VidaInputError(f"--out {out} holds simulation records but no run.json; use another folder")
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise VidaInputError(f"--out {out}: cannot read run.json ({exc}); use another folder") from None
    diffs = [k for k in _IDENTITY if old.get(k) != cfg.get(k)]
    if diffs:
        shown = ", ".join(f"{k} {old.get(k)!r} there vs {cfg.get(k)!r} now" for k in diffs if k != "card_sha256")
        if "card_sha256" in diffs:
            shown = (f"card '{old.get('card')}' (other content) there vs '{cfg['card']}' now" + (", " + shown if shown else ""))
        raise VidaInputError(f"--out {out} holds a different calibration run ({shown}); use another folder or the same settings")


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool


def _iter_serial(tasks):
    for t in tasks:
        yield run_simulation(*t)


def _new_pool(jobs: int):
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    for v in _THREAD_VARS:
        os.environ[v] = "1"
    try:
        return ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=_worker_init)
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


def _stop_pool(ex) -> None:
    procs = list(getattr(ex, "_processes", {}).values() or [])
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:  # stop simulations in flight at once (Ctrl-C); finished ones are on disk
        if p.is_alive():
            p.terminate()
    for p in procs:  # and make sure they are gone before the caller goes on (or exits)
        p.join(timeout=2.0)
        if p.is_alive():
            p.kill()
            p.join(timeout=2.0)


#: Longest the main thread waits for a simulation before it checks for a pending signal (s).
WAIT_POLL_S = 0.5

#: A simulation in flight when a worker process died this many times is recorded as failed.
MAX_POOL_BREAKS = 2


def _iter_pool(tasks, jobs: int):
    """Run ``tasks`` on a local process pool, yielding records as they finish.

    A worker process that dies (killed, out of memory) breaks the whole pool
    and fails every pending future; the pool is then restarted and the
    unfinished simulations are submitted again, so only a simulation caught in
    :data:`MAX_POOL_BREAKS` breaks is recorded as failed — not the queue behind it.
    """
    pending = list(tasks)
    breaks: dict = {}
    failed_starts = 0
    while pending:
        ex = _new_pool(jobs)
        broken = False
        try:
            try:
                futures = {ex.submit(run_simulation, *t): t for t in pending}
            except BrokenProcessPool:  # a worker died before any simulation was handed out
                failed_starts += 1
                if failed_starts >= 3:
                    raise RuntimeError("the local process pool broke three times before it could start a simulation")
                continue
            todo = set(futures)
            while todo:
                # a timed wait: a signal (Ctrl-C, kill) can be delivered to one of the pool's threads,
                # and the main thread handles it only when it runs again. Blocked until the next
                # simulation finished, a stop could take a whole fit (measured: > 30 s under load)
                done, todo = wait(todo, timeout=WAIT_POLL_S, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = futures[fut]
                    try:
                        rec = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as exc:  # pragma: no cover - run_simulation records its own errors
                        rec = _crashed(task, exc)
                    pending.remove(task)
                    yield rec
                if broken:
                    break
        finally:
            _stop_pool(ex)
        if broken:
            # the pool hands work out in submission order (one call ahead per worker): only the first
            # ``jobs + 1`` unfinished simulations can have been in a worker when it died
            for task in list(pending[: jobs + 1]):
                breaks[task[1]] = breaks.get(task[1], 0) + 1
                if breaks[task[1]] >= MAX_POOL_BREAKS:
                    pending.remove(task)
                    yield _crashed(task, RuntimeError(f"a worker process died {MAX_POOL_BREAKS} times while this simulation was running"))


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


def _iter_dask(tasks, client):
    from dask.distributed import as_completed  # as connect_dask

    futures = client.map(run_simulation, *zip(*tasks), pure=False, key=[f"vida-sbc-{t[1]}-{t[2]}" for t in tasks])
    by_key = {f.key: t for f, t in zip(futures, tasks)}
    try:
        for fut in as_completed(futures, loop=client.loop):
            try:
                yield fut.result()
            except Exception as exc:  # e.g. KilledWorker
                yield _crashed(by_key[fut.key], exc)
    finally:
        client.cancel([f for f in futures if not f.done()])


def _crashed(task, exc) -> dict:
    _, index, seed, *_ = task
    return {
        "index": int(index),
        "seed": [int(seed), int(index)],
        "status": "failed",
        "error": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
    }


def run_calibration(
    card,
    n_sims: int,
    out,
    seed: int = 0,
    duration: float = 60.0,
    fps: float = 30.0,
    jobs: int | None = None,
    dask: str | None = None,
    client=None,
    progress: bool = True,
    command: list | None = None,
    report: bool = True,
    should_stop=None,
) -> dict:
    """Run (or continue) a simulation-based calibration and write its report.

    Parameters
    ----------
    card : Card or str
        Model card or its name/path.
    n_sims : int
        Total number of simulations wanted in the run (finished ones are kept).
    out : path
        Run folder (see the module docstring).
    seed : int
        Run seed; simulation ``i`` uses ``SeedSequence([seed, i])``.
    duration, fps : float
        Simulated record length (s) and frame rate.
    jobs : int, optional
        Local worker processes (default: the cores available); 1 runs in this process.
    dask : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``) instead of a local pool.
    client : dask.distributed.Client, optional
        An existing client (instead of ``dask``).
    progress : bool
        tqdm bar on stderr.
    should_stop : callable, optional
        Asked after each finished simulation; ``True`` stops the run as Ctrl-C does
        (the CLI's answer to a signal whose ``KeyboardInterrupt`` a library swallowed).

    Returns
    -------
    dict
        The summary (as written to ``summary.json``), plus ``n_new`` (simulations run now).

    Raises
    ------
    VidaInputError
        Unknown card, ``n_sims < 1``, a record the card cannot fit, an ``out`` holding
        another run, an unreachable Dask scheduler.
    KeyboardInterrupt
        After Ctrl-C: finished simulations are on disk and the report is written.
    """
    card = card if isinstance(card, Card) else load_card(card)
    if not isinstance(n_sims, int) or n_sims < 1:
        raise VidaInputError(f"--sims must be an integer >= 1, got {n_sims!r}")
    if not (duration > 0 and fps > 0):
        raise VidaInputError(f"--duration and --fps must be > 0, got {duration}, {fps}")
    n = int(round(duration * fps))
    if n < 64:
        raise VidaInputError(f"{duration:g} s at {fps:g} fps is only {n} samples; use at least 64")
    check_record(card, n, 1.0 / fps)
    if jobs is not None and (dask is not None or client is not None):
        raise VidaInputError("give --jobs or --dask, not both")
    if jobs is not None and jobs < 1:
        raise VidaInputError(f"--jobs must be >= 1, got {jobs}")
    out = Path(out)
    cfg = run_config(card, seed, duration, fps)
    check_run_dir(out, cfg)
    own_client = False
    if dask is not None:
        client = connect_dask(dask)
        own_client = True

    out.mkdir(parents=True, exist_ok=True)
    if not (out / "run.json").is_file():
        write_json_atomic(out / "run.json", cfg)
    if has_legacy_records(out):
        import_json_records(out)
    done = {r["index"] for r in read_records(out, n_sims)}
    todo = [i for i in range(n_sims) if i not in done]
    tasks = [(card, i, int(seed), float(duration), float(fps)) for i in todo]
    if client is not None:
        executor = f"dask {getattr(client.scheduler, 'address', dask)}"
        it = _iter_dask(tasks, client) if tasks else iter(())
    else:
        jobs = jobs or default_jobs()
        jobs = min(jobs, max(1, len(tasks)))
        executor = f"local pool, {jobs} process(es)" if jobs > 1 else "serial (this process)"
        it = _iter_pool(tasks, jobs) if (tasks and jobs > 1) else _iter_serial(tasks)

    bar = None
    if progress:
        from tqdm.auto import tqdm  # looks for Jupyter (IPython is slow to import): only when a bar is shown

        bar = tqdm(total=n_sims, initial=len(done), desc="vida calibrate", unit="sim", file=sys.stderr, dynamic_ncols=True)
    n_new = n_fail = 0
    t0 = time.perf_counter()
    interrupted = False
    try:
        for rec in it:
            append_record(out, rec)
            n_new += 1
            n_fail += rec["status"] != "ok"
            if bar is not None:
                bar.update(1)
                if n_fail:
                    bar.set_postfix(failed=n_fail)
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if hasattr(it, "close"):
            it.close()
        if own_client:
            client.close()
        compact(out)  # one gzip member again: several times smaller than one per record
    wall = time.perf_counter() - t0
    summary = {}
    if report:
        provenance = {
            "command": " ".join(command) if command else None,
            "executor": executor,
            "this_invocation": {"new_simulations": n_new, "wall_time_s": wall, "interrupted": interrupted},
        }
        summary = write_report(out, card, cfg, n_sims, provenance)
    summary["n_new"] = n_new
    summary["wall_time_s"] = wall
    if interrupted:
        raise KeyboardInterrupt
    return summary
