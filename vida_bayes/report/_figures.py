"""The report's figures, one function each; every one returns ``save()``'s dict.

Conventions (as in the fit): angular frequency ``omega`` in rad/s, ``f`` in
Hz, the paper-convention DFT ``Y(nu) = (1/N) sum y e^{-j 2 pi nu tau / N}``,
periodograms ``|Y(nu)|²`` in signal units², one-sided PSDs in
(signal/s²)²/Hz.  Bands are the 5–95 % (light) and 25–75 % (dark) pointwise
quantiles over posterior draws, with the median as a line.

ArviZ, matplotlib and OpenCV are imported inside the functions that draw:
they take seconds to import, and ``vida`` imports this package to build its
parser.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from ..fit.criticism import CRITICISM_FILE, CriticismResult, draw_criticism
from ..fit.force import snr_ratio, wiener_terms
from ..tracks_io import read_table
from . import _style as S


# -- 1. input ------------------------------------------------------------------
def signal_figure(ctx) -> dict:
    sig = ctx.signal
    a, b = ctx.summary["input"].get("segment", [0, sig.n_rows])
    fig, ax = S.figure(height=3.0)
    ax.plot(sig.t_all, sig.y_all, color=S.DATA_LIGHT, lw=0.8, label="whole record")
    ax.plot(sig.t_all[a:b], sig.y_all[a:b], color=S.DATA, lw=0.8, label="segment used by the fit")
    if b - a < sig.n_rows:
        ax.axvspan(sig.t_all[a], sig.t_all[b - 1], color=S.POST, alpha=0.07, lw=0)
    bad = ~np.asarray(sig.ok_all, dtype=bool)
    if bad.any():
        lo, hi = np.nanmin(sig.y_all), np.nanmax(sig.y_all)
        ax.plot(sig.t_all[bad], np.full(bad.sum(), lo - 0.04 * (hi - lo)), "|", color=S.INVALID, ms=8,
                label=f"invalid frames ({bad.sum()})")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"{sig.column} ({ctx.units})")
    ax.set_title(f"Tracked signal '{sig.column}'")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=3)
    return S.save(fig, ctx.figdir, "input_signal")


def first_frame_figure(ctx) -> dict | None:
    """The source video's first tracked frame with the tracked points and their paths, or ``None``."""
    side = ctx.sidecar or {}
    video = side.get("video")
    if not video:
        return None
    try:
        import cv2  # OpenCV is slow to import: only where frames are read or drawn
    except ImportError:  # optional at use
        return None
    cap = cv2.VideoCapture(str(video))
    try:
        if not cap.isOpened():
            return None
        first = int(side.get("first_frame") or 0)
        if first:
            cap.set(cv2.CAP_PROP_POS_FRAMES, first)
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok or frame is None:
        return None
    rgb = frame[..., ::-1] if frame.ndim == 3 else frame
    h, w = rgb.shape[:2]
    fig, ax = S.figure(height=S.WIDTH * h / w * 0.95)
    ax.imshow(rgb, cmap="gray" if rgb.ndim == 2 else None)
    ax.grid(False)
    patch = float(side.get("patch") or 0)
    table = _tracks_table(ctx)
    for i, (x, y) in enumerate(side.get("points") or []):
        xs, ys = table.get(f"x{i}"), table.get(f"y{i}")
        if xs is not None and ys is not None:
            ax.plot(xs, ys, color="#ffdd00", lw=0.8, alpha=0.9, label="tracked path" if i == 0 else None)
        ax.plot([x], [y], "o", mfc="none", mec="#ff3030", mew=1.8, ms=9, label="tracked point (first frame)" if i == 0 else None)
        if patch:
            import matplotlib.patches as mp

            ax.add_patch(mp.Rectangle((x - patch / 2, y - patch / 2), patch, patch, fill=False, ec="#ff3030", lw=1, ls="--"))
        ax.annotate(f"point {i}", (x, y), xytext=(8, -10), textcoords="offset points", color="#ff3030", fontsize=9,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.7))
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    ax.set_title(f"First tracked frame of {_short(video)}")
    ax.legend(loc="lower right")
    return S.save(fig, ctx.figdir, "input_first_frame")


