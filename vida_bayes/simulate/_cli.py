"""``vida simulate``: argument parser and runner."""
from __future__ import annotations

from .. import _args as A

#: The longest record simulated (samples): beyond it the arrays no longer fit a laptop's memory.
MAX_SAMPLES = 10_000_000


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate a card's oscillator in the time domain (tracks.csv + truth.json)",
        description="Integrate the card's oscillator under a random force (exact discretisation, not the "
        "likelihood run backwards), add white tracking noise, and write tracks.csv, truth.json and "
        "truth_force.csv under --out.",
    )
    p.add_argument("--model", type=A.path, default="generic_oscillator", help="model card: a name in models/ or a TOML path")
    p.add_argument("--duration", type=A.positive_float, default=60.0, help="record length in seconds (default 60)")
    p.add_argument("--fps", type=A.positive_float, default=30.0, help="frame rate (default 30)")
    p.add_argument("--seed", type=A.seed, default=0, help="random seed (default 0)")
    p.add_argument("--from-prior", action="store_true", help="draw the truth from the card's prior instead of [simulate]")
    p.add_argument("--out", type=A.path, required=True, help="folder to write (replaced whole if it holds an earlier output)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change a card key, dotted (repeatable), e.g. --set phenomenon.branch_length_px=600")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._errors import VidaInputError
    from .._outputs import check_output_folder, output_lock

    if args.duration * args.fps > MAX_SAMPLES:
        raise VidaInputError(f"--duration {args.duration:g} s at --fps {args.fps:g} is {args.duration * args.fps:.3g} "
                             f"samples; simulate at most {MAX_SAMPLES:.0e}")
    check_output_folder(args.out, inputs=[args.model])
    with output_lock(args.out):
        from ..card_set import load_card_with, parse_assignments
        from ._card import simulate_card, write_simulation

        card = load_card_with(args.model, parse_assignments(args.set))
        rec, _ = simulate_card(card, args.duration, args.fps, args.seed, from_prior=args.from_prior)
        write_simulation(rec, args.out, card, args.seed, command=args._argv)
    p = rec.params
    print(f"simulated {len(rec.t)} samples: f0 = {p['f0']:.4g} Hz, zeta = {p['zeta']:.4g}, sigma_noise = {p['sigma_noise']:.4g}")
    print(f"wrote {args.out}/tracks.csv and {args.out}/truth.json")
    return 0
