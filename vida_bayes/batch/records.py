"""A batch's records: one compressed, append-only file per run folder, one record per finished task.

``DIR/records.jsonl.gz`` holds one JSON object per line (one line per finished
task, keyed by its ``"index"``), gzip-compressed.  It is read with any gzip tool
(``zcat records.jsonl.gz | head -1``).

Appending a record adds a new gzip *member* (a concatenation of gzip members
is itself a valid gzip file) and syncs it to disk, so an append never rewrites
what is already there.  A run stopped during an append (Ctrl-C, ``kill``, a
crash) leaves at most a truncated last member: :func:`read_records` keeps the
complete members before it, and the next :func:`append_record` cuts it off
first; the task it held has no record, and a rerun redoes it.  At the
end of an invocation :func:`compact` rewrites the file as a single member
(written to a temporary name and renamed into place, so it is never half
written), which compresses several times better than one member per record.

Every batch (``vida calibrate``'s simulations, ``vida series``' windows) keeps
its records here: a task with a record is done, a task without one is run
again, so a rerun after an interruption loses and duplicates nothing.
"""
from __future__ import annotations

import json
import os
import zlib
from pathlib import Path

from .._errors import VidaInputError
from .._io import atomic_path, json_ready, write_json_atomic

#: The records file of a run folder.
RECORDS_FILE = "records.jsonl.gz"

_GZIP = 16 + zlib.MAX_WBITS  # zlib's window-bits value for the gzip container


def records_path(out) -> Path:
    """``out/records.jsonl.gz``."""
    return Path(out) / RECORDS_FILE


def _members(data: bytes):
    """Yield ``(end_offset, text)`` for each complete gzip member of ``data``; stop at a truncated one."""
    offset = 0
    while offset < len(data):
        d = zlib.decompressobj(_GZIP)
        try:
            text = d.decompress(data[offset:])
        except zlib.error:
            return  # not gzip from here on (a torn write): the members before it stand
        if not d.eof:
            return  # the last member was cut short
        offset = len(data) - len(d.unused_data)
        yield offset, text


def _scan(path: Path) -> tuple[list[dict], int, int]:
    """The records in ``path``, the byte length of its intact part and its number of intact members."""
    if not path.is_file():
        return [], 0, 0
    data = path.read_bytes()
    records, good, n_members = [], 0, 0
    for end, text in _members(data):
        good, n_members = end, n_members + 1
        for line in text.decode("utf-8").splitlines():
            if line.strip():
                records.append(json.loads(line))
    return records, good, n_members


def read_records(out, n_tasks: int | None = None) -> list[dict]:
    """The finished records of the run in ``out`` (index < ``n_tasks`` if given), in index order.

    A record stored twice (a task rerun after its record was lost) is
    read once, the later copy winning.
    """
    records, _, _ = _scan(records_path(out))
    by_index = {r["index"]: r for r in records}
    return [by_index[i] for i in sorted(by_index) if n_tasks is None or i < n_tasks]


def _line(record: dict) -> bytes:
    """One record as a compact JSON line (non-finite floats ``null``, as the loose files had them)."""
    return (json.dumps(json_ready(record), separators=(",", ":")) + "\n").encode("utf-8")


def _gzip_member(payload: bytes, level: int) -> bytes:
    c = zlib.compressobj(level, zlib.DEFLATED, _GZIP)
    return c.compress(payload) + c.flush()


def append_record(out, record: dict) -> None:
    """Append one record to the folder's file and sync it to disk; a torn tail left by a crash is cut off first."""
    path = records_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file():
        _, good, _ = _scan(path)
        if good < path.stat().st_size:
            with open(path, "r+b") as fh:
                fh.truncate(good)
    with open(path, "ab") as fh:
        fh.write(_gzip_member(_line(record), 6))
        fh.flush()
        os.fsync(fh.fileno())


def write_records(out, records: list[dict]) -> None:
    """Replace the folder's file by ``records`` in one gzip member (atomically: old or new, never half)."""
    payload = b"".join(_line(r) for r in sorted(records, key=lambda r: r["index"]))
    with atomic_path(records_path(out)) as tmp:
        tmp.write_bytes(_gzip_member(payload, 9))


def compact(out) -> None:
    """Rewrite the folder's file as a single member holding each task's record once."""
    path = records_path(out)
    if not path.is_file():
        return
    records, good, n_members = _scan(path)
    if n_members > 1 or good < path.stat().st_size or len({r["index"] for r in records}) < len(records):
        write_records(out, read_records(out))




def check_run_folder(out, cfg: dict, identity, what: str) -> None:
    """Refuse an ``--out`` that a rerun of this batch cannot continue (one-line :class:`VidaInputError`).

    Parameters
    ----------
    out : path
        The run folder asked for.
    cfg : dict
        This run's ``run.json`` (as :func:`start_run_folder` would write it).
    identity : sequence of str
        The keys of ``run.json`` that must match for a rerun to continue the folder.
    what : str
        The batch in words, for the message (``"calibration run"``, ``"series"``, ``"batch of fits"``).

    A file, a folder holding something without a ``run.json`` (another command's output), an
    unreadable ``run.json`` and one that differs on an identity key are refused; a missing or
    empty folder, and this run's own, pass.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise VidaInputError(f"--out {out} exists and is not a folder")
    path = out / "run.json"
    if not path.is_file():
        if out.is_dir() and any(out.iterdir()):
            raise VidaInputError(f"--out {out} holds another vida output, not a {what} (no run.json); use another folder")
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise VidaInputError(f"--out {out}: cannot read run.json ({exc}); use another folder") from None
    diffs = [k for k in identity if old.get(k) != cfg.get(k)]
    if diffs:
        shown = [f"card '{old.get('card')}' (other content) there vs '{cfg.get('card')}' now" if k == "card_sha256"
                 else f"{k} {_short(old.get(k))} there vs {_short(cfg.get(k))} now" for k in diffs]
        raise VidaInputError(f"--out {out} holds a different {what} ({'; '.join(shown)}); use another folder or the same settings")


def _short(value, width: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def start_run_folder(out, cfg: dict) -> None:
    """Create the run folder ``out`` and its ``run.json`` (``cfg``), kept as it is when a rerun continues it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "run.json").is_file():
        write_json_atomic(out / "run.json", cfg)


def record_outcomes(results, out, to_record, *, on_record=None, should_stop=None) -> tuple[int, bool]:
    """Append a record to ``out``'s records file for every task of ``results`` as it finishes.

    Parameters
    ----------
    results : iterator of (Task, outcome)
        :func:`~vida_bayes.batch.run_tasks`' outcomes (a result or a :class:`~vida_bayes.batch.Failure`).
    out : path
        The run folder.
    to_record : callable ``(task, outcome) -> dict``
        The record of one finished task (with its ``"index"``).
    on_record : callable ``(record) -> None``, optional
        Called after each record is on disk (a progress bar, say).
    should_stop : callable ``() -> bool``, optional
        Asked after each record; true stops the batch as Ctrl-C does.

    Returns
    -------
    (int, bool)
        The number of new records, and whether the batch was stopped (Ctrl-C or ``should_stop``)
        before every task finished.  Either way the finished tasks' records are kept, the
        executor is stopped (``results.close()``) and the records file is compacted to one member.
    """
    n_new, interrupted = 0, False
    try:
        for task, outcome in results:
            rec = to_record(task, outcome)
            append_record(out, rec)
            n_new += 1
            if on_record is not None:
                on_record(rec)
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if hasattr(results, "close"):
            results.close()
        compact(out)  # one gzip member again: several times smaller than one per record
    return n_new, interrupted
