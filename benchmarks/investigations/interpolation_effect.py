"""How much the simulator's interpolation compensation changes each card's simulated spectrum.

Question: how far does a calibration run made before the simulator's interpolation compensation
(commit 4ec1fa4) stand from one made after it?

Answer (``reports/calibration/interpolation_effect.md``, 2026-12-18): for the boats, 0.006-0.007 % of the
expected periodogram on average and at most 0.4 % in any bin over 200 prior draws; for the generic card and
the trees 0.3-0.4 % on average and at most 2.5 % (the von Kármán tree 0.08 %).  The boats' earlier runs stand.

    python benchmarks/investigations/interpolation_effect.py

Before commit 4ec1fa4 the integrator's linear interpolation of the fine-grid force multiplied the force's power
by ``sinc⁴(f h)`` (``h`` = frame period / oversample).  For 200 prior draws of each card (its calibration's
record length and frame rate) this is the change of the expected periodogram, ``force part × (1 − sinc⁴) / λ``:
its largest value over the bins (median and 90th percentile over the draws, and the largest) and its mean over
bins and draws.  It says how far each card's calibration run made before the compensation stands from one made
after it.  Output: ``reports/calibration/interpolation_effect.md``.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
CARDS = (("generic_oscillator", 60.0, 30.0), ("cantilever_tree", 60.0, 30.0), ("cantilever_tree_vonkarman", 60.0, 30.0),
         ("sailboat_pitch", 180.0, 10.0), ("sailboat_roll", 180.0, 10.0))


def main() -> None:
    warnings.simplefilter("ignore")
    from vida_bayes.cards import load_card
    from vida_bayes.simulate import prior_model

    t0 = time.perf_counter()
    lines = ["<!-- produced by: python benchmarks/investigations/interpolation_effect.py -->",
             "## The interpolation compensation's effect on each card's expected periodogram",
             "",
             "200 prior draws per card; effect = force part × (1 − sinc⁴(f h)) / λ per bin (see the script's docstring).",
             "",
             "| card | record | largest over the bins: median draw | 90th percentile | largest | mean over bins and draws |",
             "|---|---|---|---|---|---|"]
    for name, duration, fps in CARDS:
        card = load_card(name)
        model = prior_model(card, int(round(duration * fps)), 1.0 / fps)
        theta = model.sample_prior(np.random.default_rng(3), 200)
        lam, force = model.expected_power(theta)
        h = 1.0 / (fps * int(card.simulate.get("oversample", 8)))
        effect = force * (1.0 - np.sinc(model.spectrum.freq * h) ** 4) / lam
        top = effect.max(axis=1)
        lines.append(f"| {name} | {duration:g} s at {fps:g} fps | {np.median(top):.2%} | {np.quantile(top, 0.9):.2%} | "
                     f"{top.max():.2%} | {effect.mean():.3%} |")
    lines += ["", f"Command: `python benchmarks/investigations/interpolation_effect.py` ({time.perf_counter() - t0:.0f} s, {time.strftime('%Y-%m-%d')})", ""]
    out = ROOT / "reports" / "calibration" / "interpolation_effect.md"
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(out)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
