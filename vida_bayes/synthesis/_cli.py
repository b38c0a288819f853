"""``vida synth``: argument parser and runner."""
from __future__ import annotations

from pathlib import Path

from .. import _args as A


def register(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="drive a synthetic shrub, snow or boats with posterior draws of the fit's wind or waves",
        description="Drive a synthetic scene with posterior draws of the fit's phenomenon (wind for shrub and "
        "snow, waves for boats), each object with its own physics from the scene card. Writes trajectories.nc, "
        "draw_<k>.csv and draw_<k>.mp4 per draw, ensemble.mp4 (all draws overlaid), synth_summary.json and, "
        "for wind, fig10_check.png (the observed tree re-driven by its posterior wind, as in the paper's Fig. 10).",
    )
    p.add_argument("fit_dir", metavar="FIT_DIR", type=A.path, help="fit folder written by 'vida fit' (with a phenomenon)")
    p.add_argument("--scene", required=True, choices=("shrub", "snow", "boats"), help="synthetic scene")
    p.add_argument("--scene-card", default=None, metavar="FILE", type=A.path,
                   help="TOML over the scene's defaults in models/scenes/<scene>.toml (every key checked)")
    p.add_argument("--draws", type=A.positive_int, default=20, metavar="N", help="posterior draws to animate (default 20)")
    p.add_argument("--video", default=None, metavar="SOURCE", type=A.path,
                   help="composite over this video (the one the fit was tracked from: same rate, covering the fit)")
    p.add_argument("--seed", type=A.seed, default=0, help="random seed: draw selection and scene randomness (default 0)")
    p.add_argument("--fps", type=A.positive_float, default=None, help="output frame rate without --video (default the fit's)")
    p.add_argument("--usd", action="store_true",
                   help="also write <scene>.usdc: a USD stage with one variant per draw plus 'ensemble' (needs usd-core)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--jobs", type=A.positive_int, default=None,
                   help="render the clips on N local worker processes (default: in this process)")
    g.add_argument("--dask", metavar="ADDRESS", type=A.name, default=None,
                   help="render the clips on an existing Dask cluster, e.g. tcp://HOST:8786 (workers sharing --out's file system)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", type=A.path, help="folder to write (replaced whole if it holds an earlier output)")
    p.set_defaults(func=run)


def _check_paths(args) -> None:
    """The fit folder, ``--scene-card``, ``--video`` and ``--out``, checked before anything heavy is imported."""
    from .._errors import VidaInputError
    from .._outputs import check_output_folder

    if not Path(args.fit_dir).is_dir():
        what = "is a file" if Path(args.fit_dir).exists() else "does not exist"
        raise VidaInputError(f"'{args.fit_dir}' is not a folder (it {what}); give the --out folder of 'vida fit'")
    for flag, path in (("--scene-card", args.scene_card), ("--video", args.video)):
        if path is not None and not Path(path).is_file():
            what = "is a folder" if Path(path).is_dir() else "not found"
            raise VidaInputError(f"{flag}: '{path}' {what}; give a file")
    check_output_folder(args.out, inputs=[args.fit_dir, args.scene_card, args.video])
    if args.video is not None:  # before the fit folder is read and the scene simulated
        import cv2

        cap = cv2.VideoCapture(str(args.video))
        try:
            if not cap.isOpened():
                raise VidaInputError(f"--video: '{args.video}' cannot be decoded by OpenCV (not a video, or a "
                                     "codec this build cannot read)")
        finally:
            cap.release()


def run(args) -> int:
    from .._outputs import output_lock

    _check_paths(args)
    with output_lock(args.out):
        from ._api import synthesize

        s = synthesize(args.fit_dir, args.out, scene=args.scene, draws=args.draws, scene_card=args.scene_card,
                       video=args.video, seed=args.seed, fps=args.fps, progress=not args.no_progress, command=args._argv,
                       usd=args.usd, jobs=args.jobs, dask=args.dask)
    print(f"{s['scene']}: {s['n_draws']} draws x {s['n_frames']} frames at {s['fps']:.4g} fps, "
          f"{s['frame_size'][0]}x{s['frame_size'][1]} px")
    chk = s["fig10_check"]
    if chk.get("available"):
        print(f"Fig. 10 check: correlation {chk['correlation']:.3f} between the re-driven tree (median) and the observed one")
    for w in s["warnings"]:
        print(f"  warning: {w}")
    print(f"wrote {args.out}/trajectories.nc, draw_<k>.csv, draw_<k>.mp4, ensemble.mp4, synth_summary.json"
          + (f", {s['files']['usd']}" if "usd" in s["files"] else ""))
    return 0
