"""Tests of `vida track` on rendered videos with a known sub-pixel motion.

Every video is rendered here (exact Fourier-domain translations, Lanczos
rotations; sensor noise sigma = 2 grey levels, a slight blur and MJPG =
JPEG compression) and written with cv2.VideoWriter to a temporary folder.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from vida_bayes.cli import main  # noqa: E402
from vida_bayes.track import synthetic as S  # noqa: E402
from vida_bayes.track import track_video  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N = 60
FPS = 30.0


def _shifts(n=N):
    t = np.arange(n) / FPS
    return np.c_[2.7 * np.sin(2 * np.pi * 0.7 * t) + 0.23, 1.3 * np.cos(2 * np.pi * 1.1 * t) - 1.3]


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("track_videos")
    v = {}
    v["move"] = d / "move.avi"
    v["move_truth"] = S.render_translation(v["move"], _shifts(), seed=1)
    v["occ"] = d / "occ.avi"
    v["occ_truth"] = S.render_translation(v["occ"], _shifts(), seed=2,
                                          occlude=(range(20, 30), (110, 70, 210, 170)))
    rng = np.random.default_rng(5)
    v["shake_cam"] = np.c_[rng.normal(0, 1.5, N), rng.normal(0, 1.5, N)]
    v["shake"] = d / "shake.avi"
    v["shake_truth"] = S.render_translation(v["shake"], _shifts(), seed=3, shake=v["shake_cam"])
    # a mast 600 px long rotating by up to +-0.8 degrees about its base
    t = np.arange(40) / FPS
    ang = np.deg2rad(0.8) * np.sin(2 * np.pi * 0.9 * t) + np.deg2rad(0.3)
    v["mast"] = d / "mast.avi"
    v["mast_truth"] = S.render_mast(v["mast"], ang, shape=(680, 240), base=(120, 640), length=600,
                                    width=70)
    # a truncated video: the container announces 40 frames, about half decode
    full = d / "full.avi"
    S.render_translation(full, _shifts(40), seed=4)
    raw = full.read_bytes()
    v["trunc"] = d / "trunc.avi"
    v["trunc"].write_bytes(raw[: len(raw) // 2])
    # flat grey with noise (featureless)
    v["flat"] = d / "flat.avi"
    rng = np.random.default_rng(6)
    with S.Writer(v["flat"], FPS, (120, 160)) as w:
        for _ in range(5):
            w.write(S.finish(np.full((120, 160), 120.0, np.float32), rng, noise=2.0))
    # not a video; a video with an unknown codec tag
    v["text"] = d / "notes.avi"
    v["text"].write_text("this is not a video\n")
    v["codec"] = d / "codec.avi"
    v["codec"].write_bytes(raw.replace(b"MJPG", b"QQQQ"))
    return v


def _rms(a):
    return float(np.sqrt(np.nanmean(np.square(a))))


def test_subpixel_translation(videos):
    truth = videos["move_truth"]
    r = track_video(videos["move"], [truth[0]], patch=41, progress=False)
    assert r.ok.all() and len(r.t) == N
    ex, ey = r.x[:, 0] - truth[:, 0], r.y[:, 0] - truth[:, 1]
    # measured about 0.008 / 0.015 px; noise sigma 2, MJPG
    assert _rms(ex) < 0.03 and _rms(ey) < 0.03, (_rms(ex), _rms(ey))
    assert np.all(r.quality[:, 0] > 0.95)
    np.testing.assert_allclose(np.diff(r.t), 1 / FPS, rtol=1e-9)
    assert r.t[0] == 0.0 and not r.partial_decode


def test_mast_angle_and_sign(videos):
    tops, bases, ang = videos["mast_truth"]
    a0 = ang[0]
    base_pt = bases[0] + 30 * np.array([np.sin(a0), -np.cos(a0)])  # on the mast axis, above the pivot
    r = track_video(videos["mast"], [tops[0], base_pt], patch=41, progress=False)
    assert r.ok.all() and r.angle is not None
    err_deg = np.degrees(r.angle - ang)
    assert _rms(err_deg) < 0.01, _rms(err_deg)  # measured about 0.002 deg for 570 px
    # DESIGN convention: angle = atan2(x_top - x_base, y_base - y_top), y down:
    # the top to the right of the base gives a positive angle
    k = int(np.argmax(ang))
    assert ang[k] > 0 and r.x[k, 0] > r.x[k, 1] and r.angle[k] > 0


def test_occlusion_flagged_and_recovered(videos, tmp_path):
    truth = videos["occ_truth"]
    r = track_video(videos["occ"], [truth[0]], patch=41, progress=False)
    lost = np.flatnonzero(~r.ok[:, 0])
    assert lost.tolist() == list(range(20, 30))
    assert np.isnan(r.x[20:30, 0]).all()  # never filled in
    good = r.ok[:, 0]
    assert _rms(r.x[good, 0] - truth[good, 0]) < 0.03
    assert _rms(r.x[30:, 0] - truth[30:, 0]) < 0.03  # recovered after
    assert r.lost_ranges(0) == [{"first_frame": 20, "last_frame": 29, "n": 10,
                                 "t_first": pytest.approx(20 / FPS), "t_last": pytest.approx(29 / FPS)}]
    assert "10 of 60 frames lost: frames 20-29" in r.summary()


def test_camera_shake_subtracted(videos):
    truth, cam = videos["shake_truth"], videos["shake_cam"]
    start = truth[0] + cam[0]
    refs = [(40, 40), (280, 40), (40, 200), (280, 200)]
    r = track_video(videos["shake"], [start], patch=41, reference=refs, progress=False)
    assert r.ok.all()
    # positions relative to the background, in the first frame's coordinates
    want = truth - truth[0] + start
    assert _rms(r.x[:, 0] - want[:, 0]) < 0.05 and _rms(r.y[:, 0] - want[:, 1]) < 0.05
    np.testing.assert_allclose(r.shake - r.shake[0], cam - cam[0], atol=0.1)
    raw = track_video(videos["shake"], [start], patch=41, progress=False)
    assert _rms(raw.x[:, 0] - want[:, 0]) > 0.5  # without references the shake stays in


def test_cli_csv_contract(videos, tmp_path, capsys):
    out = tmp_path / "o" / "tracks.csv"
    prev = tmp_path / "o" / "check.png"
    tops, bases, _ = videos["mast_truth"]
    p0 = f"{tops[0][0]:.3f},{tops[0][1]:.3f}"
    p1 = f"{bases[0][0] + 30 * np.sin(_[0]):.3f},{bases[0][1] - 30 * np.cos(_[0]):.3f}"
    rc = main(["track", str(videos["mast"]), "--point", p0, "--point", p1, "--patch", "41",
               "--out", str(out), "--preview", str(prev), "--no-progress"])
    assert rc == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,x0,y0,ok0,quality0,x1,y1,ok1,quality1,angle"
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert len(data) == 40 and np.all(data["ok0"] == 1)
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["n_frames_read"] == 40 and side["patch"] == 41 and side["partial_decode"] is False
    assert side["lost"] == {"point0": [], "point1": []}
    img = cv2.imread(str(prev))
    assert img is not None and img.shape == (680, 240, 3)
    assert "no frame lost" in capsys.readouterr().out


def test_cli_lost_frames_written_as_nan(videos, tmp_path, capsys):
    out = tmp_path / "occ.csv"
    t0 = videos["occ_truth"][0]
    assert main(["track", str(videos["occ"]), "--point", f"{t0[0]},{t0[1]}", "--patch", "41",
                 "--out", str(out), "--no-progress"]) == 0
    d = np.genfromtxt(out, delimiter=",", names=True)
    assert np.all(d["ok0"][20:30] == 0) and np.isnan(d["x0"][20:30]).all()
    assert "frames 20-29" in capsys.readouterr().out


def test_preview_only(videos, tmp_path, capsys):
    prev = tmp_path / "p.png"
    assert main(["track", str(videos["move"]), "--point", "160,120", "--preview", str(prev)]) == 0
    assert prev.exists() and not list(tmp_path.glob("*.csv"))
    assert "texture" in capsys.readouterr().out


def test_start_end_and_fps(videos):
    truth = videos["move_truth"]
    r = track_video(videos["move"], [truth[10]], patch=41, start=10 / FPS, end=29 / FPS, progress=False)
    assert len(r.t) == 20 and r.frame[0] == 10 and r.t[0] == pytest.approx(10 / FPS)
    assert _rms(r.x[:, 0] - truth[10:30, 0]) < 0.03
    r = track_video(videos["move"], [truth[0]], patch=41, fps=10.0, progress=False)
    np.testing.assert_allclose(r.t, np.arange(N) / 10.0)


def test_partial_decode_reported(videos, tmp_path, capsys):
    out = tmp_path / "t.csv"
    assert main(["track", str(videos["trunc"]), "--point", "160,120", "--patch", "41",
                 "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "of the 40 frames announced" in err
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["partial_decode"] is True and 5 < side["n_frames_read"] < 40
    assert any("--strict-decode" in w for w in side["warnings"])
    assert len(np.genfromtxt(out, delimiter=",", names=True)) == side["n_frames_read"]


def _bad(videos, tmp):
    v = {k: str(p) for k, p in videos.items() if isinstance(p, Path)}
    return {
        "missing video": [str(tmp / "nope.mp4"), "--point", "10,10"],
        "not a video": [v["text"], "--point", "160,120"],
        "unknown codec": [v["codec"], "--point", "160,120"],
        "point outside": [v["move"], "--point", "400,120"],
        "patch outside": [v["move"], "--point", "5,120", "--patch", "41"],
        "reversed range": [v["move"], "--point", "160,120", "--start", "1.5", "--end", "0.5"],
        "empty range": [v["move"], "--point", "160,120", "--start", "1.0", "--end", "1.0"],
        "start beyond end": [v["move"], "--point", "160,120", "--start", "100"],
        "featureless": [v["flat"], "--point", "80,60"],
        "patch too small": [v["move"], "--point", "160,120", "--patch", "3"],
        "bad point": [v["move"], "--point", "160;120"],
        "no point": [v["move"]],
        "strict decode": [v["trunc"], "--point", "160,120", "--strict-decode"],
    }


@pytest.mark.parametrize("case", [
    "missing video", "not a video", "unknown codec", "point outside", "patch outside",
    "reversed range", "empty range", "start beyond end", "featureless", "patch too small",
    "bad point", "no point", "strict decode"])
def test_bad_input_exit_2_one_line_no_output(videos, tmp_path, capsys, case):
    out = tmp_path / "out" / "tracks.csv"
    argv = ["track", *_bad(videos, tmp_path)[case], "--out", str(out), "--no-progress"]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("vida track: error: "), err
    assert not out.exists() and not out.with_suffix(".json").exists()
    assert not (out.parent.exists() and any(out.parent.iterdir()))
    if case == "featureless":
        assert "texture" in lines[0] and "< 2" in lines[0]
    if case == "strict decode":
        assert "of the 40 frames announced" in lines[0]
    if case == "unknown codec":
        assert "codec" in lines[0]


def test_nothing_to_write(videos, capsys):
    assert main(["track", str(videos["move"]), "--point", "160,120"]) == 2
    assert "give --out" in capsys.readouterr().err


def test_cli_import_is_cheap():
    """Building the `vida` parser (every command's) imports neither OpenCV nor matplotlib, ArviZ or xarray."""
    code = ("import sys, vida_bayes.cli; vida_bayes.cli.build_parser(); "
            "print([m for m in ('cv2', 'matplotlib', 'arviz', 'xarray') if m in sys.modules])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert res.stdout.strip() == "[]", res.stderr


def test_reference_update_is_careful_and_recorded(tmp_path):
    # the mast top turns by 12 degrees: its appearance drifts away from the first frame's patch
    n = 80
    ang = np.deg2rad(12) * np.arange(n) / (n - 1)
    video = tmp_path / "turn.avi"
    tops, _, _ = S.render_mast(video, ang, shape=(400, 240), base=(120, 380), length=300, width=80)
    fixed = track_video(video, [tops[0]], patch=41, min_quality=0.9, progress=False)
    assert (~fixed.ok).sum() > 10 and fixed.reference_updates == []  # off by default: flagged, not followed
    upd = track_video(video, [tops[0]], patch=41, min_quality=0.9, update_reference=True, progress=False)
    assert upd.ok.all()
    assert 1 <= len(upd.reference_updates) <= 3
    assert upd.reference_updates[0]["event"] == "reference updated"
    assert upd.reference_updates[0]["quality_frame_to_frame"] >= 0.95
    err = np.hypot(upd.x[:, 0] - tops[:, 0], upd.y[:, 0] - tops[:, 1])
    assert _rms(err) < 0.2  # measured about 0.1 px for a 12-degree turn (translation-only model)


def test_package_level_track_video_is_the_stage_function(videos):
    """``vida_bayes.track_video`` is the function and ``vida_bayes.track`` the subpackage, whatever was imported first."""
    import types

    import vida_bayes
    import vida_bayes.track as mod

    assert isinstance(vida_bayes.track, types.ModuleType) and vida_bayes.track is mod
    truth = videos["move_truth"]
    for f in (vida_bayes.track_video, mod.track_video):
        r = f(videos["move"], [truth[0]], patch=41, end=0.3, progress=False)
        assert len(r.t) == 10 and r.ok.all()
