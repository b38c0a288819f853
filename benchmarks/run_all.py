"""Run the benchmarks (``make bench``) and regenerate reports/benchmarks.md.

    python benchmarks/run_all.py          # the quick ones (minutes each)
    python benchmarks/run_all.py --all    # also the long accuracy and phenomenon runs (hours)
    python benchmarks/run_all.py --list   # print the commands only

Each script writes its own reports/bench_*.md fragment with the command that
produced it; this runs them one after another (they time themselves, so they
must not share the cores) and then calls collect.py.  Calibration runs are
separate commands (``vida calibrate``); benchmarks/calibration_runs.py only
tabulates the committed reports.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUICK = [
    ["benchmarks/bench_track.py", "--frames", "300", "--patch", "61"],
    ["benchmarks/bench_fit.py", "likelihood"],
    ["benchmarks/bench_fit.py", "fit"],
    ["benchmarks/bench_fit.py", "medians", "--records", "8"],
    ["benchmarks/bench_fit.py", "scaling"],
    ["benchmarks/bench_speed.py"],
    ["benchmarks/bench_report.py", "--duration", "60", "--fps", "30", "--repeats", "3"],
    ["benchmarks/calibration_runs.py"],
]
LONG = [
    ["benchmarks/bench_fit.py", "accuracy", "--sims", "50"],
    ["benchmarks/bench_phenomena.py", "--wind-sims", "40", "--wave-sims", "0"],
    ["benchmarks/bench_synth.py", "--seeds", "3"],
    ["benchmarks/bench_calibration.py", "--card", "generic_oscillator", "--sims", "12", "--workers", "1", "2",
     "--md", "reports/bench_calibration.md"],
]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    commands = QUICK + (LONG if "--all" in argv else [])
    failed = []
    for cmd in commands:
        line = " ".join(["python", *cmd])
        print(f"$ {line}", flush=True)
        if "--list" in argv:
            continue
        if subprocess.call([sys.executable, *cmd], cwd=ROOT) != 0:
            failed.append(line)
    if "--list" not in argv:
        subprocess.check_call([sys.executable, "benchmarks/collect.py"], cwd=ROOT)
    for line in failed:
        print(f"failed: {line}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
