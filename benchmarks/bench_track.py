"""Benchmark of `vida track`: accuracy against truth, against CSRT/KCF, and speed.

Run:  python benchmarks/bench_track.py [--frames 300] [--out reports/bench_track.md]

1. RMS error on a rendered 1280x720 video: a textured disc (radius 60 px)
   moving by up to +-5 px along a known sub-pixel path (exact Fourier-domain
   shift), sensor noise sigma = 2 grey levels, slight blur, MJPG; the same
   video tracked by OpenCV's CSRT and KCF (bounding-box centre).
2. Angle error for a two-point mast 1000 px long rotating by up to +-1 deg.
3. Throughput for one point on the 1280x720 video, against decoding the same
   video with OpenCV alone, in the same run.
"""
from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from vida_bayes.track import synthetic as S  # noqa: E402
from vida_bayes.track import track_video  # noqa: E402


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def opencv_tracker(name):
    for factory in (getattr(cv2, f"Tracker{name}", None), getattr(getattr(cv2, "legacy", None), f"Tracker{name}", None)):
        if factory is not None and hasattr(factory, "create"):
            return factory.create(), f"cv2.Tracker{name}.create()" if factory is getattr(cv2, f"Tracker{name}", None) else f"cv2.legacy.Tracker{name}.create()"
    raise RuntimeError(f"no {name} tracker in this OpenCV")


def run_opencv_tracker(name, video, centre, box):
    trk, how = opencv_tracker(name)
    cap = cv2.VideoCapture(str(video))
    ok, f = cap.read()
    x0, y0 = centre[0] - (box - 1) / 2, centre[1] - (box - 1) / 2
    trk.init(f, (int(round(x0)), int(round(y0)), box, box))
    off = np.array([round(x0) - x0, round(y0) - y0])  # the integer box's offset from the true centre
    out = [np.asarray(centre, float)]
    t0 = time.perf_counter()
    while True:
        ok, f = cap.read()
        if not ok:
            break
        good, bb = trk.update(f)
        c = (np.array([bb[0] + (bb[2] - 1) / 2, bb[1] + (bb[3] - 1) / 2]) - off) if good else (np.nan, np.nan)
        out.append(c)
    return np.array(out, float), time.perf_counter() - t0, how


