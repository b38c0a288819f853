"""What every VIDA USD stage shares: the pxr import, stage metadata, provenance, the ``draw`` VariantSet, attributes."""
from __future__ import annotations

import numpy as np

from ..._errors import VidaInputError

#: The one line ``--usd`` prints when ``pxr`` cannot be imported.
INSTALL_HINT = "--usd needs Pixar's USD Python modules (pxr), which are not installed: pip install 'vida_bayes[usd]' (or pip install usd-core)"

#: The root prim of every stage (its ``defaultPrim``).
ROOT = "/VIDA"


def require_pxr():
    """Import and return ``(Usd, UsdGeom, Sdf, Vt, Gf)``; a :class:`VidaInputError` naming what to install if absent."""
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt
    except ImportError:  # usd-core not installed (or a broken install)
        raise VidaInputError(INSTALL_HINT) from None
    return Usd, UsdGeom, Sdf, Vt, Gf


def time_codes(t_start: float, fps: float, n: int) -> np.ndarray:
    """USD time codes of ``n`` frames at ``fps`` from ``t_start`` s: ``t_start * fps + k`` (time code = seconds x fps)."""
    return float(t_start) * float(fps) + np.arange(n, dtype=float)


def _vt(value):
    """A Python value as something ``customLayerData`` stores with a type (lists become typed Vt arrays)."""
    from pxr import Vt

    if isinstance(value, dict):
        return {str(k): _vt(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(np.asarray(value).ravel()) if isinstance(value, np.ndarray) else list(value)
        if all(isinstance(v, (bool, np.bool_)) for v in items):
            return Vt.BoolArray(items)
        if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in items):
            return Vt.IntArray([int(v) for v in items])
        if all(isinstance(v, (int, float, np.integer, np.floating)) for v in items):
            return Vt.DoubleArray([float(v) for v in items])
        return Vt.StringArray([str(v) for v in items])
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, bool, int, float)):
        return value
    return str(value)


def new_stage(fps: float, tc: np.ndarray, provenance: dict, doc: str):
    """An in-memory stage in metres, Z up, timed at ``fps`` over time codes ``tc``, with ``provenance`` recorded.

    ``provenance`` goes into the root layer's ``customLayerData`` under the
    key ``vida_bayes`` (``None`` values left out, lists as typed arrays).
    Returns ``(stage, root_prim)``; the root is an ``Xform`` at :data:`ROOT`
    and the stage's ``defaultPrim``.
    """
    Usd, UsdGeom, Sdf, _, _ = require_pxr()
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.SetTimeCodesPerSecond(float(fps))
    stage.SetFramesPerSecond(float(fps))
    stage.SetStartTimeCode(float(tc[0]))
    stage.SetEndTimeCode(float(tc[-1]))
    layer = stage.GetRootLayer()
    layer.documentation = doc
    layer.customLayerData = {"vida_bayes": _vt(provenance)}
    root = UsdGeom.Xform.Define(stage, ROOT).GetPrim()
    Usd.ModelAPI(root).SetKind("assembly")
    stage.SetDefaultPrim(root)
    return stage, root


def vida_attr(prim, name: str, type_name, units: str, doc: str):
    """A custom ``vida:<name>`` attribute on ``prim`` with its documentation and ``customData.units``."""
    attr = prim.CreateAttribute(f"vida:{name}", type_name, custom=True)
    attr.SetDocumentation(doc)
    attr.SetCustomDataByKey("units", units)
    return attr


def set_samples(attr, tc: np.ndarray, values, make=None) -> None:
    """Author one time sample per time code: ``values[k]`` at ``tc[k]`` (``make`` converts each, e.g. to a Vt array)."""
    from pxr import Usd

    for k, t in enumerate(tc):
        v = values[k]
        attr.Set(make(v) if make is not None else float(v), Usd.TimeCode(float(t)))


def add_draw_variants(stage, root, draw_paths: list) -> list:
    """The ``draw`` VariantSet on ``root``: ``draw_<k>`` keeps only draw ``k`` active, ``ensemble`` keeps every draw.

    Each draw's prims are authored once, outside the variants; a variant only
    deactivates (``active = false``) the other draws, so switching costs
    nothing in file size.  The selection is ``ensemble``.  Returns the
    variant names, draws first.
    """
    vset = root.GetVariantSets().AddVariantSet("draw")
    names = [f"draw_{k}" for k in range(len(draw_paths))] + ["ensemble"]
    for name in names:
        vset.AddVariant(name)
    for k, name in enumerate(names[:-1]):
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            for j, path in enumerate(draw_paths):
                if j != k:
                    stage.OverridePrim(path).SetActive(False)
    vset.SetVariantSelection("ensemble")
    return names


def save(stage, path) -> None:
    """Write the stage's root layer to ``path`` (format from its extension: ``.usdc`` binary, ``.usda`` text)."""
    if not stage.GetRootLayer().Export(str(path)):
        raise VidaInputError(f"USD could not write '{path}'; check the folder is writable and the name ends in .usd, .usda or .usdc")


def bind_colour(prim, rgb, name: str) -> None:
    """Give ``prim`` the card colour ``rgb`` (0..255): ``displayColor`` and a bound ``UsdPreviewSurface`` material.

    The material ``/VIDA/looks/<name>`` is made once per stage and shared
    (renderers ignore ``displayColor``; Blender, Houdini and Omniverse read
    ``UsdPreviewSurface``).  Colours are the card's values / 255, as linear.
    """
    from pxr import Gf, Sdf, UsdGeom, UsdShade, Vt

    colour = Gf.Vec3f(*(float(c) / 255.0 for c in rgb))
    UsdGeom.Gprim(prim).CreateDisplayColorAttr(Vt.Vec3fArray([colour]))
    stage = prim.GetStage()
    path = f"{ROOT}/looks/{name}"
    mat = UsdShade.Material.Get(stage, path)
    if not mat:
        UsdGeom.Scope.Define(stage, f"{ROOT}/looks")
        mat = UsdShade.Material.Define(stage, path)
        shader = UsdShade.Shader.Define(stage, f"{path}/surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(colour)
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
        mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
