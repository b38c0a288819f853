"""Report sections: one builder per section, and the phenomenon registry.

A builder takes the :class:`~vida_bayes.report._context.ReportContext` and
returns a :class:`Section` (or ``None`` to leave it out).  Phenomenon modules
(wind on a cantilever, waves on a hull) add their own section without
editing this file::

    from vida_bayes.report.sections import register_phenomenon, Section

    @register_phenomenon("wind")
    def wind_section(ctx):          # ctx.summary["phenomenon"]["kind"] == "wind"
        ...
        return Section(id="phenomenon", title="The wind", reading=[...], figures=[...])

The report calls the builder registered under
``summary["phenomenon"]["kind"]``; with no phenomenon it shows nothing, with
an unregistered kind a one-line note.
"""
from __future__ import annotations

import numpy as np

from ..fit.criticism import p_value_text
from ..fit.results import UNITS, diagnostic_warnings
from . import _figures as F
from . import _phenomena  # noqa: F401  (registers the wind and waves sections)
from ._section import PHENOMENON_SECTIONS, Section, figure_entry, fmt, interval_text, register_phenomenon

__all__ = ["BUILDERS", "PHENOMENON_SECTIONS", "Section", "fmt", "register_phenomenon"]


# -- 1 ------------------------------------------------------------------------
def input_section(ctx) -> Section:
    inp = ctx.summary["input"]
    a, b = inp.get("segment", [0, inp.get("n_rows")])
    figs = [figure_entry(F.signal_figure(ctx), "tracked signal over time")]
    notes = []
    ff = F.first_frame_figure(ctx)
    if ff:
        figs.append(figure_entry(ff, "first video frame with the tracked points"))
    elif ctx.sidecar and ctx.sidecar.get("video"):
        notes.append(f"The source video '{ctx.sidecar['video']}' could not be read; its first frame is not shown.")
    n_inv = inp.get("n_invalid", 0)
    reading = [
        f"{inp.get('n_samples', b - a)} samples of '{inp.get('signal')}' at {fmt(inp.get('fps'), 4)} frames/s "
        f"({fmt(inp.get('duration_s'), 3)} s) were fitted: rows {a}–{b - 1} of {inp.get('n_rows')}.",
        (f"{n_inv} frames were flagged invalid (red marks); the fit used the longest valid run."
         if n_inv else "No frame was flagged invalid: the whole record was used."),
    ]
    return Section("input", "The input", reading, [f for f in figs if f], notes=notes)


# -- 2 ------------------------------------------------------------------------
def resonance_section(ctx) -> Section:
    paper = ctx.summary["paper"]
    w_lo, w_hi = paper["half_power_edges"]
    if ctx.bayes:
        reading = [
            f"The peak of the periodogram sits at ω0 ≈ {fmt(paper['omega0'], 4)} rad/s; the model spectrum λ(ω) "
            "(blue band) is the oscillator's response to the force (green) plus the tracking-noise floor (red).",
            f"The paper reads γ off the half-power width, {fmt(w_hi - w_lo, 3)} 1/s (orange); "
            f"the posterior gives γ = {interval_text(ctx.param('gamma'))} 1/s.",
        ]
    else:
        reading = [
            f"The periodogram peaks at ω0 = {fmt(paper['omega0'], 4)} rad/s (f0 = {fmt(paper['f0'], 4)} Hz).",
            f"Its half-power width, {fmt(w_hi - w_lo, 3)} rad/s, is the paper's estimate of the damping γ (orange).",
        ]
    return Section("resonance", "Resonance", reading, [figure_entry(F.resonance_figure(ctx), "periodogram and model spectrum")])


# -- 3 ------------------------------------------------------------------------
def oscillator_section(ctx) -> Section | None:
    if not ctx.bayes:
        return None

    paper = ctx.summary["paper"]
    cmp_ = ctx.summary.get("comparison", {})
    outside = [k for k in ("omega0", "gamma", "sigma_noise") if cmp_.get(k) and not cmp_[k]["paper_inside_90"]]
    reading = [
        f"Natural frequency f0 = {interval_text(ctx.param('f0'))} Hz, damping ratio ζ = {interval_text(ctx.param('zeta'))}, "
        f"tracking noise σ = {interval_text(ctx.param('sigma_noise'))} {ctx.units}.",
        ("The paper's point estimates (dashed orange) fall outside the 90 % interval for "
         + ", ".join(outside) + "." if outside else
         "The paper's point estimates (dashed orange) all lie inside the 90 % intervals."),
    ]
    figs = [figure_entry(F.posterior_figure(ctx), "posterior densities"), figure_entry(F.pair_figure(ctx), "pair plot")]
    del paper
    return Section("oscillator", "The oscillator", reading, figs)


