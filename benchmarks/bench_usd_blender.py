"""A real USD client: Blender (``bpy`` from PyPI) imports a ``vida synth --usd`` boats stage.

Not a test: the ``bpy`` wheel is ~370 MB and lives in its own venv (Blender
5.0's module needs Python 3.11)::

    python3.11 -m venv /work/bpyvenv && /work/bpyvenv/bin/python -m pip install bpy
    .venv/bin/python benchmarks/bench_usd_blender.py --stage DIR/boats.usdc \\
        --blender-python /work/bpyvenv/bin/python --out reports/usd

With the project's Python (and ``pxr``) it writes, for every variant of the
``draw`` VariantSet, a two-line selector layer that sublayers the stage and
selects that variant, and computes with ``pxr`` the world transform of
``boat_0`` of each draw at a few frames.  Blender then imports each selector
(``bpy.ops.wm.usd_import``), reports the scene's frame range and the same
transforms (``matrix_world`` after ``frame_set``), and renders one frame of
the ensemble (Cycles on the CPU, small) to ``usd_blender_ensemble.png``.
The two sets of transforms are compared and everything goes to
``bench_usd_blender.md`` / ``.json`` in ``--out``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

BLENDER_SCRIPT = textwrap.dedent(
    r'''
    import json, math, sys, time
    import bpy
    from mathutils import Vector

    job = json.load(open(sys.argv[1]))
    out = {"blender": bpy.app.version_string, "variants": {}}

    def draw_of(obj):
        p = obj.parent
        while p is not None and not p.name.startswith("draw_"):
            p = p.parent
        return None if p is None else int(p.name.split(".")[0].split("_")[1])

    for name, path in job["selectors"].items():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        t0 = time.perf_counter()
        bpy.ops.wm.usd_import(filepath=path, set_frame_range=True)
        sc = bpy.context.scene
        rec = {"import_s": time.perf_counter() - t0, "frame_start": sc.frame_start, "frame_end": sc.frame_end,
               "fps": sc.render.fps / sc.render.fps_base, "n_objects": len(bpy.data.objects),
               "draws": sorted({d for d in (draw_of(o) for o in bpy.data.objects) if d is not None}),
               "boat_0": {}}
        for obj in bpy.data.objects:
            if obj.name.split(".")[0] == "boat_0" and draw_of(obj) is not None:
                mats = {}
                for f in job["frames"]:
                    sc.frame_set(f)
                    mats[str(f)] = [list(r) for r in obj.matrix_world]
                rec["boat_0"][str(draw_of(obj))] = mats
        rec["custom_properties"] = sorted({k for o in bpy.data.objects for k in o.keys()})[:20]
        out["variants"][name] = rec
        if name == "ensemble":
            sc.frame_set(job["render_frame"])
            bpy.ops.mesh.primitive_plane_add(size=400, location=(0, 0, 0))
            water = bpy.context.object
            mat = bpy.data.materials.new("water")
            mat.diffuse_color = (0.16, 0.27, 0.43, 1)
            mat.use_nodes = True
            mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.05, 0.12, 0.25, 1)
            water.data.materials.append(mat)
            target = bpy.data.objects.new("target", None)
            sc.collection.objects.link(target)
            target.location = job["look_at"]
            cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
            sc.collection.objects.link(cam)
            cam.location = job["camera"]
            cam.data.lens = 35
            c = cam.constraints.new("TRACK_TO")
            c.target, c.track_axis, c.up_axis = target, "TRACK_NEGATIVE_Z", "UP_Y"
            sc.camera = cam
            sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
            sun.data.energy = 3.0
            sun.rotation_euler = tuple(math.radians(a) for a in job["sun_rotation_deg"])
            sc.collection.objects.link(sun)
            world = bpy.data.worlds.new("sky")
            world.use_nodes = True
            world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.55, 0.7, 0.85, 1)
            sc.world = world
            try:
                sc.render.engine = "CYCLES"
                sc.cycles.device = "CPU"
                sc.cycles.samples = job["samples"]
                engine = "CYCLES"
            except Exception as exc:  # a build without Cycles
                engine = f"BLENDER_EEVEE (Cycles unavailable: {exc})"
                sc.render.engine = "BLENDER_EEVEE"
            sc.render.resolution_x, sc.render.resolution_y = job["resolution"]
            sc.render.resolution_percentage = 100
            sc.render.filepath = job["png"]
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            out["render"] = {"engine": engine, "seconds": time.perf_counter() - t0, "frame": job["render_frame"],
                             "resolution": job["resolution"], "samples": job["samples"]}
    if job.get("shrub"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.usd_import(filepath=job["shrub"], set_frame_range=True)
        sc = bpy.context.scene
        tips = {}
        for obj in bpy.data.objects:
            if obj.name.split(".")[0] == "branch_0" and draw_of(obj) is not None:
                per = {}
                for f in job["shrub_frames"]:
                    sc.frame_set(f)
                    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
                    per[str(f)] = list(ev.data.points[len(ev.data.points) - 1].position)
                tips[str(draw_of(obj))] = {"type": obj.type, "tip": per}
        out["shrub"] = {"frame_start": sc.frame_start, "frame_end": sc.frame_end, "branch_0": tips}
    json.dump(out, open(sys.argv[2], "w"), indent=1)
    '''
)


def expected_transforms(stage_path: Path, frames):
    """Per draw, boat_0's world matrix (row-vector convention, as pxr gives it) at ``frames``, from pxr."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(stage_path))
    cache = UsdGeom.XformCache()
    out = {}
    for prim in stage.GetDefaultPrim().GetChildren():
        if not prim.GetName().startswith("draw_"):
            continue
        boat = prim.GetChild("boat_0")
        mats = {}
        for f in frames:
            cache.SetTime(Usd.TimeCode(f))
            mats[str(f)] = np.array(cache.GetLocalToWorldTransform(boat)).tolist()
        out[prim.GetName().split("_")[1]] = mats
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("draw")
    return stage, out, vset.GetVariantNames()


