"""``vida report``: the argument parser and its runner."""
from __future__ import annotations

from pathlib import Path

from .. import _args as A


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write an offline HTML report of a fit folder",
        description="Write DIR/index.html (works offline), its figures (PNG/SVG) and a copy of summary.json: "
        "the input, the resonance (paper Fig. 3-4), the oscillator's posterior, noise and signal (Fig. 5), "
        "the force (Fig. 6), a table of every quantity, sampler diagnostics and provenance.",
    )
    p.add_argument("fit_dir", metavar="FIT_DIR", type=A.path, help="the --out folder of 'vida fit'")
    p.add_argument("--out", required=True, metavar="DIR", type=A.path,
                   help="report folder to write (replaced whole if it holds an earlier output)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._errors import VidaInputError
    from .._outputs import check_output_folder

    fit_dir = Path(args.fit_dir)
    if not fit_dir.is_dir():
        what = "is a file" if fit_dir.exists() else "does not exist"
        raise VidaInputError(f"'{fit_dir}' is not a folder (it {what}); give the --out folder of 'vida fit'")
    if not (fit_dir / "summary.json").is_file():
        raise VidaInputError(f"'{fit_dir}' is not a fit folder (no summary.json); give the --out folder of 'vida fit'")
    check_output_folder(args.out, inputs=[fit_dir])
    from ._build import make_report

    index = make_report(args.fit_dir, args.out, command=getattr(args, "_argv", None))
    print(f"wrote {index}")
    return 0
