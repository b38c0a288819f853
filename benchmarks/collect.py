"""Gather the benchmark write-ups (reports/bench_*.md) into reports/benchmarks.md.

    python benchmarks/collect.py

Each bench_*.md is written by its own script (its command is inside it); this
only concatenates them in pipeline order, so the figures are never copied by hand.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["track", "track_long", "fit_likelihood", "fit_boat", "fit_fit", "fit_medians", "fit_scaling", "speed", "fit_accuracy", "phenomena_wind", "phenomena_wind_prior",
         "phenomena_waves", "phenomena_waves_prior", "phenomena_cdip", "report", "synth",
         "calibration", "calibration_runs", "series", "demo"]
TITLES = {
    "fit_likelihood": "Fit: likelihood cost against celerite2",
    "fit_boat": "Fit: the boat cards' likelihood against the wave gain's plain formulas",
    "fit_fit": "Fit: wall time and effective samples per second against celerite2 + emcee",
    "fit_medians": "Fit: posterior medians against celerite2 + emcee, several white-force records",
    "fit_scaling": "Fit: cost against record length",
    "fit_accuracy": "Fit: accuracy against the paper's estimator",
    "phenomena_wind": "Phenomena: wind from simulated trees",
    "phenomena_wind_prior": "Phenomena: wind from simulated trees, wind scale from its prior",
    "phenomena_waves": "Phenomena: waves from simulated boats",
    "phenomena_waves_prior": "Phenomena: waves from simulated boats, hull and sea state from their priors",
    "phenomena_cdip": "Phenomena: real waves (CDIP 067) through a simulated ship",
    "synth": "Synthesis",
}
HEADER = """# Benchmarks

Measured on this project's 2-core machine. Each section comes from the script and
command it names; most were taken while other jobs shared both cores, so wall
times are pessimistic and ratios (taken within one run) are the figures to trust.
Regenerate this page with `python benchmarks/collect.py`.
"""


def main():
    parts = [HEADER]
    for name in ORDER:
        f = ROOT / "reports" / f"bench_{name}.md"
        if f.is_file():
            lines = [ln for ln in f.read_text().strip().splitlines() if not ln.startswith("<!--")]
            lines = ["#" + ln if ln.startswith("#") else ln for ln in lines]  # demote every heading
            if not lines or not lines[0].startswith("## "):
                lines = [f"## {TITLES.get(name, name)}", ""] + lines
            parts.append("\n".join(lines))
    (ROOT / "reports" / "benchmarks.md").write_text("\n\n".join(parts) + "\n")


if __name__ == "__main__":
    main()
