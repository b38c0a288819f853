"""Where the shipped cards are: ``models/`` of the source tree, installed as ``vida_bayes.models``.

The model cards (``models/*.toml``) and the scene cards (``models/scenes/*.toml``) live at the
top of the repository, where users read them.  The packaging maps that folder to the package
``vida_bayes.models`` (setuptools' ``package_dir``), so a wheel carries them and
:mod:`importlib.resources` finds them wherever the package is installed.  Run from a source
tree that was never installed, the folder next to the package is used directly.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=None)
def models_dir() -> Path:
    """The folder of the shipped model cards (``models/``; scene cards in its ``scenes/``)."""
    try:
        from importlib.resources import files

        root = Path(str(files("vida_bayes.models")))
    except ModuleNotFoundError:  # a source tree on sys.path, not installed
        root = Path(__file__).resolve().parent.parent / "models"
    return root


def scenes_dir() -> Path:
    """The folder of the shipped scene cards (``models/scenes/``)."""
    return models_dir() / "scenes"