def selector_layer(batch: Path, stage, variant: str, path: Path) -> Path:
    """A layer that sublayers ``batch``, repeats its stage metadata (a stage reads those from its root layer only)
    and selects ``variant`` of the ``draw`` VariantSet: what a shot layer in a pipeline would do."""
    from pxr import Usd, UsdGeom

    sel = Usd.Stage.CreateNew(str(path))
    sel.GetRootLayer().subLayerPaths.append(str(batch.resolve()))
    UsdGeom.SetStageMetersPerUnit(sel, UsdGeom.GetStageMetersPerUnit(stage))
    UsdGeom.SetStageUpAxis(sel, UsdGeom.GetStageUpAxis(stage))
    sel.SetTimeCodesPerSecond(stage.GetTimeCodesPerSecond())
    sel.SetFramesPerSecond(stage.GetFramesPerSecond())
    sel.SetStartTimeCode(stage.GetStartTimeCode())
    sel.SetEndTimeCode(stage.GetEndTimeCode())
    root = sel.GetPrimAtPath(stage.GetDefaultPrim().GetPath())
    sel.SetDefaultPrim(root)
    root.GetVariantSets().GetVariantSet("draw").SetVariantSelection(variant)
    sel.GetRootLayer().Save()
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stage", required=True, type=Path, help="a boats.usdc written by 'vida synth --scene boats --usd'")
    ap.add_argument("--blender-python", required=True, help="Python of a venv with 'pip install bpy'")
    ap.add_argument("--shrub-stage", type=Path, default=None,
                    help="also import a shrub.usdc and compare branch_0's animated tip (BasisCurves points) per draw")
    ap.add_argument("--out", type=Path, default=Path("reports/usd"))
    ap.add_argument("--resolution", default="480,270")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--camera", type=float, nargs=3, default=[14.0, -42.0, 6.0], help="camera position (m)")
    ap.add_argument("--look-at", type=float, nargs=3, default=[14.0, 12.0, 0.5], help="point the camera looks at (m)")
    ap.add_argument("--sun", type=float, nargs=3, default=[-50.0, 0.0, 20.0], help="sun rotation, XYZ Euler (degrees)")
    args = ap.parse_args(argv)

    stage, expect, variants = expected_transforms(args.stage, [])
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    frames = [int(start), int(start + (end - start) // 3), int(end)]
    stage, expect, variants = expected_transforms(args.stage, frames)
    args.out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="vida_usd_blender_"))
    selectors = {}
    for name in variants:
        selectors[name] = str(selector_layer(args.stage, stage, name, work / f"variant_{name}.usda"))
    job = {"selectors": selectors, "frames": frames, "render_frame": int(start + (end - start) // 2),
           "png": str((args.out / "usd_blender_ensemble.png").resolve()), "resolution": [int(v) for v in args.resolution.split(",")],
           "samples": args.samples, "camera": args.camera, "look_at": args.look_at,
           "sun_rotation_deg": args.sun}
    if args.shrub_stage:
        from pxr import Usd

        sh = Usd.Stage.Open(str(args.shrub_stage))
        s0, s1 = sh.GetStartTimeCode(), sh.GetEndTimeCode()
        job["shrub"], job["shrub_frames"] = str(args.shrub_stage.resolve()), [int(s0), int((s0 + s1) // 2), int(s1)]
        shrub_expect = {p.GetName().split("_")[1]: {str(f): list(p.GetChild("branch_0").GetAttribute("points").Get(f)[-1])
                                                    for f in job["shrub_frames"]}
                        for p in sh.GetDefaultPrim().GetChildren() if p.GetName().startswith("draw_")}
    jf, rf = work / "job.json", work / "result.json"
    jf.write_text(json.dumps(job))
    script = work / "blender_job.py"
    script.write_text(BLENDER_SCRIPT)
    t0 = time.perf_counter()
    proc = subprocess.run([args.blender_python, str(script), str(jf), str(rf)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        return 1
    res = json.loads(rf.read_text())
    rows, worst = [], 0.0
    n_draws = len([v for v in variants if v != "ensemble"])
    for name in sorted(variants, key=lambda v: (v == "ensemble", v)):
        r = res["variants"][name]
        want = list(range(n_draws)) if name == "ensemble" else [int(name.split("_")[1])]
        diffs = []
        for d in want:
            got = r["boat_0"].get(str(d))
            if got is None:
                diffs.append(np.inf)
                continue
            for f in frames:
                # Blender's matrix_world is column-vector (translation in the last column); pxr's is row-vector.
                diffs.append(float(np.max(np.abs(np.array(got[str(f)]) - np.array(expect[str(d)][str(f)]).T))))
        err = max(diffs) if diffs else np.inf
        worst = max(worst, err)
        rows.append({"variant": name, "draws_in_blender": r["draws"], "draws_expected": want,
                     "frame_range": [r["frame_start"], r["frame_end"]], "fps": r["fps"],
                     "max_abs_matrix_diff": err, "import_s": r["import_s"]})
    summary = {"stage": str(args.stage), "stage_bytes": args.stage.stat().st_size, "blender": res["blender"],
               "stage_frame_range": [start, end], "stage_fps": stage.GetTimeCodesPerSecond(), "frames_compared": frames,
               "variants": rows, "worst_matrix_diff": worst, "render": res.get("render"), "wall_s": wall,
               "custom_properties_seen": res["variants"]["ensemble"]["custom_properties"],
               "command": " ".join(sys.argv)}
    if args.shrub_stage:
        got = res.get("shrub", {}).get("branch_0", {})
        sd = [float(np.max(np.abs(np.array(got[d]["tip"][f]) - np.array(v)))) if d in got else np.inf
              for d, per in shrub_expect.items() for f, v in per.items()]
        summary["shrub"] = {"stage": str(args.shrub_stage), "stage_bytes": args.shrub_stage.stat().st_size,
                            "draws_in_blender": sorted(int(d) for d in got), "blender_types": sorted({g["type"] for g in got.values()}),
                            "frame_range": [res["shrub"]["frame_start"], res["shrub"]["frame_end"]],
                            "frames_compared": job["shrub_frames"], "max_abs_tip_diff_m": max(sd)}
        worst = max(worst, max(sd))
    (args.out / "bench_usd_blender.json").write_text(json.dumps(summary, indent=1))
    lines = [f"Blender {res['blender']} imported `{args.stage}` ({summary['stage_bytes'] / 1e6:.2f} MB), "
             f"stage frames {start:g}-{end:g} at {summary['stage_fps']:g} fps.", "",
             "| variant | draws in Blender | frame range | fps | max abs diff of boat_0's world matrix vs pxr | import (s) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['draws_in_blender']} | {r['frame_range'][0]}-{r['frame_range'][1]} | "
                     f"{r['fps']:g} | {r['max_abs_matrix_diff']:.2e} | {r['import_s']:.2f} |")
    if res.get("render"):
        rr = res["render"]
        lines += ["", f"Ensemble frame {rr['frame']} rendered with {rr['engine']} ({rr['samples']} samples, "
                      f"{rr['resolution'][0]}x{rr['resolution'][1]}) in {rr['seconds']:.1f} s: `usd_blender_ensemble.png`."]
    if args.shrub_stage:
        sh = summary["shrub"]
        lines += ["", f"Shrub `{sh['stage']}` ({sh['stage_bytes'] / 1e6:.1f} MB): Blender made {sh['blender_types']} objects "
                      f"for branch_0 of draws {sh['draws_in_blender']}, frame range {sh['frame_range'][0]}-{sh['frame_range'][1]}; "
                      f"the animated tip vertex at frames {sh['frames_compared']} differs from pxr's by at most "
                      f"{sh['max_abs_tip_diff_m']:.1e} m."]
    (args.out / "bench_usd_blender.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if worst < 1e-4 else 1


if __name__ == "__main__":
    sys.exit(main())
