"""Is the boats' heavy damping read too light because of the likelihood, or because the record cannot tell?

Question: is the boats' heavy damping read too light because of the likelihood, or because the record
cannot tell?

Answer (``reports/calibration/damping_ridge.md``, 2026-12-18): the record cannot tell.  The model's expected
periodogram matches the simulations (ratio 0.92-1.05 above 0.05 Hz); with the rest held at the truth the
ζ profile peaks at the truth on 22 of 24 records.  With every coordinate free the expected log-likelihood's
maximum lies along a ridge at heavy damping (ζ 0.38-0.67 against truths 0.47-0.60, and 2.1-2.5 on one truth)
for a gain of only 0.02-0.07 nats: the force knots and ω0 stand in for a lighter ζ, and the prior decides
where the posterior sits along the ridge.  At light damping the maximum stays at the truth.

    python benchmarks/investigations/damping_ridge.py [--periodograms 100] [--heavy 8] [--light 4]

For each boat card, the calibration's own truths (seed 2025, simulation indices in order; 180 s at
10 fps) are split by the damping ratio: the first ``--heavy`` with ζ ≥ 0.3 and the first ``--light``
with 0.05 ≤ ζ ≤ 0.15 as controls.  At each truth ``--periodograms`` time-domain records are simulated,
and their mean tapered periodogram Ī stands in for the record's in the (bin-weighted, debiased)
Whittle objective: that is the expected log-likelihood of one record, so its maximiser is the
likelihood's pseudo-true point.  The report gives

- Ī over the model's expected periodogram at the truth, by band (1 where the model is right);
- the pseudo-true ζ (every coordinate free, started at the truth) and how much higher the expected
  log-likelihood is there than at the truth (within the noise of Ī: about 0.1 nats);
- the profile in ζ alone, the rest held at the truth: where it peaks, and its drop 0.3 either side in ln ζ.

A pseudo-true ζ far from the truth with a gain of a few hundredths of a nat is a ridge: the record
cannot tell the two apart, and the posterior's place along the ridge is the prior's.

Writes ``reports/calibration/damping_ridge.md``.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
warnings.simplefilter("ignore")

from scipy.optimize import minimize  # noqa: E402

from vida_bayes.calibration import simulation_seeds  # noqa: E402
from vida_bayes.cards import load_card  # noqa: E402
from vida_bayes.fit.likelihood import CorrelationWeighted, DebiasedWhittle, correlation_at, tapered_power  # noqa: E402
from vida_bayes.fit.model import OscillatorModel  # noqa: E402
from vida_bayes.simulate import calibration_rest, simulate_oscillator, truth_from_prior  # noqa: E402

SEED, DURATION, FPS = 2025, 180.0, 10.0
BANDS_HZ = [(0.0, 0.05), (0.05, 0.15), (0.15, 0.4), (0.4, 1.0), (1.0, 5.1)]


def _zeta(theta):
    """Damping ratio from the sampled coordinates (ln omega0, ln gamma, ...)."""
    return float(np.exp(theta[1] - np.log(2.0) - theta[0]))


def truths(card, heavy: int, light: int, limit: int = 200):
    """``(index, kwargs, theta)`` of the calibration's truths: ``heavy`` with ζ ≥ 0.3, ``light`` with 0.05-0.15."""
    out = {"heavy": [], "light": []}
    for index in range(limit):
        sim_rng, _, _ = simulation_seeds(SEED, index)
        kwargs, theta = truth_from_prior(card, DURATION, FPS, sim_rng)
        z = _zeta(theta)
        kind = "heavy" if z >= 0.3 else "light" if 0.05 <= z <= 0.15 else None
        if kind and len(out[kind]) < (heavy if kind == "heavy" else light):
            out[kind].append((index, kwargs, theta))
        if len(out["heavy"]) >= heavy and len(out["light"]) >= light:
            break
    return out["heavy"] + out["light"]


