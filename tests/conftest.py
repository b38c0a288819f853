"""Shared fixtures: simulated records and a quick variant of the generic card."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vida_bayes.cards import load_card

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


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
