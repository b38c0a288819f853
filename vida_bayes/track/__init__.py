"""Step 1 of the pipeline: sub-pixel tracking of patches through a video.

``track(video, points, ...)`` follows square patches centred on the given
points through the whole video, streamed frame by frame, and returns a
:class:`TrackResult` (time ``t`` in seconds, full-frame positions ``x``, ``y``
in pixels, a validity flag ``ok`` and a ``quality`` per point and frame, and
with exactly two points the mast angle ``angle = atan2(x0 - x1, y1 - y0)`` in
radians -- point 0 the top ``P1``, point 1 the base ``P2``, image y down, so
a mast leaning to the right has a positive angle).  ``write_tracks`` writes
the Tracks CSV of the design (``t, x0, y0, ok0, quality0, ..., angle``) and a
JSON sidecar with the provenance.

Method, and why
---------------
Each patch is aligned every frame to its *reference appearance*, the patch cut
from the first processed frame (see :mod:`vida_bayes.track._align`):

* **ECC alignment** (``cv2.findTransformECC``, translation motion) does the
  sub-pixel work.  It maximises the enhanced correlation coefficient by
  Gauss-Newton steps on the interpolated image, so it is sub-pixel by
  construction, invariant to brightness and contrast changes (clouds, auto
  exposure), and its final coefficient ``rho`` in [-1, 1] is a ready-made
  per-frame quality.  A prototype measured about 0.012 px RMS on a textured
  61 px patch with noise sigma 2, at about the decode rate; CSRT made about
  0.5 px.  Aligning to the first frame's patch rather than to the previous
  frame means that errors do not accumulate (no drift).
* ECC converges only within a few pixels, so each frame is **seeded by a
  coarse normalised cross-correlation search** (``cv2.matchTemplate``) of the
  same reference patch in a window around a constant-velocity prediction.
  This handles large motions (13 px per frame for the pendulum) and, with a
  window that grows while the target is lost, re-acquires it afterwards.
  We did not use CSRT/KCF as seed: NCC on the reference is as robust here,
  cheaper, and cannot drift.
* Lucas-Kanade optical flow tracks frame to frame (it drifts unless checked
  against a reference) and phase correlation is less accurate on small,
  non-periodic patches with a changing background; ECC against a fixed
  reference does both jobs better for rigid, textured patches.

A frame is valid (``ok = 1``) only if ECC converged, ``rho >= min_quality``,
the refined position is within ``max_jump`` px of the coarse peak and the
patch lies inside the frame; otherwise ``ok = 0`` and ``x``, ``y`` (and
``angle``) are NaN -- lost frames are never filled in.  Reference updates are
off by default; with ``update_reference=True`` the reference is replaced
only when alignment to it fails while the frame-to-frame alignment is very
good, every update is recorded, and the original reference is tried first on
every later frame.

Camera shake: ``reference`` points on the static background are tracked the
same way; their mean displacement (over those valid in the frame) is
subtracted from the tracked points.  A frame where no reference point is
valid is flagged ``ok = 0`` for every point.

Time: ``t = frame_index / fps`` (evenly spaced; ``fps`` from the container
unless given), so ``t`` is 0 at the first frame of the video and the first
processed frame has ``t ~= start``.  ``time_source="container"`` uses the
container's time stamps (``CAP_PROP_POS_MSEC``) instead.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time as _time
from pathlib import Path

import numpy as np

from .._errors import VidaInputError

__all__ = ["track", "TrackResult", "write_tracks", "write_preview", "make_preview", "parse_point"]

METHOD = "ECC translation alignment to the first-frame patch, seeded by NCC template search"

#: Smallest patch side accepted, pixels.
MIN_PATCH = 9


@dataclasses.dataclass
class TrackResult:
    """Tracks of ``P`` points over ``N`` processed frames.

    Attributes (shapes): ``t`` (N,) seconds; ``frame`` (N,) frame index in the
    video; ``x``, ``y`` (N, P) pixels, full-frame coordinates of each point
    (NaN where lost), corrected for camera shake if reference points were
    given; ``ok`` (N, P) bool; ``quality`` (N, P) ECC correlation coefficient
    (-1 where no alignment could be made); ``angle`` (N,) radians or None
    (exactly two points); ``shake`` (N, 2) mean reference-point displacement
    subtracted (zeros without reference points); ``ref_x``, ``ref_y``,
    ``ref_ok`` (N, R) the reference points' own tracks.
    """

    video: str
    points: list
    patch: int
    fps: float
    time_source: str
    t: np.ndarray
    frame: np.ndarray
    x: np.ndarray
    y: np.ndarray
    ok: np.ndarray
    quality: np.ndarray
    angle: np.ndarray | None
    reference_points: list
    ref_x: np.ndarray
    ref_y: np.ndarray
    ref_ok: np.ndarray
    shake: np.ndarray
    n_frames_read: int
    n_frames_announced: int | None
    partial_decode: bool
    texture: list
    min_quality: float
    reference_updates: list
    warnings: list
    method: str = METHOD
    elapsed_s: float = float("nan")

    @property
    def n_points(self) -> int:
        return self.x.shape[1]

    def lost_ranges(self, i: int) -> list[dict]:
        """Runs of lost frames of point ``i``: ``{first, last, n, t_first, t_last}``."""
        bad = ~self.ok[:, i]
        out = []
        k = 0
        while k < len(bad):
            if bad[k]:
                j = k
                while j + 1 < len(bad) and bad[j + 1]:
                    j += 1
                out.append({"first_frame": int(self.frame[k]), "last_frame": int(self.frame[j]),
                            "n": int(j - k + 1), "t_first": float(self.t[k]), "t_last": float(self.t[j])})
                k = j + 1
            else:
                k += 1
        return out

    def summary(self, warnings: bool = True) -> str:
        """Human-readable summary: frames, lost frames per point and where."""
        n = len(self.t)
        lines = [f"tracked {self.n_points} point(s) over {n} frames "
                 f"(t = {self.t[0]:.3f} .. {self.t[-1]:.3f} s, {self.fps:.4g} fps) "
                 f"from {self.video}" if n else f"no frames tracked from {self.video}"]
        for i in range(self.n_points):
            ranges = self.lost_ranges(i)
            nlost = sum(r["n"] for r in ranges)
            q = self.quality[:, i][self.ok[:, i]]
            qtxt = f", quality min {q.min():.3f} median {np.median(q):.3f}" if q.size else ""
            if nlost == 0:
                lines.append(f"  point {i}: no frame lost{qtxt}")
            else:
                where = ", ".join(
                    f"frames {r['first_frame']}-{r['last_frame']} (t {r['t_first']:.3f}-{r['t_last']:.3f} s)"
                    if r["n"] > 1 else f"frame {r['first_frame']} (t {r['t_first']:.3f} s)"
                    for r in ranges[:10])
                more = f" and {len(ranges) - 10} more runs" if len(ranges) > 10 else ""
                lines.append(f"  point {i}: {nlost} of {n} frames lost: {where}{more}{qtxt}")
        if self.reference_points:
            nores = int((~self.ref_ok.any(axis=1)).sum())
            lines.append(f"  camera shake from {len(self.reference_points)} reference point(s); "
                         f"{nores} frames without a valid reference point")
        if self.reference_updates:
            lines.append(f"  {len(self.reference_updates)} reference update(s) (see the JSON sidecar)")
        if warnings:
            lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def provenance(self) -> dict:
        """Everything the sidecar JSON records."""
        return {
            "video": self.video, "method": self.method, "fps": self.fps,
            "time_source": self.time_source, "patch": self.patch,
            "points": [list(p) for p in self.points],
            "reference_points": [list(p) for p in self.reference_points],
            "texture": self.texture, "min_quality": self.min_quality,
            "n_frames_tracked": int(len(self.t)),
            "first_frame": int(self.frame[0]) if len(self.frame) else None,
            "last_frame": int(self.frame[-1]) if len(self.frame) else None,
            "n_frames_read": self.n_frames_read, "n_frames_announced": self.n_frames_announced,
            "partial_decode": self.partial_decode,
            "lost": {f"point{i}": self.lost_ranges(i) for i in range(self.n_points)},
            "n_lost": [int((~self.ok[:, i]).sum()) for i in range(self.n_points)],
            "reference_updates": self.reference_updates,
            "warnings": self.warnings, "elapsed_s": self.elapsed_s,
            "columns": _columns(self.n_points),
        }

    def write(self, out) -> tuple[Path, Path]:
        """Write the Tracks CSV to ``out`` and its sidecar; see :func:`write_tracks`."""
        return write_tracks(self, out)


def _columns(n_points: int) -> list[str]:
    cols = ["t"]
    for i in range(n_points):
        cols += [f"x{i}", f"y{i}", f"ok{i}", f"quality{i}"]
    if n_points == 2:
        cols.append("angle")
    return cols


def sidecar_path(out) -> Path:
    """The JSON sidecar next to a Tracks CSV: ``tracks.csv`` -> ``tracks.json``."""
    out = Path(out)
    return out.with_suffix(".json")


def write_tracks(result: TrackResult, out) -> tuple[Path, Path]:
    """Write ``result`` as a Tracks CSV (header line, no comments) plus a JSON sidecar.

    Columns: ``t`` (s, 6 decimals); per point ``x<i>``, ``y<i>`` (px, 4
    decimals, ``nan`` where lost), ``ok<i>`` (1/0), ``quality<i>`` (ECC
    coefficient); with two points ``angle`` (rad, ``nan`` where either point
    is lost).  Both files are staged complete and renamed into place together.
    """
    from .._io import write_json_atomic
    from .._outputs import staged_output_files

    out = Path(out)
    side = sidecar_path(out)
    if side == out:
        raise VidaInputError(f"--out {str(out)!r} must not end in .json (the sidecar takes that name); use .csv")
    n, p = result.x.shape
    cols = [result.t]
    fmt = ["%.6f"]
    for i in range(p):
        cols += [result.x[:, i], result.y[:, i], result.ok[:, i].astype(float), result.quality[:, i]]
        fmt += ["%.4f", "%.4f", "%d", "%.4f"]
    if result.angle is not None:
        cols.append(result.angle)
        fmt.append("%.8f")
    data = np.column_stack(cols) if n else np.zeros((0, len(fmt)))
    with staged_output_files(out, side) as (tmp, tmp_side):  # the CSV and its sidecar replace the old pair together
        np.savetxt(tmp, data, fmt=fmt, delimiter=",", header=",".join(_columns(p)), comments="")
        write_json_atomic(tmp_side, result.provenance())
    return out, side


def parse_point(text: str, what: str = "--point") -> tuple[float, float]:
    """``"X,Y"`` -> ``(x, y)`` floats; raise VidaInputError on anything else."""
    try:
        xs, ys = str(text).split(",")
        x, y = float(xs), float(ys)
    except ValueError:
        raise VidaInputError(f"{what} {text!r} is not X,Y in pixels (e.g. {what} 215,113)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise VidaInputError(f"{what} {text!r} must be finite pixel coordinates X,Y")
    return x, y


def _as_points(points, what) -> list[tuple[float, float]]:
    if points is None:
        return []
    if isinstance(points, str):
        points = [points]
    out = []
    for p in points:
        out.append(parse_point(p, what) if isinstance(p, str) else (float(p[0]), float(p[1])))
    return out


def _patch_origin(point, patch, width, height, label, what):
    """Integer top-left of the patch centred on ``point``; raise if outside the frame."""
    x, y = point
    x0 = int(round(x - (patch - 1) / 2))
    y0 = int(round(y - (patch - 1) / 2))
    if not (0 <= x <= width - 1 and 0 <= y <= height - 1):
        raise VidaInputError(f"{what} {label} ({x:g},{y:g}) is outside the {width}x{height} frame; "
                             "give pixel coordinates inside it (x right, y down from the top-left)")
    if x0 < 0 or y0 < 0 or x0 + patch > width or y0 + patch > height:
        raise VidaInputError(
            f"the {patch} px patch around {what} {label} ({x:g},{y:g}) reaches outside the "
            f"{width}x{height} frame; move the point at least {patch // 2 + 1} px from the border "
            "or use a smaller --patch")
    return x0, y0


def _frame_range(start, end, fps, n_announced):
    if start is not None and (not math.isfinite(start) or start < 0):
        raise VidaInputError(f"--start {start} must be a time >= 0 in seconds")
    if end is not None and not math.isfinite(end):
        raise VidaInputError(f"--end {end} must be a time in seconds")
    s = 0.0 if start is None else float(start)
    if end is not None and end <= s:
        raise VidaInputError(f"the range --start {s:g} s .. --end {end:g} s is empty or reversed; "
                             "give --end later than --start")
    first = int(round(s * fps))
    stop = None if end is None else int(math.floor(end * fps + 1e-9)) + 1
    if stop is not None and stop <= first:
        raise VidaInputError(f"the range --start {s:g} s .. --end {end:g} s holds no frame at "
                             f"{fps:.4g} fps; widen it")
    if n_announced and first >= n_announced:
        raise VidaInputError(f"--start {s:g} s is beyond the end of the video ({n_announced} frames, "
                             f"{n_announced / fps:.3f} s at {fps:.4g} fps); choose an earlier start")
    return first, stop


def _check_args(points, patch, min_quality, time_source):
    if not points:
        raise VidaInputError("no point to track; give at least one --point X,Y")
    if int(patch) != patch or patch < MIN_PATCH:
        raise VidaInputError(f"--patch {patch} is too small; use an integer of at least {MIN_PATCH} px "
                             "(31-61 px suit most videos)")
    if not (-1.0 <= min_quality < 1.0):
        raise VidaInputError(f"--min-quality {min_quality} must lie in [-1, 1)")
    if time_source not in ("fps", "container"):
        raise VidaInputError(f"time source {time_source!r} must be 'fps' or 'container'")


def write_preview(frame_bgr, points, patch, path, reference=()):
    """Write ``frame_bgr`` with each patch drawn and numbered (references as R0, R1...)."""
    import cv2

    from .._io import atomic_path

    img = frame_bgr.copy() if frame_bgr.ndim == 3 else cv2.cvtColor(frame_bgr, cv2.COLOR_GRAY2BGR)
    h, w = img.shape[:2]
    scale = max(0.4, min(w, h) / 600)
    th = max(1, int(round(scale * 2)))
    for label, pts, colour in (("", points, (0, 0, 255)), ("R", reference, (255, 160, 0))):
        for i, (x, y) in enumerate(pts):
            x0 = int(round(x - (patch - 1) / 2))
            y0 = int(round(y - (patch - 1) / 2))
            cv2.rectangle(img, (x0, y0), (x0 + patch - 1, y0 + patch - 1), colour, th)
            cv2.drawMarker(img, (int(round(x)), int(round(y))), colour, cv2.MARKER_CROSS,
                           max(5, patch // 4), th)
            cv2.putText(img, f"{label}{i}", (x0, max(0, y0 - 4)), cv2.FONT_HERSHEY_SIMPLEX,
                        scale, colour, th, cv2.LINE_AA)
    if len(points) == 2:
        (xa, ya), (xb, yb) = points
        cv2.line(img, (int(round(xa)), int(round(ya))), (int(round(xb)), int(round(yb))), (0, 255, 0), 1)
    path = Path(path)
    if path.suffix.lower() not in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        raise VidaInputError(f"--preview {str(path)!r} needs an image suffix such as .png")
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise VidaInputError(f"could not write the preview image {str(path)!r}")
    return path


def _prepare(video, points, patch, start, end, reference, fps, min_quality, time_source, min_texture):
    """Open, check every argument, decode the first frame; nothing is written."""
    from . import _video
    from ._align import texture_measure

    pts = _as_points(points, "--point")
    refs = _as_points(reference, "--reference")
    _check_args(pts, patch, min_quality, time_source)
    patch = int(patch)
    if fps is not None and not (math.isfinite(fps) and 0 < fps < _video.MAX_FPS):
        raise VidaInputError(f"--fps {fps} must be a positive frame rate below {_video.MAX_FPS:g}")
    cap, info = _video.open_video(video)
    try:
        rate = float(fps) if fps is not None else info.fps
        if rate is None:
            raise VidaInputError(f"the video {info.path!r} does not state a usable frame rate; "
                                 "pass --fps FPS")
        first, stop = _frame_range(start, end, rate, info.n_announced)
        frame0 = _video.first_frame(cap, info, first)
        h, w = frame0.shape[:2]
        origins, textures = [], []
        for what, group in (("--point", pts), ("--reference", refs)):
            for i, p in enumerate(group):
                origins.append(_patch_origin(p, patch, w, h, i, what))
        import cv2

        grey0 = frame0 if frame0.ndim == 2 else cv2.cvtColor(frame0, cv2.COLOR_BGR2GRAY)
        labels = [f"--point {i}" for i in range(len(pts))] + [f"--reference {i}" for i in range(len(refs))]
        for (x0, y0), label, p in zip(origins, labels, pts + refs):
            tex = texture_measure(grey0[y0:y0 + patch, x0:x0 + patch])
            textures.append({"point": label, "x": p[0], "y": p[1], "texture": tex})
    except BaseException:
        cap.release()
        raise
    return dict(cap=cap, info=info, pts=pts, refs=refs, patch=patch, fps=rate, first=first,
                stop=stop, frame0=frame0, grey0=grey0, origins=origins, textures=textures,
                min_texture=min_texture)


def _check_texture(textures, min_texture, patch):
    for tx in textures:
        if not tx["texture"] >= min_texture:
            raise VidaInputError(
                f"the {patch} px patch of {tx['point']} ({tx['x']:g},{tx['y']:g}) is too featureless to "
                f"track: texture (structure-tensor min eigenvalue) {tx['texture']:.3g} < {min_texture:g} "
                "grey levels^2/px^2; pick a point on texture or corners (not a flat area or a straight "
                "edge), or a larger --patch")


def make_preview(video, points, *, patch=31, start=None, reference=(), fps=None, out="preview.png",
            min_texture=None):
    """Write only the preview image of the first processed frame; return the texture figures."""
    from ._align import MIN_TEXTURE

    min_texture = MIN_TEXTURE if min_texture is None else min_texture
    st = _prepare(video, points, patch, start, None, reference, fps, 0.5, "fps", min_texture)
    st["cap"].release()
    write_preview(st["frame0"], st["pts"], st["patch"], out, st["refs"])
    return st["textures"]


def track(video, points, *, patch: int = 31, start: float | None = None, end: float | None = None,
          reference=(), fps: float | None = None, preview: str | None = None, out=None,
          strict_decode: bool = False, min_quality: float = 0.6, search: int | None = None,
          max_jump: float = 2.0, update_reference: bool = False, time_source: str = "fps",
          min_texture: float | None = None, progress: bool = True) -> TrackResult:
    """Track patches centred on ``points`` through ``video``; see the module docstring.

    Parameters
    ----------
    video : path of the video file.
    points : ``[(x, y), ...]`` or ``["X,Y", ...]``, pixels in the first
        processed frame (x right, y down).  Two points = mast top, mast base.
    patch : side of the square patch, pixels.
    start, end : seconds; track the frames with ``start <= t <= end``.
    reference : static background points for camera-shake correction.
    fps : frame rate overriding the container's (also sets ``t``).
    preview : write the first frame with the patches drawn to this image.
    out : if given, write the Tracks CSV there (and the ``.json`` sidecar).
    strict_decode : raise instead of continuing when the video decodes only in part.
    min_quality : ECC correlation coefficient below which a frame is lost.
    search : half-size (px) of the coarse search window (default ``max(16, patch // 2)``).
    max_jump : largest allowed coarse-to-refined disagreement, px.
    update_reference : allow careful, recorded reference updates.
    time_source : ``"fps"`` (``t = frame / fps``) or ``"container"`` (time stamps).
    min_texture : texture threshold (default :data:`~vida_bayes.track._align.MIN_TEXTURE`).
    progress : show a tqdm progress bar on stderr.

    Raises
    ------
    VidaInputError
        for every bad input (missing/undecodable video, point or patch outside
        the frame, empty range, featureless patch; a partial decode with
        ``strict_decode``).  Nothing is written then.
    """
    from ._align import MIN_TEXTURE, PatchTracker
    from ._video import FrameReader

    min_texture = MIN_TEXTURE if min_texture is None else float(min_texture)
    t_start = _time.perf_counter()
    st = _prepare(video, points, patch, start, end, reference, fps, min_quality, time_source, min_texture)
    cap, info = st["cap"], st["info"]
    try:
        _check_texture(st["textures"], min_texture, st["patch"])
        if out is not None and sidecar_path(out) == Path(out):
            raise VidaInputError(f"--out {str(out)!r} must not end in .json; use .csv")
        patch = st["patch"]
        search = max(16, patch // 2) if search is None else int(search)
        if search < 1:
            raise VidaInputError(f"--search {search} must be at least 1 px")
        trackers = [PatchTracker(st["grey0"], x0, y0, patch, search=search, min_quality=min_quality,
                                 max_jump=max_jump, update_reference=update_reference)
                    for (x0, y0) in st["origins"]]
        npt, nref = len(st["pts"]), len(st["refs"])
        import cv2

        first, stop = st["first"], st["stop"]
        ms0 = cap.get(cv2.CAP_PROP_POS_MSEC)
        rows_pos = [np.array([[x0, y0] for (x0, y0) in st["origins"]], dtype=float)]
        rows_q = [np.ones(npt + nref)]
        rows_ok = [np.ones(npt + nref, dtype=bool)]
        frames, msecs = [first], [ms0]
        total = None
        if stop is not None:
            total = stop - first
        elif info.n_announced:
            total = info.n_announced - first
        from tqdm import tqdm

        bar = tqdm(total=total, unit="frame", file=sys.stderr, disable=None if progress else True,
                   desc=f"vida track {Path(info.path).name}", leave=False, dynamic_ncols=True)
        bar.update(1)
        reader = FrameReader(cap, first + 1, stop)
        try:
            rows = _run_trackers(reader, trackers, npt + nref, bar)
        finally:
            bar.close()
        for pos, q, okk, k, ms in rows:
            rows_pos.append(pos)
            rows_q.append(q)
            rows_ok.append(okk)
            frames.append(k)
            msecs.append(ms)
        n_read = frames[-1] + 1
        decoder_stopped = reader.ended_by_decoder
    finally:
        cap.release()
    return _finish(st, info, trackers, rows_pos, rows_q, rows_ok, frames, msecs, n_read,
                   decoder_stopped, strict_decode, time_source, min_quality, t_start, preview, out)


def _run_trackers(reader, trackers, n, bar):
    rows = []
    for k, grey, ms in reader:
        pos = np.full((n, 2), np.nan)
        q = np.full(n, -1.0)
        okk = np.zeros(n, dtype=bool)
        for j, tr in enumerate(trackers):
            m = tr.update(grey, k)
            pos[j] = (m.x, m.y)
            q[j], okk[j] = m.quality, m.ok
        rows.append((pos, q, okk, k, ms))
        bar.update(1)
    return rows


def _finish(st, info, trackers, rows_pos, rows_q, rows_ok, frames, msecs, n_read, decoder_stopped,
            strict_decode, time_source, min_quality, t_start, preview, out):
    npt, nref, patch = len(st["pts"]), len(st["refs"]), st["patch"]
    warnings = []
    partial = False
    n_ann = info.n_announced
    if decoder_stopped and n_ann and n_read < n_ann - max(1, round(0.005 * n_ann)):
        partial = True
        msg = (f"{Path(info.path).name}: only {n_read} of the {n_ann} frames announced by the container "
               f"decoded (the decoder stopped after frame {n_read - 1}, t = {(n_read - 1) / st['fps']:.3f} s)")
        if strict_decode:
            raise VidaInputError(msg + "; the video is truncated or damaged -- repair or re-encode it, "
                                 "or drop --strict-decode to track the decoded frames")
        warnings.append(msg + "; tracked the decoded frames only (use --strict-decode to refuse)")
    frames = np.asarray(frames)
    msecs = np.asarray(msecs, dtype=float)
    fps_used = st["fps"]
    if time_source == "container":
        t = msecs / 1000.0
    else:
        t = frames / fps_used
    if len(frames) > 2 and np.all(np.isfinite(msecs)):
        dev = float(np.max(np.abs(msecs / 1000.0 - (msecs[0] / 1000.0 + (frames - frames[0]) / fps_used))))
        if dev > 0.5 / fps_used:
            warnings.append(f"the container's time stamps depart from frame/fps by up to {dev:.3f} s "
                            f"({'used as given' if time_source == 'container' else 'ignored: t = frame / fps'}"
                            "; check the frame rate or pass --fps)")
    pos = np.stack(rows_pos)  # (N, P+R, 2) patch top-left
    q = np.stack(rows_q)
    okk = np.stack(rows_ok)
    origins = np.array(st["origins"], dtype=float)
    disp = pos - origins[None]
    allp = np.array(st["pts"] + st["refs"], dtype=float)
    xy = allp[None] + disp  # (N, P+R, 2) tracked point positions
    shake = np.zeros((len(frames), 2))
    ok_pts = okk[:, :npt].copy()
    if nref:
        rd = np.where(okk[:, npt:, None], disp[:, npt:], np.nan)
        have = okk[:, npt:].any(axis=1)
        shake[have] = np.nanmean(rd[have], axis=1)
        ok_pts &= have[:, None]
        shake[~have] = np.nan
    x = xy[:, :npt, 0] - np.nan_to_num(shake[:, 0])[:, None]
    y = xy[:, :npt, 1] - np.nan_to_num(shake[:, 1])[:, None]
    x[~ok_pts] = np.nan
    y[~ok_pts] = np.nan
    angle = None
    if npt == 2:
        angle = np.arctan2(x[:, 0] - x[:, 1], y[:, 1] - y[:, 0])
    updates = []
    labels = [f"point{i}" for i in range(npt)] + [f"reference{i}" for i in range(nref)]
    for lab, tr in zip(labels, trackers):
        updates += [{"track": lab, **u} for u in tr.updates]
    res = TrackResult(
        video=info.path, points=st["pts"], patch=patch, fps=fps_used, time_source=time_source,
        t=t, frame=frames, x=x, y=y, ok=ok_pts, quality=q[:, :npt], angle=angle,
        reference_points=st["refs"], ref_x=xy[:, npt:, 0], ref_y=xy[:, npt:, 1], ref_ok=okk[:, npt:],
        shake=shake, n_frames_read=int(n_read), n_frames_announced=n_ann, partial_decode=partial,
        texture=st["textures"], min_quality=float(min_quality), reference_updates=updates,
        warnings=warnings)
    res.elapsed_s = _time.perf_counter() - t_start
    if preview is not None:
        write_preview(st["frame0"], st["pts"], patch, preview, st["refs"])
    if out is not None:
        write_tracks(res, out)
    return res


from .._callable import make_callable  # noqa: E402

make_callable(__name__, "track")
