"""Open the video, check every argument and decode the first processed frame, before anything is written."""
from __future__ import annotations

import math

from .._errors import VidaInputError
from . import _video
from ._align import texture_measure
from ._arguments import as_points, check_arguments, frame_range, patch_origin


def prepare(video, points, patch, start, end, reference, fps, min_quality, time_source, min_texture):
    """Open, check every argument, decode the first frame; nothing is written."""
    pts = as_points(points, "--point")
    refs = as_points(reference, "--reference")
    check_arguments(pts, patch, min_quality, time_source)
    patch = int(patch)
    if fps is not None and not (math.isfinite(fps) and 0 < fps < _video.MAX_FPS):
        raise VidaInputError(f"--fps {fps} must be a positive frame rate below {_video.MAX_FPS:g}")
    cap, info = _video.open_video(video)
    try:
        rate = float(fps) if fps is not None else info.fps
        if rate is None:
            raise VidaInputError(f"the video {info.path!r} does not state a usable frame rate; "
                                 "pass --fps FPS")
        first, stop = frame_range(start, end, rate, info.n_announced)
        frame0 = _video.first_frame(cap, info, first)
        h, w = frame0.shape[:2]
        origins, textures = [], []
        for what, group in (("--point", pts), ("--reference", refs)):
            for i, p in enumerate(group):
                origins.append(patch_origin(p, patch, w, h, i, what))
        import cv2  # OpenCV is imported when a video is opened, never by `import vida_bayes.track`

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
