"""The common shape of a synthetic scene.

A scene is one small class: which phenomenon it needs, its card keys, a
``simulate`` that turns the selected posterior draws into trajectories
(numpy arrays, physical units, one row per output frame), and a ``draw`` that
renders one draw at one frame with OpenCV.  Adding a scene is copying one of
``shrub.py``, ``snow.py``, ``boats.py``, changing the physics, adding a card
in ``models/scenes/`` and a line to ``scenes/__init__.py``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Var:
    """One trajectory variable: ``values`` (draw, frame, object) or (draw, frame), with units."""

    values: np.ndarray
    units: str
    doc: str

    @property
    def per_object(self) -> bool:
        return self.values.ndim == 3


@dataclass
class Drive:
    """What a scene is driven with (every time axis from 0 = the fit's first sample).

    Attributes
    ----------
    series : ndarray (D, N)
        The selected phenomenon draws: wind speed V (m/s) or elevation eta (m).
    dt : float
        Their sample spacing (s).
    attrs : dict
        ``phenomenon.nc`` attributes (e.g. ``wave_direction_deg``).
    t_frames : ndarray (F,)
        Output frame times (s).
    width, height : int
        Frame size in pixels.
    rng : numpy.random.Generator
        For the scene's own randomness (e.g. snow's starting positions),
        shared by every draw so that draws differ only by their phenomenon.
    """

    series: np.ndarray
    dt: float
    attrs: dict
    t_frames: np.ndarray
    width: int
    height: int
    rng: np.random.Generator


def bgr(rgb) -> tuple:
    """An (R, G, B) card colour as OpenCV's (B, G, R)."""
    r, g, b = rgb
    return (int(b), int(g), int(r))


SHIFT = 4  # fixed-point bits for sub-pixel OpenCV drawing
_ONE = 1 << SHIFT


def fixed(pts) -> np.ndarray:
    """Pixel coordinates (..., 2) as OpenCV fixed-point integers (``shift=SHIFT``)."""
    return np.round(np.asarray(pts, dtype=float) * _ONE).astype(np.int32)


class Scene:
    """Base class: subclasses set the class attributes and implement ``simulate`` and ``draw``."""

    #: Scene name, as given to ``--scene`` (and the name of its card in ``models/scenes``).
    name: str = ""
    #: The phenomenon it needs from the fit folder: ``"wind"`` or ``"waves"``.
    needs: str = ""
    #: Name of the object list in the card (``[[branch]]``) or ``None``.
    objects: str | None = None
    #: Keys of the ``[scene]`` table and of each object (``{name: Key}``).
    scene_keys: dict = {}
    object_keys: dict = {}
    #: Trajectory variables written to each ``draw_<k>.csv`` (columns ``<var><i>`` per object).
    csv_vars: tuple = ()
    #: The variable whose spread across draws ``synth_summary.json`` reports.
    primary: str = ""

    def __init__(self, card: dict):
        self.card = card
        self.p = card["scene"]
        self.items = card.get(self.objects, []) if self.objects else []

    @classmethod
    def check_card(cls, card: dict, where: str) -> None:
        """Checks that involve several keys (each key alone is checked by the schema)."""

    def simulate(self, drive: Drive) -> dict:
        """Trajectories ``{name: Var}`` for every selected draw at every frame."""
        raise NotImplementedError

    def draw(self, img: np.ndarray, traj: dict, d: int, k: int) -> None:
        """Draw draw ``d`` at frame ``k`` onto ``img`` (BGR uint8, in place)."""
        raise NotImplementedError
