"""Speed at the size of real footage (issue 25): where a fit's CPU time goes, the short fit, long records.

    python benchmarks/bench_speed.py            # all four parts (about 50 minutes)
    python benchmarks/bench_speed.py boat       # the sailboat_pitch fit at the calibration's size, by parts
    python benchmarks/bench_speed.py short      # `vida fit` on the 60 s red-force record, imports included
    python benchmarks/bench_speed.py long       # generic and tree cards, N = 1,800, 18,000, 108,000, --force-draws 50
    python benchmarks/bench_speed.py long_boat  # sailboat_pitch, N = 1,800 and 18,000 (108,000 is refused), --force-draws 50

Every fit runs in its own process.  Times are CPU seconds of that process (user + system,
``resource.getrusage``): on a shared machine CPU time is what a free 2-core machine would spend
(the fit is single-threaded); the short and long parts also give the wall time, the issue's
measure, which is only meaningful on an idle machine (the report records the load).  The parts come from a second, profiled
run (cProfile): each part's share of the profiled fit times the plain run's CPU time (on a shared
machine the profile's clock is wall time, whose shares follow CPU time while the process's slice of
the cores is steady).  Writes reports/bench_speed.md (merged into reports/benchmarks.md by collect.py).
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PY = sys.executable
VIDA = str(Path(PY).with_name("vida"))

#: (label, module-qualified function) whose cumulative CPU time is reported as a part of the fit
PARTS = [
    ("mode search (find_mode)", "starts.py", "find_mode"),
    ("likelihood refinement (correlation weights, refit)", "run.py", "refine_likelihood"),
    ("warm-up (emcee)", "sampler.py", "warm_up"),
    ("sampling (emcee)", "sampler.py", "sample"),
    ("sandwich map", "sandwich.py", "apply_sandwich"),
    ("force draws", "api.py", "write_force_draws"),
    ("phenomenon draws", "api.py", "write_phenomenon"),
    ("model check (criticise_fit)", "criticism.py", "criticise_fit"),
    ("fit folder (all writing, draws included)", "api.py", "write_fit_folder"),
    ("  of the fit: log posterior evaluations", "model.py", "__call__"),
    ("  of those: the phenomenon's gain", "model.py", "log_gain"),
    ("  of those: the expected periodogram", "debiased.py", "_expected"),
    ("  of the draws: Toeplitz solves (CG + Levinson)", "force.py", "solve_covariance"),
]


def _child(tracks: str, card: str, force_draws: int, profile: bool, rest: str | None = None) -> None:
    """One fit in this process; prints a JSON line with CPU times, the parts and peak RSS."""
    t0 = time.process_time()
    from vida_bayes.fit.api import fit_tracks

    t_import = time.process_time() - t0
    out = tempfile.mkdtemp()
    parts = {}
    if profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()  # its default clock: a CPU-time clock is a Python call per event, far slower
        pr.enable()
    t1 = time.process_time()
    _, summary = fit_tracks(tracks, Path(out) / "fit", card=card, seed=0, force_draws=force_draws, rest=rest)
    t_fit = time.process_time() - t1
    if profile:
        pr.disable()
        stats = pstats.Stats(pr).stats
        for label, fname, func in PARTS:
            parts[label] = sum(v[3] for (f, _, name), v in stats.items() if f.endswith(fname) and name == func)
        total = sum(v[3] for (f, _, name), v in stats.items() if f.endswith("api.py") and name == "fit_tracks")
        parts = {k: v / total for k, v in parts.items()}  # shares of the profiled fit
    params = summary["parameters"]
    rhat = [v["r_hat"] for v in params.values() if isinstance(v, dict) and v.get("r_hat") is not None]
    ess = [v["ess_bulk"] for v in params.values() if isinstance(v, dict) and v.get("r_hat") is not None]  # sampled ones
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"import_cpu": t_import, "fit_cpu": t_fit, "process_cpu": ru.ru_utime + ru.ru_stime,
                      "peak_rss_mb": ru.ru_maxrss / 1024, "parts": parts, "n_steps": summary["sampler"]["n_steps"],
                      "max_rhat": max(rhat) if rhat else None, "min_ess_bulk": min(ess) if ess else None,
                      "intervals": {k: [v.get("q05"), v.get("q95")] for k, v in params.items() if isinstance(v, dict)}}))


def _fit(tracks, card, force_draws=200, profile=False, rest=None) -> dict:
    """One fit in a fresh process: its JSON line, and ``wall`` from process start to its exit (s)."""
    cmd = [PY, __file__, "--child", str(tracks), card, str(force_draws), "1" if profile else "0"] + ([rest] if rest else [])
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1]) | {"wall": time.perf_counter() - t0}


def _simulate(card, duration, fps, out) -> Path:
    subprocess.run([VIDA, "simulate", "--model", card, "--duration", str(duration), "--fps", str(fps), "--seed", "1",
                    "--out", str(out)], check=True, capture_output=True)
    return Path(out) / "tracks.csv"


def boat(tmp: Path) -> str:
    tracks = _simulate("sailboat_pitch", 180, 10, tmp / "boat")
    plain = _fit(tracks, "sailboat_pitch")
    prof = _fit(tracks, "sailboat_pitch", profile=True)
    rows = "\n".join(f"| {label} | {prof['parts'][label] * plain['fit_cpu']:.1f} | {100 * prof['parts'][label]:.0f} % |"
                     for label, _, _ in PARTS)
    return (
        "### The boat card at the calibration's size (sailboat_pitch, 180 s at 10 fps, N = 1,800, 200 draws)\n\n"
        f"Plain run: fit and fit folder **{plain['fit_cpu']:.1f} CPU s** (imports {plain['import_cpu']:.1f} s; "
        f"{plain['n_steps']} steps; peak RSS {plain['peak_rss_mb']:.0f} MB).  Target 10 s.  By parts (share of a "
        "profiled run times the plain run's CPU; cumulative, so the indented rows are inside the ones above):\n\n"
        "| part | CPU s | share |\n|---|---|---|\n" + rows + "\n"
    )


def short(tmp: Path) -> str:
    from vida_bayes.simulate import red_psd, simulate_oscillator
    import numpy as np

    # the record of benchmarks/bench_fit.py's red-force row (60 s at 30 fps, N = 1,800)
    r = simulate_oscillator(2 * np.pi * 0.8, 2 * 0.05 * 2 * np.pi * 0.8, red_psd(2000.0, 0.3, 5 / 3), 60, 30.0, 0.05, rng=12)
    tracks = tmp / "short.csv"
    tracks.write_text("t,x0\n" + "\n".join(f"{t:.12g},{v:.9g}" for t, v in zip(r.t, r.y)) + "\n")
    # what `vida fit` imports before it reads the record: the fit's modules and the ones it preloads
    # with the signals held (vida_bayes._interrupts.LONG_COMMAND_MODULES: ArviZ, emcee, matplotlib ...)
    imp = subprocess.run([PY, "-c", "import time; t=time.process_time(); import vida_bayes.fit.api; "
                          "from vida_bayes._interrupts import preload; preload(); print(time.process_time()-t)"],
                         capture_output=True, text=True, check=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([VIDA, "fit", str(tracks), "--out", str(tmp / "short_fit"), "--seed", "0", "--no-progress"], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    s = json.loads((tmp / "short_fit" / "summary.json").read_text())
    params = {k: v for k, v in s["parameters"].items() if isinstance(v, dict) and v.get("r_hat") is not None}
    return (
        "### The short fit (`vida fit`, 60 s red-force record of bench_fit.py, N = 1,800)\n\n"
        f"Process start to summary.json: **{cpu:.1f} CPU s** ({wall:.1f} s wall); "
        f"of it the imports `vida fit` makes (`vida_bayes.fit.api` and its preloaded ArviZ, emcee, "
        f"matplotlib, xarray) {float(imp.stdout):.2f} CPU s.  Max r_hat "
        f"{max(v['r_hat'] for v in params.values()):.3f}, min bulk ESS {min(v['ess_bulk'] for v in params.values()):.0f}, "
        f"{s['sampler']['n_steps']} steps.  Target 3 s wall.\n"
    )


#: Cards of the long-record part: (card, --rest as its [simulate] section says, quantities whose coverage is shown)
LONG_CARDS = [("generic_oscillator", None, ("f0", "zeta")),
              ("cantilever_tree", "100", ("f0", "zeta", "wind_mean_speed"))]
#: Record lengths at 30 fps (s): N = 1,800, 18,000 and 108,000
LONG_DURATIONS = (60, 600, 3600)


def _covered(fit: dict, truth: dict, names) -> str:
    out = []
    for q in names:
        lo, hi = fit["intervals"].get(q, [None, None])
        out.append(f"{q} {'yes' if lo is not None and lo <= truth[q] <= hi else 'no'}")
    return ", ".join(out)


#: The boat card's long records: its bins' correlation matrix refuses N = 108,000 (23.3 GB; fit/run.py)
LONG_BOAT = [("sailboat_pitch", None, ("f0", "zeta", "wave_height_significant"))]
LONG_BOAT_DURATIONS = (60, 600)

LONG_HEADER = ("| card | N | wall s | process CPU s | peak RSS MB | log posterior | mode | warm-up | sampling | "
               "force + phenomenon draws | model check | other writing | steps | max r_hat | min bulk ESS | covered |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
LONG_INTRO = ("Wall time from process start to its exit after `summary.json` (imports included), process CPU and peak "
              "resident memory of a plain run; the parts (CPU s) are shares of a second, profiled run times the plain "
              "run's fit CPU (the log-posterior evaluations are inside the mode search, warm-up and sampling; the "
              "writing is the fit folder without the draws and the model check).  \"covered\": the 90 % interval "
              "holds the simulation's truth.")


def _long_rows(cards, durations, tmp: Path) -> list:
    rows = []
    for card, rest, names in cards:
        for duration in durations:
            tracks = _simulate(card, duration, 30, tmp / f"{card}-{duration}")
            truth = json.loads((tracks.parent / "truth.json").read_text())["parameters"]
            plain = _fit(tracks, card, force_draws=50, rest=rest)
            r = _fit(tracks, card, force_draws=50, profile=True, rest=rest)
            p = {k: v * plain["fit_cpu"] for k, v in r["parts"].items()}
            draws = p["force draws"] + p["phenomenon draws"]
            check = p["model check (criticise_fit)"]
            rows.append(f"| {card} | {duration * 30:,} | **{plain['wall']:.1f}** | {plain['process_cpu']:.1f} | "
                        f"{plain['peak_rss_mb']:.0f} | {p['  of the fit: log posterior evaluations']:.1f} | "
                        f"{p['mode search (find_mode)']:.1f} | {p['warm-up (emcee)']:.1f} | {p['sampling (emcee)']:.1f} | "
                        f"{draws:.1f} | {check:.1f} | {p['fit folder (all writing, draws included)'] - draws - check:.1f} | "
                        f"{plain['n_steps']} | {plain['max_rhat']:.3f} | {plain['min_ess_bulk']:.0f} | "
                        f"{_covered(plain, truth, names)} |")
    return rows


def long(tmp: Path) -> str:
    rows = _long_rows(LONG_CARDS, LONG_DURATIONS, tmp)
    return (
        "### Long records (30 fps, `--force-draws 50`, one simulated record of each card and length)\n\n"
        + LONG_INTRO + "  Targets: N = 18,000 in ≤ 30 s and ≤ 2 GB for these cards, N = 108,000 in ≤ 5 min for the "
        "generic card.  The boat card's rows are in the next table.\n\n" + LONG_HEADER + "\n".join(rows) + "\n"
    )


def long_boat(tmp: Path) -> str:
    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import check_record_memory
    from vida_bayes._errors import VidaInputError

    rows = _long_rows(LONG_BOAT, LONG_BOAT_DURATIONS, tmp)
    try:
        check_record_memory(load_card(LONG_BOAT[0][0]), 3600 * 30)
        refused = "N = 108,000 is allowed on this machine but not run here."
    except VidaInputError as exc:
        refused = f"N = 108,000 is refused before the work: \"{exc}\""
    return (
        "### Long records of the boat card (30 fps, `--force-draws 50`, one simulated record of each length)\n\n"
        + LONG_INTRO + "  Target: N = 18,000 in ≤ 60 s and ≤ 2 GB.  " + refused + "\n\n" + LONG_HEADER
        + "\n".join(rows) + "\n"
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        _child(argv[1], argv[2], int(argv[3]), argv[4] == "1", argv[5] if len(argv) > 5 else None)
        return 0
    which = argv or ["boat", "short", "long", "long_boat"]
    report = ROOT / "reports" / "bench_speed.md"
    new = {}
    cmd = "python benchmarks/bench_speed.py " + " ".join(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for name in which:
            load_before = os.getloadavg()[0]
            body = {"boat": boat, "short": short, "long": long, "long_boat": long_boat}[name](Path(tmp))
            load = (load_before, os.getloadavg()[0])
            machine = (f"2-core machine shared with other jobs, 1-min load {load[0]:.1f} at the start and {load[1]:.1f} "
                       "at the end" if max(load) > 2.5 else f"2-core machine, 1-min load {max(load):.1f}")
            new[name] = body + f"\nCommand: `{cmd.strip()}` ({time.strftime('%Y-%m-%d')}, {machine}; times are CPU seconds where not marked wall).\n"
            print(body, flush=True)
    # each part's section is kept between runs (read now, not at the start), so that the parts can be rerun
    # one at a time
    sections = {}
    if report.is_file():
        for chunk in report.read_text().split("<!-- part: ")[1:]:
            name, body = chunk.split(" -->\n", 1)
            sections[name] = body.split("\n<!-- end -->")[0]
    sections.update(new)
    text = "# Speed at the size of real footage (CPU time)\n\n" + "\n".join(
        f"<!-- part: {name} -->\n{sections[name]}\n<!-- end -->" for name in ("boat", "short", "long", "long_boat") if name in sections)
    report.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
