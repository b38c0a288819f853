"""How much of a calibration run's σ_noise rank statistics the simulated noise itself decides.

Question: is σ_noise's non-uniform rank in the generic card's seed-2025 calibration (mean PIT 0.544,
KS p = 0.006) the fit's fault, or the simulated noise's?

Answer (``reports/calibration/noise_realisation.md``, 2026-12-18): the simulated noise's.  On the 239
records where the noise is well identified, the floor's realised noise power was 2.6 null sd low and the
PIT it predicts, 0.555, is what was observed, 0.557 (residual +0.002 ± 0.009, Spearman 0.90); seed 2026:
predicted 0.531, observed 0.529.  Over eight seeds (no fits) the realised statistic averages -0.0019
against -0.0018 for fresh noise: the simulator's noise is not low in general.

    python benchmarks/investigations/noise_realisation.py reports/calibration/generic_oscillator_seed2025 [more run folders]

Where the tracking noise is well identified, the posterior of σ_noise is set by the noise power in the
floor bins (those where the noise is more than half of the expected periodogram at the truth), and its
randomised PIT follows from that power alone: ``Φ(-½ ln r / s)``, with ``r`` the floor bins' noise
periodogram over its expectation and ``s`` the record's posterior sd of ln σ_noise (from its 90 %
interval).  For each record of a committed run this rebuilds the simulation (the run's seeds; the noise
``y - x`` exactly as the fit saw it), computes ``r``, and compares

* the run's mean ln r with its null distribution: 40 sets of fresh Gaussian noise of the same σ on the
  same floor bins (a fluctuation of the draws shows as a z-score, a biased simulator or kernel as a
  shift of every set);
* the observed mean PIT with the one predicted from the realised noise (a residual means the posterior
  does not follow the data) and with the prediction under fresh noise (what an average seed gives).

``--seeds A B ...`` adds the realised statistic for whole runs that were never fitted (400 simulations of the
generic card per seed, every record with a floor of ≥ 20 bins) beside one set of fresh noise: whether the
simulator's noise is low at every seed or at some.

Records with a floor of fewer than 20 bins or a posterior sd of ln σ_noise of 0.05 or more are left out
(there the force's share of the floor, not the noise, sets the posterior).  Output:
``reports/calibration/noise_realisation.md``.
"""
from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "calibration" / "noise_realisation.md"
NULL_SETS = 40
MIN_FLOOR_BINS = 20
MAX_SD = 0.05


def analyse(folder: Path) -> dict:
    """The realised floor noise and σ_noise's PIT for every usable record of one run folder."""
    from scipy import stats

    from vida_bayes.calibration import read_records, simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.likelihood import tapered_power
    from vida_bayes.fit.likelihood import DebiasedWhittle
    from vida_bayes.fit.model import OscillatorModel
    from vida_bayes.fit.run import AUTO_DEBIAS_DECAYS
    from vida_bayes.simulate import simulate_oscillator, truth_from_prior

    run = json.loads((folder / "run.json").read_text())
    card = load_card(run["card"])
    seed, duration, fps = run["seed"], run["duration"], run["fps"]
    n = int(round(duration * fps))
    real, null, pit, pred_real, pred_null = [], [], [], [], []
    records = read_records(folder)
    for rec in records:
        if rec["status"] != "ok":
            continue
        i = rec["index"]
        sim_rng, _, _ = simulation_seeds(seed, i)
        kwargs, theta = truth_from_prior(card, duration, fps, sim_rng)
        sim = simulate_oscillator(duration=duration, fps=fps, rng=sim_rng, **kwargs)
        model = OscillatorModel(sim.y, 1.0 / fps, card)
        if np.exp(theta[1]) * duration / 2 < AUTO_DEBIAS_DECAYS:
            model = model.with_likelihood(DebiasedWhittle(model.record))
        lam, force = (np.asarray(a)[0] for a in model.expected_power(theta[None]))
        floor = force < 0.5 * lam
        p = rec["parameters"]["sigma_noise"]
        sd = np.log(p["q95"] / p["q05"]) / (2 * stats.norm.ppf(0.95))
        if floor.sum() < MIN_FLOOR_BINS or sd >= MAX_SD:
            continue
        expected = (lam - force)[floor]
        log_r = np.log(np.mean(tapered_power(sim.y - sim.x)[floor] / expected))
        g = np.random.default_rng([77, seed, i])
        sigma = kwargs["sigma_noise"]
        log_r_null = np.array([np.log(np.mean(tapered_power(sigma * g.standard_normal(n))[floor] / expected))
                               for _ in range(NULL_SETS)])
        real.append(log_r)
        null.append(log_r_null)
        pit.append(p["pit"])
        pred_real.append(stats.norm.cdf(-0.5 * log_r / sd))
        pred_null.append(float(np.mean(stats.norm.cdf(-0.5 * log_r_null / sd))))
    real, null, pit, pred_real = map(np.asarray, (real, null, pit, pred_real))
    set_means = null.mean(axis=0)
    resid = pit - pred_real
    all_pit = [r["parameters"]["sigma_noise"]["pit"] for r in records if r["status"] == "ok"]
    return {
        "folder": folder.relative_to(ROOT).as_posix() if folder.is_relative_to(ROOT) else str(folder),
        "seed": seed, "n_records": len(files), "n_used": len(real),
        "mean_log_r": float(real.mean()), "null_mean": float(set_means.mean()), "null_sd": float(set_means.std(ddof=1)),
        "z": float((real.mean() - set_means.mean()) / set_means.std(ddof=1)),
        "pit_observed": float(pit.mean()), "pit_se": float(0.2887 / np.sqrt(len(pit))),
        "pit_predicted": float(pred_real.mean()), "pit_predicted_null": float(np.mean(pred_null)),
        "residual": float(resid.mean()), "residual_se": float(resid.std(ddof=1) / np.sqrt(len(resid))),
        "spearman": float(stats.spearmanr(pit, pred_real)[0]),
        "pit_all": float(np.mean(all_pit)), "ks_all": float(stats.kstest(all_pit, "uniform").pvalue),
    }


