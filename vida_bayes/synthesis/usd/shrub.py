"""Shrub as USD: each branch a linear ``BasisCurves`` whose points bend as ``phi(h) x'(t)``, sampled every frame.

In the stage's frame (metres, Z up, X = the image's right, Y = away from
the camera) the plant's base is the origin.  Branch ``i`` leans
``lean_deg`` from vertical in the X-Z plane; its rest axis is
``a = (sin lean, 0, cos lean)`` and it bends along
``p = wind_sign (cos lean, 0, -sin lean)`` (downwind), so vertex ``j`` at
height ``h_j = j l / segments`` is::

    P_j(t) = h_j a + phi(h_j) x'(t) p,    phi(h) = (h/l)^2 (6 - 4h/l + (h/l)^2) / 3

with ``x'`` the branch's tip displacement (``tip_displacement`` in
``trajectories.nc``).  Widths are the branch diameter ``diameter_m``.
"""
from __future__ import annotations

import numpy as np

from .._physics import beam_shape
from ._stage import bind_colour, set_samples, vida_attr


def branch_frames(scene):
    """Rest axis ``a`` and bending direction ``p`` of every branch, (B, 3) each, in the stage's frame."""
    th = np.radians([b["lean_deg"] for b in scene.items])
    axis = np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], axis=1)
    perp = np.stack([np.cos(th), np.zeros_like(th), -np.sin(th)], axis=1) * scene.p["wind_sign"]
    return axis, perp


def branch_points(scene, tips: np.ndarray, i: int) -> np.ndarray:
    """Vertices (F, segments + 1, 3) of branch ``i`` for its tip displacements ``tips`` (F,) in metres."""
    b = scene.items[i]
    axis, perp = branch_frames(scene)
    h = np.linspace(0.0, b["length_m"], scene.p["segments"] + 1)
    shape = beam_shape(h, b["length_m"])
    return h[None, :, None] * axis[i] + shape[None, :, None] * np.asarray(tips, dtype=float)[:, None, None] * perp[i]


def add_draw(stage, path: str, scene, traj: dict, d: int, tc: np.ndarray) -> None:
    """Author draw ``d``'s branches under ``path`` (an Xform) with one sample per time code ``tc``."""
    from pxr import Sdf, UsdGeom, Vt

    tips = traj["tip_displacement"].values[d]  # (F, B)
    for i, b in enumerate(scene.items):
        curve = UsdGeom.BasisCurves.Define(stage, f"{path}/branch_{i}")
        curve.CreateTypeAttr(UsdGeom.Tokens.linear)
        curve.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
        curve.CreateCurveVertexCountsAttr(Vt.IntArray([scene.p["segments"] + 1]))
        curve.CreateWidthsAttr(Vt.FloatArray([float(b["diameter_m"])]))
        curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        bind_colour(curve.GetPrim(), b["color"], f"branch_{i}")
        pts = branch_points(scene, tips[:, i], i).astype(np.float32)
        half = np.float32(b["diameter_m"] / 2)
        lo, hi = pts.min(axis=1) - half, pts.max(axis=1) + half
        set_samples(curve.CreatePointsAttr(), tc, pts, Vt.Vec3fArray.FromNumpy)
        set_samples(curve.CreateExtentAttr(), tc, np.stack([lo, hi], axis=1), Vt.Vec3fArray.FromNumpy)
        x = vida_attr(curve.GetPrim(), "tipDisplacement", Sdf.ValueTypeNames.Float, "m",
                      "tip displacement x' of this branch, perpendicular to its rest axis, + downwind")
        set_samples(x, tc, tips[:, i])
    wind = vida_attr(stage.GetPrimAtPath(path), "windSpeed", Sdf.ValueTypeNames.Float, "m/s",
                     "posterior wind speed V(t) at the plant (this draw)")
    set_samples(wind, tc, traj["wind_speed"].values[d])
