"""``vida calibrate``: argument parser and runner."""
from __future__ import annotations

import os
import signal
import sys

from .. import _args as A

#: Simulations in one run: more would not fit the task list in memory (and take years).
MAX_SIMS = 100_000


def register(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="simulation-based calibration of a model card (SBC ranks and interval coverage)",
        description="Draw parameters from the card's prior, simulate in the time domain, fit each simulation as "
        "`vida fit` does, and report the ranks of the truths among posterior draws (uniformity tests, "
        "ECDF plots) and the coverage of central 50/80/90/95 % intervals. Each finished simulation is "
        "appended to OUT/records.jsonl.gz; rerunning with the same --out continues the run.",
    )
    p.add_argument("--model", required=True, type=A.path, help="model card: a name in models/ or a TOML path")
    p.add_argument("--sims", type=A.positive_int, required=True, help="number of simulations in the run (>= 1)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--jobs", type=A.positive_int, default=None, help="local worker processes (default: the cores available)")
    g.add_argument("--dask", metavar="ADDRESS", type=A.name, default=None, help="run on an existing Dask cluster, e.g. tcp://HOST:8786")
    p.add_argument("--seed", type=A.seed, default=0, help="run seed; simulation i uses SeedSequence([seed, i]) (default 0)")
    p.add_argument("--duration", type=A.positive_float, default=60.0, help="simulated record length in seconds (default 60)")
    p.add_argument("--fps", type=A.positive_float, default=30.0, help="simulated frame rate (default 30)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change a card key, dotted (repeatable), e.g. --set phenomenon.branch_length_px=600")
    p.add_argument("--out", required=True, type=A.path, help="run folder (created; reused to continue a run)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._outputs import check_output_folder, output_lock

    if args.sims > MAX_SIMS:
        from .._errors import VidaInputError

        raise VidaInputError(f"--sims {args.sims}: at most {MAX_SIMS} simulations in a run")
    check_output_folder(args.out, inputs=[args.model])  # a run folder (run.json) is continued, not replaced
    with output_lock(args.out):  # one calibration per run folder at a time
        return _run_locked(args)


def _run_locked(args) -> int:
    import signal

    from .._interrupts import preload
    from ..card_set import load_card_with, parse_assignments
    from ._runner import run_calibration

    card = load_card_with(args.model, parse_assignments(args.set))  # card errors before any work
    preload()
    stop_requested = []

    def _stop(signum, frame):
        # Ctrl-C, and `kill PID` alike: finished simulations kept, report written.  Remembered as
        # well, in case a library swallows the KeyboardInterrupt: the run then stops after the
        # simulation in progress
        stop_requested.append(signum)
        raise KeyboardInterrupt

    previous = {signum: signal.signal(signum, _stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        s = run_calibration(
            card,
            args.sims,
            args.out,
            seed=args.seed,
            duration=args.duration,
            fps=args.fps,
            jobs=args.jobs,
            dask=args.dask,
            progress=not args.no_progress,
            command=args._argv,
            should_stop=lambda: bool(stop_requested),
        )
    except KeyboardInterrupt:
        # the finished simulations and the report are on disk. Exit at once: a worker stopped while
        # it was sending a result leaves the pool's manager thread waiting on a half-written
        # message, and the interpreter's exit would join that thread for ever
        signum = stop_requested[0] if stop_requested else signal.SIGINT
        name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
        print(f"vida calibrate: interrupted ({name}); the finished simulations and the report are kept in {args.out}",
              file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        from .._outputs import lock_path

        try:  # os._exit skips the lock's clean-up; the kernel releases the lock itself, the file is removed here
            os.unlink(lock_path(args.out))
        except OSError:
            pass
        os._exit(128 + int(signum))
    finally:  # called in-process (tests, notebooks): leave the caller's handlers as they were
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    worst = min(s["parameters"].items(), key=lambda kv: (kv[1]["uniformity_p"] if kv[1]["uniformity_p"] is not None else 1.0))
    print(
        f"{s['n_simulations']} simulations ({s['n_failed']} failed, {s['n_new']} new in {s['wall_time_s']:.0f} s); "
        f"lowest uniformity p = {worst[1]['uniformity_p']:.3g} ({worst[0]}); "
        f"90 % coverage of gamma = {s['parameters']['gamma']['coverage']['0.9']:.3f}"
        if worst[1]["uniformity_p"] is not None
        else f"{s['n_simulations']} simulations, all failed"
    )
    print(f"wrote {args.out}/index.html and {args.out}/summary.json")
    return 0
