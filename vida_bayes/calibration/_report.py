"""The calibration report: summary.json, ranks.csv, PNG figures and an offline index.html."""
from __future__ import annotations

import html
import json
import platform
import subprocess
from pathlib import Path

import numpy as np

from .. import __version__
from .._io import atomic_path, write_json_atomic, write_text_atomic
from ..fit.sandwich import SANDWICH_MAX_SPREAD
from ._records import read_records
from ._sim import parameter_names
from ._stats import LEVELS, acceptance_interval, summarise

#: Uniformity p below this is flagged in the report (the pass criterion of docs/calibration.md).
P_FLAG = 0.01


def versions() -> dict:
    """Versions of Python and the libraries the fit's numbers depend on."""
    import arviz  # heavy (~2 s, as emcee): imported when a report is written, not by the `vida` parser
    import emcee
    import scipy

    return {
        "vida_bayes": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "emcee": emcee.__version__,
        "arviz": arviz.__version__,
    }


def _git_commit() -> str | None:
    try:
        root = Path(__file__).resolve().parents[2]
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        return r.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _grid(n):
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    return rows, cols


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")


def _plots(out: Path, names, ok, n_rank: int) -> list[str]:
    # matplotlib, ArviZ and scipy.stats take seconds to import: here, when the figures are drawn
    import matplotlib

    matplotlib.use("Agg")
    import arviz as az
    import matplotlib.pyplot as plt
    from scipy import stats  # scipy.stats is slow to import: only when a statistic is computed

    files = []
    n = len(ok)
    if n == 0:
        return files
    rows, cols = _grid(len(names))
    # rank histograms with the 99 % band of each bin count under uniformity
    bins = int(np.clip(n // 10, 4, 20))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.4 * rows), squeeze=False)
    lo, hi = stats.binom.ppf([0.005, 0.995], n, 1 / bins)
    for ax, name in zip(axes.flat, names):
        pit = np.array([r["parameters"][name]["pit"] for r in ok])
        ax.axhspan(lo, hi, color="0.85", zorder=0)
        ax.axhline(n / bins, color="0.5", lw=0.8)
        ax.hist(pit, bins=bins, range=(0, 1), color="C0", edgecolor="white")
        ax.set_title(name, fontsize=9)
        ax.set_xlim(0, 1)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.suptitle(f"Normalised rank histograms ({n} simulations, {bins} bins; grey: 99 % band per bin)", fontsize=10)
    fig.tight_layout()
    _save(fig, out / "ranks.png")
    plt.close(fig)
    files.append("ranks.png")

    # ECDF difference with the simultaneous 95 % band (ArviZ's): every parameter has the same number
    # of ranks, so one band serves all panels (computing it per panel was 0.3 s each)
    from arviz.stats.ecdf_utils import ecdf_confidence_band  # with ArviZ above

    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.4 * rows), squeeze=False)
    grid = np.linspace(0, 1, 101)[1:-1]
    lower, upper = ecdf_confidence_band(n, grid, grid, prob=0.95, method="optimized")
    for ax, name in zip(axes.flat, names):
        pit = np.sort([r["parameters"][name]["pit"] for r in ok])
        ecdf = np.searchsorted(pit, grid, side="right") / n
        ax.fill_between(grid, lower - grid, upper - grid, color="C0", alpha=0.2, step="post", lw=0)
        ax.step(grid, ecdf - grid, where="post", color="C0", lw=1.0)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlim(0, 1)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.suptitle("ECDF − uniform CDF of the normalised ranks, simultaneous 95 % bands", fontsize=10)
    fig.tight_layout()
    _save(fig, out / "ecdf.png")
    plt.close(fig)
    files.append("ecdf.png")

    # coverage: observed vs nominal with the 99 % acceptance band
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    lv = np.array(LEVELS)
    band = np.array([acceptance_interval(n, p) for p in lv])
    ax.fill_between(lv, band[:, 0], band[:, 1], color="0.85", label="99 % binomial band")
    ax.plot([0.45, 1.0], [0.45, 1.0], color="0.5", lw=0.8)
    for j, name in enumerate(names):
        obs = [np.mean([r["parameters"][name]["covered"][str(p)] for r in ok]) for p in lv]
        ax.plot(lv + (j - len(names) / 2) * 0.002, obs, "o-", ms=3, lw=0.8, label=name)
    ax.set_xlabel("nominal coverage of the central interval")
    ax.set_ylabel("observed coverage")
    ax.legend(fontsize=6, ncol=2)
    ax.set_title(f"Coverage ({n} simulations)", fontsize=10)
    fig.tight_layout()
    _save(fig, out / "coverage.png")
    plt.close(fig)
    files.append("coverage.png")
    return files


