"""``vida demo``: argument parser and runner."""
from __future__ import annotations

import sys

from .. import _args as A

#: Draws a synthetic batch can take: the demo's fits keep the default 200 posterior draws of the phenomenon.
MAX_DRAWS = 200


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the embedded end-to-end demo (render two videos, track, fit, report, synth)",
        description="The whole pipeline on an embedded default that needs no download: render two short "
        "synthetic videos with known truth (a textured tree branch swaying in a gusty wind, 60 s at 30 fps; "
        "a sailboat mast rocking on waves, 120 s at 10 fps), track them, fit them with the wind "
        "(cantilever_tree) and wave (sailboat_pitch) cards, write both reports, and render small posterior "
        "batches of a shrub, a snow and a boats scene over them. Prints where each output is, the wall time "
        "of each stage and the truth against the 90% credible intervals. Takes a few minutes on 2 cores.",
    )
    p.add_argument("--out", default="demo_output", type=A.path, help="folder to write (default demo_output)")
    p.add_argument("--seed", type=A.seed, default=0, help="random seed (default 0)")
    p.add_argument("--draws", type=A.positive_int, default=8, help="posterior draws per synthetic batch (default 8)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars or progress lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._errors import VidaInputError
    from .._outputs import built_in_place, check_output_folder, output_lock

    if args.draws > MAX_DRAWS:  # found now, not after the videos, the tracking and the fits
        raise VidaInputError(f"--draws {args.draws}: at most {MAX_DRAWS} (the demo's fits keep {MAX_DRAWS} posterior draws)")
    check_output_folder(args.out)
    # one demo per folder at a time; an interrupted or failed demo leaves the earlier folder as it was
    with output_lock(args.out), built_in_place(args.out):
        return _run_locked(args)


def _run_locked(args) -> int:
    from .._interrupts import preload
    from ._run import run_demo
    from ._truth import format_table

    preload()  # Ctrl-C then never lands inside an import the fits would make
    print("vida demo: rendering two synthetic videos with known truth, then track -> fit -> report -> synth",
          flush=True)
    res = run_demo(args.out, seed=args.seed, progress=not args.no_progress, command=args._argv, draws=args.draws,
                   log=lambda m: print("  " + m, flush=True))
    p, tr = res["paths"], res["tracking"]
    print("\ntruth against the posterior's 90% credible interval:")
    print(format_table(res["rows"]))
    print(f"\ntracking: tree tip x RMS error {tr['tree_tip_x_rms_px']:.4f} px; "
          f"mast angle RMS error {tr['boat_angle_rms_rad']:.2e} rad")
    for case in ("tree", "boat"):
        sam = res["sampler"][case]
        if sam:
            print(f"sampler ({case}): {sam['n_walkers']} walkers x {sam['n_steps']} steps, "
                  f"tau = {sam['tau_max']:.0f}, {sam['n_draws']} draws, converged = {sam['converged']}")
    for key, ws in res["warnings"].items():
        for w in ws:
            print(f"  warning ({key}): {w}")
    print("\nstage times (wall s): " + ", ".join(f"{k} {v:.1f}" for k, v in res["times"].items()))
    print("\noutputs:")
    print(f"  tree video      {p['tree_video']}")
    print(f"  tree tracks     {p['tree_tracks']}")
    print(f"  tree fit        {p['tree_fit']}")
    print(f"  tree report     {p['tree_report']}")
    print(f"  shrub batch     {p['synth_shrub']}/ensemble.mp4 (+ draw_<k>.mp4, trajectories.nc)")
    print(f"  snow batch      {p['synth_snow']}/ensemble.mp4")
    print(f"  boat video      {p['boat_video']}")
    print(f"  boat tracks     {p['boat_tracks']}")
    print(f"  boat fit        {p['boat_fit']}")
    print(f"  boat report     {p['boat_report']}")
    print(f"  boats batch     {p['synth_boats']}/ensemble.mp4")
    print("  USD stages      " + (", ".join(p[k] for k in ("usd_shrub", "usd_boats") if k in p) or "none (pip install 'vida_bayes[usd]')"))
    print(f"  summary         {args.out}/demo_summary.json, {args.out}/truth_vs_posterior.txt")
    return 0
