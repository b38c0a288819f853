"""track -> fit on the real pendulum: the natural frequency against a plain count of its cycles."""
from pathlib import Path

import json

import numpy as np
import pytest

from vida_bayes.cli import main

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def test_pendulum_track_then_fit_matches_the_cycle_count(tmp_path, capsys):
    video = DATA / "pendulum.mp4"
    if not video.exists():
        pytest.skip(f"real data {video} not found (expected the shared data folder beside the repository)")
    tracks = tmp_path / "tracks.csv"
    assert main(["track", str(video), "--point", "215,113", "--patch", "61", "--out", str(tracks), "--no-progress"]) == 0
    d = np.genfromtxt(tracks, delimiter=",", names=True)
    t, x = d["t"], d["x0"]
    # the plain count: upward crossings of the median, first to last
    up = np.flatnonzero(np.diff(np.sign(x - np.median(x))) > 0)
    # interpolate the crossing times for a count free of the frame grid
    tc = t[up] + (np.median(x) - x[up]) / (x[up + 1] - x[up]) * (t[up + 1] - t[up])
    f_count = (len(tc) - 1) / (tc[-1] - tc[0])
    out = tmp_path / "fit"
    code = main(["fit", str(tracks), "--f0-range", "0.5,3", "--force-draws", "0", "--no-progress", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    f0 = s["parameters"]["f0"]["q50"]
    assert abs(f0 / f_count - 1) < 0.005, (f0, f_count)
