"""Output folders as units: checked before the work, one writer at a time, staged and swapped in whole.

* :func:`check_output_folder`, :func:`check_output_file` — the output
  location checked before any work starts.
* :func:`output_lock` — one writer per output at a time; a second one is
  refused with one line.  The lock is an ``flock`` on a hidden file beside
  the output, released by the kernel when its holder dies, so a crashed
  writer never leaves it stuck.
* :func:`staged_output_dir` — a whole output folder, staged complete in a
  hidden sibling and swapped in as one unit: a reader sees the old folder or
  the new one, never a mixture, and no file of an earlier run survives.
* :func:`reading_folder` — a reader of several files of a folder holds a
  shared ``flock`` on it; the swap waits for it, so what it reads comes from
  one run.
* :func:`built_in_place` — the same all-or-nothing rule for a folder that
  must be built at its final path (the demo's files name each other).
* :func:`staged_output_files` — a set of sibling files (a tracks CSV and its
  sidecar) renamed into place together.

Only the standard library is imported: the command line calls the checks
before loading NumPy.
"""
from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator

from ._errors import VidaInputError
from ._interrupts import signals_held

#: Files that mark a folder as one a ``vida`` command wrote (and may therefore replace).
OUTPUT_MARKERS = ("summary.json", "synth_summary.json", "truth.json", "demo_summary.json", "run.json")


# -- checks before the work -------------------------------------------------------------------------
def _check_parent(p: Path, flag: str) -> None:
    """The nearest existing ancestor of ``p`` must be a writable folder."""
    anc = p.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise VidaInputError(f"{flag} '{p}': '{anc}' is a file, so nothing can be created below it")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise VidaInputError(f"{flag} '{p}': cannot write in '{anc}' (permission denied); choose another location")
    try:  # permissions are not the whole story (read-only mounts, /proc, quotas, root's access() answers)
        fd, probe = tempfile.mkstemp(prefix=".vida-probe.", dir=anc)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise VidaInputError(f"{flag} '{p}': cannot write in '{anc}' ({exc.strerror}); choose another location") from None


def check_output_folder(out, flag: str = "--out", inputs=()) -> Path:
    """Check that ``out`` can be written as an output folder, before any work.

    ``out`` may not exist yet, or be an empty folder, or a folder an earlier
    ``vida`` command wrote (it holds one of :data:`OUTPUT_MARKERS`): that one
    is replaced whole.  Any other folder is refused, so that a mistyped
    ``--out`` never deletes a user's files.

    Parameters
    ----------
    inputs : iterable of path
        Files and folders the command reads: none may be ``out`` or lie
        inside it (replacing ``out`` would delete them).

    Raises
    ------
    VidaInputError
        Empty path, an existing file, a path below a file, a location that
        cannot be written, a non-empty folder of someone else's files, or an
        input inside ``out``.
    """
    if out is None or not str(out).strip():
        raise VidaInputError(f"{flag}: empty path; give the folder to write")
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise VidaInputError(f"{flag} '{p}' is an existing file; give a folder (new, empty or an earlier output)")
    _check_parent(p, flag)
    here = p.resolve()
    for item in inputs:
        if item is None or not str(item):
            continue
        q = Path(item).resolve()
        if q == here or here in q.parents:
            raise VidaInputError(f"{flag} '{p}' holds the input '{item}', which replacing the folder would delete; "
                                 "give another folder")
    if p.is_dir():
        try:
            names = {q.name for q in p.iterdir()}
        except OSError as exc:
            raise VidaInputError(f"{flag} '{p}': cannot list the folder ({exc.strerror})") from None
        if names and not names & set(OUTPUT_MARKERS):
            raise VidaInputError(
                f"{flag} '{p}' is a folder of other files (no {' / '.join(OUTPUT_MARKERS[:3])}); vida writes only "
                "into a new or empty folder or one of its own outputs"
            )
        if not os.access(p, os.W_OK | os.X_OK):
            raise VidaInputError(f"{flag} '{p}': cannot write in it (permission denied)")
    return p


