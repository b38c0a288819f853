"""The preview image: the first processed frame with each patch drawn, to check the points before tracking."""
from __future__ import annotations

from pathlib import Path

from .._errors import VidaInputError
from .._io import atomic_path
from ._align import MIN_TEXTURE
from ._prepare import prepare


def write_preview(frame_bgr, points, patch, path, reference=()):
    """Write ``frame_bgr`` with each patch drawn and numbered (references as R0, R1...)."""
    import cv2  # heavy: imported only when a preview is drawn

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


def make_preview(video, points, *, patch=31, start=None, reference=(), fps=None, out="preview.png",
            min_texture=None):
    """Write only the preview image of the first processed frame; return the texture figures."""
    min_texture = MIN_TEXTURE if min_texture is None else min_texture
    st = prepare(video, points, patch, start, None, reference, fps, 0.5, "fps", min_texture)
    st["cap"].release()
    write_preview(st["frame0"], st["pts"], st["patch"], out, st["refs"])
    return st["textures"]