def _tracks_table(ctx) -> dict:
    try:
        return read_table(ctx.summary["input"]["path"])
    except Exception:  # the figure only decorates; the signal was already read
        return {}


def _short(path) -> str:
    return Path(str(path)).name


# -- 2. resonance (paper Fig. 3-4) ---------------------------------------------
def resonance_figure(ctx) -> dict:
    """Periodogram with the model's lambda band and components (top), the paper's Fig. 4 zoom (bottom)."""
    ps = ctx.paper_spectrum
    omega, power = ps["omega"], ps["power"]
    paper = ctx.summary["paper"]
    fig, (ax1, ax2) = S.figure(2, 1, height=7.0)
    u2 = f"{ctx.units}²"
    if ctx.bayes:
        model = ctx.fit.model
        lam, force_part = model.expected_power(ctx.theta)
        noise = lam - force_part
        ax1.plot(model.omega, model.power, color=S.DATA_LIGHT, lw=0.7, label="periodogram (10 % taper, as fitted)")
        S.band(ax1, model.omega, lam, S.POST, "model λ(ω)")
        S.band(ax1, model.omega, force_part, S.FORCE, "oscillator × force", inner=None, lw=1.0)
        ax1.plot(model.omega, np.median(noise, axis=0), color=S.NOISE, lw=1.2, ls="--", label="noise floor, median")
        S.band(ax1, model.omega, noise, S.NOISE, None, inner=None, median=False)
    else:
        ax1.plot(omega, power, color=S.DATA, lw=0.7, label="|X̂(ν)|²")
    S.log_axes(ax1)
    lo = np.percentile(power, 0.5)
    ax1.set_ylim(lo / 3, power.max() * 5)
    ax1.axvline(paper["omega0"], color=S.PAPER, lw=0.9, ls=":", label="paper's ω0 (peak)")
    ax1.set_xlabel("angular frequency ω (rad/s)")
    ax1.set_ylabel(f"power ({u2})")
    ax1.set_title("Periodogram and model spectrum, whole band")
    ax1.legend(loc="lower left", ncols=2)

    # zoom around the resonance: the paper's Fig. 4 with the half-power width
    w_lo, w_hi = paper["half_power_edges"]
    width = w_hi - w_lo
    if ctx.bayes:
        width = max(width, ctx.param("gamma")["q95"])
    centre = paper["omega0"]
    half = max(5 * width, 10 * (omega[1] - omega[0]))
    sel = (omega > centre - half) & (omega < centre + half)
    if ctx.bayes:
        model = ctx.fit.model
        msel = (model.omega >= omega[sel].min()) & (model.omega <= omega[sel].max())
        S.band(ax2, model.omega[msel], lam[:, msel], S.POST, "model λ(ω)")
    ax2.plot(omega[sel], power[sel], "o-", color=S.DATA, lw=0.8, ms=3, label="|X̂(ν)|² (paper's DFT)")
    peak = power[np.argmin(np.abs(omega - centre))]
    ax2.hlines(peak / 2, w_lo, w_hi, color=S.PAPER, lw=2.2, zorder=5,
               label=f"half-power width Δω = {w_hi - w_lo:.3g} rad/s (paper's γ)")
    for e in (w_lo, w_hi):
        ax2.axvline(e, color=S.PAPER, lw=0.9, ls="--")
    ax2.set_xlim(omega[sel].min(), omega[sel].max())
    ax2.set_xlabel("angular frequency ω (rad/s)")
    ax2.set_ylabel(f"|X̂(ν)|² ({u2})")
    ax2.set_title("Around the resonance (paper Fig. 4)")
    ax2.legend(loc="upper right")
    return S.save(fig, ctx.figdir, "resonance", svg=True)


# -- 3. oscillator posteriors ----------------------------------------------------
OSC_VARS = ("omega0", "f0", "gamma", "zeta", "sigma_noise")
LABELS = {
    "omega0": "ω0 (rad/s)",
    "f0": "f0 (Hz)",
    "gamma": "γ (1/s)",
    "zeta": "ζ (damping ratio)",
    "sigma_noise": "σ_noise ({u})",
    "force_mean": "ū ({u}/s²)",
    "x_rest": "x_rest ({u})",
}


def label(name: str, units: str) -> str:
    return LABELS.get(name, name).format(u=units)


