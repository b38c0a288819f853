"""What every section builder shares: the :class:`Section` record, the phenomenon registry, number formatting."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["PHENOMENON_SECTIONS", "Section", "figure_entry", "fmt", "interval_text", "register_phenomenon"]


@dataclass
class Section:
    """One section of the page.

    Attributes
    ----------
    id, title : str
    reading : list of str
        The two-line plain-language reading shown under the title.
    figures : list of dict
        ``{"png", "svg", "alt"}`` (paths relative to ``index.html``).
    tables : list of dict
        ``{"caption", "header": [...], "rows": [[cell, ...]], "id"}``; a cell is
        text or ``{"text", "value"}`` (``value`` goes into ``data-value``).
    notes : list of str
    """

    id: str
    title: str
    reading: list
    figures: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    notes: list = field(default_factory=list)


#: ``summary["phenomenon"]["kind"]`` → section builder.
PHENOMENON_SECTIONS: dict[str, Callable] = {}


def register_phenomenon(kind: str):
    """Decorator: register ``func(ctx) -> Section`` as the report section for phenomenon ``kind``."""

    def deco(func):
        PHENOMENON_SECTIONS[kind] = func
        return func

    return deco


def figure_entry(d, alt):
    """A figure record ``{"png", "svg"}`` with its alt text, or None when the figure was not made."""
    return None if d is None else {**d, "alt": alt}


def fmt(v, digits: int = 4) -> str:
    """A number for the page: ``digits`` significant figures, '–' for missing."""
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    v = float(v)
    if v == 0:
        return "0"
    if 1e-3 <= abs(v) < 1e5:
        return f"{v:.{digits}g}"
    return f"{v:.{digits - 1}e}"


def interval_text(p):
    """``median (90 %: q05 – q95)`` of a parameter summary, three significant figures."""
    return f"{fmt(p['q50'], 3)} (90 %: {fmt(p['q05'], 3)} – {fmt(p['q95'], 3)})"
