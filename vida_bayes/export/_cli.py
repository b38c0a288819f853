"""``vida export``: argument parser and runner."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="write a fit's posterior wind or wave draws as animation data (USD) for other tools",
        description="Write the posterior draws of the fit's phenomenon (wind speed V(t) or wave elevation eta(t)) "
        "as time-sampled attributes on one prim of a USD stage (vida:windSpeed:draw_<k> or vida:eta:draw_<k>, "
        "with the median and the 5 %/95 % quantiles), timed at the fit's frame rate, for artists who bring "
        "their own objects. The draws are those 'vida synth' picks with the same --draws and --seed.",
    )
    p.add_argument("fit_dir", metavar="FIT_DIR", help="fit folder written by 'vida fit' (with a phenomenon)")
    p.add_argument("--usd", action="store_true", help="write a USD stage (the one format so far; needs usd-core)")
    p.add_argument("--draws", type=int, default=20, metavar="N", help="posterior draws to export (default 20)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the draw selection (default 0)")
    p.add_argument("--out", required=True, metavar="FILE", help="file to write (.usdc, .usda or .usd)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._errors import VidaInputError
    from ._usd import export_usd

    if not args.usd:
        raise VidaInputError("choose the format to export: --usd (the one supported so far)")
    r = export_usd(args.fit_dir, args.out, draws=args.draws, seed=args.seed, command=args._argv)
    print(f"{r['phenomenon']}: {len(r['phenomenon_draws'])} draws of vida:{r['attribute']} x {r['n_samples']} samples "
          f"at {r['fps']:.4g} fps -> {r['path']}")
    return 0
