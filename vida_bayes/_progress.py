"""Progress on long steps: a bar on a terminal, plain lines in a log.

:func:`progress_bar` returns a tqdm bar when stderr is a terminal, and otherwise a
:class:`LineProgress` that writes one line at every tenth of the work (or every 30 s,
whichever comes first, and at the end), so a batch job's log shows that a ten-minute fit
is moving.  Both offer the part of tqdm's interface the stages use: ``update``,
``set_postfix``, ``close`` and iteration over a wrapped iterable.  ``enabled=False``
(``--no-progress``) gives an object that does nothing.
"""
from __future__ import annotations

import sys
import time

#: A line at least this often (s) when the total is unknown or the work is slow.
LINE_INTERVAL_S = 30.0
#: A line each time this fraction of the total is done.
LINE_FRACTION = 0.1


class _Silent:
    """No progress output (``--no-progress``)."""

    def __init__(self, iterable=None):
        self._iterable = iterable

    def __iter__(self):
        return iter(self._iterable)

    def update(self, n=1):
        pass

    def set_postfix(self, **kw):
        pass

    def close(self):
        pass


class LineProgress:
    """Progress as plain lines on a stream that is not a terminal.

    Parameters
    ----------
    total : int or None
        Units of work expected (``None``: unknown; lines by time only).
    desc : str
        Label at the start of each line (e.g. ``"vida fit"``).
    unit : str
        Name of one unit (``"step"``, ``"frame"``, ``"sim"``).
    initial : int
        Units already done (a resumed run).
    file : text stream
        Where the lines go (default ``sys.stderr``).
    clock : callable
        Seconds, monotonic (``time.monotonic``; replaceable in tests).
    """

    def __init__(self, total=None, desc="", unit="it", initial=0, iterable=None, file=None, clock=time.monotonic,
                 interval_s=LINE_INTERVAL_S, fraction=LINE_FRACTION):
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)
        self.total, self.desc, self.unit, self.n = total, desc, unit, int(initial)
        self._iterable, self._file, self._clock = iterable, file, clock
        self._interval, self._fraction = interval_s, fraction
        self._t0 = self._last_t = clock()
        self._last_n = self.n
        self._postfix = ""
        self._closed = False

    def __iter__(self):
        for item in self._iterable:
            yield item
            self.update(1)
        self.close()

    def update(self, n=1):
        self.n += n
        now = self._clock()
        step = self._fraction * self.total if self.total else None
        if (step and self.n - self._last_n >= step) or now - self._last_t >= self._interval:
            self._write(now)

    def set_postfix(self, **kw):
        self._postfix = ", ".join(f"{k}={v}" for k, v in kw.items())

    def close(self):
        if not self._closed:
            self._closed = True
            if self.n != self._last_n:
                self._write(self._clock())

    def _write(self, now):
        self._last_n, self._last_t = self.n, now
        done = f"{self.n}/{self.total} {self.unit}s ({100.0 * self.n / self.total:.0f} %)" if self.total else f"{self.n} {self.unit}s"
        extra = f", {self._postfix}" if self._postfix else ""
        stream = self._file if self._file is not None else sys.stderr
        print(f"{self.desc}: {done}, {now - self._t0:.0f} s{extra}", file=stream, flush=True)


def progress_bar(iterable=None, *, total=None, desc="", unit="it", initial=0, enabled=True, leave=False, file=None):
    """A progress reporter: a tqdm bar on a terminal, :class:`LineProgress` otherwise, nothing when disabled.

    Parameters
    ----------
    iterable : iterable, optional
        Wrap it: iterating the result reports one unit per item.
    total, desc, unit, initial :
        As for tqdm.
    enabled : bool
        ``False`` (``--no-progress``): report nothing.
    leave : bool
        Keep the terminal bar when done.
    file : text stream, optional
        Default ``sys.stderr``.
    """
    if not enabled:
        return _Silent(iterable)
    stream = file if file is not None else sys.stderr
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, file=stream, leave=leave,
                    dynamic_ncols=True)
    return LineProgress(total=total, desc=desc, unit=unit, initial=initial, iterable=iterable, file=stream)
