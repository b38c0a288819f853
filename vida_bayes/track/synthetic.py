"""Rendered test videos with a known sub-pixel motion (for tests and benchmarks).

Textures are band-limited random fields (a sum of Gaussian-filtered noise
octaves, like leaves or bark).  Translations are rendered exactly by a
Fourier-domain shift; rotations (the mast) by Lanczos interpolation
(``cv2.warpAffine``, ``INTER_LANCZOS4``) of a smoother texture, accurate to
about 0.01 px.
Each frame is then optionally blurred, given Gaussian sensor noise and
compressed by the video codec (MJPG = JPEG per frame).
"""
from __future__ import annotations

import numpy as np


def texture(shape, rng, *, scales=(1.5, 3.0, 6.0, 12.0), contrast=40.0, mean=128.0):
    """A band-limited random texture of ``shape`` (float32, grey levels)."""
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    out = np.zeros(shape, dtype=np.float32)
    for s in scales:
        n = rng.standard_normal(shape).astype(np.float32)
        f = cv2.GaussianBlur(n, (0, 0), s)
        out += f / (f.std() + 1e-12)
    out *= contrast / out.std()
    return out + mean


def disc_mask(shape, centre, radius, soft=2.0):
    """Soft-edged disc (float32 in [0, 1])."""
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float32)
    r = np.hypot(xx - centre[0], yy - centre[1])
    return np.clip((radius - r) / soft + 0.5, 0.0, 1.0).astype(np.float32)


def warp(img, matrix, shape):
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    return cv2.warpAffine(img, np.asarray(matrix, dtype=np.float64), (shape[1], shape[0]),
                          flags=cv2.INTER_LANCZOS4, borderMode=cv2.BORDER_REFLECT)


def finish(frame, rng, *, noise=2.0, blur=0.0):
    """Blur, add sensor noise, quantise to uint8 (grey -> BGR)."""
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    f = frame
    if blur > 0:
        f = cv2.GaussianBlur(f, (0, 0), blur)
    if noise > 0:
        f = f + rng.normal(0.0, noise, f.shape).astype(np.float32)
    g = np.clip(np.rint(f), 0, 255).astype(np.uint8)
    return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)


class Writer:
    """Context manager around ``cv2.VideoWriter``; raise if it cannot open."""

    def __init__(self, path, fps, shape, fourcc="MJPG"):
        import cv2  # OpenCV is slow to import: only where frames are read or drawn

        self._w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps),
                                  (int(shape[1]), int(shape[0])))
        if not self._w.isOpened():
            raise RuntimeError(f"cannot write {path} with {fourcc}")

    def __enter__(self):
        return self

    def write(self, bgr):
        self._w.write(bgr)

    def __exit__(self, *exc):
        self._w.release()


def fourier_shift(img, dx, dy):
    """Translate a (periodic, band-limited) image by ``(dx, dy)`` px exactly, in Fourier space."""
    h, w = img.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    spec = np.fft.rfft2(img) * np.exp(-2j * np.pi * (fx * dx + fy * dy))
    return np.fft.irfft2(spec, s=(h, w)).astype(np.float32)


