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

from .._errors import VidaInputError

#: kind -> "module:Class"
REGISTRY = {
    "wind": "vida_bayes.phenomena.wind:WindPhenomenon",
    "waves": "vida_bayes.phenomena.waves:WavePhenomenon",
}


def parse_phenomenon(table: dict):
    """Build the phenomenon object from a card's ``[phenomenon]`` table."""
    import importlib

    kind = table.get("kind")
    if kind not in REGISTRY:
        raise VidaInputError(f"phenomenon.kind: unknown kind {kind!r}; use one of {', '.join(REGISTRY)}")
    module, cls = REGISTRY[kind].split(":")
    return getattr(importlib.import_module(module), cls)(table)
