"""The series' files: ``series.csv``, ``series.nc``, ``series.json`` and the report page.

* ``series.csv`` — one row per fitted window: ``window`` (from 0), ``start_s``, ``end_s``, then
  ``<q>_q05, <q>_q50, <q>_q95`` for every quantity of the windows' ``summary.json``
  ``parameters``, then the diagnostics: ``r_hat_max`` and ``ess_bulk_min`` (over the sampled
  quantities), ``n_warnings`` and ``diagnostics_ok`` (``r_hat_max <= 1.01`` and
  ``ess_bulk_min >= 400``, the thresholds of ``vida fit``'s warnings).
* ``series.nc`` — the same, and ``N_SERIES_DRAWS`` posterior draws of every quantity per window
  (``<q>`` on ``window`` × ``draw``), evenly spaced through each window's draws.
* ``series.json`` — the windows, the skipped windows (too many invalid frames), the failed fits
  with their seeds, and the change-point check (:mod:`._changes`) under ``"changes"``.
* ``index.html`` + ``series.png`` — each quantity against time with its 90 % band, the windows that
  failed a diagnostic marked, the changes, links to each window's fit folder.
"""
from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from .._io import atomic_path, write_json_atomic, write_text_atomic
from ._changes import CHANGE_QUANTITIES, describe_change, find_changes, mean_spread, process_mean_draws

#: Posterior draws per window kept in ``series.nc`` (and compared by the change-point check).
N_SERIES_DRAWS = 1000
#: Quantities drawn on the page (those compared, and the realised-record statistics users look at).
PLOTTED_QUANTITIES = ("f0", "zeta", "sigma_noise", "wind_mean_speed", "wind_turbulence_intensity",
                      "wave_height_significant", "wave_period_peak", "jonswap_hs", "jonswap_tp")
#: A window's diagnostics pass with R-hat at most this and bulk ESS at least ``ESS_MIN``.
RHAT_MAX, ESS_MIN = 1.01, 400.0


def _posterior(fit_dir: Path):
    """The ``posterior`` group of a fit folder's ``posterior.nc``, loaded (the other groups are not read)."""
    import xarray as xr

    with xr.open_dataset(fit_dir / "posterior.nc", group="posterior", engine="h5netcdf") as post:
        return post.load()


def window_draws(fit_dir, names, n: int = N_SERIES_DRAWS, post=None) -> dict:
    """``{name: n draws}`` from a fit folder: the posterior's chains, else the phenomenon's draws.

    ``post``: the folder's posterior group when already read (:func:`_posterior`).
    """
    import xarray as xr

    fit_dir = Path(fit_dir)
    post = _posterior(fit_dir) if post is None else post
    phen = None
    if (fit_dir / "phenomenon.nc").is_file():
        phen = xr.open_dataset(fit_dir / "phenomenon.nc", engine="h5netcdf").load()
    out = {}
    for name in names:
        if name in post:
            flat = np.asarray(post[name].values, float).ravel()
        elif phen is not None and name in phen:
            flat = np.asarray(phen[name].values, float).ravel()
        else:
            continue
        idx = np.round(np.linspace(0, flat.size - 1, n)).astype(int)
        out[name] = flat[idx]
    return out


def change_draws(fit_dir, seed: int, n: int = N_SERIES_DRAWS, post=None) -> dict:
    """``{quantity: n draws}`` the change check compares for one fit folder (see :mod:`._changes`).

    The sampled quantities of :data:`CHANGE_QUANTITIES` from ``posterior.nc``; a wind card's
    mean speed as ``sqrt(kappa) V̄`` (the common drag factor cancelled), from the parametric
    card's sampled ``V̄`` and ``kappa``, or, for the free spectrum, from the ``V(t)`` draws'
    means turned into process-mean draws with the window's batch-means spread (``seed``
    makes those reproducible).  ``post`` as in :func:`window_draws`.
    """
    import xarray as xr

    fit_dir = Path(fit_dir)
    post = _posterior(fit_dir) if post is None else post

    def pick(flat):
        return flat[np.round(np.linspace(0, flat.size - 1, n)).astype(int)]

    out = {q: pick(np.asarray(post[q].values, float).ravel()) for q in CHANGE_QUANTITIES if q in post}
    if "wind_mean_speed" in post and "kappa" in post:  # parametric gusts: V̄ is the process's, sampled with kappa
        out["wind_mean_speed"] = pick(np.ravel(post["wind_mean_speed"].values * np.sqrt(post["kappa"].values)))
    elif (fit_dir / "phenomenon.nc").is_file():
        with xr.open_dataset(fit_dir / "phenomenon.nc", engine="h5netcdf") as phen:
            if "wind_speed" in phen and "kappa" in phen:  # free spectrum: V(t) draws, kappa from its prior per draw
                v = np.asarray(phen["wind_speed"].values, float) * np.sqrt(np.asarray(phen["kappa"].values, float))[:, None]
                spread = mean_spread(v)
                out["wind_mean_speed"] = process_mean_draws(pick(v.mean(axis=1)), spread, np.random.default_rng(seed))
    return out


