"""Calibration with periodograms drawn from the Whittle model itself: the approximation or the code?

Question: does the generic card's calibration fail (σ_noise's mean PIT 0.56 with seed 2025) because of
the Whittle approximation or because of the code (prior, sampler, ranking)?

Answer (``reports/calibration/whittle_sbc/README.md``, 2026-12-18): not the code.  With periodograms drawn
from the Whittle model itself on the same 200 truths, every parameter passes (KS p >= 0.10, 90 % coverage
0.840-0.905, within the band [0.840, 0.950]) and σ_noise's mean PIT is 0.505 ± 0.020 (KS p = 0.94);
:mod:`noise_realisation` then traced seed 2025's departure to that seed's noise draws.

    python benchmarks/investigations/whittle_sbc.py [--sims 200] [--jobs 2]

The calibration's truths (generic card, seed 2025, indices 0..sims-1, 60 s at 30 fps) are kept, but each
record's periodogram is replaced by ``lambda_true × Exp(1)``, independent over the bins, with ``lambda``
the expected periodogram of the kernel the fit then uses (the debiased one below 15 decay times of the
true γ, the tapered one otherwise; the card's ``auto`` choice, made from the truth instead of the mode).
For such data the Whittle likelihood is the exact one, so the fit's posterior is calibrated unless the
prior, the sampler or the ranking is wrong.  A departure the time-domain calibration shows and this one
does not is the Whittle approximation's (the tapered bins' correlation, the model's spectral shape); one
both show is the code's.  Everything else is as in ``vida calibrate``: the fit seed, the starts from the
paper's estimator (on the time-domain record, which only places the starts).

The PIT is the share of the post-burn-in draws (all walkers, unthinned) below the truth; the 90 % coverage is the
share of records whose PIT lies in (0.05, 0.95).  Records are appended to
``reports/calibration/whittle_sbc/records.jsonl`` (a rerun continues); the report is
``reports/calibration/whittle_sbc/README.md``, beside the time-domain calibration's figures on the same
indices.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "calibration" / "whittle_sbc"
CARD, SEED, DURATION, FPS = "generic_oscillator", 2025, 60.0, 30.0
#: the time-domain calibration of the same truths (seed 2025), compared beside
TD_FOLDER = ROOT / "reports" / "calibration" / "generic_oscillator_seed2025"


def one(index: int) -> dict:
    """Fit one record whose periodogram is drawn from the model at the truth."""
    warnings.simplefilter("ignore")
    import vida_bayes.fit.model as model_module
    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import AUTO_DEBIAS_DECAYS, fit_signal
    from vida_bayes.simulate import calibration_rest, simulate_oscillator, truth_from_prior

    card = load_card(CARD)
    sim_rng, fit_seed, _ = simulation_seeds(SEED, index)
    kwargs, theta = truth_from_prior(card, DURATION, FPS, sim_rng)
    rec = simulate_oscillator(duration=DURATION, fps=FPS, rng=sim_rng, **kwargs)
    debiased = bool(np.exp(theta[1]) * DURATION / 2 < AUTO_DEBIAS_DECAYS)
    at_truth = model_module.OscillatorModel(rec.y, 1.0 / FPS, card)
    if debiased:
        at_truth.use_debiased()
    lam = np.asarray(at_truth.expected_power(theta[None])[0])[0]
    power = lam * np.random.default_rng([4242, index]).exponential(size=lam.shape)
    original = model_module.tapered_power
    model_module.tapered_power = lambda y, *a, **k: power.copy()  # the fit's model reads this periodogram
    try:
        kind = "debiased_whittle" if debiased else "tapered_whittle"
        fit = fit_signal(rec.y, 1.0 / FPS, dataclasses.replace(card, likelihood=kind), seed=fit_seed,
                         progress=False, rest=calibration_rest(card))
    finally:
        model_module.tapered_power = original
    post = fit.run.chain[fit.run.burn_in :].reshape(-1, len(theta))
    return {"index": index, "debiased": debiased, "names": fit.model.names, "pit": (post < theta).mean(axis=0).tolist(),
            "steps": int(fit.run.n_steps), "cap_hit": bool(fit.run.cap_hit)}


def report(records: list[dict]) -> str:
    from scipy import stats

    from vida_bayes.calibration import read_records

    records = sorted(records, key=lambda r: r["index"])
    names = records[0]["names"]
    pit = np.array([r["pit"] for r in records])
    deb = np.array([r["debiased"] for r in records])
    idx = [r["index"] for r in records]
    # the time-domain calibration's records on the same indices (the same truths)
    wanted = set(idx)
    td = {r["index"]: r for r in read_records(TD_FOLDER) if r["index"] in wanted}
    td_names = {"log_omega0": "omega0", "log_gamma": "gamma", "log_sigma_noise": "sigma_noise"}
    n = len(records)
    lo, hi = stats.binom.ppf(0.005, n, 0.9) / n, stats.binom.ppf(0.995, n, 0.9) / n
    lines = [
        "<!-- produced by: python benchmarks/investigations/whittle_sbc.py -->",
        "## Calibration with Whittle-model periodograms (generic card)",
        "",
        f"{n} of the calibration's truths (seed {SEED}, indices {min(idx)}–{max(idx)}), each record's periodogram drawn "
        "as λ_true × Exp(1) (see the script's docstring); 99 % band of the 90 % coverage at this count: "
        f"[{lo:.3f}, {hi:.3f}]. Beside it, the time-domain calibration (`{TD_FOLDER.relative_to(ROOT).as_posix()}/`) on the same "
        "truths. Mean PIT ± its standard error (0.289/√n).",
        "",
        "| parameter | Whittle data: mean PIT | KS p | 90 % coverage | time-domain: mean PIT | KS p | 90 % coverage |",
        "|---|---|---|---|---|---|---|",
    ]
    se = 0.289 / np.sqrt(n)
    for j, name in enumerate(names):
        x = pit[:, j]
        row = f"| {name} | {x.mean():.3f} ± {se:.3f} | {stats.kstest(x, 'uniform').pvalue:.3f} | {np.mean((x > 0.05) & (x < 0.95)):.3f} |"
        key = td_names.get(name, name)
        y = [td[i]["parameters"][key] for i in idx if i in td and td[i]["status"] == "ok" and key in td[i]["parameters"]]
        if y:
            yp = np.array([v["pit"] for v in y])
            row += f" {yp.mean():.3f} | {stats.kstest(yp, 'uniform').pvalue:.3f} | {np.mean([v['covered']['0.9'] for v in y]):.3f} |"
        else:
            row += " | | |"
        lines.append(row)
    lines += ["", f"By kernel (mean PIT of log_sigma_noise): debiased {pit[deb, 2].mean():.3f} (n = {deb.sum()}), "
              f"tapered {pit[~deb, 2].mean():.3f} (n = {(~deb).sum()}). At the step cap: {sum(r['cap_hit'] for r in records)}.",
              "", f"Command: `python benchmarks/investigations/whittle_sbc.py --sims {n}` ({time.strftime('%Y-%m-%d')})", ""]
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sims", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "records.jsonl"
    done = {json.loads(s)["index"]: json.loads(s) for s in path.read_text().splitlines() if s.strip()} if path.exists() else {}
    todo = [i for i in range(args.sims) if i not in done]
    with Pool(args.jobs) as pool, path.open("a") as f:
        for r in pool.imap_unordered(one, todo):
            f.write(json.dumps(r) + "\n")
            f.flush()
            done[r["index"]] = r
    text = report([done[i] for i in range(args.sims)])
    tmp = OUT / "README.md.tmp"
    tmp.write_text(text)
    tmp.replace(OUT / "README.md")
    print(text)


if __name__ == "__main__":
    main()
