"""``vida track`` on a long video: is its memory flat, and its throughput steady?

A 320×240 MJPG video of ``--minutes`` minutes at 30 fps: a textured disc
swaying sinusoidally (period 10 s), 300 distinct frames rendered once
(:func:`vida_bayes.track.synthetic.render_translation`) and written over and
over (the motion is periodic, so the loop has no seam).  ``vida track`` runs
on it as its own process with one point; its resident memory (RSS) is sampled
every 0.5 s.  Reported: RSS at 25 %, 50 % and 100 % of the run, its peak, the
growth per hour of video between 10 % and the end, and the frames per second
in the first and the second half.

Usage::

    .venv/bin/python benchmarks/bench_track_long.py [--minutes 60] [--out reports/bench_track_long.md]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vida_bayes.track import synthetic as S  # noqa: E402

FPS, SHAPE, LOOP = 30.0, (240, 320), 300


def long_video(path: Path, minutes: float) -> int:
    """Write the video; returns its number of frames."""
    import cv2

    t = np.arange(LOOP) / FPS
    shifts = np.stack([3.0 * np.sin(2 * np.pi * t / (LOOP / FPS)), 1.5 * np.cos(2 * np.pi * t / (LOOP / FPS))], axis=1)
    loop = path.with_name("loop.avi")
    S.render_translation(loop, shifts, shape=SHAPE, centre=(160.0, 120.0), radius=40, fps=FPS, seed=3)
    cap = cv2.VideoCapture(str(loop))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    n = int(round(minutes * 60 * FPS))
    with S.Writer(path, FPS, SHAPE) as w:
        for k in range(n):
            w.write(frames[k % len(frames)])
    return n


def main(argv=None):
    import psutil

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--out", default=str(ROOT / "reports" / "bench_track_long.md"))
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_track_long_") as d:
        video = Path(d) / "long.avi"
        n = long_video(video, a.minutes)
        size_mb = video.stat().st_size / 1e6
        load0 = os.getloadavg()[0]
        cmd = [sys.executable, "-m", "vida_bayes.cli", "track", str(video), "--point", "160,120", "--patch", "61",
               "--out", str(Path(d) / "tracks.csv")]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        ps = psutil.Process(proc.pid)
        samples = []  # (s since start, RSS MB, CPU s)
        while proc.poll() is None:
            try:
                with ps.oneshot():
                    c = ps.cpu_times()
                    samples.append((time.perf_counter() - t0, ps.memory_info().rss / 1e6, c.user + c.system))
            except psutil.NoSuchProcess:
                break
            time.sleep(0.5)
        err = proc.stderr.read()
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"vida track failed ({proc.returncode}): {err.strip()[-500:]}")
        load1 = os.getloadavg()[0]
        rows = np.loadtxt(Path(d) / "tracks.csv", delimiter=",", skiprows=1, max_rows=None, usecols=0).size
    s = np.array(samples)
    at = lambda frac: s[min(len(s) - 1, int(frac * (len(s) - 1)))]  # noqa: E731
    r10, r50, r100 = at(0.25), at(0.5), at(1.0)
    growth_per_hour = (r100[1] - r10[1]) / ((r100[0] - r10[0]) / wall * n / FPS / 3600.0)
    half = len(s) // 2
    cpu_first = s[half, 2] - s[0, 2]
    cpu_second = s[-1, 2] - s[half, 2]
    text = f"""# vida track on a long video

`benchmarks/bench_track_long.py {' '.join(argv if argv is not None else sys.argv[1:])}` on {os.cpu_count()} cores,
{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; 1-minute load {load0:.1f} at the start, {load1:.1f} at the end.

Video: {n} frames ({n / FPS / 60:g} min at {FPS:g} fps), {SHAPE[1]}×{SHAPE[0]} MJPG, {size_mb:.0f} MB; one point, patch 61 px;
{rows} rows written.

| | wall since start (s) | RSS (MB) |
|---|---|---|
| 25 % of the run | {r10[0]:.0f} | {r10[1]:.1f} |
| 50 % | {r50[0]:.0f} | {r50[1]:.1f} |
| end | {r100[0]:.0f} | {r100[1]:.1f} |
| peak | | {s[:, 1].max():.1f} |

RSS growth from 25 % to the end: {r100[1] - r10[1]:+.1f} MB, {growth_per_hour:+.1f} MB per hour of video.
Throughput: {n / wall:.0f} frames/s over the whole run ({wall:.0f} s wall, process start and the CSV included);
CPU seconds in the first and second half of the samples: {cpu_first:.0f} and {cpu_second:.0f}.
"""
    Path(a.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
