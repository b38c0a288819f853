"""Can a long boat record be fitted at a lower frame rate, and stay right?

**Question.** A ``sailboat_pitch`` fit of ten minutes at 30 fps (N = 18,000) costs minutes, most of
it in log-posterior evaluations whose cost grows with N, although everything the card models lies
below about 1.2 Hz (``band_hz``) and the frame rate's 15 Hz Nyquist band above it holds only
tracking noise.  Low-pass filtering and decimating the record before the fit would cut N six-fold at
5 fps.  Do the fit's intervals still cover the truth, and what does it save?

**Answer: yes, decimation leaves the posterior as it was and cuts the time; the ζ bias seen at
10 minutes is the long record's, not the decimation's.**  At the calibration's size (180 s at 10 fps),
the same 16 records fitted as recorded (q = 1) and decimated to 5 fps (q = 2) give the same posteriors:
every mean z within 0.04 of a posterior sd but σ_noise's (+0.03 against +0.23; table below), and the
same coverage but for one σ_noise interval, in 21.6 s a fit on average against 35.0 s (medians 11.9 and 18.6 s, fits only, two
at a time).  On 16 records of 10 minutes at 30 fps decimated to 5 fps (q = 6, N = 2,950) the fits took
24–48 s each on an idle machine (the first 8 ran beside a benchmark fit: 34–354 s), against 407 s for
one undecimated fit at N = 18,000 (``bench_speed.py long_boat``), and covered H_s and the draft 16 of
16, T_p, the hull length and σ_noise 15 of 16, ζ 14 and f0 13; but ζ's medians sat high there (mean
z +0.78 over 16, about 2.8 standard errors; +0.39 at 180 s with or without decimation, about one
standard error), which the paired runs put on the long records, not on the filter (the card is
calibrated on 180 s; on the tree card the long records' ζ is overdispersed too, see
long_window_coverage.py).  So decimation to the card's band is the design for long boat records; it
is not yet a card key: it needs ζ at long N understood and a ≥ 100-simulation calibration at N = 18,000.

z = (log median − log truth) / posterior sd of the log; the binomial sd of 16 intervals at 90 % is
0.075, of 8 0.11:

| quantity | 180 s at 10 fps, q = 1: coverage, mean z, sd z | same records, q = 2 | 600 s at 30 fps, q = 6, records 0–7 | records 8–15 |
|---|---|---|---|---|
| f0 | 0.88, −0.26, 0.86 | 0.88, −0.24, 0.86 | 0.75, −0.25, 0.98 | 0.88, −0.04, 0.66 |
| ζ | 0.88, +0.39, 1.29 | 0.88, +0.39, 1.31 | 0.88, +0.82, 1.21 | 0.88, +0.74, 1.03 |
| H_s (the JONSWAP parameter) | 1.00, +0.13, 0.71 | 1.00, +0.11, 0.71 | 1.00, +0.12, 0.79 | 1.00, +0.36, 0.73 |
| T_p | 0.88, +0.41, 1.02 | 0.88, +0.37, 1.03 | 1.00, −0.22, 0.89 | 0.88, +0.76, 0.75 |
| hull length | 1.00, −0.06, 0.75 | 1.00, −0.06, 0.74 | 0.88, +0.10, 1.08 | 1.00, −0.13, 0.56 |
| draft | 1.00, −0.18, 0.81 | 1.00, −0.17, 0.81 | 1.00, +0.05, 0.71 | 1.00, −0.04, 0.77 |
| σ_noise (against σ / sqrt(q)) | 1.00, +0.03, 0.75 | 0.94, +0.23, 0.81 | 0.88, +0.33, 1.04 | 1.00, +0.18, 0.68 |

The filter: a zero-phase low-pass whose power response ``|H|²`` is a raised cosine centred on the
new Nyquist frequency ``f_N`` (1 below ``(1 - beta) f_N``, 0 above ``(1 + beta) f_N``, beta = 0.2), applied by
FFT to the whole record, then every q-th sample kept and 5 s trimmed at each end (the circular
filter's wrap-around).  ``|H(f_N - d)|² + |H(f_N + d)|² = 1``, so white tracking noise stays
exactly white after decimation, with variance ``sigma² / q``: the decimated record is what the
card's likelihood assumes (a signal below the band's edge, white noise), and the fit's
``sigma_noise`` is ``sigma / sqrt(q)`` (compared with the truth so scaled).  The boat's response
above ``(1 - beta) f_N`` = 2 Hz is negligible (the hull's gain falls as ``e^{-2kd}`` and the sea's
as ``f^-5``).

Each record: parameters drawn from the card's prior (the calibration's ``truth_from_prior``),
simulated in the time domain, decimated (``q = 1``: as recorded), fitted with ``fit_signal`` as ``vida
fit`` fits (no fit folder).

Run (from the repository root; the table's runs, all ``--jobs 2`` but the third, ``--jobs 1``)::

    .venv/bin/python benchmarks/investigations/decimated_boat.py --records 16 --q 1 --duration 180 --fps 10 --out a.jsonl
    .venv/bin/python benchmarks/investigations/decimated_boat.py --records 16 --q 2 --duration 180 --fps 10 --out b.jsonl
    .venv/bin/python benchmarks/investigations/decimated_boat.py --records 8 --q 6
    .venv/bin/python benchmarks/investigations/decimated_boat.py --first 8 --records 8 --q 6 --out c.jsonl
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DURATION, FPS, BETA, TRIM_S = 600.0, 30.0, 0.2, 5.0
CHECKED = ("f0", "zeta", "hs", "tp", "hull_along", "draft", "sigma_noise")


def decimate_power_complementary(y, q: int, beta: float = BETA) -> np.ndarray:
    """``y`` low-passed (``|H|²`` a raised cosine about the new Nyquist frequency) and every ``q``-th sample
    kept; ``q = 1``: ``y`` itself."""
    if q == 1:
        return np.asarray(y, dtype=float)
    n = len(y)
    f = np.fft.rfftfreq(n)  # cycles per sample
    f_n = 0.5 / q
    x = np.clip((f - (1 - beta) * f_n) / (2 * beta * f_n), 0.0, 1.0)
    h = np.sqrt(0.5 * (1 + np.cos(np.pi * x)))
    filtered = np.fft.irfft(np.fft.rfft(y - y.mean()) * h, n) + y.mean()
    return filtered[::q]


def one(args) -> dict:
    index, q, seed, duration, fps = args
    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.fit.run import fit_signal
    from vida_bayes.simulate import calibration_rest, simulate_oscillator, truth_from_prior

    card = load_card("sailboat_pitch")
    sim_rng, fit_seed, _ = simulation_seeds(seed, index)
    kwargs, theta = truth_from_prior(card, duration, fps, sim_rng)
    sim = simulate_oscillator(duration=duration, fps=fps, rng=sim_rng, **kwargs)
    y = decimate_power_complementary(np.asarray(sim.y, dtype=float), q)
    trim = int(round(TRIM_S * fps / q))
    y = y[trim:-trim]  # the same samples whatever q (the filter's wrap-around at the ends)
    t0 = time.perf_counter()
    fit = fit_signal(y, q / fps, card, method="bayes", seed=fit_seed, progress=False, rest=calibration_rest(card))
    elapsed = time.perf_counter() - t0
    names = fit.model.names
    draws = fit.theta.reshape(-1, fit.theta.shape[-1])

    def quantities(th):
        omega0, gamma = np.exp(th[..., 0]), np.exp(th[..., 1])
        return {"f0": omega0 / (2 * np.pi), "zeta": gamma / (2 * omega0), "sigma_noise": np.exp(th[..., 2]),
                **{k: np.exp(th[..., names.index("log_" + k)]) for k in ("hs", "tp", "hull_along", "draft")}}

    post, truth = quantities(draws), quantities(theta[None])
    truth["sigma_noise"] = truth["sigma_noise"] / np.sqrt(q)
    out = {"index": index, "n": len(y), "fit_s": elapsed, "steps": int(fit.run.n_steps)}
    for k in CHECKED:
        lo, mid, hi = np.quantile(post[k], [0.05, 0.5, 0.95])
        sd = np.std(np.log(post[k]))
        out[k] = {"covered": bool(lo <= truth[k][0] <= hi), "z": float((np.log(mid) - np.log(truth[k][0])) / sd)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--records", type=int, default=16)
    ap.add_argument("--first", type=int, default=0, help="index of the first record (to extend a run)")
    ap.add_argument("--q", type=int, default=6)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--duration", type=float, default=DURATION, help="record length (s)")
    ap.add_argument("--fps", type=float, default=FPS, help="simulated frame rate")
    ap.add_argument("--out", type=Path, help="JSON-lines file the records are appended to; the summary is over all of it")
    a = ap.parse_args(argv)
    tasks = [(i, a.q, a.seed, a.duration, a.fps) for i in range(a.first, a.first + a.records)]
    if a.jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(a.jobs) as pool:
            rows = pool.map(one, tasks)
    else:
        rows = [one(t) for t in tasks]
    if a.out is not None:
        with a.out.open("a") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
        rows = [json.loads(line) for line in a.out.read_text().splitlines() if line.strip()]
    times = [r["fit_s"] for r in rows]
    print(f"{a.duration:g} s at {a.fps:g} fps, q = {a.q} ({a.fps / a.q:g} fps), {len(rows)} records of N = {rows[0]['n']}: fit {np.mean(times):.1f} s "
          f"wall on average (median {np.median(times):.1f}, min {min(times):.1f}, max {max(times):.1f}), "
          f"steps {np.median([r['steps'] for r in rows]):.0f} (median)")
    print("| quantity | 90 % coverage | mean z | sd z |\n|---|---|---|---|")
    for k in CHECKED:
        z = np.array([r[k]["z"] for r in rows])
        cov = np.mean([r[k]["covered"] for r in rows])
        print(f"| {k} | {cov:.2f} ({sum(r[k]['covered'] for r in rows)} of {len(rows)}) | {z.mean():+.2f} | {z.std(ddof=1):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
