"""Step 1 of the pipeline: sub-pixel tracking of patches through a video.

``track_video(video, points, ...)`` follows square patches centred on the given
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
  per-frame quality; it is far more precise than OpenCV's box trackers such
  as CSRT (``reports/bench_track.md``).  Aligning to the first frame's patch
  rather than to the previous frame means that errors do not accumulate (no
  drift).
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
from ._align import MIN_TEXTURE
from ._arguments import MIN_PATCH, parse_point
from ._preview import make_preview, write_preview
from ._result import METHOD, TrackResult, sidecar_path, write_tracks
from ._tracker import track_video

__all__ = [
    "METHOD",
    "MIN_PATCH",
    "MIN_TEXTURE",
    "TrackResult",
    "make_preview",
    "parse_point",
    "sidecar_path",
    "track_video",
    "write_preview",
    "write_tracks",
]
