"""``track_video``: follow the patches through the whole video, streamed frame by frame."""
from __future__ import annotations

import time as _time
from pathlib import Path

import numpy as np
from .._errors import VidaInputError
from .._progress import progress_bar
from ._align import MIN_TEXTURE, PatchTracker
from ._arguments import check_texture
from ._prepare import prepare
from ._preview import write_preview
from ._result import TrackResult, sidecar_path, write_tracks
from ._video import FrameReader


def track_video(video, points, *, patch: int = 31, start: float | None = None, end: float | None = None,
          reference=(), fps: float | None = None, preview: str | None = None, out=None,
          strict_decode: bool = False, min_quality: float = 0.6, search: int | None = None,
          max_jump: float = 2.0, update_reference: bool = False, time_source: str = "fps",
          min_texture: float | None = None, progress: bool = True) -> TrackResult:
    """Track patches centred on ``points`` through ``video``; see :mod:`vida_bayes.track` for the method.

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
    progress : report progress on stderr (a bar on a terminal, lines in a log; :mod:`vida_bayes._progress`).

    Raises
    ------
    VidaInputError
        for every bad input (missing/undecodable video, point or patch outside
        the frame, empty range, featureless patch; a partial decode with
        ``strict_decode``).  Nothing is written then.
    """
    min_texture = MIN_TEXTURE if min_texture is None else float(min_texture)
    t_start = _time.perf_counter()
    st = prepare(video, points, patch, start, end, reference, fps, min_quality, time_source, min_texture)
    cap, info = st["cap"], st["info"]
    try:
        check_texture(st["textures"], min_texture, st["patch"])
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
        import cv2  # heavy; already loaded by prepare(), which opened the video

        first, stop = st["first"], st["stop"]
        ms0 = cap.get(cv2.CAP_PROP_POS_MSEC)
        rows = _Rows(npt + nref)
        rows.add(np.array([[x0, y0] for (x0, y0) in st["origins"]], dtype=float), np.ones(npt + nref),
                 np.ones(npt + nref, dtype=bool), first, ms0)
        total = None
        if stop is not None:
            total = stop - first
        elif info.n_announced:
            total = info.n_announced - first
        bar = progress_bar(total=total, unit="frame", enabled=progress, desc=f"vida track {Path(info.path).name}")
        bar.update(1)
        reader = FrameReader(cap, first + 1, stop)
        try:
            _run_trackers(reader, trackers, rows, bar)
        finally:
            bar.close()
        rows_pos, rows_q, rows_ok, frames, msecs = rows.arrays()
        n_read = frames[-1] + 1
        decoder_stopped = reader.ended_by_decoder
    finally:
        cap.release()
    return _finish(st, info, trackers, rows_pos, rows_q, rows_ok, frames, msecs, n_read,
                   decoder_stopped, strict_decode, time_source, min_quality, t_start, preview, out)


class _Rows:
    """The per-frame results, in arrays that grow by doubling: a few tens of bytes per frame and point.

    (A list of small arrays per frame costs about ten times that, which an hour at 30 fps makes
    tens of megabytes; the frames themselves are never kept.)
    """

    def __init__(self, n_tracks: int, capacity: int = 4096):
        self.n = 0
        self.pos = np.empty((capacity, n_tracks, 2))
        self.q = np.empty((capacity, n_tracks))
        self.ok = np.empty((capacity, n_tracks), dtype=bool)
        self.frame = np.empty(capacity, dtype=np.int64)
        self.ms = np.empty(capacity)

    def add(self, pos, q, ok, frame, ms) -> None:
        if self.n == len(self.frame):
            for name in ("pos", "q", "ok", "frame", "ms"):
                old = getattr(self, name)
                new = np.empty((2 * len(old), *old.shape[1:]), dtype=old.dtype)
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        k = self.n
        self.pos[k], self.q[k], self.ok[k], self.frame[k], self.ms[k] = pos, q, ok, frame, ms
        self.n += 1

    def arrays(self):
        """``(pos, q, ok, frame, ms)`` over the frames added (copies, trimmed)."""
        return tuple(getattr(self, name)[: self.n].copy() for name in ("pos", "q", "ok", "frame", "ms"))


def _run_trackers(reader, trackers, rows: _Rows, bar):
    n = rows.pos.shape[1]
    for k, grey, ms in reader:
        pos = np.full((n, 2), np.nan)
        q = np.full(n, -1.0)
        okk = np.zeros(n, dtype=bool)
        for j, tr in enumerate(trackers):
            m = tr.update(grey, k)
            pos[j] = (m.x, m.y)
            q[j], okk[j] = m.quality, m.ok
        rows.add(pos, q, okk, k, ms)
        bar.update(1)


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
    pos = np.asarray(rows_pos)  # (N, P+R, 2) patch top-left
    q = np.asarray(rows_q)
    okk = np.asarray(rows_ok)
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
