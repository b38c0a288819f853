"""A calibration run's simulation records: the batch records store, and the loose files of earlier runs.

The store itself (``DIR/records.jsonl.gz``, append-only, crash-safe) is
:mod:`vida_bayes.batch.records`, shared by every batch.  Earlier calibration
runs kept one pretty-printed JSON file per simulation under ``DIR/sims/``;
:func:`import_json_records` moves such a folder into the store.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..batch.records import (  # noqa: F401  (re-exported: the calibration's names for the store)
    RECORDS_FILE,
    _line,
    append_record,
    compact,
    read_records,
    records_path,
    write_records,
)

#: The folder of loose JSON records that earlier runs wrote.
LEGACY_DIR = "sims"


def has_legacy_records(out) -> bool:
    """Whether ``out/sims/`` holds loose JSON records of an earlier format."""
    return any((Path(out) / LEGACY_DIR).glob("sim_*.json"))


def import_json_records(out) -> int:
    """Move the loose ``out/sims/sim_*.json`` records into the run's file; returns how many were moved.

    Unreadable files are left out (their simulations are rerun).  The store
    is written and read back before the loose files are removed.
    """
    out = Path(out)
    legacy = sorted((out / LEGACY_DIR).glob("sim_*.json"))
    loose = []
    for p in legacy:
        try:
            loose.append(json.loads(p.read_text(encoding="utf-8")))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            continue
    merged = {r["index"]: r for r in read_records(out)}
    merged.update({r["index"]: r for r in loose})
    records = [merged[i] for i in sorted(merged)]
    write_records(out, records)
    if [_line(r) for r in read_records(out)] != [_line(r) for r in records]:  # pragma: no cover
        raise RuntimeError(f"{records_path(out)} does not read back what was written; the loose records are kept")
    for p in legacy:
        p.unlink()
    try:
        (out / LEGACY_DIR).rmdir()
    except OSError:
        pass  # other files there: left alone
    return len(loose)
