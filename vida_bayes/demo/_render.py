"""Render the demo's two synthetic videos with a known sub-pixel truth.

Both are streamed frame by frame to ``cv2.VideoWriter`` (MJPG in an AVI:
JPEG per frame, decodable everywhere OpenCV is), BGR, with mild Gaussian
sensor noise.  Textures are band-limited random fields
(:func:`vida_bayes.track.synthetic.texture`), so the sub-pixel motions
below are rendered without aliasing.

Tree (:func:`render_tree`)
    A vertical branch of length ``length`` px standing on the ground, with a
    bark texture, a few leaf clusters along it and a leafy blob at the tip.
    The tip moves horizontally by ``tip_dx[k]`` px (the oscillator's tip
    displacement about its rest position); the branch bends like the
    cantilever shape ``phi(h) = (h/l)^2 (6 - 4h/l + (h/l)^2)/3`` (``phi(l) =
    1``): row ``h`` above the base is shifted by ``phi(h) tip_dx``
    (``cv2.remap``, cubic).  The tip blob is translated rigidly and exactly
    (a Fourier-domain shift of its block), so a patch inside it moves by
    exactly ``tip_dx``.

Boat (:func:`render_boat`)
    Water and sky, a hull, a mast and a sail rotated about the pivot (deck
    centre) by ``angle[k]`` rad (positive: the top leans right, image y
    down) with ``cv2.warpAffine`` (Lanczos), the whole boat heaving
    vertically by ``heave_px[k]``.  The two tracking targets -- a round flag
    at the mast top and a round plate at the pivot -- are drawn analytically
    at their exact sub-pixel centres with a rotationally symmetric ring
    texture: the boat's rotation then leaves their appearance unchanged, so
    a translation-only tracker follows their centres exactly (a plain
    textured patch rotating by up to ~20 degrees would decorrelate).  The
    angle ``atan2(x_top - x_base, y_base - y_top)`` of the two centres is
    exactly ``angle[k]``; heave cancels in it.
"""
from __future__ import annotations

import numpy as np

from ..track.synthetic import Writer, texture


def cantilever_shape(h, length):
    """``phi(h) = (h/l)^2 (6 - 4h/l + (h/l)^2)/3``, zero at the base, one at the tip."""
    s = np.clip(np.asarray(h, dtype=float) / float(length), 0.0, 1.0)
    return s**2 * (6.0 - 4.0 * s + s**2) / 3.0


def _tex(shape, rng, scales, contrast, mean, aniso=None):
    """Band-limited texture; ``aniso=(sy, sx)`` adds a directional blur (streaks)."""
    import cv2  # heavy: imported only when a clip is rendered

    t = texture(shape, rng, scales=scales, contrast=contrast, mean=mean)
    if aniso is not None:
        t = cv2.GaussianBlur(t, (0, 0), sigmaX=aniso[1], sigmaY=aniso[0])
        t = (t - t.mean()) * (contrast / (t.std() + 1e-9)) + mean
    return t.astype(np.float32)


def _shift3(img, dx, dy):
    """Exact (periodic) Fourier shift of an (h, w, c) float image."""
    h, w = img.shape[:2]
    fy = np.fft.fftfreq(h)[:, None, None]
    fx = np.fft.rfftfreq(w)[None, :, None]
    spec = np.fft.rfft2(img, axes=(0, 1)) * np.exp(-2j * np.pi * (fx * dx + fy * dy))
    return np.fft.irfft2(spec, s=(h, w), axes=(0, 1)).astype(np.float32)


def _soft(d, soft=1.0):
    """Soft step: 1 where ``d > 0`` (inside), 0 outside, ``soft`` px wide."""
    return np.clip(d / soft + 0.5, 0.0, 1.0).astype(np.float32)


def _finish(frame, rng, noise):
    """Add grey sensor noise, quantise to uint8 BGR."""
    frame = frame + np.float32(0.5)  # round half up on the truncating cast below
    if noise > 0:
        frame += np.float32(noise) * rng.standard_normal(frame.shape[:2] + (1,), dtype=np.float32)
    np.clip(frame, 0, 255, out=frame)
    return frame.astype(np.uint8)


def _colour(gray, bgr):
    """A grey-level texture (mean ~128) tinted by a BGR colour."""
    return (gray[..., None] / 128.0) * np.asarray(bgr, dtype=np.float32)[None, None, :]