def posterior_figure(ctx) -> dict:
    import arviz as az

    plt = S.pyplot()
    fig, axes = S.figure(2, 3, height=5.2)
    axes = axes.ravel()
    az.plot_posterior(ctx.fit.idata, var_names=list(OSC_VARS), hdi_prob="hide", point_estimate=None,
                      ax=axes[: len(OSC_VARS)], textsize=9)
    paper = ctx.summary["paper"]
    for ax, name in zip(axes, OSC_VARS):
        p = ctx.param(name)  # the interval drawn is summary.json's 5-95 %, as in the table
        ax.set_title(f"{label(name, ctx.units)}\nmedian {p['q50']:.3g}, 90 %: {p['q05']:.3g} – {p['q95']:.3g}", fontsize=9.5)
        ax.plot([p["q05"], p["q95"]], [0, 0], color="k", lw=4, solid_capstyle="butt", zorder=5, clip_on=False)
        ax.plot([p["q50"]], [0], "o", color="white", mec="k", ms=6, zorder=6, clip_on=False)
        if name in paper:
            ax.axvline(paper[name], color=S.PAPER, lw=1.6, ls="--")
    axes[-1].axis("off")
    from matplotlib.lines import Line2D  # matplotlib is slow to import: only when a figure is drawn

    axes[-1].legend(
        handles=[Line2D([], [], color="C0", lw=2, label="posterior density"),
                 Line2D([], [], color="k", lw=4, marker="o", mfc="white", label="median and 5–95 % interval"),
                 Line2D([], [], color=S.PAPER, lw=1.6, ls="--", label="paper's point estimate")],
        loc="center", fontsize=9, frameon=False)
    del plt
    return S.save(fig, ctx.figdir, "oscillator_posteriors")


def pair_figure(ctx) -> dict:
    import arviz as az

    plt = S.pyplot()
    names = ["omega0", "gamma", "sigma_noise"]
    paper = ctx.summary["paper"]
    with plt.rc_context({"axes.grid": False}):
        axes = az.plot_pair(
            ctx.fit.idata, var_names=names, kind="scatter", marginals=True, figsize=(S.WIDTH * 0.75, S.WIDTH * 0.75),
            scatter_kwargs={"alpha": 0.15, "s": 3, "rasterized": True}, textsize=9,
            reference_values={k: paper[k] for k in names}, reference_values_kwargs={"color": S.PAPER, "marker": "X", "ms": 9},
        )
    fig = np.asarray(axes).ravel()[0].figure
    axes[0, 0].set_ylabel("density")
    for i, n in enumerate(names):
        axes[-1, i].set_xlabel(label(n, ctx.units))
        if i > 0:
            axes[i, 0].set_ylabel(label(n, ctx.units))
    fig.suptitle("Joint posterior (dots: draws; ✕: paper's estimate)", fontsize=11)
    return S.save(fig, ctx.figdir, "oscillator_pair")


# -- 4. noise and signal (paper Fig. 5) ---------------------------------------
def snr_figure(ctx) -> dict:
    ps = ctx.paper_spectrum
    paper = ctx.summary["paper"]
    thr = paper.get("snr_threshold", 50.0)
    omega0 = paper["omega0"]
    fig, (ax1, ax2) = S.figure(2, 1, height=6.4, sharex=True)
    if ctx.bayes:
        model = ctx.fit.model
        g_u, H, g_e = wiener_terms(model, ctx.theta)
        x = model.omega / np.median(np.exp(ctx.theta[:, 0]))
        S.band(ax1, x, g_u, S.FORCE, "force PSD G_u")
        S.band(ax1, x, g_e / np.abs(H) ** 2, S.NOISE, "noise PSD in the force", inner=None)
        S.band(ax2, x, snr_ratio(model, ctx.theta), S.POST, "ratio (posterior)")
    xp = ps["omega"] / omega0
    ax1.plot(xp, ps["force_psd"], color=S.PAPER, lw=0.6, alpha=0.8, label="paper: force PSD")
    ax1.plot(xp, ps["noise_psd"], color=S.PAPER, lw=1.0, ls="--", label="paper: noise PSD")
    ax2.plot(xp, ps["snr"], color=S.PAPER, lw=0.6, alpha=0.8, label="paper: ratio")
    ax2.axhline(thr, color="k", lw=1.0, ls="--", label=f"paper's threshold {thr:g}")
    band = ps["in_band"] > 0.5
    if band.any():
        ax2.axvspan(xp[band].min(), paper["band_omega_max"] / omega0, color=S.PAPER, alpha=0.08, lw=0,
                    label=f"paper's band (ω/ω0 ≤ {paper['band_omega_max'] / omega0:.2f})")
    for ax in (ax1, ax2):
        S.log_axes(ax)
        ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax1.set_ylabel(f"PSD (({ctx.force_units})²/Hz)")
    ax1.set_title("Force and noise power densities (paper Fig. 5, top)")
    ax1.legend(loc="lower left", ncols=2)
    ax2.set_ylabel("force / noise PSD ratio")
    ax2.set_xlabel("ω/ω0 (posterior median ω0; paper's ω0 for the paper's curves)" if ctx.bayes else "ω/ω0")
    ax2.set_title("Signal-to-noise ratio (paper Fig. 5, bottom)")
    ax2.legend(loc="lower left", ncols=2)
    lo = max(np.nanpercentile(ps["snr"][ps["snr"] > 0], 1), 1e-6)
    ax2.set_ylim(lo / 3, None)
    return S.save(fig, ctx.figdir, "snr")