def check_output_file(out, flag: str = "--out", example: str = "tracks.csv") -> Path:
    """Check that the file ``out`` can be written, before any work (no existing folder in the way).

    ``example`` is the file name suggested when ``out`` is a folder.
    """
    if out is None or not str(out).strip():
        raise VidaInputError(f"{flag}: empty path; give the file to write")
    p = Path(out)
    if p.is_dir():
        raise VidaInputError(f"{flag} '{p}' is an existing folder; give a file name, e.g. '{p / example}'")
    _check_parent(p, flag)
    if p.exists() and not os.access(p, os.W_OK):
        raise VidaInputError(f"{flag} '{p}': the file is not writable (permission denied)")
    return p


# -- one writer at a time ----------------------------------------------------------------------------
_held_locks: dict[str, int] = {}
_held_guard = threading.Lock()


def _real(out) -> Path:
    """``out`` as an absolute path with symbolic links resolved: one name per output, whatever way it is written."""
    return Path(os.path.realpath(out))


def lock_path(out) -> Path:
    """The hidden lock file beside ``out``."""
    out = _real(out)
    return out.parent / f".{out.name}.lock"


def _make_parents(folder: Path) -> list[Path]:
    """``mkdir -p folder``; returns the folders it created, outermost first."""
    missing = []
    q = folder
    while not q.exists() and q != q.parent:
        missing.append(q)
        q = q.parent
    folder.mkdir(parents=True, exist_ok=True)
    return missing[::-1]


def _remove_if_empty(folders: list[Path]) -> None:
    for q in reversed(folders):
        try:
            q.rmdir()
        except OSError:
            return


@contextlib.contextmanager
def output_lock(out) -> Iterator[None]:
    """Hold the exclusive lock on the output ``out`` (re-entrant within a process).

    Raises
    ------
    VidaInputError
        Another process holds it: another ``vida`` command is writing ``out``.
    """
    lpath = lock_path(out)
    key = str(lpath)
    with _held_guard:
        if key in _held_locks:
            _held_locks[key] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield
        finally:
            with _held_guard:
                _held_locks[key] -= 1
        return
    created = []
    while True:
        try:
            created += _make_parents(lpath.parent)
            fd = os.open(lpath, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            _remove_if_empty(created)
            raise VidaInputError(f"cannot write beside '{out}' ({exc.strerror}); choose another --out") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 32).decode("ascii", "replace").strip()
            finally:
                os.close(fd)
            _remove_if_empty(created)
            who = f" (process {holder})" if holder.isdigit() else ""
            raise VidaInputError(
                f"'{out}' is being written by another vida command{who}; wait for it to finish or choose another --out"
            ) from None
        # the file may have been unlinked by a holder that finished meanwhile: lock the one on disk
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lpath))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, str(os.getpid()).encode())
    with _held_guard:
        _held_locks[key] = 1
    try:
        _remove_stale_stages(_real(out))
        yield
    finally:
        with _held_guard:
            _held_locks.pop(key, None)
        with signals_held():
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lpath)
            os.close(fd)
            if not _real(out).exists():  # nothing written: the folders made for it go too
                _remove_if_empty(created)