def ridge(card, index, kwargs, theta, n_periodograms: int) -> dict:
    """The pseudo-true point and the ζ profile of the expected objective at one truth."""
    dt = 1.0 / FPS
    rng = np.random.default_rng([SEED, index, 7])
    ys = [simulate_oscillator(duration=DURATION, fps=FPS, rng=rng, **kwargs).y for _ in range(n_periodograms)]
    mean_power = np.mean([tapered_power(y) for y in ys], axis=0)
    phen = copy.copy(card.phenomenon).bind(ys[0], dt, calibration_rest(card), {})
    model = OscillatorModel(ys[0], dt, card, phenomenon=phen)
    corr = correlation_at(DebiasedWhittle(model.record), theta, model.log_gain)  # as the fit weights them, here at the truth
    lam = DebiasedWhittle(model.record).expected(theta[None], model.log_gain)[0]
    freq = model.spectrum.freq
    bands = {f"{a:g}-{b:g}": float(np.mean((mean_power / lam)[(freq >= a) & (freq < b)])) for a, b in BANDS_HZ}
    # the same weights on the mean periodogram: a record whose power is the mean of the simulations'
    averaged = dataclasses.replace(model.record, power=mean_power)
    model = model.with_likelihood(CorrelationWeighted(DebiasedWhittle(averaged), corr))

    def objective(x):
        return -float(model.log_likelihood(np.atleast_2d(x))[0])

    res = minimize(objective, theta, method="Nelder-Mead", options={"maxiter": 20000, "maxfev": 20000, "xatol": 1e-5, "fatol": 1e-6})
    res = minimize(objective, res.x, method="L-BFGS-B")
    grid = np.log(_zeta(theta)) + np.linspace(-0.6, 0.6, 25)
    profile = []
    for log_zeta in grid:
        x = theta.copy()
        x[1] = log_zeta + np.log(2.0) + x[0]
        profile.append(-objective(x))
    profile = np.array(profile)
    return {"index": index, "zeta": _zeta(theta), "omega0": float(np.exp(theta[0])), "bands": bands,
            "pseudo_zeta": _zeta(res.x), "pseudo_omega0": float(np.exp(res.x[0])), "gain": objective(theta) - float(res.fun),
            "profile_peak": float(np.exp(grid[int(np.argmax(profile))])),
            "drop": (float(profile[12] - profile[6]), float(profile[12] - profile[18]))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periodograms", type=int, default=100)
    ap.add_argument("--heavy", type=int, default=8)
    ap.add_argument("--light", type=int, default=4)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    lines = []
    for name in ("sailboat_roll", "sailboat_pitch"):
        card = load_card(name)
        lines += [f"\n### {name}\n",
                  "| simulation | ζ (truth) | ω0 (rad/s) | Ī / E I by band (Hz) | pseudo-true ζ | its ω0 | gain (nats) | ζ profile's peak | drop at ln ζ −0.3 / +0.3 (nats) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for index, kwargs, theta in truths(card, args.heavy, args.light):
            r = ridge(card, index, kwargs, theta, args.periodograms)
            bands = ", ".join(f"{k}: {v:.2f}" for k, v in r["bands"].items())
            lines.append(f"| {r['index']} | {r['zeta']:.3f} | {r['omega0']:.2f} | {bands} | {r['pseudo_zeta']:.3g} | "
                         f"{r['pseudo_omega0']:.3g} | {r['gain']:.2f} | {r['profile_peak']:.3f} | {r['drop'][0]:.2f} / {r['drop'][1]:.2f} |")
            print(lines[-1], flush=True)
    cmd = "python benchmarks/investigations/damping_ridge.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = ("# The boats' damping: the expected log-likelihood at heavy and light damping\n\n"
            f"{args.periodograms} time-domain records per truth (seed {SEED}, {DURATION:g} s at {FPS:g} fps); the mean "
            "periodogram in the bin-weighted debiased Whittle objective (weights at the truth). See the script's docstring.\n"
            + "\n".join(lines)
            + f"\n\nCommand: `{cmd.strip()}` ({time.strftime('%Y-%m-%d')}, 2-core machine, {time.perf_counter() - t0:.0f} s)\n")
    out = ROOT / "reports" / "calibration" / "damping_ridge.md"
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(out)


if __name__ == "__main__":
    main()
