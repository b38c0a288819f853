"""The paper's Fig. 10 check: a clone of the observed tree, driven by the posterior wind, must move like the tree."""
from __future__ import annotations

import numpy as np

from ._fit import FitInputs, paired_oscillator
from ._physics import sdof_periodic


def clone_displacement(wind, kappa, omega0, gamma, dt):
    """Displacement (signal units, e.g. px) of the observed tree re-driven by its posterior wind.

    Per draw ``d``: ``x'' + gamma_d x' + omega0_d² x = kappa_d V_d(t)²`` (periodic
    steady state, exact first-order-hold integration on the fit grid).
    ``wind`` (D, N) in m/s, ``kappa`` (D,) in signal/s² per (m/s)²; returns (D, N).
    """
    return np.stack([sdof_periodic(k * v**2, w, g, dt) for v, k, w, g in zip(wind, kappa, omega0, gamma)])


def fig10_check(fit: FitInputs, idx: np.ndarray) -> dict:
    """Median clone displacement vs the observed signal: correlation and band (``available`` False if impossible)."""
    ph = fit.phenomenon
    if fit.y_obs is None:
        return {"available": False, "reason": "the observed signal could not be read (no posterior.nc or tracks file)"}
    if "kappa" not in ph:
        return {"available": False, "reason": "phenomenon.nc has no kappa(draw)"}
    pair = paired_oscillator(fit, idx)
    if pair is None:
        return {"available": False, "reason": "no per-draw omega0/gamma to pair the wind draws with"}
    w0, gam, how = pair
    V = np.asarray(ph["wind_speed"].values, dtype=float)[idx]
    kap = np.asarray(ph["kappa"].values, dtype=float)[idx]
    x = clone_displacement(V, kap, w0, gam, fit.dt)
    xc = x - x.mean(axis=1, keepdims=True)
    med = np.median(xc, axis=0)
    lo, hi = np.percentile(xc, [5, 95], axis=0)
    y = fit.y_obs - fit.y_obs.mean()
    clipped = None
    if fit.force is not None and "u" in fit.force and fit.force.sizes["draw"] == ph.sizes["draw"]:
        clipped = float(np.mean(np.asarray(fit.force["u"].values)[idx] < 0))
    r = float(np.corrcoef(med, y)[0, 1])
    per_draw = [float(np.corrcoef(xd, y)[0, 1]) for xd in xc]
    return {
        "available": True,
        "correlation": r,
        "per_draw_correlation_median": float(np.median(per_draw)),
        "rms_residual_over_sd_observed": float(np.sqrt(np.mean((med - y) ** 2)) / np.std(y)),
        "band_coverage_of_observed": float(np.mean((y >= lo) & (y <= hi))),
        "n_draws": int(len(idx)),
        "pairing": how,
        "fraction_force_below_zero": clipped,
        "note": "means removed from both (the rest position is not part of the check); "
                "the observed signal includes tracking noise",
        "_series": {"t": fit.t_start + np.arange(fit.n) * fit.dt, "y": y, "median": med, "lo": lo, "hi": hi},
    }


def plot_fig10(check: dict, path, units: str = "px") -> None:
    """Write the Fig. 10 check figure (PNG)."""
    import matplotlib  # matplotlib is slow to import: only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = check["_series"]
    fig, ax = plt.subplots(figsize=(9, 3.4), dpi=110)
    ax.fill_between(s["t"], s["lo"], s["hi"], color="C1", alpha=0.3, lw=0, label="synthetic, 5–95% of draws")
    ax.plot(s["t"], s["y"], color="k", lw=0.8, label="observed")
    ax.plot(s["t"], s["median"], color="C1", lw=1.0, label="synthetic, median")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"displacement − mean ({units})")
    ax.set_title(f"Fig. 10 check: the observed tree re-driven by its posterior wind (r = {check['correlation']:.3f})")
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)
