"""Running a series: the run folder, one seeded task per window on the batch executor, resuming.

Run folder layout (``--out DIR``)::

    DIR/run.json              what the series is (tracks file's checksum, card, window, step, options, seed):
                              a rerun with other settings is refused
    DIR/tracks/<k>.csv        window k's rows as a tracks file
    DIR/windows/<k>/          window k's complete fit folder, as ``vida fit tracks/<k>.csv --seed <fit seed> ...``
                              writes it (staged and swapped in whole, so a killed fit leaves none)
    DIR/records.jsonl.gz      one record per finished window (:mod:`vida_bayes.batch.records`)
    DIR/series.csv, series.nc, series.json, index.html, series.png   the series (rewritten after every run)

Window ``k`` is fitted with the seed ``SeedSequence([seed, k])`` gives (:func:`window_seed`),
so the fits do not depend on the executor; a window with a record is done, one
without is fitted again (its folder rewritten whole), so a rerun after an
interruption finishes the rest and nothing is lost or fitted twice.

The output rules of the other commands hold (:mod:`vida_bayes._outputs`): ``DIR`` is checked
before any work (new, empty, or a folder a ``vida`` command wrote; no input inside it), one
``vida series`` writes it at a time (a second one is refused with one line), and every input
is read and checked before ``DIR`` is created, so bad input leaves nothing behind.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import sha256_file, write_text_atomic
from .._outputs import check_output_folder, output_lock
from ..batch import (Failure, Task, check_executor_args, check_run_folder, connect_dask, default_jobs, describe, read_records,
                     record_outcomes, run_tasks, start_run_folder)
from ..cards import Card, load_card
from ..fit.api import fit_tracks
from ..fit.run import check_record
from ..tracks_io import format_table, read_signal, read_table
from ._windows import MAX_INVALID_DEFAULT, plan_windows

#: Format of ``run.json`` and of the window records.
FORMAT_VERSION = 1
#: Keys of ``run.json`` that must match for a rerun to continue a series.
_IDENTITY = ("format_version", "tracks_sha256", "card_sha256", "window_s", "step_s", "max_invalid", "seed", "fit_options")


def window_seed(seed: int, index: int) -> int:
    """The ``vida fit --seed`` of window ``index`` in a series seeded ``seed``."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] % (2**31 - 1))


def fit_window(tracks_csv: str, out: str, card, seed: int, fit_options: dict, report: bool = False) -> dict:
    """Fit one window's tracks file into its fit folder, as ``vida fit`` does; return the window's record part.

    The diagnostics are over the quantities sampled by the chains (those with an R-hat): the
    phenomenon's independent draws have none.  With ``report`` the window's own report is written
    to ``out/report/`` (as ``vida report``).
    """
    _, summary = fit_tracks(tracks_csv, out=out, card=card, seed=seed, **fit_options)
    if report:
        from ..report import make_report

        make_report(out, Path(out) / "report")
    params = summary["parameters"]
    sampled = [s for s in params.values() if s.get("r_hat") is not None and np.isfinite(s["r_hat"])]
    rhat = [s["r_hat"] for s in sampled]
    ess = [s["ess_bulk"] for s in sampled if s.get("ess_bulk") is not None and np.isfinite(s["ess_bulk"])]
    return {"parameters": params, "warnings": summary["warnings"],
            "r_hat_max": max(rhat) if rhat else None, "ess_bulk_min": min(ess) if ess else None}


def run_series(tracks, out, *, card="generic_oscillator", window: float, step: float | None = None,
               max_invalid: float = MAX_INVALID_DEFAULT, seed: int = 0, fit_options: dict | None = None,
               reports: bool = False,
               jobs: int | None = None, dask: str | None = None, client=None, progress: bool = False,
               command=None, should_stop=None) -> dict:
    """Fit every window of a long record and write the series (the Python face of ``vida series``).

    Parameters
    ----------
    tracks : path
        Tracks CSV of the whole record.
    out : path
        Run folder (see the module docstring).
    card : str, Path or Card
    window, step : float
        Window length and start-to-start spacing (s); ``step`` defaults to ``window``.
    max_invalid : float
        Largest share of invalid frames a fitted window may have (the others are skipped and listed).
    seed : int
        Series seed; window ``k`` is fitted with :func:`window_seed` ``(seed, k)``.
    fit_options : dict, optional
        Keyword arguments of :func:`vida_bayes.fit.api.fit_tracks` (``signal``, ``force_draws``,
        ``rest``, ``f0_range``, ``reference_wind``); the method is always ``bayes``.
    jobs, dask, client
        The executor (:mod:`vida_bayes.batch`).
    reports : bool
        Write each window's report (``windows/<k>/report/index.html``), linked from the series' page.
    should_stop : callable, optional
        Asked after each finished window; ``True`` stops the run as Ctrl-C does.

    Returns
    -------
    dict
        The content of ``series.json`` plus ``n_new`` and ``wall_time_s``.
    """
    check_output_folder(out, inputs=[tracks, None if isinstance(card, Card) else card])
    with output_lock(out):
        return _run_locked(tracks, Path(out), card, window, step, max_invalid, seed, fit_options, reports, jobs, dask,
                           client, progress, command, should_stop)


