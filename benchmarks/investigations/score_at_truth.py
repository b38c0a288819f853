"""Is the Whittle likelihood's first moment right at the calibration's truths?

Question: is the Whittle likelihood's first moment right at the calibration's truths (a biased score
would make σ_noise or the knots rank off-centre)?

Answer (``reports/calibration/score_at_truth_generic_oscillator.md``, 2026-12-18): yes.  Over 400 truths of
the generic card every parameter's mean standardised score and one-step deviation is within 1.4 standard
errors of zero (|mean| <= 0.07, se about 0.05), and within 2 se for each kernel alone, while the control
(noise variance × 1.02) moves log_sigma_noise's score to -0.41 ± 0.05: a 2 % error in the noise level shows.

    python benchmarks/investigations/score_at_truth.py [--card generic_oscillator] [--sims 400] [--oversample 8]

For the card's calibration truths (seed 2025, simulation indices 0..sims-1, 60 s at 30 fps) one new
time-domain record each is simulated, and the Whittle score at the truth is computed with the kernel
the fit would use there (``auto``: the debiased one below 15 decay times of the true γ):

    s_j = sum_m (I_m / lambda_m - 1) d ln lambda_m / d theta_j,   I = J Jᵀ (J = d ln lambda / d theta).

If the model's expected periodogram is right, ``E[s] = 0`` at the truth, whatever the bins' correlation.
The weights are data-independent, so each record's standardised score ``s_j / sqrt(I_jj)`` and its
one-step joint deviation ``(I⁻¹ s)_j / sqrt((I⁻¹)_jj)`` (the maximum-likelihood estimate's first-order
error, in its own standard deviations) have mean zero too.  Their means over the truths, with standard
errors, are the report.  A control row repeats the computation with the model's noise variance scaled
by 1.02 (a 1 % error in sigma_noise): a bias of that size shows there.

Writes ``reports/calibration/score_at_truth_<card>.md``.
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
warnings.simplefilter("ignore")

from vida_bayes.calibration import simulation_seeds  # noqa: E402
from vida_bayes.cards import load_card  # noqa: E402
from vida_bayes.fit.likelihood import DebiasedWhittle  # noqa: E402
from vida_bayes.fit.model import OscillatorModel  # noqa: E402
from vida_bayes.fit.run import AUTO_DEBIAS_DECAYS  # noqa: E402
from vida_bayes.simulate import simulate_oscillator, truth_from_prior  # noqa: E402

DURATION, FPS, STEP = 60.0, 30.0, 1e-4


def record_scores(model, theta, noise_scale: float = 1.0):
    """``(standardised score, one-step joint deviation)`` per coordinate at ``theta`` (D,) each."""
    d = len(theta)
    pts = np.concatenate([theta[None], theta + STEP * np.eye(d), theta - STEP * np.eye(d)])
    lam = np.asarray(model.expected_power(pts)[0])
    if noise_scale != 1.0:
        # the model's noise term 2 T sigma² (over the periodogram's normalisation: sigma² / N) scaled
        lam = lam + (noise_scale - 1.0) * (np.exp(2 * pts[:, 2]) / model.n)[:, None]
    jac = (np.log(lam[1 : d + 1]) - np.log(lam[d + 1 :])) / (2 * STEP)
    score = jac @ (model.power / lam[0] - 1.0)
    info = jac @ jac.T
    inv = np.linalg.pinv(info)
    return score / np.sqrt(np.diag(info)), (inv @ score) / np.sqrt(np.diag(inv))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--card", default="generic_oscillator")
    ap.add_argument("--sims", type=int, default=400)
    ap.add_argument("--oversample", type=int, default=None, help="the simulator's fine steps per frame (default: the card's)")
    args = ap.parse_args(argv)
    card = load_card(args.card)
    if card.phenomenon is not None:
        raise SystemExit("score_at_truth: phenomenon cards are not supported (their gain enters lambda)")
    t0 = time.perf_counter()
    rows = {"auto": [], "control": []}
    kinds = []
    names = None
    for i in range(args.sims):
        sim_rng, _, _ = simulation_seeds(2025, i)
        kwargs, theta = truth_from_prior(card, DURATION, FPS, sim_rng)
        if args.oversample:
            kwargs["oversample"] = args.oversample
        rec = simulate_oscillator(duration=DURATION, fps=FPS, rng=np.random.default_rng([99, i]), **kwargs)
        model = OscillatorModel(rec.y, 1.0 / FPS, card)
        names = model.names
        debiased = np.exp(theta[1]) * DURATION / 2 < AUTO_DEBIAS_DECAYS
        if debiased:
            model = model.with_likelihood(DebiasedWhittle(model.record))
        kinds.append(debiased)
        rows["auto"].append(np.concatenate(record_scores(model, theta)))
        rows["control"].append(np.concatenate(record_scores(model, theta, noise_scale=1.02)))
    kinds = np.array(kinds)
    d = len(names)

    def line(label, a):
        cells = []
        for k in range(d):
            z, dev = a[:, k], a[:, d + k]
            se_z, se_d = z.std(ddof=1) / np.sqrt(len(z)), dev.std(ddof=1) / np.sqrt(len(dev))
            cells.append(f"{z.mean():+.3f} ± {se_z:.3f} / {dev.mean():+.3f} ± {se_d:.3f}")
        return f"| {label} | " + " | ".join(cells) + " |"

    command = f"python benchmarks/investigations/score_at_truth.py --card {args.card} --sims {args.sims}" + (
        f" --oversample {args.oversample}" if args.oversample else "")
    out = [
        f"<!-- produced by: {command} -->",
        f"## The Whittle score at the truth: {args.card}",
        "",
        f"{args.sims} calibration truths (seed 2025, indices 0–{args.sims - 1}, {DURATION:g} s at {FPS:g} fps), one new "
        f"time-domain record each (simulator oversample {args.oversample or card.simulate.get('oversample', 8)}). "
        "Each cell: the mean standardised score s_j / √I_jj, then the mean one-step joint deviation "
        "(I⁻¹ s)_j / √(I⁻¹)_jj (the maximum-likelihood estimate's first-order error in its own sd), "
        "each ± its standard error over the truths. Both are zero in expectation when the model's "
        "expected periodogram is right. The control row scales the model's noise variance by 1.02.",
        "",
        "| records | " + " | ".join(names) + " |",
        "|---|" + "---|" * d,
    ]
    a_auto, a_ctl = np.array(rows["auto"]), np.array(rows["control"])
    out.append(line(f"all ({len(kinds)})", a_auto))
    out.append(line(f"debiased kernel ({kinds.sum()})", a_auto[kinds]))
    out.append(line(f"tapered kernel ({(~kinds).sum()})", a_auto[~kinds]))
    out.append(line(f"control: noise variance × 1.02, all ({len(kinds)})", a_ctl))
    out += ["", f"Command: `{command}` ({time.perf_counter() - t0:.0f} s, {time.strftime('%Y-%m-%d')})", ""]
    path = ROOT / "reports" / "calibration" / f"score_at_truth_{args.card}.md"
    text = "\n".join(out)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    print(text)


if __name__ == "__main__":
    main()