# -- 5. the force (paper Fig. 6) ----------------------------------------------
def force_figure(ctx) -> dict:
    t = ctx.t
    y = ctx.y - np.mean(ctx.y)
    if ctx.bayes:
        ds = ctx.fit.force_draws()
        u = np.asarray(ds["u"].values)
        tt = np.asarray(ds["t"].values)
        ref = np.median(u, axis=0)
    else:
        u = None
        tt = ctx.paper_force["t"]
        ref = ctx.paper_force["u"]
    k = float(np.std(ref) / max(np.std(y), 1e-300))  # the paper's "scaled version of the displacement"
    duration = t[-1] - t[0]
    window = min(duration, max(10.0, 12.0 / max(ctx.summary["paper"]["f0"], 1e-9)))
    start = t[0] + 0.5 * (duration - window)
    # the paper's "large scale fluctuation": the zoom shows the draws low-passed to omega <= 1.2 omega0
    w_cut = 1.2 * (float(np.median(ds["omega0"].values)) if u is not None else ctx.summary["paper"]["omega0"])
    u_low = _low_pass(u, ctx.dt, w_cut) if u is not None else None
    fig, (ax1, ax2) = S.figure(2, 1, height=6.4)
    for ax, zoom in ((ax1, False), (ax2, True)):
        if u is not None:
            S.band(ax, tt, u_low if zoom else u, S.FORCE, "force u(t) draws", lw=0.9)
        ax.plot(ctx.paper_force["t"], ctx.paper_force["u"] + (np.mean(ref) if u is not None else 0.0),
                color=S.PAPER, lw=0.7, label="paper's force (band-cut)", zorder=5)
        ax.plot(t, k * y + np.mean(ref), color=S.DATA, lw=0.8, alpha=0.8,
                label=f"displacement × {k:.3g} 1/s² (scaled to the force's sd)", zorder=4)
        ax.set_ylabel(f"u ({ctx.force_units})")
        sel = (tt >= start) & (tt <= start + window) if zoom else np.ones(len(tt), dtype=bool)
        r = (np.median(u_low, axis=0) if zoom else ref) if u is not None else ref
        shown = [r[sel]] + ([np.percentile(u_low, [5, 95], axis=0)[:, sel].ravel()] if zoom and u is not None else [])
        if len(y) == len(sel):
            shown.append((k * y + np.mean(ref))[sel])
        # limits from the bulk of the series: the Wiener draws can swing at the record's ends (wrap-around)
        lo, hi = np.percentile(np.concatenate(shown), [0.2, 99.8])
        pad = 0.12 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)
        if zoom:
            ax.set_xlim(start, start + window)
            ax.set_title(f"Zoom: {window:.0f} s in the middle of the record"
                         + (f"; force draws low-passed to ω ≤ 1.2 ω0 = {w_cut:.3g} rad/s" if u is not None else ""))
        else:
            ax.set_xlim(t[0], t[-1])
            ax.set_title("Force per unit mass against the scaled displacement (paper Fig. 6)")
    fig.legend(*ax1.get_legend_handles_labels(), loc="outside lower center", ncols=3)
    ax2.set_xlabel("time t (s)")
    return S.save(fig, ctx.figdir, "force")


