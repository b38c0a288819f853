"""The synthetic scenes: one module per scene on :class:`~.base.Scene`."""
from __future__ import annotations

from .base import Drive, Scene, Var
from .boats import Boats
from .shrub import Shrub
from .snow import Snow

#: ``--scene`` name -> scene class.
SCENES = {cls.name: cls for cls in (Shrub, Snow, Boats)}

__all__ = ["SCENES", "Scene", "Drive", "Var", "Shrub", "Snow", "Boats"]