def _remove_stale_stages(out: Path) -> None:
    """Delete staging folders a killed writer of ``out`` left (only called with the lock held)."""
    parent = out.parent
    if not parent.is_dir():
        return
    stale = [*parent.glob(f".{out.name}.*.part"), *parent.glob(f".{out.name}.*.part.*")]
    for q in stale:
        if q.is_dir():
            shutil.rmtree(q, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                q.unlink()


# -- readers and the swap -----------------------------------------------------------------------------
#: Longest wait of a writer for the readers of the folder it replaces (s).
READER_WAIT_S = 600.0


@contextlib.contextmanager
def reading_folder(folder) -> Iterator[None]:
    """Read several files of an output folder as one version of it.

    Holds a shared ``flock`` on the folder itself; a writer swapping a new
    version in waits for it (:func:`staged_output_dir`), so the files read
    in the block all come from the same run.  A folder that does not exist
    is left to the caller's own checks.
    """
    path = Path(folder)
    while True:
        try:
            fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        except OSError:  # missing, not a folder, unreadable: the caller says which
            yield
            return
        fcntl.flock(fd, fcntl.LOCK_SH)
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except OSError:
            same = False
        if same:  # not swapped out between the open and the lock
            break
        os.close(fd)
    try:
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def _no_readers(folder: Path) -> Iterator[None]:
    """Exclusive ``flock`` on the existing folder ``folder``: its readers have finished, new ones wait."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except FileNotFoundError:
        yield
        return
    try:
        waited = 0.0
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if waited >= READER_WAIT_S:
                    raise VidaInputError(f"'{folder}' has been read by another vida command for over "
                                         f"{READER_WAIT_S:.0f} s; rerun when it has finished") from None
                time.sleep(0.01)
                waited += 0.01
        yield
    finally:
        os.close(fd)


# -- files and folders as units ----------------------------------------------------------------------
def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); ``False`` where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _swap_in(stage: Path, out: Path) -> None:
    """Put the complete folder ``stage`` at ``out``; the previous ``out`` ends up at ``stage``."""
    if not out.exists():
        os.rename(stage, out)
        return
    if _exchange(stage, out):
        return
    # no atomic exchange here: two renames, during which ``out`` is briefly absent (never mixed)
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    os.rmdir(old)
    os.rename(out, old)
    try:
        os.rename(stage, out)
    except OSError:
        os.rename(old, out)
        raise
    os.rename(old, stage)


@contextlib.contextmanager
def staged_output_dir(out: str | os.PathLike) -> Iterator[Path]:
    """Stage a whole output folder and swap it in at ``out`` as one unit.

    The block writes into a hidden sibling folder (``.OUT.*.part``).  When it
    finishes, that folder replaces ``out`` whole (an atomic exchange on
    Linux), so nothing of an earlier output survives and a reader sees the
    old or the new folder (the swap waits for the readers that hold
    :func:`reading_folder` on the old one).  If the block raises (a bad input, Ctrl-C,
    SIGTERM), the staging folder is deleted and ``out`` is left as it was.
    The output's lock (:func:`output_lock`) is held throughout.

    Raises
    ------
    VidaInputError
        ``out`` cannot be an output folder (:func:`check_output_folder`) or
        another command is writing it.
    """
    check_output_folder(out)
    with output_lock(out):
        out = _real(out)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
        try:
            os.chmod(stage, 0o755)
            yield stage
            with _no_readers(out), signals_held():
                _swap_in(stage, out)
        finally:
            with signals_held():
                shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def built_in_place(out) -> Iterator[Path]:
    """Build an output folder at its final path, all or nothing (for outputs whose files name each other by path).

    Yields ``out``, an empty folder.  An earlier folder at ``out`` is moved aside first; if the block raises
    (a bad input, Ctrl-C, SIGTERM), what it wrote is deleted and the earlier
    folder is put back; on success the earlier one is deleted.  While the
    block runs, ``out`` holds only the new, incomplete output: never a
    mixture of two runs.  Call it with the output's lock held.
    """
    check_output_folder(out)
    out = _real(out)
    old = None
    if out.is_dir() and any(out.iterdir()):
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
        os.rmdir(old)
        os.rename(out, old)
    try:
        out.mkdir(parents=True, exist_ok=True)
        yield out
    except BaseException:
        with signals_held():
            shutil.rmtree(out, ignore_errors=True)
            if old is not None:
                os.rename(old, out)
        raise
    if old is not None:
        with signals_held():
            shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_output_files(*paths) -> Iterator[list[Path]]:
    """Temporary paths for several output files, renamed into place together when the block ends.

    Used where one output is a set of sibling files (a tracks CSV and its
    sidecar): each is complete before any is renamed, and the renames run
    with the signals held, so an interrupt leaves the old set or the new one.
    """
    targets = [Path(p) for p in paths]
    tmps = []
    try:
        for p in targets:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=f".part{p.suffix}", dir=p.parent)
            os.close(fd)
            os.chmod(tmp, 0o644)
            tmps.append(Path(tmp))
        yield tmps
        with signals_held():
            for tmp, p in zip(tmps, targets):
                os.replace(tmp, p)
    finally:
        with signals_held():
            for tmp in tmps:
                with contextlib.suppress(FileNotFoundError):
                    tmp.unlink()
