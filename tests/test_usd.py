"""USD output: ``vida synth --usd`` stages and ``vida export --usd``, read back with ``pxr``.

The fit folders are fabricated (``summary.json`` + ``phenomenon.nc``: a gusty
wind and a Pierson–Moskowitz sea, a few draws), so every batch takes a
fraction of a second to simulate; the values in the stage are checked
against ``trajectories.nc`` and ``phenomenon.nc``, the geometry against
formulas written out here, and the stage against USD's own validators.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from vida_bayes.cli import main

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install 'vida_bayes[usd]')")
from pxr import Usd, UsdGeom  # noqa: E402

SHA = "0123456789abcdef" * 4
SMALL = "[render]\nwidth = 160\nheight = 96\n"


def _fit_folder(root: Path, kind: str, values: np.ndarray, dt: float, t_start: float, card: str, attrs: dict) -> Path:
    import xarray as xr

    d = root / "fit"
    d.mkdir(parents=True)
    var = "wind_speed" if kind == "wind" else "eta"
    n = values.shape[1]
    xr.Dataset({var: (("draw", "time"), values, {"units": "m/s" if kind == "wind" else "m"})},
               coords={"t": (("time",), t_start + np.arange(n) * dt)},
               attrs={"kind": kind, **attrs}).to_netcdf(d / "phenomenon.nc", engine="h5netcdf")
    summary = {"tool": "vida_bayes", "format_version": 1, "method": "bayes", "model": {"card": card}, "seed": 5,
               "input": {"n_samples": n, "dt": dt, "fps": 1 / dt, "t_start": t_start, "path": "tracks.csv",
                         "sha256": SHA, "signal": "x"},
               "phenomenon": {"kind": kind, "file": "phenomenon.nc", "n_draws": int(values.shape[0])}}
    (d / "summary.json").write_text(json.dumps(summary))
    return d


@pytest.fixture(scope="module")
def wind_fit(tmp_path_factory):
    """12 draws of a gusty wind, 20 s at 10 fps, the record starting at t = 1.5 s."""
    rng = np.random.default_rng(7)
    n, dt = 200, 0.1
    t = np.arange(n) * dt
    v = np.stack([4 + 0.6 * rng.standard_normal() + 1.2 * np.sin(2 * np.pi * 0.3 * t + rng.uniform(0, 6))
                  + 0.3 * rng.standard_normal(n) for _ in range(12)])
    return _fit_folder(tmp_path_factory.mktemp("usd_wind"), "wind", v, dt, 1.5, "cantilever_tree", {})


@pytest.fixture(scope="module")
def wave_fit(tmp_path_factory):
    """10 draws of a Pierson–Moskowitz sea (Hs about 0.8 m, Tp 5 s), 30 s at 10 fps."""
    rng = np.random.default_rng(4)
    n, dt = 300, 0.1
    f = np.fft.rfftfreq(n, dt)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = np.where(f > 0, f**-5 * np.exp(-1.25 * (0.2 / f) ** 4), 0.0)
    eta = []
    for _ in range(10):
        e = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) * np.sqrt(s), n)
        eta.append(e * 0.8 * np.exp(0.2 * rng.standard_normal()) / (4 * e.std()))
    return _fit_folder(tmp_path_factory.mktemp("usd_waves"), "waves", np.stack(eta), dt, 0.0, "sailboat_pitch",
                       {"axis": "pitch", "wave_direction_deg": 20.0})


def _synth(tmp: Path, fit: Path, scene: str, draws: int, extra: str = "") -> Path:
    card = tmp / f"{scene}.toml"
    card.write_text(SMALL + extra)
    out = tmp / scene
    assert main(["synth", str(fit), "--scene", scene, "--scene-card", str(card), "--draws", str(draws), "--seed", "3",
                 "--no-progress", "--usd", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def shrub_out(wind_fit, tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("usd_shrub"), wind_fit, "shrub", 4)


@pytest.fixture(scope="module")
def boats_out(wave_fit, tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("usd_boats"), wave_fit, "boats", 3)


@pytest.fixture(scope="module")
def snow_out(wind_fit, tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("usd_snow"), wind_fit, "snow", 3, "[scene]\nn_particles = 25\n")


def _traj(out: Path):
    import xarray as xr

    with xr.open_dataset(out / "trajectories.nc", engine="h5netcdf") as ds:
        return ds.load()


def _open(path: Path):
    stage = Usd.Stage.Open(str(path))
    assert stage, path
    return stage


def _select(stage, name):
    root = stage.GetDefaultPrim()
    root.GetVariantSets().GetVariantSet("draw").SetVariantSelection(name)
    return sorted(int(p.GetName().split("_")[1]) for p in root.GetChildren() if p.GetName().startswith("draw_"))


def _per_variant(stage, n_draws):
    """Yield (variant, active draw indices) for every variant, checking each shows what its name says."""
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("draw")
    names = vset.GetVariantNames()
    expected = sorted([f"draw_{k}" for k in range(n_draws)] + ["ensemble"])
    assert sorted(names) == expected, names
    assert vset.GetVariantSelection() == "ensemble"
    for name in names:
        active = _select(stage, name)
        assert active == (list(range(n_draws)) if name == "ensemble" else [int(name.split("_")[1])]), (name, active)
        yield name, active


def _samples(attr, tc):
    assert attr.GetTimeSamples() == list(tc), attr.GetPath()
    return np.array([np.asarray(attr.Get(t)) for t in tc])


def _check_timing(stage, ds, fps):
    tc = np.asarray(ds["t"].values) * fps
    assert stage.GetTimeCodesPerSecond() == fps and stage.GetFramesPerSecond() == fps
    assert stage.GetStartTimeCode() == pytest.approx(tc[0], abs=1e-9)
    assert stage.GetEndTimeCode() == pytest.approx(tc[-1], abs=1e-9)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    return stage.GetStartTimeCode() + np.arange(ds.sizes["frame"])


def test_demo_sees_usd_core():
    from vida_bayes.demo import usd_available

    assert usd_available()


def _validate(stage):
    """Every registered UsdValidation validator, through one ValidationContext; the error messages."""
    UsdValidation = pytest.importorskip("pxr.UsdValidation", reason="this usd-core has no UsdValidation (added in 25.05)")

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10  # usd-core 26 registers about 30
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e.GetErrorAsString() for e in errors if not e.HasNoError()]


def _phi(h, length):
    r = h / length
    return r**2 * (6 - 4 * r + r**2) / 3


def test_shrub_stage_holds_every_draw_as_trajectories_nc(shrub_out, wind_fit):
    ds, s = _traj(shrub_out), json.loads((shrub_out / "synth_summary.json").read_text())
    assert s["files"]["usd"] == "shrub.usdc"
    stage = _open(shrub_out / "shrub.usdc")
    tc = _check_timing(stage, ds, 10.0)
    assert tc[0] == 15.0 and tc[-1] == 214.0  # t from 1.5 s to 21.4 s at 10 fps
    card = s["scene_card"]
    sign = card["scene"]["wind_sign"]
    tips, wind = ds["tip_displacement"].values, ds["wind_speed"].values
    seen = set()
    for name, active in _per_variant(stage, 4):
        for d in active:
            draw = stage.GetPrimAtPath(f"/VIDA/draw_{d}")
            assert draw.GetAttribute("vida:phenomenonDraw").Get() == int(ds["phenomenon_draw"].values[d])
            np.testing.assert_array_equal(_samples(draw.GetAttribute("vida:windSpeed"), tc), wind[d].astype(np.float32))
            for i, b in enumerate(card["branch"]):
                curve = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/VIDA/draw_{d}/branch_{i}"))
                assert curve and curve.GetTypeAttr().Get() == "linear"
                assert list(curve.GetCurveVertexCountsAttr().Get()) == [card["scene"]["segments"] + 1]
                x = _samples(curve.GetPrim().GetAttribute("vida:tipDisplacement"), tc)
                np.testing.assert_array_equal(x, tips[d, :, i].astype(np.float32))
                pts = _samples(curve.GetPointsAttr(), tc)  # (F, S+1, 3)
                th = np.radians(b["lean_deg"])
                h = np.linspace(0, b["length_m"], card["scene"]["segments"] + 1)
                axis, perp = np.array([np.sin(th), 0, np.cos(th)]), sign * np.array([np.cos(th), 0, -np.sin(th)])
                want = h[None, :, None] * axis + _phi(h, b["length_m"])[None, :, None] * tips[d, :, i, None, None] * perp
                np.testing.assert_allclose(pts, want, rtol=0, atol=2e-7 * b["length_m"])  # float32 rounding
                assert list(curve.GetWidthsAttr().Get()) == [pytest.approx(b["diameter_m"], rel=1e-7)]
                seen.add((d, i))
    assert len(seen) == 4 * len(card["branch"])
    assert np.ptp(tips) > 1e-3  # the branches do move


def test_boats_stage_transforms_follow_heave_pitch_roll(boats_out):
    ds, s = _traj(boats_out), json.loads((boats_out / "synth_summary.json").read_text())
    stage = _open(boats_out / "boats.usdc")
    tc = _check_timing(stage, ds, 10.0)
    boats = s["scene_card"]["boat"]
    cache = UsdGeom.XformCache()
    for name, active in _per_variant(stage, 3):
        for d in active:
            for i, b in enumerate(boats):
                prim = stage.GetPrimAtPath(f"/VIDA/draw_{d}/boat_{i}")
                xf = UsdGeom.Xformable(prim)
                ops = {op.GetOpName(): op for op in xf.GetOrderedXformOps()}
                assert list(ops) == ["xformOp:translate", "xformOp:rotateZ:heading", "xformOp:rotateY:pitch",
                                     "xformOp:rotateX:roll"]
                move = _samples(ops["xformOp:translate"].GetAttr(), tc)
                np.testing.assert_array_equal(move[:, :2], np.float32(np.broadcast_to([b["x_m"], b["y_m"]], (len(tc), 2))))
                np.testing.assert_array_equal(move[:, 2], ds["heave"].values[d, :, i].astype(np.float32))
                np.testing.assert_allclose(_samples(ops["xformOp:rotateY:pitch"].GetAttr(), tc),
                                           np.float32(-np.degrees(ds["pitch"].values[d, :, i])), rtol=1e-6, atol=1e-6)
                np.testing.assert_allclose(_samples(ops["xformOp:rotateX:roll"].GetAttr(), tc),
                                           np.float32(np.degrees(ds["roll"].values[d, :, i])), rtol=1e-6, atol=1e-6)
                np.testing.assert_array_equal(_samples(prim.GetAttribute("vida:eta"), tc),
                                              ds["eta"].values[d, :, i].astype(np.float32))
                # the bow's waterline point in the world: heading, then bow-up pitch lifts it by (L/2) sin(pitch)
                for k in (0, len(tc) // 3, len(tc) - 1):
                    cache.SetTime(Usd.TimeCode(tc[k]))
                    m = cache.GetLocalToWorldTransform(prim)
                    bow = np.array(m.Transform(pxr.Gf.Vec3d(b["length_m"] / 2, 0, 0)))
                    pitch, head = ds["pitch"].values[d, k, i], np.radians(b["heading_deg"])
                    half = b["length_m"] / 2 * np.cos(pitch)
                    want = [b["x_m"] + half * np.cos(head), b["y_m"] + half * np.sin(head),
                            ds["heave"].values[d, k, i] + b["length_m"] / 2 * np.sin(pitch)]
                    np.testing.assert_allclose(bow, want, rtol=0, atol=1e-5)
                hull = UsdGeom.Mesh(stage.GetPrimAtPath(f"/VIDA/draw_{d}/boat_{i}/hull"))
                pts = np.asarray(hull.GetPointsAttr().Get())
                assert pts[:, 2].min() == pytest.approx(-b["draft_m"]) and pts[:, 0].max() == pytest.approx(b["length_m"] / 2)
                from pxr import UsdShade

                mat = UsdShade.MaterialBindingAPI(hull.GetPrim()).ComputeBoundMaterial()[0]
                shader = UsdShade.Shader(stage.GetPrimAtPath(mat.GetPath().AppendChild("surface")))
                assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
                np.testing.assert_allclose(shader.GetInput("diffuseColor").Get(), np.array(b["color"]) / 255, rtol=1e-6)
    assert np.ptp(ds["pitch"].values) > 1e-3


def test_snow_stage_points_and_widths(snow_out):
    ds, s = _traj(snow_out), json.loads((snow_out / "synth_summary.json").read_text())
    stage = _open(snow_out / "snow.usdc")
    tc = _check_timing(stage, ds, 10.0)
    p = s["scene_card"]["scene"]
    for name, active in _per_variant(stage, 3):
        for d in active:
            pts = UsdGeom.Points(stage.GetPrimAtPath(f"/VIDA/draw_{d}/flakes"))
            xyz = _samples(pts.GetPointsAttr(), tc)
            assert xyz.shape == (len(tc), 25, 3)
            np.testing.assert_array_equal(xyz[..., 0], ds["x"].values[d].astype(np.float32))
            np.testing.assert_array_equal(xyz[..., 1], 0)
            np.testing.assert_array_equal(xyz[..., 2], ds["y"].values[d].astype(np.float32))
            w = _samples(pts.GetWidthsAttr(), tc)
            np.testing.assert_allclose(w, 2 * p["radius_px"] / p["pixels_per_metre"], rtol=1e-7)
            np.testing.assert_array_equal(_samples(stage.GetPrimAtPath(f"/VIDA/draw_{d}").GetAttribute("vida:windSpeed"), tc),
                                          ds["wind_speed"].values[d].astype(np.float32))


def test_provenance_in_custom_layer_data(shrub_out, wind_fit):
    s = json.loads((shrub_out / "synth_summary.json").read_text())
    stage = _open(shrub_out / "shrub.usdc")
    prov = stage.GetRootLayer().customLayerData["vida_bayes"]
    assert list(prov["phenomenon_draws"]) == s["phenomenon_draws"]
    assert prov["input_sha256"] == SHA and prov["card"] == "cantilever_tree" and prov["fit_seed"] == 5
    assert prov["seed"] == 3 and prov["scene"] == "shrub" and prov["fps"] == 10.0 and prov["t_start"] == 1.5
    assert prov["command"].startswith("vida synth ") and "--usd" in prov["command"]
    assert prov["fit_dir"] == str(wind_fit)


@pytest.mark.parametrize("scene", ["shrub", "boats", "snow"])
def test_usd_validators_report_no_errors_in_any_variant(scene, shrub_out, boats_out, snow_out):
    out = {"shrub": shrub_out, "boats": boats_out, "snow": snow_out}[scene]
    stage = _open(out / f"{scene}.usdc")
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("draw")
    for name in vset.GetVariantNames():
        vset.SetVariantSelection(name)
        assert _validate(stage) == [], name


def test_validators_do_catch_a_broken_stage(tmp_path):
    """The validation above can fail: a stage without metersPerUnit/upAxis and a bad geom is reported."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Xform.Define(stage, "/A")
    stage.GetRootLayer().Save()
    assert _validate(stage), "an unitless stage without a defaultPrim should give errors"


