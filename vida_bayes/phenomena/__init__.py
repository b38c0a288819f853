"""Step 2(c): from the force posterior to the natural phenomenon (paper §4–5).

One module per phenomenon, each a :class:`~vida_bayes.phenomena.base.Phenomenon`
subclass of the same shape: it parses its ``[phenomenon]`` card table, may
add sampled parameters and likelihood terms to the fit, maps posterior draws
to the phenomenon's series and summaries, and simulates the whole chain
forward from a known record.

* :mod:`.wind` — wind speed from a tree (cantilever beam + drag, §4).
* :mod:`.waves` — wave elevation from a boat's pitch or roll (Froude–Krylov, §5).
"""
from __future__ import annotations

from ..cards import PHENOMENA as REGISTRY, parse_phenomenon  # noqa: F401  (the card parses; the registry lives there)