def _low_pass(u, dt, omega_max):
    """Zero the DFT bins above ``omega_max`` (rad/s) of each row of ``u`` (S, N)."""
    n = u.shape[-1]
    U = np.fft.rfft(u, axis=-1)
    w = 2 * np.pi * np.fft.rfftfreq(n, dt)
    U[..., w > omega_max] = 0
    return np.fft.irfft(U, n=n, axis=-1)


# -- 8. diagnostics ------------------------------------------------------------
DIAG_VARS = ["omega0", "gamma", "sigma_noise"]


def trace_figure(ctx) -> dict:
    import arviz as az

    plt = S.pyplot()
    axes = az.plot_trace(ctx.fit.idata, var_names=DIAG_VARS, compact=True, combined=True, figsize=(S.WIDTH, 5.4),
                         trace_kwargs={"linewidth": 0.4, "alpha": 0.5}, plot_kwargs={"linewidth": 0.6})
    fig = axes[0, 0].figure
    for i, n in enumerate(DIAG_VARS):
        axes[i, 0].set_title(f"{label(n, ctx.units)}: density (all walkers)", fontsize=10)
        axes[i, 1].set_title(f"{label(n, ctx.units)}: trace", fontsize=10)
        axes[i, 1].set_xlabel("draw (after burn-in and thinning)" if i == len(DIAG_VARS) - 1 else "")
    fig.set_layout_engine("constrained")
    del plt
    return S.save(fig, ctx.figdir, "diag_trace")


def rank_figure(ctx) -> dict:
    import arviz as az

    fig, axes = S.figure(1, 3, height=3.0)
    az.plot_rank(ctx.fit.idata, var_names=DIAG_VARS, kind="vlines", ax=axes, vlines_kwargs={"linewidth": 0.6})
    for ax, n in zip(axes, DIAG_VARS):
        ax.set_title(f"rank plot of {label(n, ctx.units)}", fontsize=10)
        ax.set_xlabel("rank (all walkers)")
    axes[0].set_ylabel("walker")
    return S.save(fig, ctx.figdir, "diag_rank")


def tau_figure(ctx) -> dict:
    smp = ctx.summary["sampler"]
    hist = np.asarray(smp.get("tau_history") or [], dtype=float).reshape(-1, 2)
    fig, ax = S.figure(height=3.0)
    if len(hist):
        ax.plot(hist[:, 0], hist[:, 1], "o-", color=S.POST, ms=3, lw=1.2, label="max integrated autocorrelation time τ")
        mult = None
        if ctx.fit.model is not None:
            mult = float(ctx.fit.model.card.sampler.tau_multiple)
        if mult:
            steps = np.linspace(0, hist[:, 0].max(), 50)
            ax.plot(steps, steps / mult, color="k", ls="--", lw=0.9, label=f"steps / {mult:g} (stopping rule)")
    ax.set_xlabel("sampler step")
    ax.set_ylabel("τ (steps)")
    ax.set_title("Autocorrelation time during sampling")
    ax.legend(loc="upper left")
    return S.save(fig, ctx.figdir, "diag_tau", svg=True)


# -- 9. model check --------------------------------------------------------------
def criticism_figure(ctx) -> dict | None:
    """The posterior predictive check's residuals I/λ against frequency and against Exp(1), from the fit folder.

    ``None`` when the fit folder holds no ``criticism.csv`` (a fit written before the check existed).
    """
    path = ctx.fit.path / CRITICISM_FILE
    if not path.is_file():
        return None
    table = read_table(path)
    missing = [c for c in ("freq_hz", "residual", "replicate_residual") if c not in table]
    if missing:
        raise VidaInputError(f"'{path}' lacks the column {missing[0]!r}; rerun 'vida fit'")
    crit = CriticismResult.from_saved(ctx.summary["criticism"], table)
    fig, (ax1, ax2) = S.figure(1, 2, height=3.6, gridspec_kw={"width_ratios": [1.6, 1]})
    draw_criticism(crit, ax1, ax2)
    S.log_axes(ax1)
    return S.save(fig, ctx.figdir, "criticism")
