"""`vida track` on the real videos of ../shared/data (skipped if absent).

Points were chosen by looking at the first frames: the pendulum's ball, a
leaf edge and the pot of the plant, a textured branch low in the tree.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2")

from vida_bayes.cli import main  # noqa: E402
from vida_bayes.track import track_video  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _video(name):
    p = DATA / name
    if not p.exists():
        pytest.skip(f"real data {p} not found (expected the shared data folder beside the repository)")
    return p


def test_pendulum_all_frames_no_loss():
    r = track_video(_video("pendulum.mp4"), [(215, 113)], patch=61, progress=False)
    assert len(r.t) == 1535 and r.n_frames_read == 1535 and not r.partial_decode
    assert r.ok.all(), r.summary()
    x = r.x[:, 0]
    assert 120 < x.max() - x.min() < 150  # the ball swings about 130 px peak to peak
    # no jumps: the ball moves at most ~13 px per frame
    assert np.abs(np.diff(x)).max() < 16
    # about 25 cycles of about 1.03 s
    crossings = np.flatnonzero(np.diff(np.sign(x - np.median(x))) > 0)
    period = np.median(np.diff(r.t[crossings]))
    assert 0.95 < period < 1.1


def test_plants_tiny_motion_no_loss():
    r = track_video(_video("plants.avi"), [(300, 460), (240, 530), (330, 250)], patch=41, progress=False)
    assert len(r.t) == 150 and r.ok.all(), r.summary()
    assert np.all(r.quality > 0.9)
    # the motion is tiny: a few pixels at most
    assert np.nanmax(np.abs(r.x - r.x[0])) < 10 and np.nanmax(np.abs(r.y - r.y[0])) < 10


def test_tree_partial_decode_reported_and_tracked(tmp_path, capsys):
    video = _video("tree.avi")
    out = tmp_path / "tree.csv"
    assert main(["track", str(video), "--point", "120,200", "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: tree.avi: only 69 of the 451 frames announced by the container decoded" in err
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["partial_decode"] is True and side["n_frames_read"] == 69
    assert side["n_frames_announced"] == 451 and side["n_lost"] == [0]
    d = np.genfromtxt(out, delimiter=",", names=True)
    assert len(d) == 69 and np.all(d["ok0"] == 1)
    np.testing.assert_allclose(np.diff(d["t"]), 1 / 15, rtol=1e-3)  # evenly spaced, container fps


def test_tree_strict_decode_refuses(tmp_path, capsys):
    out = tmp_path / "tree.csv"
    rc = main(["track", str(_video("tree.avi")), "--point", "120,200", "--strict-decode",
               "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "only 69 of the 451 frames" in err[0]
    assert not out.exists() and not out.with_suffix(".json").exists()
