"""The demo's truth table: each true value against the posterior's 90 % credible interval."""
from __future__ import annotations

import numpy as np

from ..phenomena.waves import smooth_peak_period


def visible_band_height(eta, dt, band_hz) -> float:
    """Significant height ``4 std`` of ``eta`` restricted to frequencies in ``band_hz`` (m)."""
    eta = np.asarray(eta, dtype=float)
    n = eta.size
    E = np.fft.rfft(eta - eta.mean())
    f = np.fft.rfftfreq(n, dt)
    lo, hi = band_hz
    E[(f < lo) | (f > hi)] = 0
    return float(4 * np.fft.irfft(E, n=n).std())


def truth_table(tree_rec, tree_summary, boat_rec, boat_summary, boat_dt) -> list[dict]:
    """Rows ``{case, name, truth, q05, q50, q95, note}`` for the printed table."""
    rows = []

    def add(case, name, truth, summary, note=""):
        s = summary["parameters"][name]
        rows.append({"case": case, "name": name, "truth": float(truth), "q05": s["q05"], "q50": s["q50"],
                     "q95": s["q95"], "note": note})

    for name in ("f0", "zeta", "wind_mean_speed"):
        add("tree", name, tree_rec.params[name], tree_summary)
    for name in ("f0", "zeta"):
        add("boat", name, boat_rec.params[name], boat_summary)
    band = boat_summary["phenomenon"]["visible_band_hz"]
    hs_vis = visible_band_height(boat_rec.extra["eta"], boat_dt, band)
    add("boat", "wave_height_significant", hs_vis, boat_summary,
        f"truth over the hull's visible band {band[0]:.3g}-{band[1]:.3g} Hz "
        f"(all frequencies: {boat_rec.params['wave_height_significant']:.3g} m; the hull cannot see the rest)")
    tp_real = realised_peak_period(boat_rec.extra["eta"], boat_dt, band)
    add("boat", "wave_period_peak", tp_real, boat_summary,
        f"truth: the peak period of this record's true elevation over the visible band, picked like the fit "
        f"picks it (the smooth peak of the 5-bin running mean, bin width {1 / (len(boat_rec.extra['eta']) * boat_dt):.3g} Hz)")
    if "jonswap_tp" in boat_summary["parameters"] and "jonswap_tp" in boat_rec.params:
        add("boat", "jonswap_tp", boat_rec.params["jonswap_tp"], boat_summary,
            "the sea state's peak period: the JONSWAP spectrum the record was drawn from")
    return rows


def realised_peak_period(eta, dt, band_hz) -> float:
    """Peak period (s) of ``eta``'s periodogram over ``band_hz``, picked as the waves card picks it."""
    eta = np.asarray(eta, dtype=float)
    E = np.fft.rfft(eta - eta.mean())
    f = np.fft.rfftfreq(eta.size, dt)
    E[(f < band_hz[0]) | (f > band_hz[1])] = 0
    return float(smooth_peak_period(np.abs(E[1:]) ** 2, f[1:]))


def covered(row) -> bool:
    """Whether the row's truth lies in its 90 % credible interval ``[q05, q95]``."""
    return row["q05"] <= row["truth"] <= row["q95"]


def format_table(rows) -> str:
    """The truth against the 90 % credible interval, one line per quantity (notes below)."""
    lines = [f"  {'case':<5} {'quantity':<24} {'truth':>10} {'q05':>10} {'q50':>10} {'q95':>10}  in 90%"]
    notes = []
    for r in rows:
        mark = "yes" if covered(r) else "NO"
        star = ""
        if r.get("note"):
            notes.append(r["note"])
            star = f" [{len(notes)}]"
        lines.append(f"  {r['case']:<5} {r['name']:<24} {r['truth']:10.4g} {r['q05']:10.4g} {r['q50']:10.4g} "
                     f"{r['q95']:10.4g}  {mark}{star}")
    for i, n in enumerate(notes, 1):
        lines.append(f"  [{i}] {n}")
    return "\n".join(lines)
