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

from ._api import synth

__all__ = ["synth"]

from .._callable import make_callable  # noqa: E402

make_callable(__name__, "synth")
