"""vida demo: the rendered videos are tracked to their known truth; the truth table formats right.

The full demo (`vida demo`, a few minutes) is run by benchmarks/bench_demo.py, not here.
"""
from types import SimpleNamespace

import numpy as np
import pytest

from vida_bayes.demo import covered, format_table, realised_peak_period, truth_table, visible_band_height
from vida_bayes.demo import cantilever_shape, render_boat, render_tree
from vida_bayes.track import track_video


def test_cantilever_shape_ends():
    assert cantilever_shape(0.0, 400) == 0.0
    assert cantilever_shape(400.0, 400) == pytest.approx(1.0)
    h = np.linspace(0, 400, 50)
    assert np.all(np.diff(cantilever_shape(h, 400)) > 0)


def test_tree_render_then_track_recovers_tip(tmp_path):
    fps = 30.0
    t = np.arange(int(4 * fps)) / fps
    dx = 2.5 * np.sin(2 * np.pi * 1.1 * t) + 0.8 * np.sin(2 * np.pi * 0.37 * t + 1.0) + 1.7
    video = tmp_path / "tree.avi"
    tip = render_tree(video, dx, fps=fps, size=(200, 160), base=(80, 190), length=150, blob_radius=30, seed=3)
    assert tip.shape == (t.size, 2)
    np.testing.assert_allclose(tip[:, 0] - tip[0, 0], dx - dx[0])
    res = track_video(video, [tuple(tip[0])], patch=31, progress=False, out=tmp_path / "tracks.csv")
    assert res.ok[:, 0].all()
    rms = np.sqrt(np.mean((res.x[:, 0] - tip[:, 0]) ** 2))
    assert rms < 0.1, rms
    assert np.sqrt(np.mean((res.y[:, 0] - tip[:, 1]) ** 2)) < 0.1


def test_boat_render_then_track_recovers_angle(tmp_path):
    fps = 10.0
    t = np.arange(30) / fps
    ang = 0.3 * np.sin(2 * np.pi * 0.33 * t)  # up to ~17 degrees: the ring targets keep their look
    heave = 5.0 * np.sin(2 * np.pi * 0.17 * t)
    video = tmp_path / "boat.avi"
    top, base, truth = render_boat(video, ang, heave, fps=fps, seed=4)
    np.testing.assert_allclose(truth, ang, atol=1e-12)
    res = track_video(video, [tuple(top[0]), tuple(base[0])], patch=31, progress=False)
    assert res.ok.all()
    # 0.1 px at the 190 px mast is 5e-4 rad
    assert np.sqrt(np.mean((res.angle - ang) ** 2)) < 5e-4


#: a peak a few bins wide, with a unique maximum after the 5-bin smoothing
AMP = np.exp(-np.arange(-6, 7) ** 2 / 8.0)


def _peaked(t, f, df):
    return sum(a * np.sin(2 * np.pi * (f + k * df) * t + k) for k, a in zip(range(-6, 7), AMP))


def test_visible_band_quantities():
    dt, n = 0.1, 1200
    t = np.arange(n) * dt
    f_in, f_out = 20 / (n * dt), 3 / (n * dt)  # on DFT bins: 0.1667 Hz (inside), 0.025 Hz (outside)
    df = 1 / (n * dt)
    # a peak three bins wide (the 5-bin smoothing then peaks at its centre) and a swell outside the band
    eta = _peaked(t, f_in, df) + 3 * np.sin(2 * np.pi * f_out * t)
    assert visible_band_height(eta, dt, (0.1, 0.5)) == pytest.approx(4 * np.sqrt(np.sum(AMP**2) / 2), rel=1e-6)
    assert realised_peak_period(eta, dt, (0.1, 0.5)) == pytest.approx(1 / f_in)


def _summary(values, band=None):
    s = {"parameters": {k: {"q05": lo, "q50": mid, "q95": hi} for k, (lo, mid, hi) in values.items()}}
    if band is not None:
        s["phenomenon"] = {"visible_band_hz": band}
    return s


def test_truth_table_and_format():
    tree = SimpleNamespace(params={"f0": 1.0, "zeta": 0.06, "wind_mean_speed": 6.0})
    dt, n = 0.1, 1200
    t = np.arange(n) * dt
    eta = 0.3 * _peaked(t, 20 / (n * dt), 1 / (n * dt))
    boat = SimpleNamespace(params={"f0": 0.333, "zeta": 0.12, "wave_height_significant": 0.85,
                                   "wave_period_peak": 6.0, "jonswap_tp": 6.2}, extra={"eta": eta})
    ts = _summary({"f0": (0.98, 1.0, 1.02), "zeta": (0.03, 0.05, 0.1), "wind_mean_speed": (2, 5, 9)})
    bs = _summary({"f0": (0.34, 0.36, 0.38), "zeta": (0.08, 0.12, 0.18),
                   "wave_height_significant": (1.2, 1.6, 2.0), "wave_period_peak": (5.5, 6.0, 6.5),
                   "jonswap_tp": (6.3, 6.8, 7.5)},
                  band=[0.117, 0.483])
    rows = truth_table(tree, ts, boat, bs, dt)
    assert [r["name"] for r in rows] == ["f0", "zeta", "wind_mean_speed", "f0", "zeta",
                                         "wave_height_significant", "wave_period_peak", "jonswap_tp"]
    hs = [r for r in rows if r["name"] == "wave_height_significant"][0]
    # (the band starts just above the peak's lowest, 1 %-amplitude bin)
    assert hs["truth"] == pytest.approx(4 * 0.3 * np.sqrt(np.sum(AMP**2) / 2), rel=1e-3)
    assert rows[-2]["truth"] == pytest.approx(6.0)  # the record's own peak, not the card's number
    assert rows[-1]["truth"] == pytest.approx(6.2)
    assert [covered(r) for r in rows] == [True, True, True, False, True, True, True, False]
    text = format_table(rows)
    lines = text.splitlines()
    assert "in 90%" in lines[0]
    assert lines[4].rstrip().endswith("NO")  # boat f0
    assert "visible band 0.117-0.483 Hz" in text and "[1]" in text and "[2]" in text
    assert sum(1 for ln in lines if ln.rstrip().endswith("yes") or " yes [" in ln) == 6
