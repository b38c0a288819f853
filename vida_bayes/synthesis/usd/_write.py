"""Assemble and write the two kinds of stage: a synthesis batch and the phenomenon draws alone."""
from __future__ import annotations

import numpy as np

from ..._io import atomic_path
from . import boats, shrub, snow
from ._stage import ROOT, add_draw_variants, new_stage, require_pxr, save, set_samples, time_codes, vida_attr

#: Scene name -> function authoring one draw's prims: ``add_draw(stage, path, scene, traj, d, tc)``.
WRITERS = {"shrub": shrub.add_draw, "snow": snow.add_draw, "boats": boats.add_draw}

_PHENOMENON = {"wind": ("windSpeed", "m/s", "posterior wind speed V(t) at the observed tree"),
               "waves": ("eta", "m", "posterior wave elevation eta(t) at the observed boat")}


def write_batch(path, scene, traj: dict, idx, t_start: float, fps: float, provenance: dict) -> list:
    """Write a synthesis batch as a USD stage at ``path`` (atomically); returns the ``draw`` variant names.

    Parameters
    ----------
    path : path
        ``.usdc`` (binary) or ``.usda`` (text).
    scene : Scene
        The scene object that simulated ``traj`` (its card gives the geometry).
    traj : dict
        ``{name: Var}`` as written to ``trajectories.nc``: (draw, frame[, object]).
    idx : sequence of int
        The phenomenon draw behind each trajectory draw.
    t_start, fps : float
        Time of the first frame (s) and the frame rate (frames per s).
    provenance : dict
        Recorded in ``customLayerData["vida_bayes"]``.
    """
    Usd, UsdGeom, Sdf, _, _ = require_pxr()
    n_frames = next(iter(traj.values())).values.shape[1]
    tc = time_codes(t_start, fps, n_frames)
    stage, root = new_stage(fps, tc, provenance,
                            f"vida_bayes {scene.name} batch: {len(idx)} posterior draws, VariantSet 'draw' "
                            "(draw_<k> or ensemble)")
    add = WRITERS[scene.name]
    paths = []
    for d, j in enumerate(idx):
        p = f"{ROOT}/draw_{d}"
        prim = UsdGeom.Xform.Define(stage, p).GetPrim()
        vida_attr(prim, "phenomenonDraw", Sdf.ValueTypeNames.Int, "-",
                  "index of this draw in the fit's phenomenon.nc").Set(int(j))
        add(stage, p, scene, traj, d, tc)
        paths.append(p)
    names = add_draw_variants(stage, root, paths)
    with atomic_path(path) as tmp:
        save(stage, tmp)
    return names


def write_phenomenon(path, kind: str, series: np.ndarray, all_series: np.ndarray, idx, t_start: float, dt: float,
                     provenance: dict) -> None:
    """Write the phenomenon draws alone as sampled attributes on ``/VIDA/phenomenon`` at ``path`` (atomically).

    ``series`` (D, N): the exported draws (indices ``idx`` into
    ``all_series``, every draw of ``phenomenon.nc``, from which the median
    and 5 %/95 % quantiles are taken), sampled every ``dt`` s from
    ``t_start``; ``kind`` is ``"wind"`` or ``"waves"``.
    """
    Usd, UsdGeom, Sdf, Vt, _ = require_pxr()
    fps = 1.0 / dt
    tc = time_codes(t_start, fps, series.shape[1])
    name, units, doc = _PHENOMENON[kind]
    stage, _ = new_stage(fps, tc, provenance, f"vida_bayes {kind} phenomenon: {len(idx)} posterior draws of vida:{name}")
    prim = UsdGeom.Scope.Define(stage, f"{ROOT}/phenomenon").GetPrim()
    q05, q50, q95 = np.percentile(np.asarray(all_series, dtype=float), [5, 50, 95], axis=0)
    vida_attr(prim, "phenomenonDraws", Sdf.ValueTypeNames.IntArray, "-",
              "index in the fit's phenomenon.nc of each exported draw, in the order of the draw_<k> attributes"
              ).Set(Vt.IntArray([int(j) for j in idx]))
    for k, j in enumerate(idx):
        set_samples(vida_attr(prim, f"{name}:draw_{k}", Sdf.ValueTypeNames.Float, units,
                              f"{doc}, posterior draw #{int(j)}"), tc, series[k])
    for label, q, what in (("median", q50, "median"), ("q05", q05, "5 % quantile"), ("q95", q95, "95 % quantile")):
        set_samples(vida_attr(prim, f"{name}:{label}", Sdf.ValueTypeNames.Float, units,
                              f"{doc}, pointwise {what} over every posterior draw in phenomenon.nc"), tc, q)
    with atomic_path(path) as tmp:
        save(stage, tmp)
