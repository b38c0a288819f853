"""Small I/O helpers shared by every stage: atomic files, JSON, checksums, the user's TOML files.

Every file the tool writes goes to a temporary name in the same folder and
is renamed into place only when complete, so an error never leaves a partial
file behind.  Whole output folders are units too: see :mod:`vida_bayes._outputs`
(:func:`staged_output_dir` is re-exported here for the stages that write one).
Only the standard library is imported.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
import tomllib
from pathlib import Path
from typing import Iterator

from ._errors import VidaInputError
from ._interrupts import signals_held
from ._outputs import staged_output_dir  # noqa: F401  (the stages' import path)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` on success.

    The temporary file keeps the final suffix (OpenCV and NetCDF writers pick
    the format from it).  On any exception the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{suffix}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o644)  # mkstemp makes 0600; outputs are ordinary files
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        with signals_held():
            if tmp_path.exists():
                tmp_path.unlink()


def read_toml(path, what: str) -> dict:
    """Parse a TOML file the user gave (a model or scene card); every fault is a one-line error naming ``what``.

    Integers outside TOML's 64-bit range, which ``tomllib`` accepts, are refused
    too: NumPy and the float conversions downstream cannot take them.

    Raises
    ------
    VidaInputError
        Not found, a folder, unreadable, not UTF-8 text, not valid TOML, or an
        integer out of range.
    """
    try:
        with open(path, "rb") as fh:
            raw = tomllib.loads(fh.read().decode("utf-8"))
    except FileNotFoundError:
        raise VidaInputError(f"{what}: not found") from None
    except UnicodeDecodeError as exc:
        raise VidaInputError(f"{what}: not a text file (byte {exc.start} is not UTF-8); give a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise VidaInputError(f"{what}: not valid TOML ({exc})") from None
    except OSError as exc:  # a folder, no permission
        raise VidaInputError(f"{what}: cannot be read ({exc.strerror or exc.__class__.__name__})") from None
    _check_integers(raw, what)
    return raw


def _check_integers(value, what: str, key: str = "") -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _check_integers(v, what, f"{key}.{k}" if key else str(k))
    elif isinstance(value, list):
        for v in value:
            _check_integers(v, what, key)
    elif isinstance(value, int) and not isinstance(value, bool) and not -(2 ** 63) <= value < 2 ** 63:
        raise VidaInputError(f"{what}: '{key}' is an integer of {len(str(abs(value)))} digits, beyond TOML's "
                             "64-bit range; write it as a float (e.g. 1e30)")


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _json_default(obj):
    if hasattr(obj, "tolist"):  # NumPy scalars and arrays
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite_or_none(obj):
    """Replace NaN/inf by None so that the JSON stays standard."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def json_ready(data):
    """``data`` as plain JSON types: numpy scalars and arrays converted, non-finite floats ``None``."""
    return _finite_or_none(json.loads(json.dumps(data, default=_json_default)))


def write_json_atomic(path: str | os.PathLike, data: dict) -> None:
    """Write ``data`` as indented JSON (non-finite floats become ``null``)."""
    text = json.dumps(json_ready(data), indent=2)
    write_text_atomic(path, text + "\n")


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk), b""):
            h.update(block)
    return h.hexdigest()
