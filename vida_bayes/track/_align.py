"""Sub-pixel patch tracking against a fixed reference appearance.

One :class:`PatchTracker` follows one square patch.  Each frame it

1. predicts the patch position from the last two good positions (constant
   velocity) and searches a window around the prediction with normalised
   cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``) of the
   *reference* patch -- the coarse, integer-pixel step that copes with large
   motions (a pendulum ball moving 13 px per frame);
2. refines that position to sub-pixel precision with ECC alignment
   (``cv2.findTransformECC``, ``MOTION_TRANSLATION``) of the same reference
   patch, which maximises the enhanced correlation coefficient and is
   invariant to brightness and contrast changes;
3. declares the frame valid only if ECC converged, its correlation
   coefficient ``rho`` (the per-frame ``quality``) is at least
   ``min_quality``, the refined position agrees with the coarse peak to
   within ``max_jump`` pixels and the patch lies wholly inside the frame.

Because every frame is aligned to the reference (the first frame's patch),
errors do not accumulate: there is no frame-to-frame chaining.  The
reference is replaced only if ``update_reference`` is set and the alignment
to it fails while a frame-to-frame alignment to the last good frame is very
good (``rho >= update_quality``); every such update is recorded, and the
original reference is tried again first on every later frame so that the
tracker returns to it as soon as it matches.

Coordinates: pixels, full frame, x to the right, y down; the tracked point
moves with the patch (``point = initial point + patch displacement``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

#: Default threshold of the texture measure (structure-tensor minimum
#: eigenvalue of the Gaussian-smoothed patch, grey levels^2 / px^2).
MIN_TEXTURE = 2.0

#: Gaussian smoothing (px) applied to template and input before ECC, and
#: the margin of real pixels kept around them while smoothing.
SMOOTH_SIGMA = 1.0
SMOOTH_MARGIN = 4


def texture_measure(patch: np.ndarray) -> float:
    """Minimum eigenvalue of the patch's mean structure tensor.

    ``J = mean([[gx^2, gx gy], [gx gy, gy^2]])`` with gradients (grey levels
    per pixel) of the patch smoothed by a Gaussian of sigma 1 px.  It is
    small for flat patches and for straight edges (aperture problem); the
    translation precision of the alignment scales as
    ``sigma_noise / sqrt(n_pixels * lambda_min)``.
    """
    import cv2  # OpenCV is slow to import: only where frames are read or drawn

    p = cv2.GaussianBlur(np.asarray(patch, dtype=np.float32), (0, 0), 1.0)
    gx = cv2.Sobel(p, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(p, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    sl = (slice(2, -2), slice(2, -2))  # drop the border where the filters pad
    a, b, c = (float(np.mean(v[sl])) for v in (gx * gx, gx * gy, gy * gy))
    return 0.5 * (a + c) - float(np.sqrt(0.25 * (a - c) ** 2 + b * b))


@dataclasses.dataclass
class Measurement:
    """What the tracker says about one frame (positions: patch top-left)."""

    x: float
    y: float
    quality: float
    ok: bool


class PatchTracker:
    """Track one square patch of side ``patch`` whose top-left is ``(x0, y0)``.

    Parameters
    ----------
    grey0 : 2-D array (uint8 or float32), the first frame in grey levels.
    x0, y0 : integer top-left corner of the patch in ``grey0``.
    patch : side of the square patch, pixels.
    search : half-size of the coarse search window around the prediction.
    min_quality : ECC correlation coefficient below which the frame is lost.
    max_jump : largest allowed distance (px) between coarse and refined position.
    update_reference : allow careful reference updates (see module docstring).
    """

    def __init__(self, grey0, x0: int, y0: int, patch: int, *, search: int = 16,
                 min_quality: float = 0.75, max_jump: float = 2.0,
                 update_reference: bool = False, update_quality: float = 0.95,
                 max_search: int | None = None):
        import cv2  # OpenCV is slow to import: only where frames are read or drawn

        self._cv2 = cv2
        self.patch = int(patch)
        self.ref0 = self._cut(grey0, (x0, y0))
        self.ref = self.ref0
        self.search = int(search)
        self.max_search = max_search
        self.min_quality = float(min_quality)
        self.max_jump = float(max_jump)
        self.update_reference = bool(update_reference)
        self.update_quality = float(update_quality)
        self.pos = np.array([x0, y0], dtype=float)  # last good top-left
        self.vel = np.zeros(2)
        self.n_lost = 0  # consecutive lost frames
        self.last_patch = self.ref0
        self.updates: list[dict] = []
        self._crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)

    # -- one alignment ------------------------------------------------------
    def _ecc(self, template, roi, guess):
        cv2 = self._cv2
        warp = np.array([[1, 0, guess[0]], [0, 1, guess[1]]], dtype=np.float32)
        try:
            rho, warp = cv2.findTransformECC(template, roi, warp, cv2.MOTION_TRANSLATION,
                                             self._crit, None, 1)
        except cv2.error:  # did not converge / images uncorrelated
            return -1.0, None
        return float(rho), np.array([warp[0, 2], warp[1, 2]], dtype=float)

    def _coarse(self, template, grey, centre, radius):
        """Integer top-left of the best NCC match within ``radius`` of ``centre``."""
        cv2 = self._cv2
        h, w = grey.shape
        p = self.patch
        cx, cy = int(round(centre[0])), int(round(centre[1]))
        x_lo, y_lo = max(0, cx - radius), max(0, cy - radius)
        x_hi, y_hi = min(w - p, cx + radius), min(h - p, cy + radius)
        if x_hi < x_lo or y_hi < y_lo:
            return None, -1.0
        win = grey[y_lo:y_hi + p, x_lo:x_hi + p].astype(np.float32)
        res = cv2.matchTemplate(win, template, cv2.TM_CCOEFF_NORMED)
        _, peak, _, loc = cv2.minMaxLoc(res)
        if not np.isfinite(peak):
            return None, -1.0
        return np.array([x_lo + loc[0], y_lo + loc[1]], dtype=float), float(peak)

    def _refine(self, template, grey, coarse):
        """ECC refinement of ``template`` around the integer ``coarse`` top-left.

        Both images are smoothed *here*, with real neighbouring pixels as
        margin, and ECC's own smoothing is turned off (``gaussFiltSize=1``):
        ECC would smooth the small template with reflected borders but the
        input with real neighbours, which biases the estimate by a few
        hundredths of a pixel.
        """
        h, w = grey.shape
        p, m, b = self.patch, 4, SMOOTH_MARGIN
        x, y = int(coarse[0]), int(coarse[1])
        x_lo, y_lo = max(0, x - m), max(0, y - m)
        x_hi, y_hi = min(w, x + p + m), min(h, y + p + m)
        bx_lo, by_lo = max(0, x_lo - b), max(0, y_lo - b)
        big = grey[by_lo:min(h, y_hi + b), bx_lo:min(w, x_hi + b)].astype(np.float32)
        big = self._cv2.GaussianBlur(big, (0, 0), SMOOTH_SIGMA)
        roi = np.ascontiguousarray(big[y_lo - by_lo:y_hi - by_lo, x_lo - bx_lo:x_hi - bx_lo])
        rho, t = self._ecc(template, roi, (x - x_lo, y - y_lo))
        if t is None:
            return rho, None
        pos = t + (x_lo, y_lo)
        if (np.abs(pos - coarse) > self.max_jump).any():
            return rho, None
        if pos[0] < 0 or pos[1] < 0 or pos[0] > w - p or pos[1] > h - p:
            return rho, None
        return rho, pos

    # -- one frame ----------------------------------------------------------
    def update(self, grey: np.ndarray, index: int = -1) -> Measurement:
        """Track the patch into ``grey`` (2-D uint8/float32 frame number ``index``)."""
        h, w = grey.shape
        if self.n_lost == 0:
            pred = self.pos + self.vel
            radius = self.search
        else:  # lost: search ever wider around the last good position
            pred = self.pos
            radius = self.search * 2 ** min(self.n_lost, 12)
            if self.max_search is not None:
                radius = min(radius, self.max_search)
        radius = int(min(radius, max(h, w)))

        rho, pos = self._align(self.ref0, grey, pred, radius)
        if rho >= self.min_quality and self.ref is not self.ref0:
            self.updates.append({"frame": index, "event": "back to the original reference",
                                 "quality": rho})
            self.ref = self.ref0
        elif rho < self.min_quality and self.ref is not self.ref0:
            r, p = self._align(self.ref, grey, pred, radius)
            if r > rho:
                rho, pos = r, p
        good = pos is not None and rho >= self.min_quality
        if not good and self.update_reference and self.n_lost == 0:
            r, p = self._align(self.last_patch, grey, pred, self.search)
            if p is not None and r >= self.update_quality:
                new_ref = self._cut(grey, p)
                if texture_measure(new_ref) >= MIN_TEXTURE:
                    self.updates.append({"frame": index, "event": "reference updated",
                                         "quality": max(rho, -1.0), "quality_frame_to_frame": r})
                    self.ref, rho, pos, good = new_ref, r, p, True
        if not good:
            self.n_lost += 1
            return Measurement(np.nan, np.nan, rho, False)
        self.vel = (pos - self.pos) if self.n_lost == 0 else np.zeros(2)
        self.pos = pos
        self.n_lost = 0
        if self.update_reference:
            self.last_patch = self._cut(grey, pos)
        return Measurement(pos[0], pos[1], rho, True)

    def _align(self, template, grey, pred, radius):
        coarse, _ = self._coarse(template, grey, pred, radius)
        if coarse is None:
            return -1.0, None
        return self._refine(template, grey, coarse)

    def _cut(self, grey, pos):
        """The smoothed patch whose top-left is at the (sub-pixel) position ``pos``.

        Cut with a margin of real pixels, smoothed, then cropped -- exactly as
        :meth:`_refine` prepares the input -- so that template and input see
        the same filter.
        """
        cv2 = self._cv2
        p, b = self.patch, SMOOTH_MARGIN
        h, w = grey.shape
        x, y = float(pos[0]), float(pos[1])
        x_lo, y_lo = max(0, int(np.floor(x)) - b - 1), max(0, int(np.floor(y)) - b - 1)
        x_hi, y_hi = min(w, int(np.ceil(x)) + p + b + 1), min(h, int(np.ceil(y)) + p + b + 1)
        big = cv2.GaussianBlur(grey[y_lo:y_hi, x_lo:x_hi].astype(np.float32), (0, 0), SMOOTH_SIGMA)
        if x == int(x) and y == int(y):
            xi, yi = int(x) - x_lo, int(y) - y_lo
            return np.ascontiguousarray(big[yi:yi + p, xi:xi + p])
        c = (x - x_lo + (p - 1) / 2, y - y_lo + (p - 1) / 2)
        return cv2.getRectSubPix(big, (p, p), c)
