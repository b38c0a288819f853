"""Ctrl-C and ``kill`` that stop a long command where it is safe to stop.

Python raises ``KeyboardInterrupt`` wherever the main thread is when SIGINT
lands (and ``vida calibrate`` turns SIGTERM into the same).  Two places make
that unsafe:

* an import of a C extension, where CPython turns the interrupt into an
  ``ImportError`` ("PyCapsule_Import could not import module ...").  The
  optional-import fallbacks of xarray and pandas then swallow it (a
  ``vida calibrate`` would ignore ``kill`` and run to the end), or it leaves a
  half-initialised module behind (a later ``import matplotlib.pyplot`` then
  fails, a traceback instead of the report);
* emcee's likelihood wrapper, which prints the walkers and a traceback for
  any exception; :func:`vida_bayes.fit.sampler.run_emcee` holds the signals
  during a step for that reason.

:func:`preload` imports what a long command needs lazily (the fit imports
ArviZ for its first R-hat) with the signals held, before the work starts.
:func:`signals_held` holds them around a few system calls that must not be
cut in two (the swap of an output folder, the clean-up of a staging one).
"""
from __future__ import annotations

import contextlib
import importlib
import signal
import threading
from typing import Iterator

#: what ``vida fit`` and ``vida calibrate`` would otherwise import in the middle of the work
LONG_COMMAND_MODULES = ("scipy.optimize", "scipy.stats", "emcee", "arviz", "xarray", "matplotlib.pyplot", "tqdm.auto")

_HELD = {signal.SIGINT, signal.SIGTERM}


def preload(modules=LONG_COMMAND_MODULES) -> None:
    """Import ``modules`` with SIGINT and SIGTERM held (delivered as soon as the imports are done).

    In a thread other than the main one (where signals are not delivered to
    Python code anyway) the modules are imported as they are.
    """
    if threading.current_thread() is not threading.main_thread():
        for name in modules:
            importlib.import_module(name)
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        for name in modules:
            importlib.import_module(name)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT/SIGTERM for a few system calls that must not be cut in two (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
