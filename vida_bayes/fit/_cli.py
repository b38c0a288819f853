"""``vida fit``: the argument parser and its runner.

Arguments, the tracks path and the output folder are checked before NumPy
and the sampler are imported.
"""
from __future__ import annotations

import math
from pathlib import Path

from .. import _args as A
from .._errors import VidaInputError


def _numbers(text: str, flag: str, counts=(2,), what: str = "A,B") -> tuple:
    """``text`` split at commas into finite numbers (as many as one of ``counts``)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in counts:
        raise VidaInputError(f"{flag}: expected {what} (numbers), got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise VidaInputError(f"{flag}: expected finite numbers {what}, got {text!r}")
    return values


def _pair(text: str, flag: str):
    """``A,B``: two finite numbers."""
    return _numbers(text, flag)


def check_tracks_path(path: str) -> None:
    """The tracks file exists and is a file (before anything is imported to read it)."""
    p = Path(path)
    if p.is_dir():
        raise VidaInputError(f"tracks file '{p}' is a folder; give the CSV written by 'vida track' or 'vida simulate'")
    if not p.exists():
        raise VidaInputError(f"tracks file '{p}' not found; give the CSV written by 'vida track' or 'vida simulate'")


def register(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit the oscillator and the force behind a tracked signal",
        description="Fit a tracked signal: the paper's estimator (--method paper) or the Bayesian "
        "posterior of omega0, gamma, sigma_noise and the force spectrum (default), with posterior "
        "draws of the force u(t). Writes posterior.nc, summary.json, force_draws.nc and the paper's "
        "spectrum/force tables under --out.",
    )
    p.add_argument("tracks", nargs="+", type=A.path, help="tracks CSV (columns t, x0, y0, ok0, ...; see the README); several "
                   "files or a folder of them fit each into OUT/<name>/ with an index (OUT/index.csv)")
    p.add_argument("--out", type=A.path, required=True, help="fit folder to write (replaced whole if it holds an earlier output; "
                   "several files: the folder of their fit folders)")
    p.add_argument("--signal", type=A.name, help="column to fit (default: angle if present, else x0)")
    p.add_argument("--model", type=A.path, default="generic_oscillator", help="model card: a name in models/ or a TOML path")
    p.add_argument("--method", default="bayes", choices=["bayes", "paper"], help="estimator (default: bayes)")
    p.add_argument("--fps", type=A.positive_float, help="override the time stamps with this frame rate (1/s)")
    p.add_argument("--seed", type=A.seed, default=0, help="random seed (default 0): same seed, same result")
    p.add_argument("--force-draws", type=A.nonnegative_int, default=200, help="posterior draws of u(t) to write (default 200)")
    p.add_argument("--rest", help="rest position X or X,SD in signal units (default: the card's rule)")
    p.add_argument("--reference-wind", help="MEAN,SD in m/s: a measured mean wind speed (wind cards) that narrows kappa")
    p.add_argument("--f0-range", help="LOW,HIGH in Hz: replace the card's prior on f0 by log-uniform over it")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change a card key, dotted (repeatable), e.g. --set phenomenon.branch_length_px=600")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--jobs", type=A.positive_int, default=None, help="several files: local worker processes (default: the cores available)")
    g.add_argument("--dask", metavar="ADDRESS", type=A.name, default=None, help="several files: run on an existing Dask cluster")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._outputs import check_output_folder, output_lock

    if len(args.tracks) > 1 or Path(args.tracks[0]).is_dir():
        return _run_batch(args)
    args.tracks = args.tracks[0]
    check_tracks_path(args.tracks)
    check_output_folder(args.out, inputs=[args.tracks, args.model])
    f0_range, reference = _checked_options(args)
    with output_lock(args.out):  # a second 'vida fit' on this --out is refused now, not after its fit
        from ..card_set import load_card_with, parse_assignments
        from .api import fit_tracks

        card = load_card_with(args.model, parse_assignments(args.set))  # card errors before any work
        if args.method != "paper":
            from .._interrupts import preload

            preload()  # Ctrl-C then never lands inside an import the sampler would make
        result, summary = fit_tracks(
            args.tracks,
            out=args.out,
            card=card,
            signal=args.signal,
            method=args.method,
            fps=args.fps,
            seed=args.seed,
            force_draws=args.force_draws if args.method == "bayes" else 0,
            rest=args.rest,
            f0_range=f0_range,
            progress=not args.no_progress,
            command=args._argv,
            reference_wind=reference,
        )
    print(format_summary(summary))
    print(f"wrote {args.out}/summary.json")
    return 0


def _checked_options(args):
    """``(f0_range, reference_wind)`` of the options one fit and a batch share, checked (one-line errors)."""
    f0_range = _pair(args.f0_range, "--f0-range") if args.f0_range else None
    if f0_range is not None and not 0 < f0_range[0] < f0_range[1]:
        raise VidaInputError(f"--f0-range: need 0 < LOW < HIGH (Hz), got {args.f0_range!r}")
    reference = _pair(args.reference_wind, "--reference-wind") if args.reference_wind else None
    if args.rest is not None:
        _numbers(args.rest, "--rest", counts=(1, 2), what="X or X,SD")
    return f0_range, reference


def _run_batch(args) -> int:
    """Several tracks files (or a folder of them): one fit folder each under ``--out``, and an index."""
    from .._outputs import output_lock

    if args.force_draws < 0:
        raise VidaInputError("--force-draws must be >= 0")
    f0_range, reference = _checked_options(args)
    with output_lock(args.out):  # one batch per --out at a time
        from ..card_set import load_card_with, parse_assignments
        from ..fit_batch import fit_batch

        card = load_card_with(args.model, parse_assignments(args.set))  # card errors before any work
        return _fit_batch(fit_batch, args, card, f0_range, reference)


def _fit_batch(fit_batch, args, card, f0_range, reference) -> int:
    options = {"signal": args.signal, "method": args.method, "fps": args.fps,
               "force_draws": args.force_draws if args.method == "bayes" else 0, "rest": args.rest,
               "f0_range": f0_range, "reference_wind": reference}
    index = fit_batch(args.tracks, args.out, card=card, seed=args.seed,
                      fit_options={k: v for k, v in options.items() if v is not None},
                      jobs=args.jobs, dask=args.dask, command=args._argv)
    print(f"vida fit: {len(index['fits'])} files fitted ({index['n_new']} now), {len(index['failed'])} failed")
    for f in index["failed"]:
        print(f"  failed: {f['file']} (seed {f['seed']}): {' '.join(f['error'])}")
    print(f"wrote {args.out}/index.csv and {args.out}/index.json")
    return 1 if index["failed"] else 0


def format_summary(summary: dict) -> str:
    """A short table of the main parameters for the terminal."""
    lines = [f"vida fit ({summary['method']}, card {summary['model']['card']}):"]
    paper = summary["paper"]
    lines.append(f"  {'quantity':<12} {'q05':>11} {'q50':>11} {'q95':>11} {'r_hat':>6} {'ess':>6} {'paper':>11}")
    for name in ("f0", "omega0", "gamma", "zeta", "sigma_noise"):
        s = summary["parameters"][name]
        fmt = lambda v: f"{v:11.5g}" if v is not None else f"{'-':>11}"
        rh = f"{s['r_hat']:6.3f}" if s.get("r_hat") is not None else f"{'-':>6}"
        es = f"{s['ess_bulk']:6.0f}" if s.get("ess_bulk") is not None else f"{'-':>6}"
        lines.append(f"  {name:<12} {fmt(s['q05'])} {fmt(s['q50'])} {fmt(s['q95'])} {rh} {es} {fmt(paper.get(name))}")
    for name in ("wind_mean_speed", "wind_turbulence_intensity", "wave_height_significant", "wave_period_peak"):
        if name in summary["parameters"]:
            s = summary["parameters"][name]
            lines.append(f"  {name:<26} {s['q05']:11.5g} {s['q50']:11.5g} {s['q95']:11.5g}")
    for w in summary.get("warnings", []):
        lines.append(f"  warning: {w}")
    return "\n".join(lines)
