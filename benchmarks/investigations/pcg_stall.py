"""Where do a boat fit's force and elevation draws spend their time, and what would a stall rule save?

Question: the force and wave-elevation draws of a ``sailboat_pitch`` fit folder (200 + 200 exact
conditional draws, N = 1,800) take about half of the fit's CPU time.  Is that the Toeplitz solve's
conjugate gradients, and would handing a draw to Levinson recursion once its CG stalls save it, at
what change of the draws?

Answer: yes.  On a boat's spectra (hull zeros, the JONSWAP cut-off: decades of dynamic range) the
preconditioned CG does not reach its tolerance: after 300 iterations the residual is still 1e6-1e8
times the bound (1e10 at the start), the restart's 300 more rarely help, and the draw then goes to
Levinson from scratch, so the 600 iterations are wasted.  The stall rule is now shipped
(``vida_bayes.fit.force.PCG_STALL_ITER``, ``PCG_STALL_DROP``): a row whose residual is not below 1e-2
of its start after 100 iterations goes to Levinson at once, without the restart.

Why 100 and 1e-2, not the 40 and 1e-3 first tried: the residual histories overlap early.  On the
simulated boat below (40 draws, first attempt) the relative residual at iteration 40 is 0.24-0.75
and at 100 still 0.11-0.57 (0.003 at 300); on the resonant covariances of
``tests/test_force.py`` (N = 600, γ = 0.05 and 0.5 1/s), which converge by CG alone in about 210
and 125 iterations, it is 0.28 and 7e-3 at iteration 40 but below 1e-3 by 80-100.  A 40-iteration
window would send those converging rows to Levinson, which costs 20-40x CG at N = 18,000.

Measured with this script (CPU s of the draws alone, the machine shared, load 11; "without" sets
``PCG_STALL_ITER`` past the iteration cap):

| card | N | draws | CPU without (s) | CPU stall rule (s) | ratio | max rel. change |
|---|---|---|---|---|---|---|
| sailboat_pitch | 1800 | 40 | 2.16 | 0.82 | 2.6x | 0 |
| generic_oscillator | 1800 | 40 | 0.28 | 0.25 | 1.2x | 0 |
| generic_oscillator | 18000 | 20 | 1.44 | 0.80 | 1.8x | 0 |

The draws are bitwise equal on these records (every stalled row went to Levinson anyway); on the
regression test's small boat records (N = 280) a few late-converging draws now get Levinson's
solution, which moved summary numbers at ~4e-12 relative (both solves meet the 1e-10 residual
tolerance), and that fixture was regenerated.

    python benchmarks/investigations/pcg_stall.py --tracks /tmp/b/tracks.csv   # a simulated 180 s, 10 fps boat

(``vida simulate --model sailboat_pitch --duration 180 --fps 10 --seed 1 --out /tmp/b``; the generic rows
from ``vida simulate --model generic_oscillator --duration 60|600 --fps 30 --seed 1`` with ``--card
generic_oscillator``, ``--draws 20`` for N = 18,000.)  Prints the table; writes nothing.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import vida_bayes.fit.force as F
from vida_bayes.cards import load_card
from vida_bayes.fit.run import fit_signal
from vida_bayes.tracks_io import read_signal

def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", required=True)
    ap.add_argument("--card", default="sailboat_pitch")
    ap.add_argument("--draws", type=int, default=40)
    args = ap.parse_args(argv)
    card = load_card(args.card)
    # a short run: the draws' cost, not the posterior, is what is measured
    card = dataclasses.replace(card, sampler=dataclasses.replace(card.sampler, min_steps=200, max_steps=200,
                                                                 check_every=200, n_starts=3, screen_draws=200))
    sig = read_signal(args.tracks)
    res = fit_signal(sig.y, sig.dt, card, seed=0)
    theta = res.flat_theta()[:: max(1, res.flat_theta().shape[0] // args.draws)][: args.draws]
    shipped = F.PCG_STALL_ITER
    out = {}
    for label, stall_iter in (("without", 10**9), ("stall rule", shipped)):
        F.PCG_STALL_ITER = stall_iter
        t = time.process_time()
        out[label] = (F.force_draws(res.model, theta, rng=1), time.process_time() - t)
    F.PCG_STALL_ITER = shipped
    (u0, c0), (u1, c1) = out["without"], out["stall rule"]
    rel = np.max(np.abs(u1 - u0)) / np.max(np.abs(u0))
    print(f"| card | N | draws | CPU without (s) | CPU stall rule (s) | ratio | max rel. change |")
    print(f"|---|---|---|---|---|---|---|")
    print(f"| {args.card} | {res.model.n} | {len(theta)} | {c0:.2f} | {c1:.2f} | {c0 / c1:.1f}x | {rel:.1e} |")


if __name__ == "__main__":
    main()