def decode_rate(video, repeats=3):
    best = 0.0
    for _ in range(repeats):
        cap = cv2.VideoCapture(str(video))
        n, t0 = 0, time.perf_counter()
        while True:
            ok, f = cap.read()
            if not ok:
                break
            n += 1
        best = max(best, n / (time.perf_counter() - t0))
    return best, n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--patch", type=int, default=61)
    ap.add_argument("--out", default=str(ROOT / "reports" / "bench_track.md"))
    args = ap.parse_args(argv)
    n, fps = args.frames, 30.0
    tmp = Path(tempfile.mkdtemp(prefix="bench_track_"))
    lines = []

    # 1) accuracy on 1280x720
    t = np.arange(n) / fps
    shifts = np.c_[5.0 * np.sin(2 * np.pi * 0.37 * t) + 0.31 * np.sin(2 * np.pi * 2.3 * t),
                   4.0 * np.sin(2 * np.pi * 0.53 * t + 1.0) + 0.17]
    shifts = np.clip(shifts, -5, 5)
    video = tmp / "target_1280x720.avi"
    t0 = time.perf_counter()
    truth = S.render_translation(video, shifts, shape=(720, 1280), centre=(640.3, 360.6), radius=60,
                                 noise=2.0, blur=0.6, seed=11)
    t_render = time.perf_counter() - t0
    res = track_video(video, [truth[0]], patch=args.patch, progress=False)
    e = np.c_[res.x[:, 0], res.y[:, 0]] - truth
    ours = (rms(e[:, 0]), rms(e[:, 1]), rms(np.hypot(e[:, 0], e[:, 1])))
    lost = int((~res.ok).sum())
    others = {}
    for name in ("CSRT", "KCF"):
        c, dt, how = run_opencv_tracker(name, video, truth[0], args.patch)
        ec = c - truth
        good = np.isfinite(ec).all(axis=1)
        others[name] = (rms(ec[good, 0]), rms(ec[good, 1]), rms(np.hypot(ec[good, 0], ec[good, 1])),
                        int((~good).sum()), (n - 1) / dt, how)

    # 2) mast 1000 px long
    nm = 150
    tm = np.arange(nm) / fps
    ang = np.deg2rad(1.0) * np.sin(2 * np.pi * 0.4 * tm)
    mast = tmp / "mast_1000px.avi"
    tops, bases, ang_true = S.render_mast(mast, ang, shape=(1100, 400), base=(200, 1040), length=1000,
                                          width=90, noise=2.0, blur=0.6, seed=12)
    top0 = tops[0]
    base_pt = bases[0] + 40 * np.array([np.sin(ang_true[0]), -np.cos(ang_true[0])])
    rm = track_video(mast, [top0, base_pt], patch=args.patch, progress=False)
    ang_err_deg = rms(np.degrees(rm.angle - ang_true))

    # 3) throughput (same video as 1), best of 3 each, interleaved
    dec, tr = [], []
    for _ in range(3):
        r_dec, nd = decode_rate(video, repeats=1)
        dec.append(r_dec)
        r = track_video(video, [truth[0]], patch=args.patch, progress=False)
        tr.append(len(r.t) / r.elapsed_s)
    r_dec, r_trk = max(dec), max(tr)

    cmd = f".venv/bin/python benchmarks/bench_track.py --frames {n} --patch {args.patch}"
    lines += [
        "# Benchmark: `vida track`",
        "",
        f"Command (from the repository root): `{cmd}`  ",
        f"Machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
        f"OpenCV {cv2.__version__}, {__import__('os').cpu_count()} cores.  Rendering took {t_render:.1f} s.",
        "",
        f"## 1. Sub-pixel accuracy, 1280x720, {n} frames",
        "",
        "Textured disc (radius 60 px) on a textured static background, moved by an exact Fourier-domain",
        "shift along a known path within +-5 px; blur sigma 0.6 px, sensor noise sigma = 2 grey levels,",
        f"MJPG (JPEG) compression. Patch / box {args.patch} px.",
        "",
        "| tracker | RMS x (px) | RMS y (px) | RMS 2-D (px) | lost frames | rate (frames/s) |",
        "|---|---|---|---|---|---|",
        f"| vida track (ECC on reference, NCC seed) | {ours[0]:.4f} | {ours[1]:.4f} | {ours[2]:.4f} | {lost} | {r_trk:.0f} |",
    ]
    for name, v in others.items():
        lines.append(f"| OpenCV {name} (`{v[5]}`) | {v[0]:.4f} | {v[1]:.4f} | {v[2]:.4f} | {v[3]} | {v[4]:.0f} |")
    lines += [
        "",
        f"Target: RMS <= 0.02 px -> **{'met' if ours[2] <= 0.02 else 'MISSED'}** ({ours[2]:.4f} px, 2-D).  ",
        f"Target: >= 20x lower than CSRT -> **{'met' if others['CSRT'][2] >= 20 * ours[2] else 'MISSED'}** "
        f"(CSRT / ours = {others['CSRT'][2] / ours[2]:.0f}x; KCF / ours = {others['KCF'][2] / ours[2]:.0f}x).",
        "",
        "## 2. Mast angle, 1000 px mast",
        "",
        f"Textured mast 1000 px long (frame 400x1100), rotated about its base by up to +-1 deg (Lanczos),",
        f"{nm} frames, same noise/blur/MJPG; points at the top and 40 px above the pivot (960 px apart).",
        "",
        f"RMS angle error: **{ang_err_deg:.5f} deg** (target <= 0.01 deg: "
        f"**{'met' if ang_err_deg <= 0.01 else 'MISSED'}**); lost frames: {int((~rm.ok).sum())}.",
        "",
        "## 3. Throughput, one point on 1280x720",
        "",
        f"| | frames/s (best of 3) |",
        "|---|---|",
        f"| OpenCV decode alone (`cap.read()` loop) | {r_dec:.0f} |",
        f"| `vida_bayes.track(...)` end to end (open, decode, track) | {r_trk:.0f} |",
        "",
        f"Ratio tracker / decode: **{r_trk / r_dec:.2f}** (target >= 0.7: **{'met' if r_trk / r_dec >= 0.7 else 'MISSED'}**).",
        "The decoder runs in a background thread (bounded queue of 4 frames) and converts to grey there;",
        "the tracker works on a search window and a small region of interest around each point.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