def _ranks_csv(names, records) -> str:
    head = ["index", "seed", "index_in_seed", "status", "n_rank_draws"] + [f"rank_{n}" for n in names] + [f"pit_{n}" for n in names]
    lines = [",".join(head)]
    for r in records:
        row = [str(r["index"]), str(r["seed"][0]), str(r["seed"][1]), r["status"]]
        if r["status"] == "ok":
            row.append(str(r["n_rank_draws"]))
            row += [str(r["parameters"][n]["rank"]) for n in names]
            row += [f"{r['parameters'][n]['pit']:.6f}" for n in names]
        else:
            row += [""] * (1 + 2 * len(names))
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _fmt(x, spec=".3f"):
    return "—" if x is None else format(x, spec)


#: Records are split at this many amplitude decay times ``gamma T / 2`` (the fit's light-damping warning).
DECAYS_SPLIT = 15.0


def coverage_by_decays(ok: list, names, duration: float) -> dict:
    """90 % coverage per parameter in records holding fewer / at least :data:`DECAYS_SPLIT` decay times.

    The Whittle likelihood is an asymptotic approximation: where the record is
    short against the resonance's decay time (light damping) it is
    over-confident, and this table shows it apart from the rest.
    """
    out = {}
    for label, keep in ((f"decays<{DECAYS_SPLIT:g}", lambda d: d < DECAYS_SPLIT),
                        (f"decays>={DECAYS_SPLIT:g}", lambda d: d >= DECAYS_SPLIT)):
        sub = [r for r in ok if keep(r["parameters"]["gamma"]["truth"] * duration / 2)]
        out[label] = {
            "n": len(sub),
            "coverage_0.9": {k: (float(np.mean([r["parameters"][k]["covered"]["0.9"] for r in sub])) if sub else None)
                             for k in names},
        }
    return out


def _regime_table(regimes: dict) -> str:
    e = html.escape
    labels = list(regimes)
    names = list(regimes[labels[0]]["coverage_0.9"]) if labels else []
    head = "".join(f"<th>{e(l.replace('decays', 'γT/2 '))} (n = {regimes[l]['n']})</th>" for l in labels)
    rows = "".join(
        f"<tr><td>{e(k)}</td>" + "".join(f"<td>{_fmt(regimes[l]['coverage_0.9'][k], '.2f')}</td>" for l in labels) + "</tr>"
        for k in names
    )
    return f"<table><tr><th>parameter</th>{head}</tr>{rows}</table>"


def _unadjusted_table(raw: dict | None, sandwich: dict | None = None) -> str:
    """The same fits before the sandwich map (``summary["unadjusted"]``), or nothing."""
    if not raw:
        return ""
    gate = ""
    if sandwich:
        gate = (f" The map was applied in {sandwich['n_applied']} of {sandwich['n_simulations']} fits; "
                f"{sandwich['n_with_wide_directions']} had directions where the draws were over {sandwich['max_spread']:g} times "
                f"wider (in variance) than the mode's Gaussian, which it left alone "
                f"({sandwich['wide_directions_mean']:.1f} of {sandwich['informed_directions_mean']:.1f} informed directions on average).")
    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{_fmt(s['uniformity_p'], '.3g')}</td>"
        + "".join(f"<td>{_fmt(s['coverage'][str(lv)], '.3f')}</td>" for lv in LEVELS)
        + "</tr>"
        for name, s in raw["parameters"].items()
    )
    return f"""<h2>Without the curvature adjustment</h2>
<p>The same {raw['n_simulations']} fits' draws before the sandwich map (<code>[likelihood] curvature_adjustment</code>),
ranked the same way: what the card gives without it.{gate}</p>
<table><tr><th>parameter</th><th>KS p</th>{''.join(f'<th>{lv:.0%}</th>' for lv in LEVELS)}</tr>{rows}</table>"""


