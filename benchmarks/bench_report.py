"""Benchmark of `vida report`: time to write a report against the time of the `vida fit` behind it.

Run:  python benchmarks/bench_report.py [--duration 60] [--fps 30] [--repeats 3] [--out reports/bench_report.md]

1. `vida simulate` (generic_oscillator, default 60 s at 30 fps: N = 1800).
2. `vida fit` of that record (default card and sampler), timed as a subprocess.
3. `vida report` of the fit folder, timed as a subprocess (best and median of
   ``--repeats``), in the same run, so the ratio report/fit does not depend on
   the machine; plus an in-process breakdown per section.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
VIDA = [sys.executable, "-m", "vida_bayes.cli"]


def timed(argv) -> float:
    t0 = time.perf_counter()
    subprocess.run(VIDA + argv, check=True, capture_output=True, text=True, cwd=ROOT)
    return time.perf_counter() - t0


def breakdown(fit_dir: Path, tmp: Path) -> list:
    """Seconds per section builder, in process (imports already paid)."""
    import warnings

    from vida_bayes.report import sections as SEC
    from vida_bayes.report import load_context

    t0 = time.perf_counter()
    ctx = load_context(fit_dir, tmp / "figs")
    out = [("load fit folder + input", time.perf_counter() - t0)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for b in SEC.BUILDERS:
            t0 = time.perf_counter()
            b(ctx)
            out.append((b.__name__, time.perf_counter() - t0))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "reports" / "bench_report.md"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sim, fit = tmp / "sim", tmp / "fit"
        subprocess.run(VIDA + ["simulate", "--duration", str(args.duration), "--fps", str(args.fps), "--out", str(sim)],
                       check=True, capture_output=True, cwd=ROOT)
        n = sum(1 for _ in open(sim / "tracks.csv")) - 1
        t_fit = timed(["fit", str(sim / "tracks.csv"), "--no-progress", "--out", str(fit)])
        t_rep = [timed(["report", str(fit), "--out", str(tmp / f"rep{i}")]) for i in range(args.repeats)]
        t_paper_fit = timed(["fit", str(sim / "tracks.csv"), "--method", "paper", "--out", str(tmp / "fitpaper")])
        t_paper_rep = timed(["report", str(tmp / "fitpaper"), "--out", str(tmp / "reppaper")])
        parts = breakdown(fit, tmp)
        size = sum(f.stat().st_size for f in (tmp / "rep0").rglob("*") if f.is_file())
        n_png = len(list((tmp / "rep0" / "figures").glob("*.png")))
    best, med = min(t_rep), statistics.median(t_rep)
    cmd = f".venv/bin/python benchmarks/bench_report.py --duration {args.duration:g} --fps {args.fps:g} --repeats {args.repeats}"
    lines = [
        "# Benchmark: `vida report`",
        "",
        f"Command (from the repository root): `{cmd}`  ",
        f"Machine: {platform.machine()}, CPython {platform.python_version()}, {os.cpu_count()} cores "
        f"(shared with other jobs: timings are wall clock).",
        "",
        f"Simulated generic_oscillator record, N = {n} samples; default card and sampler; "
        f"report bands from 200 posterior draws; {n_png} PNG figures, {size / 1e6:.1f} MB in all.",
        "",
        "| step (subprocess, imports included) | wall time (s) |",
        "|---|---|",
        f"| `vida fit` (bayes) | {t_fit:.1f} |",
        f"| `vida report` of it, best of {args.repeats} | {best:.1f} |",
        f"| `vida report` of it, median of {args.repeats} | {med:.1f} |",
        f"| `vida fit --method paper` | {t_paper_fit:.1f} |",
        f"| `vida report` of the paper fit | {t_paper_rep:.1f} |",
        "",
        f"Ratio report / fit (same run): **{med / t_fit:.2f}** (median), {best / t_fit:.2f} (best).",
        "",
        "In-process breakdown (one run, after imports):",
        "",
        "| part | s |",
        "|---|---|",
        *[f"| {name} | {sec:.2f} |" for name, sec in parts],
        "",
    ]
    Path(args.out).write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
