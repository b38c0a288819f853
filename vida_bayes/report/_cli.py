"""``vida report``: the argument parser and its runner."""
from __future__ import annotations

from ._build import make_report


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write an offline HTML report of a fit folder",
        description="Write DIR/index.html (works offline), its figures (PNG/SVG) and a copy of summary.json: "
        "the input, the resonance (paper Fig. 3-4), the oscillator's posterior, noise and signal (Fig. 5), "
        "the force (Fig. 6), a table of every quantity, sampler diagnostics and provenance.",
    )
    p.add_argument("fit_dir", metavar="FIT_DIR", help="the --out folder of 'vida fit'")
    p.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    p.set_defaults(func=run)


def run(args) -> int:
    index = make_report(args.fit_dir, args.out, command=getattr(args, "_argv", None))
    print(f"wrote {index}")
    return 0