def test_export_writes_the_synth_draws_at_the_fit_rate(wind_fit, shrub_out, tmp_path, capsys):
    import xarray as xr

    out = tmp_path / "wind.usda"
    assert main(["export", str(wind_fit), "--usd", "--draws", "4", "--seed", "3", "--out", str(out)]) == 0
    assert "4 draws of vida:windSpeed x 200 samples" in capsys.readouterr().out
    stage = _open(out)
    assert stage.GetTimeCodesPerSecond() == 10.0 and stage.GetStartTimeCode() == 15.0 and stage.GetEndTimeCode() == 214.0
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    prim = stage.GetPrimAtPath("/VIDA/phenomenon")
    idx = list(prim.GetAttribute("vida:phenomenonDraws").Get())
    assert idx == json.loads((shrub_out / "synth_summary.json").read_text())["phenomenon_draws"]
    with xr.open_dataset(wind_fit / "phenomenon.nc", engine="h5netcdf") as ds:
        v = ds["wind_speed"].values
    tc = 15.0 + np.arange(200)
    for k, j in enumerate(idx):
        np.testing.assert_array_equal(_samples(prim.GetAttribute(f"vida:windSpeed:draw_{k}"), tc), v[j].astype(np.float32))
    np.testing.assert_allclose(_samples(prim.GetAttribute("vida:windSpeed:median"), tc), np.median(v, axis=0), rtol=1e-6)
    assert prim.GetAttribute("vida:windSpeed:draw_0").GetCustomDataByKey("units") == "m/s"
    assert _validate(stage) == []