def render_tree(path, tip_dx, *, fps=30.0, size=(480, 480), base=(240, 462), length=400, blob_radius=46,
                noise=2.0, seed=0, fourcc="MJPG"):
    """Write the tree video; returns the tip blob's true centre per frame, (N, 2) px.

    ``size`` is (height, width); ``base`` the branch's foot (x, y); the tip's
    rest position is ``(base_x, base_y - length)``.
    """
    import cv2  # heavy: imported only when a clip is rendered

    rng = np.random.default_rng(seed)
    tip_dx = np.asarray(tip_dx, dtype=float)
    H, W = size
    bx, by = base
    ty = by - length
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)

    # background: sky gradient with faint clouds, hedge on the horizon, ground
    sky = _tex((H, W), rng, (6.0, 14.0, 30.0), 10.0, 128.0)
    grad = (1.0 - 0.25 * yy / H)[..., None]
    bg = _colour(sky, (235, 200, 160)) * grad
    hedge_top = by - 70 + 10 * np.sin(xx[0] / 23.0) + 6 * np.sin(xx[0] / 9.0 + 1.0)
    hedge = _soft(yy - hedge_top[None, :], 2.0)[..., None]
    bg = bg * (1 - hedge) + hedge * _colour(_tex((H, W), rng, (1.5, 3.0, 6.0), 30.0, 128.0), (50, 110, 60))
    ground = _soft(yy - (by - 8), 2.0)[..., None]
    bg = bg * (1 - ground) + ground * _colour(_tex((H, W), rng, (1.5, 4.0), 25.0, 128.0), (60, 95, 120))

    # the branch: tapering bark strip plus leaf clusters, in a column strip that gets bent per row
    reach = int(np.ceil(np.abs(tip_dx).max())) + 4 if tip_dx.size else 4
    x0s, x1s = max(0, bx - 60 - reach), min(W, bx + 60 + reach)
    ys, xs = yy[:, x0s:x1s], xx[:, x0s:x1s]
    h = np.clip(by - ys, 0, None)
    half_w = 9.0 - 5.0 * np.clip(h / length, 0, 1)
    trunk_m = _soft(half_w - np.abs(xs - bx), 1.2) * _soft(ys - ty, 1.0) * _soft(by + 2 - ys, 1.0)
    bark = _tex(ys.shape, rng, (1.0, 2.0, 4.0), 35.0, 128.0, aniso=(5.0, 0.8))
    layer = _colour(bark, (40, 70, 105)) * trunk_m[..., None]
    alpha = trunk_m.copy()
    leaf_tex = _tex(ys.shape, rng, (1.2, 2.5, 5.0), 45.0, 128.0)
    for frac, side in ((0.55, -1), (0.7, 1), (0.84, -1)):
        cy, cx = by - frac * length, bx + side * 26.0
        d = 17.0 - np.hypot(xs - cx, (ys - cy) * 1.3)
        m = _soft(d, 1.5)
        layer = layer * (1 - m[..., None]) + m[..., None] * _colour(leaf_tex, (45, 140, 70))
        alpha = np.maximum(alpha, m)
    phi_rows = cantilever_shape(np.clip(by - np.arange(H), 0, None), length).astype(np.float32)

    # the tip blob: irregular leafy disc in a block, shifted exactly (premultiplied)
    half = int(blob_radius * 1.2 + reach + 12)
    S = 2 * half
    by_, bx_ = np.mgrid[0:S, 0:S].astype(np.float32)
    theta = np.arctan2(by_ - half, bx_ - half)
    r = np.hypot(bx_ - half, by_ - half)
    edge = blob_radius * (1 + 0.10 * np.sin(5 * theta + 0.7) + 0.06 * np.sin(9 * theta + 2.1))
    bm = _soft(edge - r, 2.0)
    lum = _tex((S, S), rng, (1.2, 2.5, 5.0, 10.0), 48.0, 128.0)
    mix = np.clip((_tex((S, S), rng, (6.0,), 1.0, 0.0) + 1.0) / 2.0, 0, 1)[..., None]
    col = (mix * np.array([40, 150, 60], np.float32) + (1 - mix) * np.array([30, 170, 130], np.float32))
    blob = np.concatenate([(lum[..., None] / 128.0) * col * bm[..., None], bm[..., None]], axis=2)
    fy0, fx0 = ty - half, bx - half
    sl_f = (slice(max(0, fy0), min(H, fy0 + S)), slice(max(0, fx0), min(W, fx0 + S)))
    sl_b = (slice(sl_f[0].start - fy0, sl_f[0].stop - fy0), slice(sl_f[1].start - fx0, sl_f[1].stop - fx0))

    map_y = ys.astype(np.float32)
    with Writer(path, fps, (H, W), fourcc) as w:
        for dx in tip_dx:
            f = bg.copy()
            map_x = (xs - x0s - phi_rows[:, None] * dx).astype(np.float32)
            lay = cv2.remap(layer, map_x, map_y, cv2.INTER_CUBIC, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            al = np.clip(cv2.remap(alpha, map_x, map_y, cv2.INTER_CUBIC, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=0), 0, 1)
            strip = f[:, x0s:x1s]
            f[:, x0s:x1s] = lay + (1 - al[..., None]) * strip
            b = _shift3(blob, dx, 0.0)
            a = np.clip(b[..., 3:4], 0, 1)
            f[sl_f] = b[sl_b][..., :3] + (1 - a[sl_b]) * f[sl_f]
            w.write(_finish(f, rng, noise))
    return np.column_stack([bx + tip_dx, np.full(tip_dx.size, float(ty))])


def _ring_profile(rng, radius, n=6):
    """A random, rotationally symmetric grey profile g(r) (wavelengths 4-12 px) for a round target."""
    lam = rng.uniform(4.0, 12.0, n)
    amp = rng.uniform(0.6, 1.0, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    norm = 60.0 / np.sqrt(0.5 * np.sum(amp**2))

    def g(r):
        out = np.zeros_like(r)
        for lk, ak, pk in zip(lam, amp, ph):
            out += ak * np.cos(2 * np.pi * r / lk + pk)
        return 128.0 + norm * out

    return g


def _draw_target(f, centre, radius, profile, bgr):
    """Composite a round ring target at a sub-pixel centre (analytic, no interpolation)."""
    cx, cy = centre
    H, W = f.shape[:2]
    x0, x1 = max(0, int(cx - radius - 3)), min(W, int(cx + radius + 4))
    y0, y1 = max(0, int(cy - radius - 3)), min(H, int(cy + radius + 4))
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float64)
    r = np.hypot(xx - cx, yy - cy)
    m = np.clip((radius - r) / 1.5 + 0.5, 0, 1)[..., None].astype(np.float32)
    c = np.clip(profile(r), 0, 255)[..., None].astype(np.float32) / 128.0 * np.asarray(bgr, np.float32)
    f[y0:y1, x0:x1] = m * c + (1 - m) * f[y0:y1, x0:x1]


def render_boat(path, angle, heave_px, *, fps=10.0, size=(360, 480), pivot=(240, 282), mast_length=190,
                target_radius=24, noise=2.0, seed=1, fourcc="MJPG"):
    """Write the boat video; returns ``(top, base, angle)``: true target centres (N, 2) px and the angle.

    ``size`` is (height, width).  ``pivot`` is the deck centre at rest (the
    base target), ``mast_length`` the pivot-to-top-target distance, px.
    """
    import cv2  # heavy: imported only when a clip is rendered

    rng = np.random.default_rng(seed)
    angle = np.asarray(angle, dtype=float)
    heave_px = np.asarray(heave_px, dtype=float)
    H, W = size
    px, py = pivot
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    horizon = 120

    # sky and water (water: horizontal streaks, darker and coarser towards the viewer)
    sky = _colour(_tex((H, W), rng, (8.0, 20.0), 8.0, 128.0), (240, 215, 190)) * (0.85 + 0.15 * yy / H)[..., None]
    water_t = _tex((H, W), rng, (1.0, 2.0, 4.0), 30.0, 128.0, aniso=(0.8, 5.0))
    depth = np.clip((yy - horizon) / (H - horizon), 0, 1)[..., None]
    water = _colour(water_t, (120, 80, 30)) * (1.1 - 0.35 * depth)
    wm = _soft(yy - horizon, 1.5)[..., None]
    bg = sky * (1 - wm) + wm * water

    # the boat, drawn at rest: hull (trapezoid), mast, sail; rotated about the pivot per frame
    deck, keel = py - 8, py + 28
    t = np.clip((yy - deck) / (keel - deck), 0, 1)
    hull_half = 105 - 45 * t
    hull_m = _soft(hull_half - np.abs(xx - px), 1.0) * _soft(yy - deck, 1.0) * _soft(keel - yy, 1.0)
    hull_c = _colour(_tex((H, W), rng, (1.0, 2.5), 25.0, 128.0), (235, 235, 240))
    stripe = _soft(3.0 - np.abs(yy - (py + 12)), 1.0)[..., None]
    hull_c = hull_c * (1 - stripe) + stripe * np.array([40, 40, 170], np.float32)
    mast_top = py - mast_length - 10
    mast_m = _soft(3.5 - np.abs(xx - px), 1.0) * _soft(yy - mast_top, 1.0) * _soft(deck + 1 - yy, 1.0)
    mast_c = _colour(_tex((H, W), rng, (1.0, 3.0), 20.0, 128.0, aniso=(6.0, 0.7)), (150, 160, 165))
    # triangular main sail to the right of the mast
    s_top, s_bot = py - mast_length + 30, deck - 12
    frac = np.clip((yy - s_top) / (s_bot - s_top), 0, 1)
    sail_m = (_soft(yy - s_top, 1.0) * _soft(s_bot - yy, 1.0) * _soft(xx - (px + 5), 1.0)
              * _soft(px + 5 + 95 * frac - xx, 1.0))
    sail_c = _colour(_tex((H, W), rng, (1.5, 4.0, 10.0), 14.0, 128.0), (225, 235, 245))
    layer = hull_c * hull_m[..., None]
    alpha = hull_m
    for m, c in ((sail_m, sail_c), (mast_m, mast_c)):
        layer = layer * (1 - m[..., None]) + m[..., None] * c
        alpha = np.maximum(alpha, m)
    layer = np.ascontiguousarray(layer, dtype=np.float32)
    alpha = np.ascontiguousarray(alpha, dtype=np.float32)
    top_profile = _ring_profile(rng, target_radius)
    base_profile = _ring_profile(rng, target_radius)

    # only the region the boat can reach is warped (the rest of the frame is background)
    ys_, xs_ = np.nonzero(alpha > 0)
    rad = float(np.hypot(xs_ - px, ys_ - py).max()) + 4
    amax = float(np.abs(angle).max()) if angle.size else 0.0
    hmax = float(np.abs(heave_px).max()) if heave_px.size else 0.0
    rx0 = max(0, int(px - rad * min(1.0, np.sin(amax) + 0.6) - 4))
    rx1 = min(W, int(px + rad * min(1.0, np.sin(amax) + 0.6) + 5))
    ry0 = max(0, int(min(ys_.min(), py - rad * np.cos(min(amax, np.pi / 2))) - hmax - 4))
    ry1 = min(H, int(max(ys_.max(), py + rad * np.sin(min(amax, np.pi / 2))) + hmax + 5))
    roi = (slice(ry0, ry1), slice(rx0, rx1))
    tops, bases = [], []
    with Writer(path, fps, (H, W), fourcc) as w:
        for a, hv in zip(angle, heave_px):
            c, s = np.cos(a), np.sin(a)
            # source -> destination: rotate about the pivot by a (top to +x), then move up by hv;
            # expressed for the ROI's output origin (rx0, ry0)
            rot = np.array([[c, -s, px - c * px + s * py - rx0], [s, c, py - s * px - c * py - hv - ry0]])
            size_roi = (rx1 - rx0, ry1 - ry0)
            lay = cv2.warpAffine(layer, rot, size_roi, flags=cv2.INTER_LANCZOS4, borderMode=cv2.BORDER_CONSTANT)
            al = np.clip(cv2.warpAffine(alpha, rot, size_roi, flags=cv2.INTER_LANCZOS4,
                                        borderMode=cv2.BORDER_CONSTANT), 0, 1)
            f = bg.copy()
            f[roi] = lay + (1 - al[..., None]) * bg[roi]
            base = (px, py - hv)
            top = (px + mast_length * s, py - hv - mast_length * c)
            _draw_target(f, top, target_radius, top_profile, (60, 140, 240))
            _draw_target(f, base, target_radius, base_profile, (90, 200, 230))
            w.write(_finish(f, rng, noise))
            tops.append(top)
            bases.append(base)
    tops, bases = np.array(tops, dtype=float), np.array(bases, dtype=float)
    ang = np.arctan2(tops[:, 0] - bases[:, 0], bases[:, 1] - tops[:, 1])
    return tops, bases, ang
