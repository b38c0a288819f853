"""``vida series``: the argument parser and its runner."""
from __future__ import annotations

import os
import signal
import sys

from .._errors import VidaInputError
#: Largest share of invalid frames in a fitted window (the default of :func:`vida_bayes.series.plan_windows`);
#: a plain constant here so that building the parser imports no NumPy.
MAX_INVALID_DEFAULT = 0.1


def register(sub) -> None:
    p = sub.add_parser(
        "series",
        help="fit a long record window by window: a time series with credible bands and its changes",
        description="Cut a tracks file into windows (overlap allowed), fit each as `vida fit` does (a complete fit "
        "folder per window under OUT/windows/), and write series.csv, series.nc, series.json (with the "
        "change-point check under \"changes\") and a report page. Windows with too many invalid frames are "
        "skipped and listed. Rerunning with the same --out continues the run.",
    )
    p.add_argument("tracks", help="tracks CSV of the whole record")
    p.add_argument("--window", type=float, required=True, help="window length in seconds")
    p.add_argument("--step", type=float, default=None, help="start-to-start spacing in seconds (default: --window)")
    p.add_argument("--model", default="generic_oscillator", help="model card: a name in models/ or a TOML path")
    p.add_argument("--max-invalid", type=float, default=MAX_INVALID_DEFAULT,
                   help=f"largest share of invalid frames in a fitted window (default {MAX_INVALID_DEFAULT:g})")
    p.add_argument("--signal", help="column to fit (default: angle if present, else x0)")
    p.add_argument("--fps", type=float, help="override the time stamps with this frame rate (1/s)")
    p.add_argument("--seed", type=int, default=0, help="series seed; window k is fitted with a seed from SeedSequence([seed, k])")
    p.add_argument("--force-draws", type=int, default=200, help="posterior draws of u(t) per window (default 200)")
    p.add_argument("--rest", help="rest position X or X,SD in signal units (default: the card's rule)")
    p.add_argument("--reference-wind", help="MEAN,SD in m/s: a measured mean wind speed (wind cards)")
    p.add_argument("--f0-range", help="LOW,HIGH in Hz: replace the card's prior on f0 by log-uniform over it")
    p.add_argument("--reports", action="store_true", help="also write each window's report (OUT/windows/<k>/report/)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--jobs", type=int, default=None, help="local worker processes (default: the cores available)")
    g.add_argument("--dask", metavar="ADDRESS", default=None, help="run on an existing Dask cluster, e.g. tcp://HOST:8786")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="series folder (created; reused to continue a run)")
    p.set_defaults(func=run)


def _pair(text, flag):
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise VidaInputError(f"{flag}: expected two numbers A,B, got {text!r}") from None
    return a, b


def run(args) -> int:
    from .._interrupts import preload
    from ..cards import load_card
    from ._run import run_series

    card = load_card(args.model)  # card errors before any work
    if args.force_draws < 0:
        raise VidaInputError("--force-draws must be >= 0")
    options = {"signal": args.signal, "fps": args.fps, "force_draws": args.force_draws, "rest": args.rest,
               "f0_range": _pair(args.f0_range, "--f0-range") if args.f0_range else None,
               "reference_wind": _pair(args.reference_wind, "--reference-wind") if args.reference_wind else None}
    options = {k: v for k, v in options.items() if v is not None}
    preload()
    stop_requested = []

    def _stop(signum, frame):  # Ctrl-C and `kill PID`: finished windows are kept, a rerun continues
        stop_requested.append(signum)
        raise KeyboardInterrupt

    previous = {signum: signal.signal(signum, _stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        s = run_series(args.tracks, args.out, card=card, window=args.window, step=args.step, max_invalid=args.max_invalid,
                       seed=args.seed, fit_options=options, reports=args.reports, jobs=args.jobs, dask=args.dask,
                       progress=not args.no_progress and sys.stderr.isatty(), command=args._argv,
                       should_stop=lambda: bool(stop_requested))
    except KeyboardInterrupt:
        print("vida series: interrupted; rerun the same command to finish", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)  # as vida calibrate: a pool stopped mid-message must not hang the exit
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    print(f"vida series: {len(s['windows'])} windows fitted ({s['n_new']} now), {len(s['skipped'])} skipped, "
          f"{len(s['failed'])} failed; {len(s['changes'])} change(s) above P > {s['change_check']['threshold']:.4f}")
    for c in s["changes"]:
        print(f"  {c['quantity']}: window {c['before_window']} -> {c['after_window']}, ratio {c['ratio_q50']:.4g} "
              f"[{c['ratio_q05']:.4g}, {c['ratio_q95']:.4g}], P = {c['probability']:.4f}")
    print(f"wrote {args.out}/series.csv, series.nc, series.json and index.html")
    return 0
