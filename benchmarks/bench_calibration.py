"""Throughput of ``vida calibrate`` on a Dask LocalCluster: simulations per minute with 1 vs 2 workers.

Each configuration runs the same batch (same seeds, so the same work) into a
fresh folder, on a ``LocalCluster(n_workers=W, threads_per_worker=1,
processes=True)`` started before the clock; the wall time covers submitting,
fitting and writing the records (the report, written afterwards, is timed apart).  The records of the two
configurations are also compared (they must be identical).

Usage::

    .venv/bin/python benchmarks/bench_calibration.py [--sims 8] [--card small|generic_oscillator]
        [--workers 1 2] [--json OUT.json]

``--card small`` (default) is the reduced card of ``tests/test_calibration.py``
(N = 600 samples at 10 fps, 3 knots, short sampler); ``generic_oscillator`` is the
shipped card at N = 1800 (60 s at 30 fps), about 10-40 s per simulation.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def _small_card(folder: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_calibration import SMALL_CARD

    p = folder / "small.toml"
    p.write_text(SMALL_CARD)
    return p


def _ranks(out: Path) -> dict:
    """Each simulation's ranks, from the run's records file (``records.jsonl.gz``)."""
    from vida_bayes.batch import read_records

    return {r["index"]: {k: v["rank"] for k, v in r.get("parameters", {}).items()} for r in read_records(out)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sims", type=int, default=8)
    ap.add_argument("--card", default="small")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--json", default=None)
    ap.add_argument("--md", default=None, help="write the table as a Markdown fragment (e.g. reports/bench_calibration.md)")
    args = ap.parse_args(argv)

    from dask.distributed import LocalCluster

    from vida_bayes.calibration import run_calibration

    tmp = Path(tempfile.mkdtemp(prefix="bench_cal."))
    if args.card == "small":
        card, duration, fps = _small_card(tmp), 60.0, 10.0
    else:
        card, duration, fps = args.card, 60.0, 30.0
    results, ranks = [], {}
    for w in args.workers:
        out = tmp / f"w{w}"
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            t0 = time.perf_counter()
            s = run_calibration(card, args.sims, out, seed=args.seed, duration=duration, fps=fps,
                                dask=cluster.scheduler_address, progress=False, report=False)
            wall = time.perf_counter() - t0
        from vida_bayes.calibration import write_report
        from vida_bayes.calibration import run_config
        from vida_bayes.cards import load_card

        c = load_card(card)
        t1 = time.perf_counter()
        s = write_report(out, c, run_config(c, args.seed, duration, fps), args.sims, {"command": "bench"})
        report_s = time.perf_counter() - t1
        ranks[w] = _ranks(out)
        row = {"workers": w, "sims": args.sims, "wall_s": wall, "sims_per_min": 60.0 * args.sims / wall,
               "mean_sim_s": s["provenance"]["mean_simulation_s"], "n_failed": s["n_failed"], "report_s": report_s}
        results.append(row)
        print(f"{w} worker(s): {args.sims} sims in {wall:.1f} s = {row['sims_per_min']:.2f} sims/min "
              f"(mean {row['mean_sim_s']:.1f} s per simulation; report afterwards {report_s:.1f} s)", flush=True)
    base = results[0]["sims_per_min"]
    for r in results:
        r["speedup_vs_first"] = r["sims_per_min"] / base
    same = all(ranks[w] == ranks[args.workers[0]] for w in args.workers)
    load = os.getloadavg()
    print(f"speed-up {args.workers[-1]} vs {args.workers[0]} worker(s): {results[-1]['speedup_vs_first']:.2f}x; "
          f"identical ranks: {same}; load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; cores: {os.cpu_count()}")
    if args.md:
        import numpy as np
        import scipy

        import vida_bayes

        rec = f"the reduced test card (N = 600 at 10 fps)" if args.card == "small" else f"card {args.card} (N = {int(duration * fps)}: {duration:g} s at {fps:g} fps)"
        rows = "\n".join(f"| {r['workers']} | {r['wall_s']:.1f} | {r['sims_per_min']:.2f} | {r['mean_sim_s']:.1f} | {r['report_s']:.1f} |" for r in results)
        Path(args.md).write_text(
            "## Calibration: throughput and speed-up on a Dask LocalCluster\n\n"
            f"Script: `benchmarks/bench_calibration.py`. {args.sims} simulations of {rec}, run seed {args.seed}, on a fresh "
            "`dask.distributed.LocalCluster(n_workers=W, threads_per_worker=1, processes=True)` per configuration, started "
            "before the clock; the report is written afterwards and timed apart.\n\n"
            "| workers | wall (s) | sims/min | mean time per simulation (s) | report afterwards (s) |\n|---|---|---|---|---|\n"
            f"{rows}\n\n"
            f"**Speed-up {args.workers[-1]} vs {args.workers[0]} worker(s): {results[-1]['speedup_vs_first']:.2f}×**; identical ranks in "
            f"every configuration: {same} (seeds are per simulation). Load average after the run: {load[0]:.2f} "
            f"on {os.cpu_count()} cores; at {results[-1]['sims_per_min']:.1f} sims/min, 200 simulations take "
            f"{200 / results[-1]['sims_per_min']:.1f} min.\n\n"
            f"Command: `python benchmarks/bench_calibration.py {' '.join(argv if argv is not None else sys.argv[1:])}` "
            f"(vida_bayes {vida_bayes.__version__}, numpy {np.__version__}, scipy {scipy.__version__})\n"
        )
    if args.json:
        Path(args.json).write_text(json.dumps({"card": str(args.card), "results": results, "identical_ranks": same,
                                               "loadavg": load, "cpu_count": os.cpu_count()}, indent=2) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