def test_export_waves(wave_fit, tmp_path):
    import xarray as xr

    out = tmp_path / "eta.usdc"
    assert main(["export", str(wave_fit), "--usd", "--draws", "2", "--out", str(out)]) == 0
    stage = _open(out)
    prim = stage.GetPrimAtPath("/VIDA/phenomenon")
    idx = list(prim.GetAttribute("vida:phenomenonDraws").Get())
    with xr.open_dataset(wave_fit / "phenomenon.nc", engine="h5netcdf") as ds:
        eta = ds["eta"].values
    np.testing.assert_array_equal(_samples(prim.GetAttribute("vida:eta:draw_1"), np.arange(300.0)),
                                  eta[idx[1]].astype(np.float32))


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and match in err, err
    assert "Traceback" not in err


def test_without_usd_core_one_line_and_no_output(wind_fit, tmp_path, capsys, monkeypatch):
    """A missing pxr (simulated: the import fails) stops --usd before any work, with what to install."""
    for mod in [m for m in sys.modules if m == "pxr" or m.startswith("pxr.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "pxr", None)  # 'from pxr import ...' now raises ImportError
    out = tmp_path / "batch"
    _one_line_error(capsys, ["synth", str(wind_fit), "--scene", "shrub", "--draws", "2", "--usd", "--no-progress",
                             "--out", str(out)], "pip install 'vida_bayes[usd]'")
    assert not out.exists()
    _one_line_error(capsys, ["export", str(wind_fit), "--usd", "--out", str(tmp_path / "w.usdc")],
                    "pip install 'vida_bayes[usd]'")
    assert not list(tmp_path.iterdir())
    from vida_bayes.demo import usd_available

    assert not usd_available()  # the demo then writes its batches without USD


def test_export_bad_inputs(wind_fit, tmp_path, capsys):
    _one_line_error(capsys, ["export", str(wind_fit), "--out", str(tmp_path / "w.usdc")], "--usd")
    _one_line_error(capsys, ["export", str(wind_fit), "--usd", "--out", str(tmp_path / "w.txt")], "must end in .usdc")
    _one_line_error(capsys, ["export", str(wind_fit), "--usd", "--draws", "13", "--out", str(tmp_path / "w.usdc")],
                    "exceeds the 12")
    _one_line_error(capsys, ["export", str(tmp_path), "--usd", "--out", str(tmp_path / "w.usdc")], "not a fit folder")
    generic = tmp_path / "generic"
    generic.mkdir()
    s = json.loads((wind_fit / "summary.json").read_text())
    s.pop("phenomenon")
    (generic / "summary.json").write_text(json.dumps(s))
    _one_line_error(capsys, ["export", str(generic), "--usd", "--out", str(tmp_path / "w.usdc")], "nothing to export")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["generic"]