# -- 4 ------------------------------------------------------------------------
def snr_section(ctx) -> Section:
    paper = ctx.summary["paper"]
    reading = [
        ("Where the force's power density (green) stands well above the noise mapped into the force (red), "
         "the force is seen; where it does not, the posterior falls back to the prior." if ctx.bayes else
         "Where the force's power density (solid) stands well above the noise mapped into the force (dashed), "
         "the force estimate can be trusted; elsewhere it is mostly tracking noise."),
        f"The paper keeps only bins whose ratio exceeds {fmt(paper.get('snr_threshold', 50), 3)}: here ω/ω0 up to "
        f"{fmt(paper.get('band_over_omega0'), 3)}" + ("; the blue band is the same ratio with its uncertainty." if ctx.bayes else "."),
    ]
    return Section("snr", "Noise and signal", reading, [figure_entry(F.snr_figure(ctx), "force and noise PSD and their ratio")])


# -- 5 ------------------------------------------------------------------------
def force_section(ctx) -> Section:
    if ctx.bayes and not ctx.summary.get("force_draws"):
        # a valid fit ('vida fit --force-draws 0'): there is nothing to draw, and the page says why
        return Section("force", "The force", [
            "This fit holds no posterior draws of the force u(t): it was run with --force-draws 0.",
            "Rerun 'vida fit' with --force-draws N (default 200) to see the force with its credible band.",
        ], [])
    if ctx.bayes:
        n = ctx.summary.get("force_draws", {}).get("n_draws")
        reading = [
            f"The green band is the force per unit mass u(t) in {ctx.force_units} from {n} posterior draws "
            "(median, 50 % and 90 %), the orange line the paper's band-cut reconstruction.",
            "Large, slow swings of the force line up with those of the displacement (grey, scaled to match): "
            "the slow force drives the slow motion.",
        ]
    else:
        reading = [
            f"The orange line is the paper's force per unit mass u(t) in {ctx.force_units}, rebuilt from the "
            "bins above the threshold.",
            "It is compared with the scaled displacement (grey): slow force swings drive slow motion.",
        ]
    return Section("force", "The force", reading, [figure_entry(F.force_figure(ctx), "force time series")])


# -- 6 ------------------------------------------------------------------------
def phenomenon_section(ctx) -> Section | None:
    phen = ctx.summary.get("phenomenon")
    if not phen:
        return None
    kind = phen.get("kind") if isinstance(phen, dict) else None
    builder = PHENOMENON_SECTIONS.get(kind)
    if builder is None:
        return Section("phenomenon", "The phenomenon", [],
                       notes=[f"This fit has a phenomenon of kind '{kind}', but no report section is registered for it."])
    return builder(ctx)


# -- 6b -----------------------------------------------------------------------
def criticism_section(ctx) -> Section | None:
    """Does the card's model describe the record?  The posterior predictive check of the periodogram."""
    if not ctx.bayes:
        return None
    crit = ctx.summary.get("criticism")
    if not crit:
        return Section("criticism", "Model check", [], notes=[
            "This fit folder holds no model check (it was written by a vida_bayes without one): rerun 'vida fit'."])
    p_text = p_value_text(crit["p_value"], crit["n_draws"])
    verdict = (f"The record departs from the card's model more than its posterior predicts ({p_text}, below "
               f"{fmt(crit['alpha'], 2)}): the intervals above assume a model the record contradicts (see the warning box)."
               if crit["misfit"] else
               f"The residuals are within what the model predicts ({p_text}, not below {fmt(crit['alpha'], 2)}); "
               "the check cannot see a misfit that the fitted parameters absorb.")
    reading = [
        "If the card's model describes the record, the periodogram over its expected value, I/λ, looks like Exp(1) "
        "draws with no structure in frequency (left: points near 1, the red band means inside the blue range; "
        "right: the red quantiles on the diagonal, like the blue replicate's).",
        verdict,
    ]
    rows = []
    for name, st in (crit.get("statistics") or {}).items():
        rows.append([name, {"text": fmt(st.get("observed_median")), "value": st.get("observed_median"), "key": "observed"},
                     f"{fmt(st.get('replicated_q05'))} – {fmt(st.get('replicated_q95'))}",
                     {"text": fmt(crit["p_values"].get(name), 3), "value": crit["p_values"].get(name), "key": "p"}])
    rows.append(["combined (smallest tail probability)", "", "",
                 {"text": fmt(crit["p_value"], 3), "value": crit["p_value"], "key": "p"}])
    tables = [{"id": "criticism", "caption": f"Discrepancies of the data and of {crit['n_draws']} replicated periodograms "
               "(data: median over posterior draws)", "header": ["statistic", "data", "replicates 5–95 %",
                                                               "posterior predictive p"], "rows": rows}]
    fig = F.criticism_figure(ctx)
    notes = [f"The test: {crit['test']}."] if crit.get("test") else []
    if fig is None:
        notes.append("The fit folder holds no criticism.csv (the per-bin residuals): rerun 'vida fit' for the figure.")
    return Section("criticism", "Model check", reading, [figure_entry(fig, "residuals I/λ against frequency and Exp(1)")]
                   if fig else [], tables, notes)