def diagnostics_ok(rec: dict) -> bool:
    r, e = rec.get("r_hat_max"), rec.get("ess_bulk_min")
    return r is not None and e is not None and r <= RHAT_MAX and e >= ESS_MIN


def _fmt(v) -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.8g}"


def series_csv(rows, names) -> str:
    head = ["window", "start_s", "end_s"] + [f"{q}_{s}" for q in names for s in ("q05", "q50", "q95")]
    head += ["r_hat_max", "ess_bulk_min", "n_warnings", "diagnostics_ok"]
    lines = [",".join(head)]
    for r in rows:
        p = r["parameters"]
        cells = [str(r["index"]), _fmt(r["start_s"]), _fmt(r["end_s"])]
        cells += [_fmt(p.get(q, {}).get(s)) for q in names for s in ("q05", "q50", "q95")]
        cells += [_fmt(r.get("r_hat_max")), _fmt(r.get("ess_bulk_min")), str(len(r.get("warnings", []))),
                  str(int(diagnostics_ok(r)))]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_series(out, plan, skipped, records, cfg, provenance=None) -> dict:
    """Write every file of the series from its window records; return ``series.json``'s content."""
    out = Path(out)
    ok = sorted((r for r in records if r["status"] == "ok"), key=lambda r: r["index"])
    failed = [r for r in records if r["status"] != "ok"]
    names = list(dict.fromkeys(q for r in ok for q in r["parameters"]))
    by_index = {w.index: w for w in plan}
    windows = [by_index[r["index"]] for r in ok]
    folders = [out / "windows" / str(r["index"]) for r in ok]
    posteriors = [_posterior(f) for f in folders]  # read once, for the series' draws and the change check
    draws = {}
    if ok:
        per = [window_draws(f, names, post=p) for f, p in zip(folders, posteriors)]
        draws = {q: np.stack([d[q] for d in per]) for q in names if all(q in d for d in per)}
    compared = [change_draws(f, r["fit_seed"], post=p) for f, r, p in zip(folders, ok, posteriors)]
    check = find_changes(windows, {q: np.stack([d[q] for d in compared]) for q in CHANGE_QUANTITIES
                                   if compared and all(q in d for d in compared)})
    write_text_atomic(out / "series.csv", series_csv(ok, names))
    if ok:
        _write_nc(out / "series.nc", ok, names, draws)
    series = {
        "format_version": cfg["format_version"],
        "run": cfg,
        "quantities": names,
        "windows": [{"window": r["index"], "start_s": r["start_s"], "end_s": r["end_s"], "fit_folder": f"windows/{r['index']}",
                     "fit_seed": r["fit_seed"], "r_hat_max": r.get("r_hat_max"), "ess_bulk_min": r.get("ess_bulk_min"),
                     "diagnostics_ok": diagnostics_ok(r), "warnings": r.get("warnings", [])} for r in ok],
        "skipped": [{"window": w.index, "start_s": w.start_s, "end_s": w.end_s, "invalid_fraction": w.invalid_fraction,
                     "reason": f"{w.n_invalid} of {w.n_rows} frames invalid (more than {cfg['max_invalid']:g})"} for w in skipped],
        "failed": [{"window": r["index"], "seed": r["seed"], "fit_seed": r["fit_seed"],
                    "error": r.get("error", "").strip().splitlines()[-1:]} for r in failed],
        "change_check": {k: check[k] for k in ("alpha", "n_tests", "threshold", "tests")} | {
            "rule": "each fitted window against the next disjoint one, on the process quantities (sampled parameters; "
                    "the mean wind speed as sqrt(kappa) times the process mean, realised-record statistics left out); "
                    "listed when the posterior probability of the direction exceeds 1 - alpha / (2 n_tests) "
                    "(Bonferroni over every pair and compared quantity)",
            "quantities": sorted({t["quantity"] for t in check["tests"]}, key=CHANGE_QUANTITIES.index)},
        "changes": check["changes"],
        "provenance": provenance or {},
    }
    write_json_atomic(out / "series.json", series)
    _write_page(out, series, ok, by_index)
    return series


def _write_nc(path, ok, names, draws) -> None:
    import xarray as xr

    data = {}
    for q in names:
        for s in ("q05", "q50", "q95"):
            data[f"{q}_{s}"] = (("window",), np.array([np.nan if r["parameters"][q].get(s) is None else r["parameters"][q][s]
                                                       for r in ok], float))
        if q in draws:
            data[q] = (("window", "draw"), draws[q])
    data["r_hat_max"] = (("window",), np.array([np.nan if r.get("r_hat_max") is None else r["r_hat_max"] for r in ok], float))
    data["ess_bulk_min"] = (("window",), np.array([np.nan if r.get("ess_bulk_min") is None else r["ess_bulk_min"] for r in ok], float))
    data["diagnostics_ok"] = (("window",), np.array([diagnostics_ok(r) for r in ok], np.int8))
    ds = xr.Dataset(data, coords={"window": [r["index"] for r in ok],
                                  "start_s": (("window",), [r["start_s"] for r in ok], {"units": "s"}),
                                  "end_s": (("window",), [r["end_s"] for r in ok], {"units": "s"})},
                    attrs={"draws": "evenly spaced through each window's posterior draws (chains flattened)"})
    with atomic_path(path) as tmp:
        ds.to_netcdf(str(tmp), engine="h5netcdf")


