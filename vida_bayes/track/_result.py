"""What ``track_video`` returns, and the Tracks CSV plus JSON sidecar it is written to."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import write_json_atomic
from .._outputs import staged_output_files

__all__ = ["METHOD", "TrackResult", "sidecar_path", "tracks_columns", "write_tracks"]

METHOD = "ECC translation alignment to the first-frame patch, seeded by NCC template search"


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
            "columns": tracks_columns(self.n_points),
        }

    def write(self, out) -> tuple[Path, Path]:
        """Write the Tracks CSV to ``out`` and its sidecar; see :func:`write_tracks`."""
        return write_tracks(self, out)


def tracks_columns(n_points: int) -> list[str]:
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
        np.savetxt(tmp, data, fmt=fmt, delimiter=",", header=",".join(tracks_columns(p)), comments="")
        write_json_atomic(tmp_side, result.provenance())
    return out, side