# -- 7 ------------------------------------------------------------------------
def table_section(ctx) -> Section:
    params = ctx.summary["parameters"]
    paper = ctx.summary["paper"]
    post = ctx.fit.idata.posterior if ctx.bayes else None
    rows = []
    for name, s in params.items():
        unit = UNITS.get(name, ctx.summary.get("units", {}).get(name, ""))
        unit = unit.replace("signal", ctx.units)
        q25 = q75 = None
        if post is not None and name in post:
            q25, q75 = (float(v) for v in np.percentile(np.asarray(post[name].values).ravel(), [25, 75]))
        cells = [name, unit]
        for key in ("q50", "q05", "q95"):
            cells.append({"text": fmt(s.get(key)), "value": s.get(key), "key": key})
        if ctx.bayes:
            cells += [{"text": fmt(q25), "value": q25, "key": "q25"}, {"text": fmt(q75), "value": q75, "key": "q75"}]
            cells += [{"text": fmt(s.get("mean")), "value": s.get("mean"), "key": "mean"},
                      {"text": fmt(s.get("sd")), "value": s.get("sd"), "key": "sd"},
                      {"text": fmt(s.get("r_hat")), "value": s.get("r_hat"), "key": "r_hat"},
                      {"text": fmt(s.get("ess_bulk"), 4) if s.get("ess_bulk") is None else f"{s['ess_bulk']:.0f}",
                       "value": s.get("ess_bulk"), "key": "ess_bulk"}]
        if ctx.bayes:
            cells.append({"text": fmt(paper.get(name)), "value": paper.get(name), "key": "paper"})
        else:
            del cells[3:5]
        rows.append(cells)
    if ctx.bayes:
        header = ["quantity", "units", "median", "5 %", "95 %", "25 %", "75 %", "mean", "sd", "r_hat", "ess_bulk", "paper"]
        reading = [
            "Median, 90 % (5–95 %) and 50 % (25–75 %) intervals, mean, sd, r_hat and bulk ESS of every scalar quantity.",
            "All numbers but the 25/75 % columns are copied from summary.json; the 25/75 % are percentiles of the posterior draws in posterior.nc.",
        ]
    else:
        header = ["quantity", "units", "estimate"]
        reading = ["The paper's estimator gives point estimates only: no intervals, no convergence diagnostics.",
                   "The numbers are copied from summary.json."]
    tables = [{"id": "parameters", "caption": "Parameters and derived quantities", "header": header, "rows": rows}]
    fs = ctx.summary.get("force_spectrum")
    if fs:
        krows = [[f"ln G_u at {fmt(f, 3)} Hz", f"ln(({ctx.force_units})²/Hz)"]
                 + [{"text": fmt(v), "value": v, "key": k} for v, k in ((a, "q50"), (b, "q05"), (c, "q95"))]
                 for f, a, b, c in zip(fs["knots_hz"], fs["log_psd_q50"], fs["log_psd_q05"], fs["log_psd_q95"])]
        tables.append({"id": "force_spectrum", "caption": "Force spectrum knots (summary.json \"force_spectrum\")",
                       "header": ["knot", "units", "median", "5 %", "95 %"], "rows": krows})
    return Section("table", "All quantities", reading, tables=tables)