def _write_page(out: Path, series: dict, ok, by_index) -> None:
    from ..report._style import INVALID, POST, figure

    shown = [q for q in PLOTTED_QUANTITIES if q in series["quantities"]]
    changes = series["changes"]
    if ok and shown:
        fig, axes = figure(len(shown), 1, height=2.0 * len(shown) + 0.6, sharex=True, squeeze=False)
        bad = [not diagnostics_ok(r) for r in ok]
        for ax, q in zip(axes[:, 0], shown):
            for k, r in enumerate(ok):  # each window's band over the time it covers: nothing drawn between windows
                s = r["parameters"][q]
                first = k == 0
                ax.fill_between([r["start_s"], r["end_s"]], s["q05"], s["q95"], color=POST, alpha=0.25, lw=0,
                                label="90 % interval" if first else None)
                ax.plot([r["start_s"], r["end_s"]], [s["q50"]] * 2, color=POST, lw=2, label="median" if first else None)
                if bad[k]:
                    ax.plot(0.5 * (r["start_s"] + r["end_s"]), s["q50"], "x", color=INVALID, ms=9, mew=2,
                            label="failed a diagnostic" if k == bad.index(True) else None)
            for c in changes:
                if c["quantity"] == q:
                    ax.axvline(by_index[c["after_window"]].start_s, color=INVALID, ls="--", lw=1)
            ax.set_ylabel(q)
        axes[-1, 0].set_xlabel("time (s)")
        axes[0, 0].legend(loc="best")
        fig.savefig(out / "series.png")
        import matplotlib.pyplot as plt

        plt.close(fig)
    def report_link(k) -> str:
        return f"<a href='windows/{k}/report/index.html'>report</a>" if (out / "windows" / str(k) / "report" / "index.html").is_file() else ""

    rows = "".join(
        f"<tr><td><a href='windows/{w['window']}/summary.json'>{w['window']}</a></td><td>{w['start_s']:g}</td>"
        f"<td>{w['end_s']:g}</td><td>{'yes' if w['diagnostics_ok'] else '<b>no</b>'}</td><td>{len(w['warnings'])}</td>"
        f"<td>{report_link(w['window'])}</td></tr>"
        for w in series["windows"])
    change_items = "".join(f"<li>{html.escape(describe_change(c, by_index))}</li>" for c in changes) or "<li>none</li>"
    skipped = "".join(f"<li>window {s['window']} ({s['start_s']:g}–{s['end_s']:g} s): {html.escape(s['reason'])}</li>"
                      for s in series["skipped"]) or "<li>none</li>"
    failed = "".join(f"<li>window {f['window']} (seed {f['seed']}): {html.escape(' '.join(f['error']))}</li>"
                     for f in series["failed"]) or "<li>none</li>"
    cc = series["change_check"]
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>vida series</title>
<style>body{{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;color:#222}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 8px;text-align:right}}img{{max-width:100%}}</style></head><body>
<h1>Series: {html.escape(series['run']['card'])} on {html.escape(Path(series['run']['tracks']).name)}</h1>
<p>Windows of {series['run']['window_s']:g} s every {series['run']['step_s']:g} s, each fitted as <code>vida fit</code> fits its
own <code>tracks/own <code>windows/&lt;k&gt;/tracks.csv</code>lt;kown <code>windows/&lt;k&gt;/tracks.csv</code>gt;.csv</code>. Bands: central 90 % posterior intervals; crosses: windows that failed a
diagnostic (R-hat &gt; {RHAT_MAX} or bulk ESS &lt; {ESS_MIN:g}); dashed lines: changes.</p>
<img src="series.png" alt="each quantity against time">
<h2>Changes</h2><ul>{change_items}</ul>
<p>Rule: {html.escape(cc['rule'])}; alpha = {cc['alpha']}, {cc['n_tests']} tests, threshold P &gt; {cc['threshold']:.5f}.</p>
<h2>Windows</h2><table><tr><th>window</th><th>start (s)</th><th>end (s)</th><th>diagnostics ok</th><th>warnings</th><th>report</th></tr>{rows}</table>
<h2>Skipped windows</h2><ul>{skipped}</ul><h2>Failed fits</h2><ul>{failed}</ul>
</body></html>
"""
    write_text_atomic(out / "index.html", page)
