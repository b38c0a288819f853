"""``vida track``: the command-line face of :func:`vida_bayes.track.track_video`.

Kept cheap to import: OpenCV is imported only when the command runs.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import _args as A
from .._errors import VidaInputError

# the tracker's modules (NumPy, OpenCV) are imported in run(), once the arguments and paths are checked

DESCRIPTION = """\
Track square patches through a video with sub-pixel precision and write the
Tracks CSV: t (s), then per point i: x<i>, y<i> (px, full frame, y down),
ok<i> (1 valid / 0 lost) and quality<i> (ECC correlation coefficient); with
exactly two points (mast top first, then base) also angle = atan2(x0 - x1,
y1 - y0) in radians.  Lost frames have ok=0 and empty (nan) positions; they
are never filled in.  A JSON sidecar (OUT with suffix .json) records the
provenance, the lost frame ranges and any partial decode.

Method: each frame, a normalised cross-correlation search around a
constant-velocity prediction, refined by ECC alignment (translation) to the
first frame's patch, so errors do not accumulate.

Check your points first:  vida track VIDEO --point X,Y --preview check.png
"""

EPILOG = """\
examples:
  vida track pendulum.mp4 --point 215,113 --patch 61 --preview p.png
  vida track pendulum.mp4 --point 215,113 --patch 61 --out tracks.csv
  vida track boat.mp4 --point 640,120 --point 650,700 --reference 60,650 --out mast.csv
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track", help="track points through a video (sub-pixel) and write a Tracks CSV",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("video", metavar="VIDEO", type=A.path, help="the video file (anything OpenCV/FFmpeg decodes)")
    p.add_argument("--point", action="append", metavar="X,Y", default=[],
                   help="a point to track, pixels in the first processed frame (x right, y down "
                        "from the top-left); repeat for more points; two points = mast top, mast base")
    p.add_argument("--patch", type=A.positive_int, default=31, metavar="PX",
                   help="side of the square patch tracked around each point, px (default 31; "
                        "use 41-61 for large frames)")
    p.add_argument("--start", type=A.nonnegative_float, default=None, metavar="S", help="first time to track, seconds")
    p.add_argument("--end", type=A.nonnegative_float, default=None, metavar="S", help="last time to track, seconds")
    p.add_argument("--reference", action="append", metavar="X,Y", default=[],
                   help="a point on the static background; the mean motion of the reference points "
                        "(camera shake) is subtracted from the tracked points; repeatable")
    p.add_argument("--fps", type=A.positive_float, default=None,
                   help="frame rate to use when the container's is missing or wrong (sets t = frame/fps)")
    p.add_argument("--preview", metavar="PNG", type=A.path, default=None,
                   help="write the first processed frame with each patch drawn and numbered; "
                        "without --out, only write this image and exit")
    p.add_argument("--out", metavar="TRACKS.csv", type=A.path, default=None, help="the Tracks CSV to write")
    p.add_argument("--strict-decode", action="store_true",
                   help="stop with an error (exit 2) if only part of the video decodes, instead of "
                        "tracking the decoded frames with a warning")
    p.add_argument("--min-quality", type=A.finite_float, default=0.6, metavar="RHO",
                   help="ECC correlation coefficient below which a frame is flagged lost (default 0.6)")
    p.add_argument("--search", type=A.positive_int, default=None, metavar="PX",
                   help="half-size of the coarse search window around the predicted position, px "
                        "(default max(16, patch/2)); it grows while a point is lost")
    p.add_argument("--update-reference", action="store_true",
                   help="allow the reference patch to be replaced (recorded in the sidecar) when "
                        "alignment to the first frame's patch fails but frame-to-frame alignment is "
                        "excellent; off by default (no drift)")
    p.add_argument("--time-source", choices=("fps", "container"), default="fps",
                   help="t from frame index / fps (default, evenly spaced) or from the container's "
                        "time stamps")
    p.add_argument("--no-progress", action="store_true", help="do not show the progress bar")
    p.set_defaults(func=run)


def _check_paths(args) -> None:
    """The video, ``--out``, its sidecar and ``--preview``, checked before OpenCV is imported."""
    from .._errors import VidaInputError
    from .._outputs import check_output_file

    video = Path(args.video)
    if video.is_dir():
        raise VidaInputError(f"video {args.video!r} is a folder; give the path of a video file")
    if not video.exists():
        raise VidaInputError(f"video {args.video!r} does not exist; check the path")
    outputs = [("--preview", args.preview, "preview.png")]
    if args.out is not None:
        out = Path(args.out)
        if out.suffix.lower() == ".json":
            raise VidaInputError(f"--out {args.out!r} must not end in .json (the sidecar takes that name); use .csv")
        outputs += [("--out", args.out, "tracks.csv"), ("--out's sidecar", str(out.with_suffix(".json")), "tracks.csv")]
    for flag, path, example in outputs:
        if path is not None:
            check_output_file(path, flag, example)
            if Path(path).resolve() == video.resolve():
                raise VidaInputError(f"{flag} {path!r} is the video itself; give another file name")


def run(args) -> int:
    from .._outputs import output_lock

    _check_paths(args)
    if not args.point:
        raise VidaInputError("no point to track; give at least one --point X,Y "
                             "(check it with --preview first)")
    if args.out is None and args.preview is None:
        raise VidaInputError("nothing to write; give --out TRACKS.csv (and/or --preview PNG to check "
                             "the points)")
    if args.out is None:
        from ._align import MIN_TEXTURE
        from ._preview import make_preview

        textures = make_preview(args.video, args.point, patch=args.patch, start=args.start,
                                reference=args.reference, fps=args.fps, out=args.preview)
        print(f"wrote the preview {args.preview}")
        for tx in textures:
            flag = "" if tx["texture"] >= MIN_TEXTURE else f"  <-- too featureless (< {MIN_TEXTURE:g}), would be refused"
            print(f"  {tx['point']} ({tx['x']:g},{tx['y']:g}): texture {tx['texture']:.3g}{flag}")
        return 0
    with output_lock(args.out):  # a second 'vida track' writing the same CSV is refused
        from ._result import sidecar_path
        from ._tracker import track_video

        res = track_video(args.video, args.point, patch=args.patch, start=args.start, end=args.end,
                          reference=args.reference, fps=args.fps, preview=args.preview, out=args.out,
                          strict_decode=args.strict_decode, min_quality=args.min_quality, search=args.search,
                          update_reference=args.update_reference, time_source=args.time_source,
                          progress=not args.no_progress)
    for w in res.warnings:
        print(f"vida track: warning: {w}", file=sys.stderr)
    print(res.summary(warnings=False))
    print(f"wrote {args.out} and its sidecar {sidecar_path(args.out)}"
          f" ({res.elapsed_s:.1f} s, {len(res.t) / max(res.elapsed_s, 1e-9):.0f} frames/s)")
    return 0
