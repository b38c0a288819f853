"""glibc's heap thresholds for the length of one task, where the environment has fixed them.

Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (its
``distributed.nanny.pre-spawn-environ``), so that they hand freed memory back
to the system.  Setting that variable also turns off glibc's sliding mmap
threshold: every array above 128 KiB is then mapped and unmapped on each
allocation, and a fit, which allocates arrays of walkers × bins at every step,
spends about as long in page faults as in its arithmetic (twice the CPU for
the same fit).  :func:`task_heap` raises the two thresholds to the values
glibc's sliding rule would reach (mmap at 32 MiB, trim at twice that) while a
task runs, and puts back the environment's afterwards, so that the worker
between tasks trims as its owner asked.

Where the variable is not set (a local pool, this process), glibc's own sliding
rule is in force and nothing is changed; off glibc it is a no-op.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
from contextlib import contextmanager

#: ``mallopt`` parameter numbers (glibc's ``malloc.h``).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: glibc's defaults and the ceiling of its sliding mmap threshold on 64-bit systems (bytes).
DEFAULT_MMAP_THRESHOLD = 128 * 1024
MAX_MMAP_THRESHOLD = 32 * 1024 * 1024
#: The thresholds while a task runs (bytes): what the sliding rule reaches for large arrays.
TASK_MMAP_THRESHOLD = MAX_MMAP_THRESHOLD
TASK_TRIM_THRESHOLD = 2 * MAX_MMAP_THRESHOLD


def _env_bytes(name: str) -> int | None:
    try:
        return int(os.environ[name])
    except (KeyError, ValueError):
        return None


def _mallopt():
    """glibc's ``mallopt``, or None off glibc."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return None
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt


def fixed_thresholds() -> tuple[int, int] | None:
    """``(trim, mmap)`` thresholds fixed by the environment (bytes), or None where glibc slides them."""
    trim = _env_bytes("MALLOC_TRIM_THRESHOLD_")
    mmap = _env_bytes("MALLOC_MMAP_THRESHOLD_")
    if trim is None and mmap is None:
        return None
    return (trim if trim is not None else 2 * (mmap or DEFAULT_MMAP_THRESHOLD),
            mmap if mmap is not None else DEFAULT_MMAP_THRESHOLD)


@contextmanager
def task_heap():
    """Run the body with large-array-friendly heap thresholds where the environment fixed small ones."""
    fixed = fixed_thresholds()
    mallopt = _mallopt() if fixed is not None else None
    if mallopt is None:
        yield
        return
    trim, mmap = fixed
    mallopt(M_MMAP_THRESHOLD, max(mmap, TASK_MMAP_THRESHOLD))
    mallopt(M_TRIM_THRESHOLD, max(trim, TASK_TRIM_THRESHOLD))
    try:
        yield
    finally:
        mallopt(M_MMAP_THRESHOLD, mmap)
        mallopt(M_TRIM_THRESHOLD, trim)
