"""Streaming video frames with OpenCV: open, check, seek, read in a thread.

Frames are decoded by a background thread into a small bounded queue (four
frames), converted to 8-bit grey there, and handed to the tracker one at a
time: the video is never held in memory, and decoding (which releases the
GIL inside OpenCV) overlaps with tracking on a second core.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import queue
import threading
from pathlib import Path

from .._errors import VidaInputError

#: Frames per second above which a container's rate is taken as bogus.
MAX_FPS = 1000.0


def _cv2():
    # FFmpeg's own log lines (e.g. "cinepak_decode failed") would bypass our
    # one-line messages; we report decode problems ourselves.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    return cv2


@contextlib.contextmanager
def _quiet_opencv(cv2):
    """Silence OpenCV's own log lines (e.g. "Could not find decoder") for a block."""
    try:
        lg = cv2.utils.logging
        old = lg.getLogLevel()
        lg.setLogLevel(lg.LOG_LEVEL_SILENT)
    except AttributeError:  # pragma: no cover - builds without the logging utils
        yield
        return
    try:
        yield
    finally:
        lg.setLogLevel(old)


def _container_kind(path: Path) -> str | None:
    """Name the container from its magic bytes (and the AVI video codec tag)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    if head[:4] == b"RIFF" and head[8:12] == b"AVI ":
        k = head.find(b"vids")
        tag = head[k + 4:k + 8].decode("latin-1") if k >= 0 else "?"
        return f"an AVI file (video codec tag {tag!r})"
    if head[4:8] == b"ftyp":
        return "an MP4/MOV file"
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return "a Matroska/WebM file"
    if head[:4] == b"OggS":
        return "an Ogg file"
    return None


@dataclasses.dataclass
class VideoInfo:
    """What the container says about a video."""

    path: str
    width: int
    height: int
    fps: float | None          # container frame rate (None if missing/bogus)
    n_announced: int | None    # frame count announced by the container
    fourcc: str
    backend: str


def _fourcc(code: float) -> str:
    c = int(code)
    s = "".join(chr((c >> (8 * i)) & 0xFF) for i in range(4))
    return s if s.isprintable() and s.strip() else f"0x{c:08x}"


def open_video(path):
    """Open ``path`` and return ``(capture, info)``; raise VidaInputError if unusable."""
    cv2 = _cv2()
    p = Path(path)
    if not p.exists():
        raise VidaInputError(f"video {str(p)!r} does not exist; check the path")
    if not p.is_file():
        raise VidaInputError(f"video {str(p)!r} is not a file; give the path of a video file")
    try:
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise VidaInputError(f"cannot read video {str(p)!r} ({exc.strerror}); check its permissions") from None
    with _quiet_opencv(cv2):
        cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        kind = _container_kind(p)
        if kind:
            raise VidaInputError(
                f"{str(p)!r} is {kind} but OpenCV cannot decode it (no decoder for its codec in this "
                "build, or a damaged header); re-encode it, e.g. "
                "`ffmpeg -i INPUT -c:v libx264 -pix_fmt yuv420p out.mp4`")
        raise VidaInputError(
            f"OpenCV cannot open {str(p)!r}: not a video, or a container/codec this OpenCV build "
            "cannot read; convert it, e.g. `ffmpeg -i INPUT -c:v libx264 -pix_fmt yuv420p out.mp4`")
    fps = cap.get(cv2.CAP_PROP_FPS)
    n = cap.get(cv2.CAP_PROP_FRAME_COUNT)
    info = VideoInfo(
        path=str(p),
        width=int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
        height=int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        fps=float(fps) if math.isfinite(fps) and 0 < fps < MAX_FPS else None,
        n_announced=int(n) if math.isfinite(n) and n > 0 else None,
        fourcc=_fourcc(cap.get(cv2.CAP_PROP_FOURCC)),
        backend=cap.getBackendName(),
    )
    return cap, info


def first_frame(cap, info: VideoInfo, start_frame: int):
    """Skip to ``start_frame`` and decode it (BGR); raise if it cannot be decoded."""
    for k in range(start_frame):
        if not cap.grab():
            raise VidaInputError(
                f"the video {info.path!r} ends (or stops decoding) after {k} frames, before the "
                f"requested start frame {start_frame}; choose an earlier --start")
    ok, frame = cap.read()
    if not ok or frame is None:
        if start_frame == 0:
            raise VidaInputError(
                f"OpenCV opened {info.path!r} but could not decode its first frame (codec "
                f"{info.fourcc!r} not supported by this OpenCV build, or the file is damaged); "
                "convert it, e.g. `ffmpeg -i INPUT -c:v libx264 -pix_fmt yuv420p out.mp4`")
        raise VidaInputError(
            f"could not decode frame {start_frame} of {info.path!r} (the video is shorter, or "
            "damaged there); choose an earlier --start")
    return frame


class FrameReader:
    """Iterate ``(index, grey_uint8, pos_msec)`` from an open capture in a thread.

    ``stop_index`` (exclusive) bounds the read.  After iteration,
    ``ended_by_decoder`` tells whether the decoder stopped before
    ``stop_index`` (end of file or a decode failure).
    """

    def __init__(self, cap, first_index: int, stop_index: int | None, maxsize: int = 4):
        self._cap = cap
        self._next = first_index
        self._stop = stop_index
        self._q: queue.Queue = queue.Queue(maxsize=maxsize)
        self._halt = threading.Event()
        self.ended_by_decoder = False
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        cv2 = _cv2()
        cap, k = self._cap, self._next
        try:
            while not self._halt.is_set() and (self._stop is None or k < self._stop):
                with _quiet_opencv(cv2):
                    ok, frame = cap.read()
                if not ok or frame is None:
                    self.ended_by_decoder = True
                    break
                ms = cap.get(cv2.CAP_PROP_POS_MSEC)
                grey = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
                self._put((k, grey, ms))
                k += 1
        except Exception as exc:  # surfaced in the consumer, not swallowed
            self._put(exc)
        finally:
            self._put(None)

    def _put(self, item):
        while not self._halt.is_set():
            try:
                self._q.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def __iter__(self):
        self._thread.start()
        try:
            while True:
                item = self._q.get()
                if item is None:
                    return
                if isinstance(item, Exception):
                    raise item
                yield item
        finally:
            self._halt.set()
            self._thread.join()
