"""Where do a boat fit's force and elevation draws spend their time, and what would a stall rule save?

Question: the force and wave-elevation draws of a ``sailboat_pitch`` fit folder (200 + 200 exact
conditional draws, N = 1,800) take about half of the fit's CPU time.  Is that the Toeplitz solve's
conjugate gradients, and would handing a draw to Levinson recursion once its CG stalls save it, at
what change of the draws?

Answer (run below, 2026-12-21, CPU time on the loaded 2-core machine): yes.  On a boat's spectra
(hull zeros, the JONSWAP cut-off: decades of dynamic range) the preconditioned CG does not reach its
tolerance: after 300 iterations the residual is still 1e6-1e8 times the bound (1e10 at the start),
the restart's 300 more rarely help, and the draw then goes to Levinson from scratch, so the 600
iterations are wasted.  On a simulated 180 s, 10 fps boat (N = 1,800), 40 draws: 3.29 CPU s now,
0.91 s with the stall rule here (a draw whose residual is not below ``STALL_DROP`` of its start after
``STALL_ITER`` iterations goes to Levinson at once): 3.6x, and the draws are bitwise equal (every
draw went to Levinson anyway).  It is not shipped because it is not bitwise equal everywhere: on the
regression test's boat record (N = 280) one draw of 40 converged at iteration 185 of the restart,
with its residual still at 0.14 of its start at iteration 50, and the stall rule would hand it to
Levinson, moving the fit folder's numbers at about 1e-10 (both solves meet the same 1e-10 residual
tolerance, so the conditional is the same to that tolerance) and failing
``tests/test_fit_regression.py``'s 1e-12.  A candidate once the regression's fixture may be
regenerated for it.

    python benchmarks/investigations/pcg_stall.py --tracks /tmp/b/tracks.csv   # a simulated 180 s, 10 fps boat

(``vida simulate --model sailboat_pitch --duration 180 --fps 10 --seed 1 --out /tmp/b``.)  Prints the
table; writes nothing.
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

STALL_ITER = 40
STALL_DROP = 1e-3


def _pcg_with_stall(x, res, todo, bound, matvec, precond, maxiter):
    """:func:`vida_bayes.fit.force._pcg` with the stall rule: rows stalled at STALL_ITER stop (their
    residual stays above the bound, so solve_covariance hands them to Levinson)."""
    start = np.linalg.norm(res, axis=1)
    z = precond(res, todo)
    p = z.copy()
    rz = np.einsum("ij,ij->i", res, z)
    for it in range(maxiter):
        q = matvec(p, todo)
        a = rz / np.einsum("ij,ij->i", p, q)
        x[todo] += a[:, None] * p
        res -= a[:, None] * q
        norm = np.linalg.norm(res, axis=1)
        keep = norm > bound[todo]
        if it + 1 == STALL_ITER:
            keep &= norm <= STALL_DROP * start
        if not keep.any():
            return
        todo, p, rz, res, start = todo[keep], p[keep], rz[keep], res[keep], start[keep]
        z = precond(res, todo)
        rz_new = np.einsum("ij,ij->i", res, z)
        p = z + (rz_new / rz)[:, None] * p
        rz = rz_new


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
    original = F._pcg
    out = {}
    for label, pcg in (("current", original), ("stall rule", _pcg_with_stall)):
        F._pcg = pcg
        t = time.process_time()
        out[label] = (F.force_draws(res.model, theta, rng=1), time.process_time() - t)
    F._pcg = original
    (u0, c0), (u1, c1) = out["current"], out["stall rule"]
    rel = np.max(np.abs(u1 - u0)) / np.max(np.abs(u0))
    print(f"| card | N | draws | CPU current (s) | CPU stall rule (s) | ratio | max rel. change |")
    print(f"|---|---|---|---|---|---|---|")
    print(f"| {args.card} | {res.model.n} | {len(theta)} | {c0:.2f} | {c1:.2f} | {c0 / c1:.1f}x | {rel:.1e} |")


if __name__ == "__main__":
    main()
