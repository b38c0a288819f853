"""The ``vida`` command line: one subcommand per pipeline stage.

Each stage keeps its own argument parser in ``vida_bayes/<stage>/_cli.py``
with a ``register(subparsers)`` function that adds the subcommand and sets
``func`` to the function that runs it.  This module only dispatches and turns
:class:`~vida_bayes._errors.VidaInputError` into a one-line message with exit
status 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from ._errors import VidaInputError

#: Stage modules, in pipeline order, that register subcommands.
STAGES = (
    "vida_bayes.simulate._cli",
    "vida_bayes.track._cli",
    "vida_bayes.fit._cli",
    "vida_bayes.report._cli",
    "vida_bayes.synthesis._cli",
    "vida_bayes.calibration._cli",
    "vida_bayes.series._cli",
    "vida_bayes.demo._cli",
)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="vida",
        description="Video Input Driven Animation, made Bayesian: track an oscillating object, "
        "infer the force behind its motion with credible bands, and drive synthetic objects with it.",
    )
    parser.add_argument("--version", action="version", version=f"vida_bayes {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in STAGES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a stage not built yet
            if exc.name and exc.name.startswith("vida_bayes"):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    args._argv = list(sys.argv if argv is None else ["vida", *argv])
    try:
        result = args.func(args)
    except VidaInputError as exc:
        msg = " ".join(str(exc).split())  # exactly one line
        print(f"vida {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vida {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
