"""Fitting a batch of tracks files: one fit folder each, an index, resuming.

Run folder layout (``--out DIR``)::

    DIR/run.json            the files (name and SHA-256), card, seed and fit options: a rerun with others is refused
    DIR/<stem>/             the fit folder of ``<stem>.csv``, exactly what ``vida fit <stem>.csv --seed S`` writes
    DIR/records.jsonl.gz    one record per finished file (:mod:`vida_bayes.batch.records`)
    DIR/index.csv           one row per file: ``file``, ``folder``, ``status``, then ``<q>_q05,<q>_q50,<q>_q95``
    DIR/index.json          the same, the failed fits with their seeds and errors, provenance

Every file is fitted with the same ``--seed`` (as ``vida fit`` would fit it alone), so
each folder is the single fit's, whatever the executor; a file with a record is done.
"""
from __future__ import annotations

import time
from pathlib import Path

from .._errors import VidaInputError
from .._io import sha256_file, write_json_atomic, write_text_atomic
from ..batch import (Failure, Task, check_executor_args, check_run_folder, connect_dask, default_jobs, describe, read_records,
                     record_outcomes, run_tasks, start_run_folder)
from ..cards import Card, load_card
from ..fit.api import fit_tracks
from ..tracks_io import read_signal

FORMAT_VERSION = 1

def tracks_files(paths) -> list[Path]:
    """The tracks files named by ``paths`` (files, or folders: their ``*.csv``, sorted); stems must be distinct."""
    files = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.glob("*.csv") if q.is_file())
            if not found:
                raise VidaInputError(f"folder '{p}' holds no *.csv tracks files")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise VidaInputError(f"tracks file '{p}' not found")
    stems = [f.stem for f in files]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise VidaInputError(f"several tracks files are named {', '.join(dup)}: their fit folders would collide; rename them")
    return files

def fit_one(tracks: str, out: str, card, seed: int, fit_options: dict) -> dict:
    """One file's fit folder, as ``vida fit`` writes it; the quantiles for the index."""
    _, summary = fit_tracks(tracks, out=out, card=card, seed=seed, **fit_options)
    return {"parameters": {k: {s: v.get(s) for s in ("q05", "q50", "q95")} for k, v in summary["parameters"].items()},
            "n_warnings": len(summary["warnings"])}

def fit_batch(tracks, out, *, card="generic_oscillator", seed: int = 0, fit_options: dict | None = None,
              jobs: int | None = None, dask: str | None = None, client=None, command=None) -> dict:
    """Fit every tracks file of ``tracks`` (paths or folders) into ``out/<stem>/``; write the index.

    Parameters
    ----------
    tracks : list of path
    out : path
        Run folder (see the module docstring).
    card : str, Path or Card
    seed : int
        ``vida fit --seed`` of every file.
    fit_options : dict, optional
        Keyword arguments of :func:`vida_bayes.fit.api.fit_tracks`.
    jobs, dask, client
        The executor (:mod:`vida_bayes.batch`).

    Returns
    -------
    dict
        The content of ``index.json`` plus ``n_new``.
    """
    card = card if isinstance(card, Card) else load_card(card)
    fit_options = dict(fit_options or {})
    check_executor_args(jobs, dask, client)
    files = tracks_files(tracks)
    for f in files:  # a bad file stops the batch before anything is written, as it would stop `vida fit`
        read_signal(f, column=fit_options.get("signal"), fps=fit_options.get("fps"))
    out = Path(out)
    cfg = {"format_version": FORMAT_VERSION, "files": [[f.name, sha256_file(f)] for f in files], "card": card.name,
           "card_sha256": card.checksum(),
           "seed": int(seed), "fit_options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(fit_options.items())}}
    check_run_folder(out, cfg, tuple(cfg), "batch of fits")
    own_client = dask is not None
    if own_client:
        client = connect_dask(dask)
    start_run_folder(out, cfg)
    done = {r["index"] for r in read_records(out)}
    tasks = [Task(i, int(seed), (str(f), str(out / f.stem), card, int(seed), fit_options)) for i, f in enumerate(files) if i not in done]
    jobs = min(jobs or default_jobs(), max(1, len(tasks)))
    t0 = time.perf_counter()
    it = run_tasks(fit_one, tasks, jobs=jobs, client=client, key_prefix=f"vida-fit-{cfg['card_sha256'][:8]}-{seed}")

    def to_record(task, outcome):
        f = files[task.index]
        rec = {"index": task.index, "file": str(f), "folder": f.stem, "seed": task.seed}
        return {**rec, **({"status": "failed", "error": outcome.error} if isinstance(outcome, Failure) else {"status": "ok", **outcome})}

    try:
        n_new, interrupted = record_outcomes(it, out, to_record)
    finally:
        if own_client:
            client.close()
    if interrupted:
        raise KeyboardInterrupt
    records = read_records(out)
    names = list(dict.fromkeys(q for r in records if r["status"] == "ok" for q in r["parameters"]))
    head = ["file", "folder", "status"] + [f"{q}_{s}" for q in names for s in ("q05", "q50", "q95")]
    lines = [",".join(head)]
    for r in records:
        p = r.get("parameters", {})
        cells = [Path(r["file"]).name, r["folder"], r["status"]]
        cells += ["" if p.get(q, {}).get(s) is None else f"{p[q][s]:.8g}" for q in names for s in ("q05", "q50", "q95")]
        lines.append(",".join(cells))
    write_text_atomic(out / "index.csv", "\n".join(lines) + "\n")
    index = {"format_version": FORMAT_VERSION, "run": cfg,
             "fits": [{"file": r["file"], "folder": r["folder"], "status": r["status"], "seed": r["seed"]} for r in records],
             "failed": [{"file": r["file"], "seed": r["seed"], "error": r["error"].strip().splitlines()[-1:]}
                        for r in records if r["status"] != "ok"],
             "provenance": {"command": " ".join(command) if command else None, "executor": describe(jobs, client),
                            "this_invocation": {"new_fits": n_new, "wall_time_s": time.perf_counter() - t0}}}
    write_json_atomic(out / "index.json", index)
    index["n_new"] = n_new
    return index
