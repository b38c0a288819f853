"""Tabulate the committed calibration runs (reports/calibration/*/) into reports/bench_calibration_runs.md.

    python benchmarks/calibration_runs.py

Each run folder was written by ``vida calibrate`` (its command is in the folder's
``history.json``); this reads their ``summary.json`` so that the figures in
``reports/benchmarks.md`` are never copied by hand: simulations, wall time of the
invocations, CPU seconds per simulation, the 90 % coverage against its 99 %
binomial band and the lowest rank-uniformity p-value per card.
"""
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def row(folder: Path) -> str:
    s = json.loads((folder / "summary.json").read_text())
    prov = s["provenance"]
    hist = json.loads((folder / "history.json").read_text()) if (folder / "history.json").is_file() else []
    wall = sum(h.get("this_invocation", {}).get("wall_time_s", 0.0) for h in hist)
    executors = sorted({str(h["executor"]) for h in hist if h.get("executor")})
    params = s["parameters"]
    cov = {k: v["coverage"]["0.9"] for k, v in params.items()}
    band = next(iter(params.values()))["coverage_detail"]["0.9"]["accept99"]
    outside = [k for k, c in cov.items() if c is not None and not band[0] <= c <= band[1]]
    p_min_name = min(params, key=lambda k: params[k]["uniformity_p"] if params[k]["uniformity_p"] is not None else 1.0)
    n = int(round(prov["duration"] * prov["fps"]))
    return (
        f"| {prov['card']}{'' if folder.name == prov['card'] else f' (`{folder.name}`)'} | {s['n_simulations']} ({s['n_failed']} failed, {s.get('n_cap_hit', 0)} at the cap) | "
        f"N = {n} ({prov['duration']:g} s at {prov['fps']:g} fps) | {wall / 60:.1f} min ({', '.join(executors)}) | "
        f"{prov['mean_simulation_s']:.1f} s | {min(cov.values()):.3f}–{max(cov.values()):.3f} "
        f"(band [{band[0]:.3f}, {band[1]:.3f}]; outside: {', '.join(outside) or 'none'}) | "
        f"{params[p_min_name]['uniformity_p']:.3g} ({p_min_name}) |"
    )


def main():
    folders = sorted(p.parent for p in (ROOT / "reports" / "calibration").glob("*/summary.json"))
    commands = []
    for f in folders:
        hist = json.loads((f / "history.json").read_text()) if (f / "history.json").is_file() else []
        commands += [h["command"] for h in hist if h.get("command")]
    text = [
        "## Calibration runs (`vida calibrate`, committed under `reports/calibration/`)",
        "",
        "Simulation-based calibration over each card's prior. Wall time sums the invocations (a run can be",
        "continued). They were taken while other jobs shared the 2 cores, so wall and per-simulation times are",
        "pessimistic; the throughput on an idle machine is in the calibration benchmark above.",
        "",
        "| card | simulations | record | wall | mean time per simulation | 90 % coverage, all parameters | lowest uniformity p |",
        "|---|---|---|---|---|---|---|",
        *[row(f) for f in folders],
        "",
        "Commands:",
        "",
        *[f"    {c}" for c in commands],
        "",
        "Produced by: `python benchmarks/calibration_runs.py`",
    ]
    (ROOT / "reports" / "bench_calibration_runs.md").write_text("\n".join(text) + "\n")


if __name__ == "__main__":
    main()
