"""The argument parser every ``vida`` subcommand shares, and the value types its options use.

Only the standard library is imported here: a bad argument is answered
before NumPy, SciPy, ArviZ or OpenCV are loaded.
"""
from __future__ import annotations

import argparse
import math


class OneLineArgumentParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors take one line.

    argparse prints the whole usage block before an error; this parser
    prints ``vida <command>: error: <what is wrong>; see 'vida <command>
    --help'`` and exits with status 2.  Subparsers made with
    ``add_subparsers`` are of the same class (argparse's default), so every
    subcommand answers the same way.
    """

    def error(self, message: str):  # noqa: D102 (argparse's hook)
        message = " ".join(str(message).split())
        head, sep, tail = message.partition(": expected one argument")
        if sep and head.startswith("argument --"):
            # '--f0-range -1,3': argparse takes a value starting with '-' for an option
            option = head[len("argument "):].split("/")[0]
            message = f"{head}: expected one value (a value starting with '-' is written {option}=VALUE){tail}"
        self.exit(2, f"{self.prog}: error: {message}; see '{self.prog} --help'\n")


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r} (not finite)")
    return value


def finite_float(text: str) -> float:
    """A finite number (``nan`` and ``inf`` refused)."""
    return _number(text, "a finite number")


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text, "a number > 0")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text, "a number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def _integer(text: str, low: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def seed(text: str) -> int:
    """A random seed: an integer >= 0 (NumPy's seed sequences refuse negative ones)."""
    return _integer(text, 0, "an integer >= 0")


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    return _integer(text, 0, "an integer >= 0")


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _integer(text, 1, "an integer >= 1")


def path(text: str) -> str:
    """A non-empty path (``''`` would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a path, got an empty string")
    return text



def name(text: str) -> str:
    """A non-empty name (a column, a card)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a name, got an empty string")
    return text
