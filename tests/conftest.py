"""Shared fixtures: simulated records, a quick variant of the generic card, a terminal's signals."""
from __future__ import annotations

import dataclasses
import signal
from pathlib import Path

import numpy as np
import pytest

from vida_bayes.cards import load_card

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


def _as_from_a_terminal() -> None:
    """SIGINT and SIGTERM as a shell's foreground command has them: default, not blocked.

    A child inherits an ignored SIGINT (Python then installs no handler, as ``nohup`` wants) and a
    blocked signal mask from whatever ran the tests (seen under pytest-xdist: the child ignored
    Ctrl-C); a test of a user's Ctrl-C and ``kill`` starts its command as a terminal would.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


@pytest.fixture(scope="session")
def terminal_signals():
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child's signals as from a terminal."""
    return _as_from_a_terminal


@pytest.fixture(scope="session")
def generic_card():
    return load_card("generic_oscillator")


@pytest.fixture(scope="session")
def quick_card(generic_card):
    """The generic card with a short sampler run: for tests of plumbing, not of convergence."""
    s = dataclasses.replace(generic_card.sampler, min_steps=250, max_steps=750, check_every=250, n_starts=3)
    return dataclasses.replace(generic_card, sampler=s)


def write_card(tmp_path, text: str, name="card.toml") -> Path:
    base = (ROOT / "models" / "generic_oscillator.toml").read_text()
    p = tmp_path / name
    p.write_text(base + "\n" + text if text.startswith("#append") else text)
    return p


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
