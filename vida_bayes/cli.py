"""The ``vida`` command line: one subcommand per pipeline stage.

Each stage keeps its own argument parser in ``vida_bayes/<stage>/_cli.py``
with a ``register(subparsers)`` function that adds the subcommand and sets
``func`` to the function that runs it.  This module dispatches, and makes
every command fail the same way:

* a bad argument: one line from :class:`~vida_bayes._args.OneLineArgumentParser`,
  exit status 2;
* :class:`~vida_bayes._errors.VidaInputError`: ``vida <command>: error:
  <message>`` on one line, exit status 2;
* Ctrl-C (SIGINT) and ``kill`` (SIGTERM) alike: the command stops, removes
  what it was staging, says so in one line and exits with 130 or 143
  (128 + the signal's number).

The stage parsers are loaded without their packages, whose ``__init__``
imports NumPy and SciPy: argument and path errors are answered before any
heavy import.
"""
from __future__ import annotations

import importlib
import importlib.util
import os
import signal
import sys
import threading
from pathlib import Path

from ._args import OneLineArgumentParser
from ._errors import VidaInputError

#: Stage modules, in pipeline order, that register subcommands.
STAGES = (
    "vida_bayes.simulate._cli",
    "vida_bayes.track._cli",
    "vida_bayes.fit._cli",
    "vida_bayes.report._cli",
    "vida_bayes.synthesis._cli",
    "vida_bayes.export._cli",
    "vida_bayes.calibration._cli",
    "vida_bayes.series._cli",
    "vida_bayes.demo._cli",
    "vida_bayes.cards_cli",
)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that it unwinds (and cleans up) as for Ctrl-C."""

    signum = signal.SIGTERM


def _raise_terminated(signum, frame):
    raise Terminated


def _load_stage_cli(name: str):
    """Import a stage's ``_cli`` module without running its package's ``__init__`` (when not yet imported)."""
    if name in sys.modules:
        return sys.modules[name]
    package = name.rpartition(".")[0]
    if package in sys.modules:
        return importlib.import_module(name)
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).parent / package.rpartition(".")[2] / "_cli.py")
    if spec is None or not Path(spec.origin).is_file():
        return None  # a stage not built yet
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def build_parser() -> OneLineArgumentParser:
    from . import __version__

    parser = OneLineArgumentParser(
        prog="vida",
        description="Video Input Driven Animation, made Bayesian: track an oscillating object, "
        "infer the force behind its motion with credible bands, and drive synthetic objects with it.",
    )
    parser.add_argument("--version", action="version", version=f"vida_bayes {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineArgumentParser)
    for name in STAGES:
        module = _load_stage_cli(name)
        if module is not None:
            module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # FFmpeg (inside OpenCV) prints its own complaints about a file that is not a video ("moov atom not
    # found") on stderr before our one-line error; keep it quiet unless the user asked for its messages
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (2, message printed), --help or --version (0): a status to return
        return exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    args._argv = list(sys.argv if argv is None else ["vida", *argv])
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main_thread else None
    try:
        result = args.func(args)
    except VidaInputError as exc:
        msg = " ".join(str(exc).split())  # exactly one line
        print(f"vida {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
        print(f"vida {args.command}: interrupted ({name}); no partial output left", file=sys.stderr)
        return 128 + int(signum)
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