def _html(card, cfg, n_sims, summary, failed, files, provenance) -> str:
    e = html.escape
    rows = []
    for name, s in summary["parameters"].items():
        u = s["uniformity"]
        flag = ' class="bad"' if (s["uniformity_p"] is not None and s["uniformity_p"] < P_FLAG) else ""
        cov = s["coverage_detail"]
        cells = []
        for lv in map(str, LEVELS):
            c = cov[lv]
            bad = "" if c["ok"] in (True, None) else ' class="bad"'
            cells.append(
                f"<td{bad}>{_fmt(c['observed'], '.3f')} <small>[{_fmt(c['ci95'][0], '.2f')}, {_fmt(c['ci95'][1], '.2f')}]</small></td>"
            )
        rows.append(
            f"<tr><td>{e(name)}</td><td{flag}>{_fmt(u['ks_p'], '.3g')}</td><td>{_fmt(u['chi2_p'], '.3g')}</td>"
            + "".join(cells)
            + f"<td>{e(s['shape'])}</td></tr>"
        )
    n_ok = summary["n_simulations"] - summary["n_failed"]
    acc = "".join(
        f"<li>{lv:.0%}: observed coverage must lie in [{acceptance_interval(n_ok, lv)[0]:.3f}, {acceptance_interval(n_ok, lv)[1]:.3f}]</li>"
        for lv in LEVELS
    ) if n_ok else ""
    fail_rows = "".join(
        f"<tr><td>{r['index']}</td><td>SeedSequence({r['seed']})</td><td><pre>{e((r.get('error') or '').strip().splitlines()[-1] if r.get('error') else '')}</pre></td></tr>"
        for r in failed
    ) or '<tr><td colspan="3">none</td></tr>'
    figs = "".join(f'<p><img src="{f}" alt="{f}"></p>' for f in files)
    prov = e(json.dumps(provenance, indent=2))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Calibration: {e(card.name)}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 6px;font-size:90%}}
