"""Are the windows of a long record as well calibrated as the cards' 60 s calibration runs?

**Question.** ``vida series``' change check assumes calibrated window posteriors.  On constant-wind
tree records (``bench_series.py --parts false_alarm`` at 30 fps) one of 20 series listed a ζ change
with ``1 − P ≈ 1e-5``, far out in a tail that calibrated posteriors reach once in 50,000 tests.  The
cards are calibrated on 60 s records (N = 1,800); a 10-minute window at 30 fps has N = 18,000, where
the posterior is √10 narrower and a small mismatch between the simulator and the model, invisible at
1,800, can show.  Do the 90 % intervals of f0, ζ and the noise cover the truth at N = 18,000?

**Answer: not quite.**  ζ and f0 are calibrated at N = 1,800 and their posteriors are 15–20 %
too narrow at N = 18,000 on the tree's wind chain; the noise level is read slightly low on both cards,
a bias that grows with N.  Runs of this script (records of 1 h at 30 fps with constant truth, each
window fitted as ``vida series`` fits it; ``z = (median − truth) / sd`` of the window's posterior,
sd 1 and mean 0 for calibrated posteriors; the binomial sd of a 90 % coverage is 0.05 at 36 windows
and 0.03 at 120):

| arm | windows | f0: coverage, sd z, mean z | ζ | σ_noise |
|---|---|---|---|---|
| ``tree600`` (``cantilever_tree``, 6 m/s, 10-min windows, N = 18,000; 6 records) | 36 | 0.78, 1.18, +0.07 | 0.83, 1.17, +0.19 | 0.78, 1.05, −0.78 |
| ``tree60`` (the same card and wind, 60 s windows, N = 1,800; 2 of those records) | 120 | 0.86, 1.06, +0.12 | 0.90, 1.00, +0.00 | 0.86, 0.98, −0.39 |
| ``generic600`` (``generic_oscillator``, its own Gaussian force, N = 18,000; 6 records) | 36 | 0.83, 0.87, −0.39 | 0.89, 1.11, +0.08 | 0.75, 0.85, −0.85 |
| ``generic600flat`` (the same truth, its red force spectrum held flat above the frame Nyquist frequency) | 36 | 0.92, 0.96, −0.25 | 0.83, 0.87, −0.74 | 0.83, 0.68, −0.65 |

* The overdispersion of f0 and ζ at N = 18,000 is the tree's (sd of z 1.17–1.18, against 0.87–1.11
  on the generic card's Gaussian force): the wind force ``kappa V(t)²`` is not Gaussian, and its
  periodogram ordinates are more variable and more correlated than the Whittle likelihood assumes, an
  error that does not shrink with N while the posterior does.  This is a hypothesis the runs are
  consistent with, not a demonstration.  It gives the change check a heavier tail than it assumes:
  with both windows' posteriors 1.18 × too narrow, the threshold of an hour's series (3.0 sd, 20
  tests) is 2.5 true sd, so a test fires about 4 times as often as the threshold allows.
* The noise is read low on both cards (mean z −0.39 at N = 1,800, −0.78 and −0.85 at 18,000): a
  mismatch between the simulator and the likelihood common to both, small in absolute terms (about
  half a per cent of σ_noise) but most of a posterior sd at long N.  Where it comes from is not found.  The
  likelihood's alias terms hold the force spectrum at its Nyquist value above the frame Nyquist
  frequency, while the card's red spectrum falls there; simulating a force that is flat above Nyquist
  (``generic600flat``) leaves the noise bias (mean z −0.65; its standard error is about 0.11) and moves
  ζ low instead (−0.74), so that mismatch is not the cause, or not the only one.
* The cards' calibration runs are at N = 1,800, where both effects are under the runs' resolution.

Run (from the repository root; each arm about 5 minutes on 2 cores)::

    .venv/bin/python benchmarks/investigations/long_window_coverage.py tree600|tree60|generic600|generic600flat [--records 6]

(the ``tree60`` row used ``--records 2``)
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))
import bench_series as B  # noqa: E402
from vida_bayes.series import run_series  # noqa: E402

#: arm: (card file, window s, --rest, mean wind for the tree or None)
ARMS = {"tree600": (B.CARD, 600, B.REST, 6.0), "tree60": (B.CARD, 60, B.REST, 6.0),
        "generic600": (ROOT / "models" / "generic_oscillator.toml", 600, None, None)}
QUANTITIES = ("f0", "zeta", "sigma_noise")


def flat_above_nyquist_record(tmp: Path, seed: int, fps: float = 30.0, duration: float = 3600.0):
    """The generic card's ``[simulate]`` truth with its red force spectrum held at its frame-Nyquist value
    above the frame Nyquist frequency (what the likelihood's alias terms assume); ``(tracks, truth)``."""
    from vida_bayes.cards import load_card
    from vida_bayes.simulate import red_psd, simulate_oscillator
    from vida_bayes.tracks_io import format_table

    sim = load_card(str(ARMS["generic600"][0])).simulate
    red = red_psd(sim["force_psd"]["level"], sim["force_psd"]["corner_hz"], sim["force_psd"]["slope"])
    omega0, zeta = sim["omega0"], sim["zeta"]
    r = simulate_oscillator(omega0, 2 * zeta * omega0, lambda f: red(np.minimum(f, fps / 2)), duration, fps,
                            sim["sigma_noise"], oversample=int(sim["oversample"]), rng=seed)
    tracks = tmp / f"flat-{seed}.csv"
    tracks.write_text(format_table({"t": r.t, "x0": r.y}))
    return tracks, r.params


def run_arm(arm: str, n_records: int, tmp: Path) -> list[dict]:
    if arm == "generic600flat":
        return _run_records(arm, n_records, tmp, ARMS["generic600"][0], 600, None,
                            lambda seed: flat_above_nyquist_record(tmp, seed))
    card, window, rest, wind = ARMS[arm]
    if wind is not None:
        card = B._card_with(tmp, "wind", mean_speed=wind)

    def record(seed):
        tracks = B.two_halves(tmp, card, card, 3600, 30, seed)
        return tracks, json.loads((tmp / f"{card.stem}-{2 * seed}" / "truth.json").read_text())["parameters"]

    return _run_records(arm, n_records, tmp, card, window, rest, record)


def _run_records(arm, n_records, tmp, card, window, rest, record) -> list[dict]:
    rows = []
    for k in range(n_records):
        seed = 300 + k  # the records of the tree arms are the same simulations
        tracks, truth = record(seed)
        out = tmp / f"{arm}-{seed}"
        s = run_series(tracks, out, card=str(card), window=window, seed=0,
                       fit_options={"rest": rest} if rest else {}, jobs=2)
        for w in s["windows"]:
            p = json.loads((out / w["fit_folder"] / "summary.json").read_text())["parameters"]
            rows.append({"record": seed, "window": w["window"], **{q: (p[q]["q05"], p[q]["q50"], p[q]["q95"], p[q]["sd"],
                                                                         truth[q]) for q in QUANTITIES}})
    return rows


def summarise(rows) -> str:
    lines = ["| quantity | windows | 90 % coverage | sd of z | mean of z |", "|---|---|---|---|---|"]
    for q in QUANTITIES:
        lo, med, hi, sd, t = (np.array([r[q][i] for r in rows]) for i in range(5))
        z = (med - t) / sd
        lines.append(f"| {q} | {len(rows)} | {np.mean((lo <= t) & (t <= hi)):.3f} | {z.std():.2f} | {z.mean():+.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("arm", choices=sorted(ARMS) + ["generic600flat"])
    ap.add_argument("--records", type=int, default=6)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        rows = run_arm(a.arm, a.records, Path(d))
    print(f"{a.arm}: {a.records} records of 1 h at 30 fps\n\n{summarise(rows)}")


if __name__ == "__main__":
    main()
