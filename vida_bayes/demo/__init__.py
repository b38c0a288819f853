"""The embedded demo (``vida demo``, what ``make demo`` runs).

Until the full pipeline demo exists (rendered videos → track → fit with the
wind and wave cards → reports → synthesis), the demo simulates the generic
card's tree-like oscillator in the time domain, fits it with both estimators
and prints the credible intervals next to the truth.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def run_demo(out="demo_output", seed: int = 0, progress: bool = True, command=None) -> dict:
    """Simulate → fit → compare; returns ``{name: (truth, q05, q50, q95, paper)}``."""
    from ..cards import load_card
    from ..fit.api import fit
    from ..simulate._card import simulate, write_simulation

    out = Path(out)
    card = load_card("generic_oscillator")
    rec, _ = simulate(card, duration=60.0, fps=30.0, seed=seed)
    write_simulation(rec, out / "simulation", card, seed, command=command)
    _, summary = fit(out / "simulation" / "tracks.csv", out / "fit", card=card, seed=seed, progress=progress, command=command)
    table = {}
    for name in ("f0", "omega0", "gamma", "zeta", "sigma_noise"):
        s = summary["parameters"][name]
        table[name] = (rec.params[name], s["q05"], s["q50"], s["q95"], summary["paper"][name])
    return {"table": table, "summary": summary, "out": out}


def format_table(table: dict) -> str:
    lines = [f"  {'quantity':<12} {'truth':>10} {'q05':>10} {'q50':>10} {'q95':>10}  {'in 90%':<6} {'paper':>10}"]
    for name, (truth, q05, q50, q95, paper) in table.items():
        inside = "yes" if q05 <= truth <= q95 else "NO"
        lines.append(f"  {name:<12} {truth:10.4g} {q05:10.4g} {q50:10.4g} {q95:10.4g}  {inside:<6} {paper:10.4g}")
    return "\n".join(lines)