.bad{{background:#f6c0c0}}img{{max-width:100%}}pre{{margin:0;white-space:pre-wrap}}</style></head><body>
<h1>Simulation-based calibration: {e(card.name)}</h1>
<p>{summary['n_simulations']} simulations ({summary['n_failed']} failed) of {cfg['duration']:g} s at {cfg['fps']:g} fps
(N = {int(round(cfg['duration'] * cfg['fps']))}), run seed {cfg['seed']}. Each simulation draws every sampled
parameter from the card's prior, simulates the oscillator in the time domain, fits it as <code>vida fit</code>
does, thins the posterior to roughly independent draws (every ceil(τ<sub>max</sub>/thin)-th draw per walker) and ranks the
truth among {cfg['n_rank_draws']} of them (Talts et al. 2018). Normalised ranks are randomised PIT values
(rank + U)/(L + 1), uniform on (0, 1) for a calibrated posterior.</p>
<h2>Uniformity and coverage</h2>
<p>KS p: Kolmogorov–Smirnov test of the normalised ranks against Uniform(0, 1) (the <code>uniformity_p</code> of
summary.json); χ² p: chi-square on the rank histogram's bins. Red: p &lt; {P_FLAG}, or coverage outside the 99 %
binomial interval around the nominal rate. Coverage cells show the observed rate [95 % Clopper–Pearson interval].</p>
<table><tr><th>parameter</th><th>KS p</th><th>χ² p</th>{''.join(f'<th>{lv:.0%}</th>' for lv in LEVELS)}<th>shape</th></tr>
{''.join(rows)}</table>
<ul>{acc}</ul>
{_unadjusted_table(summary.get("unadjusted"), summary.get("sandwich"))}
<h2>Coverage by record length against the decay time</h2>
<p>90 % coverage in records holding fewer than / at least {DECAYS_SPLIT:g} amplitude decay times γT/2 (by the true γ).
The Whittle likelihood is asymptotic: a record short against a light damping's decay time is where it is
over-confident, and where <code>vida fit</code> warns.</p>
{_regime_table(summary.get("coverage_by_decays", {}))}
{figs}
<h2>Failed simulations</h2>
<p>Rerun one with <code>vida_bayes.calibration.run_simulation(card, index, seed, duration, fps)</code>; the full traceback is in
its record in <code>records.jsonl.gz</code> (one JSON line per simulation: <code>zcat records.jsonl.gz</code>).</p>
<table><tr><th>index</th><th>seed</th><th>error</th></tr>{fail_rows}</table>
<h2>Provenance</h2><pre>{prov}</pre>
</body></html>
"""


def write_report(out, card, cfg: dict, n_sims: int, provenance: dict) -> dict:
    """Write ``summary.json``, ``ranks.csv``, the PNGs and ``index.html`` from the records in ``out``."""
    out = Path(out)
    records = read_records(out, n_sims)
    ok = [r for r in records if r["status"] == "ok"]
    # the records name what was ranked (a phenomenon card adds its sampled parameters)
    names = list(ok[0]["parameters"]) if ok else parameter_names(card.n_knots)
    failed = [r for r in records if r["status"] != "ok"]
    params = summarise(records, names)
    hist_path = out / "history.json"
    history = json.loads(hist_path.read_text()) if hist_path.is_file() else []
    history.append(provenance)
    write_json_atomic(hist_path, history)
    elapsed = [r["elapsed_s"] for r in ok if "elapsed_s" in r]
    prov = {
        "card": cfg["card"],
        "card_path": cfg["card_path"],
        "card_sha256": cfg["card_sha256"],
        "seed": cfg["seed"],
        "simulation_seeds": "numpy.random.SeedSequence([seed, index])",
        "duration": cfg["duration"],
        "fps": cfg["fps"],
        "n_rank_draws": cfg["n_rank_draws"],
        "versions": versions(),
        "git_commit": _git_commit(),
        "invocations": history,
        "mean_simulation_s": float(np.mean(elapsed)) if elapsed else None,
        "total_simulation_cpu_s": float(np.sum(elapsed)) if elapsed else None,
    }
    if "miscalibrate_noise_variance" in cfg:
        prov["miscalibrate_noise_variance"] = cfg["miscalibrate_noise_variance"]
    summary = {
        "n_simulations": len(records),
        "n_failed": len(failed),
        "n_requested": n_sims,
        "parameters": params,
        "failed": [{"index": r["index"], "seed": r["seed"], "error": (r.get("error") or "").strip().splitlines()[-1:]} for r in failed],
        "n_cap_hit": int(sum(r.get("sampler", {}).get("cap_hit", False) for r in ok)),
        "coverage_by_decays": coverage_by_decays(ok, names, float(cfg["duration"])),
        "provenance": prov,
    }
    raw = [{"status": "ok", "parameters": r["unadjusted"]} for r in ok if "unadjusted" in r]
    if raw:
        # the same fits' draws before the curvature adjustment's map: the card without it, for comparison
        summary["unadjusted"] = {"n_simulations": len(raw), "parameters": summarise(raw, names)}
    sandwiched = [r["sandwich"] for r in ok if "sandwich" in r]
    if sandwiched:
        wide = [int(np.sum(np.asarray(s.get("draws_spread", []), dtype=float) > SANDWICH_MAX_SPREAD)) for s in sandwiched]
        summary["sandwich"] = {
            "n_simulations": len(sandwiched),
            "n_applied": int(sum(bool(s["applied"]) for s in sandwiched)),
            # directions whose draws are wider than the mode's Gaussian allows: the map leaves them alone
            "max_spread": SANDWICH_MAX_SPREAD,
            "n_with_wide_directions": int(sum(w > 0 for w in wide)),
            "wide_directions_mean": float(np.mean(wide)),
            "informed_directions_mean": float(np.mean([len(s.get("draws_spread", [])) for s in sandwiched])),
        }
    files = _plots(out, names, ok, cfg["n_rank_draws"])
    write_text_atomic(out / "ranks.csv", _ranks_csv(names, records))
    write_json_atomic(out / "summary.json", summary)
    write_text_atomic(out / "index.html", _html(card, cfg, n_sims, summary, failed, files, prov))
    return summary
