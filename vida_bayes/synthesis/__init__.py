"""Synthesis (paper §4.4, §5.2): drive synthetic objects with posterior draws of the phenomenon.

``vida synth FIT_DIR --scene shrub|snow|boats --draws N [--video SOURCE] --out DIR``
turns each selected draw of the wind ``V(t)`` or wave elevation ``eta(t)`` into
the trajectory of a synthetic scene with its own physics (``scenes/``), writes
the trajectories (``trajectories.nc``, ``draw_<k>.csv``) and renders one clip
per draw plus an ensemble clip where the posterior spread shows.  The physics
is array-first in ``_physics.py``; OpenCV and matplotlib are imported only
when rendering.
"""
from __future__ import annotations

from ._api import synthesize
from ._card import RENDER_KEYS, load_scene_card
from ._fit import FitInputs, read_fit, select_draws
from .scenes import SCENES, Drive

__all__ = [
    "RENDER_KEYS",
    "SCENES",
    "Drive",
    "FitInputs",
    "load_scene_card",
    "read_fit",
    "select_draws",
    "synthesize",
]