# -- 8 ------------------------------------------------------------------------
def diagnostics_section(ctx) -> Section | None:
    if not ctx.bayes:
        return None

    smp = ctx.summary["sampler"]
    ok = not diagnostic_problems(ctx)
    reading = [
        f"{smp['n_walkers']} walkers ran {smp['n_steps']} steps; the chain is {fmt(smp['chain_over_tau'], 3)} "
        f"autocorrelation times long (max τ = {fmt(smp['tau_max'], 3)} steps), acceptance {fmt(smp['acceptance_fraction'], 2)}.",
        ("All diagnostics pass: the walkers agree (r_hat ≤ 1.01) and every ESS ≥ 400." if ok else
         "Some diagnostics fail: see the warning box at the top of the page."),
    ]
    figs = [figure_entry(F.trace_figure(ctx), "trace plots"), figure_entry(F.rank_figure(ctx), "rank plots"),
            figure_entry(F.tau_figure(ctx), "autocorrelation time")]
    rows = [["walkers", smp["n_walkers"]], ["steps", smp["n_steps"]], ["burn-in", smp["burn_in"]], ["thin", smp["thin"]],
            ["draws kept", smp["n_draws"]], ["acceptance fraction (mean / min)", f"{fmt(smp['acceptance_fraction'], 3)} / {fmt(smp['acceptance_fraction_min'], 3)}"],
            ["max τ (steps)", fmt(smp["tau_max"], 3)], ["chain length / τ", fmt(smp["chain_over_tau"], 3)],
            ["converged", "yes" if smp["converged"] else "no"], ["step cap hit", "yes" if smp["cap_hit"] else "no"],
            ["walkers excluded (stuck)", ", ".join(map(str, smp["walkers_excluded"])) or "none"],
            ["walkers re-seeded in warm-up", smp.get("walkers_reseeded_in_warmup", 0)],
            ["moves", smp.get("moves", "")], ["MAP log-probability", fmt(smp.get("map_log_prob"), 8)],
            ["optimizer starts", smp.get("n_optimizer_starts", "")], ["sampling time (s)", fmt(smp.get("elapsed_s"), 3)]]
    tau_rows = [[k, fmt(v, 3)] for k, v in (smp.get("tau") or {}).items()]
    tables = [{"id": "sampler", "caption": "Sampler", "header": ["", ""], "rows": rows},
              {"id": "tau", "caption": "τ per sampled coordinate (steps)", "header": ["coordinate", "τ"], "rows": tau_rows}]
    return Section("diagnostics", "Diagnostics", reading, figs, tables)


def diagnostic_problems(ctx) -> list:
    """Messages for failed diagnostics that the fit's own warnings do not already state."""
    if not ctx.bayes:
        return []

    have = list(ctx.summary.get("warnings") or [])
    out = [w for w in diagnostic_warnings(ctx.summary["parameters"]) if w not in have]
    smp = ctx.summary.get("sampler", {})
    text = " ".join(have).lower()
    if smp.get("walkers_excluded") and "walker" not in text:
        out.append(f"walkers {smp['walkers_excluded']} were stuck and excluded from the posterior")
    if smp.get("cap_hit") and "cap" not in text:
        out.append("the sampler hit its step cap before the chain was long enough; run longer (sampler.max_steps)")
    if smp.get("converged") is False and "converg" not in text and not smp.get("cap_hit"):
        out.append("the sampler's stopping rule was not met")
    return out


# -- 9 ------------------------------------------------------------------------
def provenance_section(ctx) -> Section:
    s = ctx.summary
    prov = s.get("provenance") or {}
    inp = s.get("input") or {}
    model = s.get("model") or {}
    rows = [["input file", inp.get("path")], ["input SHA-256", inp.get("sha256")], ["signal column", inp.get("signal")],
            ["model card", f"{model.get('card')} ({model.get('path')})"], ["likelihood", model.get("likelihood", "")],
            ["method", s.get("method")], ["seed", s.get("seed")], ["fit command", prov.get("command")],
            ["fit date", prov.get("date")], ["fit folder format version", s.get("format_version")]]
    rows += [[f"version: {k}", v] for k, v in (prov.get("versions") or {}).items()]
    rows += [["report", "vida report (this page)"]]
    reading = ["Where the numbers come from: the input file and its checksum, the model card, the seed and the exact command.",
               "Rerunning that command with the same versions reproduces the fit exactly."]
    return Section("provenance", "Provenance", reading,
                   tables=[{"id": "provenance", "caption": "Provenance", "header": ["", ""], "rows": rows}])


#: The sections, in page order.
BUILDERS = (input_section, resonance_section, oscillator_section, snr_section, force_section,
            phenomenon_section, criticism_section, table_section, diagnostics_section, provenance_section)

