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
The simulations run on :mod:`vida_bayes.batch` (this process, a local pool or Dask),
the executor every batch shares.
"""
from __future__ import annotations

import time
from pathlib import Path

from .._errors import VidaInputError
from ..batch import (Failure, Task, check_executor_args, check_run_folder, connect_dask, default_jobs, describe, record_outcomes,
                     run_tasks, start_run_folder)
from ..cards import Card, load_card
from ..fit.run import check_record
from ._records import has_legacy_records, import_json_records, read_records
from ._report import write_report
from ._sim import N_RANK_DRAWS, run_simulation

#: Format of ``run.json`` and of each record (the JSON object; how the records are stored is :mod:`._records`).
FORMAT_VERSION = 1


def run_config(card: Card, seed: int, duration: float, fps: float) -> dict:
    """What identifies a run, as ``run.json`` stores it: a rerun must match it."""
    return {
        "format_version": FORMAT_VERSION,
        "card": card.name,
        "card_path": str(card.path) if card.path else None,
        "card_sha256": card.checksum(),
        "seed": int(seed),
        "duration": float(duration),
        "fps": float(fps),
        "n_rank_draws": N_RANK_DRAWS,
    }


#: Keys of ``run.json`` that must match for a rerun to continue a run.  A run made with the test
#: hook of earlier versions (``miscalibrate_noise_variance`` in its run.json) is not continued.
_IDENTITY = ("format_version", "card_sha256", "seed", "duration", "fps", "n_rank_draws", "miscalibrate_noise_variance")


def _crashed(task: Task, failure: Failure) -> dict:
    return {"index": int(task.index), "seed": list(task.seed), "status": "failed", "error": failure.error}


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
        progress on stderr (a bar on a terminal, lines in a log).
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
    check_executor_args(jobs, dask, client)
    out = Path(out)
    cfg = run_config(card, seed, duration, fps)
    check_run_folder(out, cfg, _IDENTITY, "calibration run")
    own_client = False
    if dask is not None:
        client = connect_dask(dask)
        own_client = True

    start_run_folder(out, cfg)
    if has_legacy_records(out):
        import_json_records(out)
    done = {r["index"] for r in read_records(out, n_sims)}
    todo = [i for i in range(n_sims) if i not in done]
    tasks = [Task(i, (int(seed), i), (card, i, int(seed), float(duration), float(fps))) for i in todo]
    jobs = min(jobs or default_jobs(), max(1, len(tasks)))
    executor = describe(jobs, client)
    it = run_tasks(run_simulation, tasks, jobs=jobs, client=client, key_prefix=f"vida-sbc-{int(seed)}")

    bar = None
    if progress:
        from .._progress import progress_bar

        bar = progress_bar(total=n_sims, initial=len(done), desc="vida calibrate", unit="sim", leave=True)
    n_fail = 0

    def on_record(rec):
        nonlocal n_fail
        n_fail += rec["status"] != "ok"
        if bar is not None:
            bar.update(1)
            if n_fail:
                bar.set_postfix(failed=n_fail)

    t0 = time.perf_counter()
    try:
        n_new, interrupted = record_outcomes(
            it, out, lambda task, rec: _crashed(task, rec) if isinstance(rec, Failure) else rec,
            on_record=on_record, should_stop=should_stop)
    finally:
        if bar is not None:
            bar.close()
        if own_client:
            client.close()
    wall = time.perf_counter() - t0
    summary = {}
    if report:
        provenance = {
            "command": " ".join(command) if command else None,
            "card_set": dict(card.overrides),
            "executor": executor,
            "this_invocation": {"new_simulations": n_new, "wall_time_s": wall, "interrupted": interrupted},
        }
        summary = write_report(out, card, cfg, n_sims, provenance)
    summary["n_new"] = n_new
    summary["wall_time_s"] = wall
    if interrupted:
        raise KeyboardInterrupt
    return summary