def seed_statistic(seed: int, n_sims: int = 400, card_name: str = "generic_oscillator", duration: float = 60.0,
                   fps: float = 30.0) -> tuple:
    """``(mean ln r realised, its se, mean ln r of one fresh noise set, records)`` for a run never fitted."""
    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.likelihood import tapered_power
    from vida_bayes.fit.likelihood import DebiasedWhittle
    from vida_bayes.fit.model import OscillatorModel
    from vida_bayes.fit.run import AUTO_DEBIAS_DECAYS
    from vida_bayes.simulate import simulate_oscillator, truth_from_prior

    card = load_card(card_name)
    n = int(round(duration * fps))
    real, fresh = [], []
    for i in range(n_sims):
        sim_rng, _, _ = simulation_seeds(seed, i)
        kwargs, theta = truth_from_prior(card, duration, fps, sim_rng)
        sim = simulate_oscillator(duration=duration, fps=fps, rng=sim_rng, **kwargs)
        model = OscillatorModel(sim.y, 1.0 / fps, card)
        if np.exp(theta[1]) * duration / 2 < AUTO_DEBIAS_DECAYS:
            model = model.with_likelihood(DebiasedWhittle(model.record))
        lam, force = (np.asarray(a)[0] for a in model.expected_power(theta[None]))
        floor = force < 0.5 * lam
        if floor.sum() < MIN_FLOOR_BINS:
            continue
        expected = (lam - force)[floor]
        real.append(np.log(np.mean(tapered_power(sim.y - sim.x)[floor] / expected)))
        noise = kwargs["sigma_noise"] * np.random.default_rng([5, seed, i]).standard_normal(n)
        fresh.append(np.log(np.mean(tapered_power(noise)[floor] / expected)))
    real = np.asarray(real)
    return float(real.mean()), float(real.std(ddof=1) / np.sqrt(len(real))), float(np.mean(fresh)), len(real)


def main(argv=None) -> None:
    warnings.simplefilter("ignore")
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", help="calibration run folders (vida calibrate --out)")
    ap.add_argument("--seeds", type=int, nargs="*", default=[], help="also the realised statistic of these seeds' runs (no fits)")
    args = ap.parse_args(argv)
    folders = [Path(a).resolve() for a in args.folders]
    t0 = time.perf_counter()
    rows = [analyse(f) for f in folders]
    lines = [
        f"<!-- produced by: python benchmarks/investigations/noise_realisation.py {' '.join(r['folder'] for r in rows)} -->",
        "## σ_noise's ranks against the realised tracking noise",
        "",
        "Per run: records with a noise floor of ≥ 20 bins and a posterior sd of ln σ_noise < 0.05 (the noise well",
        "identified). r = the floor bins' noise periodogram over its expectation at the truth; the null is 40 sets",
        "of fresh Gaussian noise on the same bins. Predicted PIT = Φ(−½ ln r / s), s the record's posterior sd of",
        "ln σ_noise. See the script's docstring.",
        "",
        "| run | records used | mean ln r (realised) | null mean ± sd | z | mean PIT observed | predicted from the realised noise | predicted under fresh noise | observed − predicted | Spearman | all records: mean PIT, KS p |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['folder']}` (seed {r['seed']}) | {r['n_used']} of {r['n_records']} | {r['mean_log_r']:+.5f} | "
            f"{r['null_mean']:+.5f} ± {r['null_sd']:.5f} | {r['z']:+.2f} | {r['pit_observed']:.3f} ± {r['pit_se']:.3f} | "
            f"{r['pit_predicted']:.3f} | {r['pit_predicted_null']:.3f} | {r['residual']:+.3f} ± {r['residual_se']:.3f} | "
            f"{r['spearman']:.2f} | {r['pit_all']:.3f}, {r['ks_all']:.3g} |"
        )
    if args.seeds:
        lines += ["", "The realised statistic over whole runs, no fits (400 simulations per seed, every record with a floor of",
                  "≥ 20 bins), beside one set of fresh noise on the same bins:", "",
                  "| seed | records | mean ln r realised ± se | fresh noise |", "|---|---|---|---|"]
        stats_by_seed = [(seed, *seed_statistic(seed)) for seed in args.seeds]
        for seed, mean, se, fresh, k in stats_by_seed:
            lines.append(f"| {seed} | {k} | {mean:+.5f} ± {se:.5f} | {fresh:+.5f} |")
        lines.append(f"| all | | {np.mean([r[1] for r in stats_by_seed]):+.5f} | {np.mean([r[3] for r in stats_by_seed]):+.5f} |")
    seeds_arg = f" --seeds {' '.join(map(str, args.seeds))}" if args.seeds else ""
    lines += ["", f"Command: `python benchmarks/investigations/noise_realisation.py {' '.join(r['folder'] for r in rows)}{seeds_arg}` "
              f"({time.perf_counter() - t0:.0f} s, {time.strftime('%Y-%m-%d')})", ""]
    text = "\n".join(lines)
    tmp = OUT.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(OUT)
    print(text)


if __name__ == "__main__":
    main()
