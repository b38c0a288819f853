"""Checks of ``vida track``'s arguments: points, patch, time range, texture.  Each raises VidaInputError."""
from __future__ import annotations

import math

from .._errors import VidaInputError

#: Smallest patch side accepted, pixels.
MIN_PATCH = 9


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


def as_points(points, what) -> list[tuple[float, float]]:
    """Points given as ``"X,Y"`` strings or pairs -> a list of ``(x, y)`` floats (pixels)."""
    if points is None:
        return []
    if isinstance(points, str):
        points = [points]
    out = []
    for p in points:
        out.append(parse_point(p, what) if isinstance(p, str) else (float(p[0]), float(p[1])))
    return out


def patch_origin(point, patch, width, height, label, what):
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


def frame_range(start, end, fps, n_announced):
    """``--start``/``--end`` (s) -> the first frame and the frame to stop before (None: to the end)."""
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


def check_arguments(points, patch, min_quality, time_source):
    """Refuse an empty point list, a too-small patch, a quality outside [-1, 1) or an unknown time source."""
    if not points:
        raise VidaInputError("no point to track; give at least one --point X,Y")
    if int(patch) != patch or patch < MIN_PATCH:
        raise VidaInputError(f"--patch {patch} is too small; use an integer of at least {MIN_PATCH} px "
                             "(31-61 px suit most videos)")
    if not (-1.0 <= min_quality < 1.0):
        raise VidaInputError(f"--min-quality {min_quality} must lie in [-1, 1)")
    if time_source not in ("fps", "container"):
        raise VidaInputError(f"time source {time_source!r} must be 'fps' or 'container'")


def check_texture(textures, min_texture, patch):
    """Refuse a patch whose texture measure is below ``min_texture`` (it cannot be aligned)."""
    for tx in textures:
        if not tx["texture"] >= min_texture:
            raise VidaInputError(
                f"the {patch} px patch of {tx['point']} ({tx['x']:g},{tx['y']:g}) is too featureless to "
                f"track: texture (structure-tensor min eigenvalue) {tx['texture']:.3g} < {min_texture:g} "
                "grey levels^2/px^2; pick a point on texture or corners (not a flat area or a straight "
                "edge), or a larger --patch")
