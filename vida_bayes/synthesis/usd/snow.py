"""Snow as USD: the flakes of one draw as a ``Points`` prim with positions and widths sampled every frame.

In the stage's frame (metres, Z up, X = the image's right) the flakes move
in the plane ``Y = 0`` of the frame they were simulated in: ``X`` = the
``x`` of ``trajectories.nc`` (from the frame's left edge), ``Z`` = its ``y``
(height above the bottom edge).  Positions wrap around that frame, as in
the clips.  Widths are the drawn flake's diameter, ``2 radius_px /
pixels_per_metre``, the same at every frame (sampled with the positions so
that a reader sees matching counts at every time).
"""
from __future__ import annotations

import numpy as np

from ._stage import bind_colour, set_samples, vida_attr


def flake_points(traj: dict, d: int) -> np.ndarray:
    """Positions (F, P, 3) of draw ``d``'s flakes in the stage's frame (m)."""
    x, y = np.asarray(traj["x"].values[d], dtype=np.float32), np.asarray(traj["y"].values[d], dtype=np.float32)
    return np.stack([x, np.zeros_like(x), y], axis=-1)


def add_draw(stage, path: str, scene, traj: dict, d: int, tc: np.ndarray) -> None:
    """Author draw ``d``'s flakes under ``path`` (an Xform) with one sample per time code ``tc``."""
    from pxr import Sdf, UsdGeom, Vt

    pts = flake_points(traj, d)
    n = pts.shape[1]
    width = np.full(n, 2 * scene.p["radius_px"] / scene.p["pixels_per_metre"], dtype=np.float32)
    flakes = UsdGeom.Points.Define(stage, f"{path}/flakes")
    bind_colour(flakes.GetPrim(), scene.p["color"], "flake")
    flakes.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    half = width[0] / 2
    set_samples(flakes.CreatePointsAttr(), tc, pts, Vt.Vec3fArray.FromNumpy)
    set_samples(flakes.CreateWidthsAttr(), tc, [width] * len(tc), Vt.FloatArray.FromNumpy)
    set_samples(flakes.CreateExtentAttr(), tc, np.stack([pts.min(axis=1) - half, pts.max(axis=1) + half], axis=1),
                Vt.Vec3fArray.FromNumpy)
    wind = vida_attr(stage.GetPrimAtPath(path), "windSpeed", Sdf.ValueTypeNames.Float, "m/s",
                     "posterior wind speed V(t) at the observed tree (this draw); a flake at downwind distance s "
                     "feels it s / mean(V) later")
    set_samples(wind, tc, traj["wind_speed"].values[d])
