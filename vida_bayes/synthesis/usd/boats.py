"""Boats as USD: each boat an ``Xform`` with sampled heave, pitch and roll over a simple hull mesh and mast.

Stage frame: metres, Z up, X along the observed boat's pitch axis (the
image's right), Y across it (away from the camera); the observed boat is at
the origin and the still water is ``Z = 0``.  Boat ``i``'s transform is, in
USD's ``xformOpOrder`` (the first op outermost)::

    xformOp:translate          (x_m, y_m, heave(t))                 sampled, m (float3)
    xformOp:rotateZ:heading    heading_deg                          constant, degrees
    xformOp:rotateY:pitch      -degrees(pitch(t))                   sampled; pitch is bow up positive and
                                                                    USD turns +X (the bow) down for +angles about +Y
    xformOp:rotateX:roll       degrees(roll(t))                     sampled; roll is +Y side up positive

In the boat's own frame the bow points along +X, the waterline is
``Z = 0``: the hull is a block of length ``L``, beam ``B`` and height ``H``
from ``Z = -draft`` to ``H - draft`` with a pointed bow, and the mast a
cylinder of ``mast_m`` on the deck.  ``vida:eta`` on the boat is the wave
elevation at the boat (m), the phenomenon that moves it.
"""
from __future__ import annotations

import numpy as np

from ._stage import bind_colour, set_samples, vida_attr


def hull_mesh(length: float, beam: float, draft: float, height: float):
    """Points (10, 3), face vertex counts and indices of a pointed block hull, faces wound outward (right-handed)."""
    half_l, half_b = length / 2, beam / 2
    outline = [(-half_l, -half_b), (0.25 * length, -half_b), (half_l, 0.0), (0.25 * length, half_b), (-half_l, half_b)]
    z0, z1 = -draft, height - draft
    pts = [(x, y, z0) for x, y in outline] + [(x, y, z1) for x, y in outline]
    n = len(outline)
    counts, idx = [n, n], list(range(n))[::-1] + list(range(n, 2 * n))  # bottom faces down, deck up
    for a in range(n):
        b = (a + 1) % n
        counts.append(4)
        idx += [a, b, n + b, n + a]
    return np.asarray(pts, dtype=np.float32), counts, idx


def boat_ops(traj: dict, d: int, i: int):
    """Sampled transform of boat ``i`` in draw ``d``: heave (m), ``rotateY:pitch`` and ``rotateX:roll`` (degrees)."""
    heave = np.asarray(traj["heave"].values[d, :, i], dtype=float)
    return heave, -np.degrees(np.asarray(traj["pitch"].values[d, :, i], dtype=float)), \
        np.degrees(np.asarray(traj["roll"].values[d, :, i], dtype=float))


def add_draw(stage, path: str, scene, traj: dict, d: int, tc: np.ndarray) -> None:
    """Author draw ``d``'s boats under ``path`` (an Xform) with one sample per time code ``tc``."""
    from pxr import Gf, Sdf, UsdGeom, Vt

    for i, b in enumerate(scene.items):
        boat = UsdGeom.Xform.Define(stage, f"{path}/boat_{i}")
        heave, pitch_deg, roll_deg = boat_ops(traj, d, i)
        move = boat.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat)  # float: half the file, mm-exact at km
        for t, z in zip(tc, heave):
            move.Set(Gf.Vec3f(b["x_m"], b["y_m"], float(z)), float(t))
        boat.AddRotateZOp(opSuffix="heading").Set(float(b["heading_deg"]))
        set_samples(boat.AddRotateYOp(opSuffix="pitch"), tc, pitch_deg)
        set_samples(boat.AddRotateXOp(opSuffix="roll"), tc, roll_deg)
        pts, counts, idx = hull_mesh(b["length_m"], b["beam_m"], b["draft_m"], b["height_m"])
        hull = UsdGeom.Mesh.Define(stage, f"{path}/boat_{i}/hull")
        hull.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
        hull.CreateFaceVertexCountsAttr(Vt.IntArray(counts))
        hull.CreateFaceVertexIndicesAttr(Vt.IntArray(idx))
        hull.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        hull.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(axis=0), pts.max(axis=0)])))
        bind_colour(hull.GetPrim(), b["color"], f"boat_{i}")
        if b["mast_m"] > 0:
            radius = 0.04 * b["beam_m"]
            mast = UsdGeom.Cylinder.Define(stage, f"{path}/boat_{i}/mast")
            mast.CreateAxisAttr(UsdGeom.Tokens.z)
            mast.CreateHeightAttr(float(b["mast_m"]))
            mast.CreateRadiusAttr(float(radius))
            mast.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(-radius, -radius, -b["mast_m"] / 2),
                                                 Gf.Vec3f(radius, radius, b["mast_m"] / 2)]))
            mast.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, b["height_m"] - b["draft_m"] + b["mast_m"] / 2))
            bind_colour(mast.GetPrim(), b["color"], f"boat_{i}")
        eta = vida_attr(boat.GetPrim(), "eta", Sdf.ValueTypeNames.Float, "m",
                        "posterior wave elevation eta(t) at this boat (this draw), up positive")
        set_samples(eta, tc, traj["eta"].values[d, :, i])