def _run_locked(tracks, out, card, window, step, max_invalid, seed, fit_options, reports, jobs, dask, client, progress,
                command, should_stop) -> dict:
    from ._outputs import write_series

    card = card if isinstance(card, Card) else load_card(card)
    fit_options = dict(fit_options or {})
    if not (0 <= max_invalid < 1):
        raise VidaInputError(f"--max-invalid must be in [0, 1), got {max_invalid}")
    check_executor_args(jobs, dask, client)
    if reports and fit_options.get("force_draws", 200) == 0:
        raise VidaInputError("--reports draws each window's force: give --force-draws > 0")
    sig = read_signal(tracks, column=fit_options.get("signal"), fps=fit_options.get("fps"))
    plan = plan_windows(sig.t_all, sig.ok_all, window, step)
    check_record(card, plan[0].n_rows, sig.dt)
    cfg = {"format_version": FORMAT_VERSION, "tracks": str(tracks), "tracks_sha256": sha256_file(tracks),
           "card": card.name, "card_sha256": card.checksum(), "window_s": float(window),
           "step_s": float(step if step is not None else window), "max_invalid": float(max_invalid),
           "seed": int(seed), "fit_options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(fit_options.items())}}
    check_run_folder(out, cfg, _IDENTITY, "series")
    own_client = dask is not None
    if own_client:
        client = connect_dask(dask)
    start_run_folder(out, cfg)
    skipped = [w for w in plan if w.invalid_fraction > max_invalid]
    fitted = [w for w in plan if w.invalid_fraction <= max_invalid]
    done = {r["index"] for r in read_records(out)}
    table = read_table(tracks)
    header = table.pop("__header__")
    if fit_options.get("fps") is not None:
        table["t"] = sig.t_all
    tasks = []
    for w in fitted:
        if w.index in done:
            continue
        wdir = out / "windows" / str(w.index)
        csv = out / "tracks" / f"{w.index}.csv"
        write_text_atomic(csv, format_table({h: table[h][w.row0:w.row1] for h in header}))
        opts = {k: v for k, v in fit_options.items() if k != "fps"}
        tasks.append(Task(w.index, [int(seed), w.index], (str(csv), str(wdir), card, window_seed(seed, w.index), opts, bool(reports))))
    jobs = min(jobs or default_jobs(), max(1, len(tasks)))
    executor = describe(jobs, client)
    by_index = {w.index: w for w in plan}
    it = run_tasks(fit_window, tasks, jobs=jobs, client=client, key_prefix=f"vida-series-{cfg['tracks_sha256'][:12]}-{seed}")
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(fitted), initial=len(fitted) - len(tasks), desc="vida series", unit="window", file=sys.stderr)
    def to_record(task, outcome):
        w = by_index[task.index]
        rec = {"index": w.index, "seed": task.seed, "fit_seed": window_seed(seed, w.index),
               "start_s": w.start_s, "end_s": w.end_s, "n_rows": w.n_rows, "n_invalid": w.n_invalid}
        if isinstance(outcome, Failure):
            return {**rec, "status": "failed", "error": outcome.error}
        return {**rec, "status": "ok", **outcome}

    t0 = time.perf_counter()
    try:
        n_new, interrupted = record_outcomes(it, out, to_record, on_record=(lambda rec: bar.update(1)) if bar is not None else None,
                                             should_stop=should_stop)
    finally:
        if bar is not None:
            bar.close()
        if own_client:
            client.close()
    if interrupted:
        raise KeyboardInterrupt
    records = [r for r in read_records(out) if r["index"] in {w.index for w in fitted}]
    series = write_series(out, plan, skipped, records, cfg, provenance={
        "command": " ".join(command) if command else None, "executor": executor,
        "this_invocation": {"new_windows": n_new, "wall_time_s": time.perf_counter() - t0}})
    series["n_new"] = n_new
    series["wall_time_s"] = time.perf_counter() - t0
    return series
