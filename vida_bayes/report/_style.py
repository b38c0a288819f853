"""One plotting style for every report figure (matplotlib, Agg backend).

Figures are saved as PNG (what the page shows) and, for line plots, SVG
(sharp when zoomed or printed).  matplotlib is imported here, at use,
never when the command line starts.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: Colours: data, posterior band/median, paper, noise, warnings.
DATA = "#333333"
DATA_LIGHT = "#b0b0b0"
POST = "#1f5fa8"
FORCE = "#2a8c55"
NOISE = "#c0392b"
PAPER = "#e08a00"
INVALID = "#d62728"

#: Figure width (inches) and resolution; 9 in at 110 dpi ≈ 1000 px, the page's content width.
WIDTH = 9.0
DPI = 110

_RC = {
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "legend.framealpha": 0.85,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "svg.fonttype": "none",
    "figure.constrained_layout.use": False,
}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, with the report's style applied."""
    import matplotlib  # matplotlib is slow to import: only when a figure is drawn

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(_RC)
    return plt


def figure(nrows=1, ncols=1, height=3.6, **kw):
    plt = pyplot()
    fig, ax = plt.subplots(nrows, ncols, figsize=(WIDTH, height), layout="constrained", **kw)
    return fig, ax


def save(fig, folder: Path, name: str, svg: bool = False) -> dict:
    """Write ``name.png`` (and ``name.svg``) into ``folder``; close the figure.

    Returns ``{"png": file name, "svg": file name or None}`` relative to the page.
    """
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    png = f"{name}.png"
    fig.savefig(folder / png)
    out = {"png": f"{folder.name}/{png}", "svg": None}
    if svg:
        fig.savefig(folder / f"{name}.svg")
        out["svg"] = f"{folder.name}/{name}.svg"
    plt.close(fig)
    return out


def band(ax, x, draws, color, label=None, q=(5, 95), inner=(25, 75), median=True, lw=1.4, zorder=3):
    """Median line and shaded 90 % (and 50 %) bands of ``draws`` (S, M) along ``x``."""
    inn = inner or (25, 75)
    lo, q25, q50, q75, hi = np.percentile(draws, [q[0], inn[0], 50, inn[1], q[1]], axis=0)
    what = "median, 50 and 90 %" if inner and median else ("median and 90 %" if median else "90 %")
    ax.fill_between(x, lo, hi, color=color, alpha=0.18, lw=0, zorder=zorder, label=f"{label} ({what})" if label else None)
    if inner:
        ax.fill_between(x, q25, q75, color=color, alpha=0.30, lw=0, zorder=zorder)
    if median:
        ax.plot(x, q50, color=color, lw=lw, zorder=zorder + 1)
    return q50


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _decade_label(v, _pos=None) -> str:
    if v <= 0:
        return ""
    e = math.log10(v)
    if abs(e - round(e)) > 1e-6:
        return ""
    return "10" + str(int(round(e))).translate(_SUP)


def log_axes(ax, which: str = "xy") -> None:
    """Log scale with plain-text decade labels (10⁻³): mathtext labels cost seconds per figure."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # as matplotlib above

    for w in which:
        axis = ax.xaxis if w == "x" else ax.yaxis
        (ax.set_xscale if w == "x" else ax.set_yscale)("log")
        axis.set_major_locator(LogLocator(base=10, numticks=12))
        axis.set_major_formatter(FuncFormatter(_decade_label))
        axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0), numticks=12))
        axis.set_minor_formatter(NullFormatter())
