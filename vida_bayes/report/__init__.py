"""``vida report``: an offline HTML report of a fit folder.

:func:`make_report` writes ``index.html``, the figures (PNG, and SVG for the
line plots) under ``figures/`` and a copy of ``summary.json``.  Sections
follow the paper's §3 figures (Fig. 3–6) with posterior bands; phenomenon
modules add a section through :func:`vida_bayes.report.sections.register_phenomenon`.
matplotlib and ArviZ are imported only when a report is made.
"""
from __future__ import annotations

from ._build import make_report
from ._context import ReportContext, load_context
from ._section import Section, register_phenomenon

__all__ = ["ReportContext", "Section", "load_context", "make_report", "register_phenomenon"]
