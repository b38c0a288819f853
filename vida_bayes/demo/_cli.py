"""``vida demo``: argument parser and runner."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the embedded demo (simulate a tree-like oscillator, fit it, compare with the truth)",
        description="Simulate the generic card's tree-like oscillator (0.8 Hz, zeta 0.04, red force, "
        "60 s at 30 fps), fit it with the paper's estimator and the Bayesian posterior, and print the "
        "90% credible intervals next to the truth. Needs no download.",
    )
    p.add_argument("--out", default="demo_output", help="folder to write (default demo_output)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=run)


def run(args) -> int:
    from . import format_table, run_demo

    res = run_demo(args.out, seed=args.seed, progress=sys.stderr.isatty(), command=args._argv)
    s = res["summary"]
    print("vida demo: a tree-like oscillator simulated in the time domain, then fitted")
    print(format_table(res["table"]))
    sam = s["sampler"]
    print(f"  sampler: {sam['n_walkers']} walkers x {sam['n_steps']} steps, tau = {sam['tau_max']:.0f} steps, "
          f"{sam['n_draws']} draws, converged = {sam['converged']}")
    for w in s["warnings"]:
        print(f"  warning: {w}")
    print(f"outputs: {res['out']}/simulation (tracks.csv, truth.json), {res['out']}/fit (posterior.nc, summary.json, force_draws.nc)")
    return 0