def render_translation(path, shifts, *, shape=(240, 320), centre=(160, 120), radius=40, fps=30.0,
                       noise=2.0, blur=0.6, seed=0, occlude=None, shake=None, fourcc="MJPG"):
    """A textured disc translated by ``shifts`` (N, 2) px over a static textured background.

    The disc (texture and soft mask) lives in a square block around
    ``centre`` and is moved by an exact Fourier-domain shift of the block
    (the mask is zero near the block's edges, so the periodic wrap is
    invisible), then composited over the background; only that block is
    transformed, so large frames stay cheap.  ``occlude``: optional
    ``(frames, (x0, y0, x1, y1))`` -- a flat grey box drawn over the target
    on those frame indices.  ``shake``: optional (N, 2) camera motion, px --
    the whole frame is then shifted (exactly, in Fourier space, wrapping at
    the edges).  Returns the true centre of the disc per frame relative to
    the background, (N, 2) (add ``shake`` for its position in the image).
    """
    rng = np.random.default_rng(seed)
    shifts = np.asarray(shifts, dtype=float)
    bg = texture(shape, rng, contrast=25.0, mean=110.0)
    reach = int(np.ceil(np.abs(shifts).max())) if len(shifts) else 0
    half = int(radius + reach + 12)
    size = 2 * half
    cx, cy = int(round(centre[0])), int(round(centre[1]))
    fx, fy = centre[0] - cx, centre[1] - cy
    obj = texture((size, size), rng, contrast=45.0, mean=140.0)
    mask = disc_mask((size, size), (half + fx, half + fy), radius)
    # the block's pixels map to frame rows cy-half .. cy+half-1 (clipped to the frame)
    y_lo, x_lo = cy - half, cx - half
    fy_lo, fx_lo = max(0, y_lo), max(0, x_lo)
    fy_hi, fx_hi = min(shape[0], y_lo + size), min(shape[1], x_lo + size)
    sl_frame = (slice(fy_lo, fy_hi), slice(fx_lo, fx_hi))
    sl_block = (slice(fy_lo - y_lo, fy_hi - y_lo), slice(fx_lo - x_lo, fx_hi - x_lo))
    occ_frames, box = (set(), None) if occlude is None else (set(occlude[0]), occlude[1])
    with Writer(path, fps, shape, fourcc) as w:
        for k, (dx, dy) in enumerate(shifts):
            a = np.clip(fourier_shift(mask, dx, dy), 0.0, 1.0)
            o = fourier_shift(obj * mask, dx, dy)  # premultiplied, so the wrap stays invisible
            f = bg.copy()
            f[sl_frame] = o[sl_block] + (1 - a[sl_block]) * bg[sl_frame]
            if k in occ_frames:
                x0, y0, x1, y1 = box
                f[y0:y1, x0:x1] = 128.0
            if shake is not None:
                f = fourier_shift(f, *shake[k])
            w.write(finish(f, rng, noise=noise, blur=blur))
    return np.asarray(centre, dtype=float)[None] + shifts


def render_mast(path, angles, *, shape=(1100, 400), base=(200, 1040), length=1000, width=90, fps=30.0,
                noise=2.0, blur=0.6, seed=1, fourcc="MJPG"):
    """A textured vertical mast rotated about its base by ``angles`` (rad, DESIGN convention).

    Returns ``(top, base)`` true positions per frame, each (N, 2), and the
    true angle ``atan2(x_top - x_base, y_base - y_top)``.
    """
    rng = np.random.default_rng(seed)
    bg = texture(shape, rng, contrast=20.0, mean=100.0)
    obj = texture(shape, rng, contrast=45.0, mean=150.0)
    bx, by = base
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float32)
    mask = (np.clip((width / 2 - np.abs(xx - bx)) / 2 + 0.5, 0, 1)
            * np.clip((yy - (by - length - 40)) / 2 + 0.5, 0, 1)).astype(np.float32)
    tops = []
    with Writer(path, fps, shape, fourcc) as w:
        for a in angles:
            # positive angle: the top moves to +x (right) -- image y down
            c, s = np.cos(a), np.sin(a)
            # x' = bx + c (x - bx) + s (by - y)... as an affine map from source to destination
            rot = np.array([[c, -s, bx - c * bx + s * by], [s, c, by - s * bx - c * by]])
            # the top (bx, by - L) must go to (bx + L sin a, by - L cos a): rot maps (x, y) ->
            # (c x - s y + .., s x + c y + ..); with y = by - L: x' = bx + s L  (ok), y' = by - c L (ok)
            am = warp(mask, rot, shape)
            f = am * warp(obj, rot, shape) + (1 - am) * bg
            w.write(finish(f, rng, noise=noise, blur=blur))
            tops.append((bx + length * s, by - length * c))
    tops = np.array(tops)
    bases = np.tile(np.array(base, dtype=float), (len(tops), 1))
    ang = np.arctan2(tops[:, 0] - bases[:, 0], bases[:, 1] - tops[:, 1])
    return tops, bases, ang
