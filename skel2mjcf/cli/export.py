"""``skel2mjcf export``: one mesh file per frame of a motion, SKEL's exact posed skin.

The clip (a SKEL ``.npz``/``.pkl`` motion, an OpenSim ``.mot``, or the ``simulated.npz``
a ``skel2mjcf track`` run writes) is posed through MuJoCo with the corrective-exact skin
(:mod:`skel2mjcf.io.motion_meshes`): ``OUT/skin_00000.obj`` ... in SKEL's vertex order, SKEL world
frame (Y up), metres; with ``--bones`` also ``OUT/bones_00000.obj`` ... (the posed
skeleton mesh). The body has the clip's β unless ``--betas`` gives one.

Frames: ``--every N`` keeps every N-th frame, ``--fps F`` every n-th for about F frames per
second (:func:`~skel2mjcf.io.motion_meshes.frame_step`: the clip's own frames, never interpolated).
By default a clip of at most :data:`MAX_FULL_RATE_FPS` fps is written whole and a faster
one (a ``track`` run's ``simulated.npz`` holds every 2 ms step: 500 fps) at about
:data:`DEFAULT_FPS`. Before the rest is written the command prints how many frames it
writes and the output's size estimated from the first frame's files.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import numpy as np

from skel2mjcf.cli.args import add_model_dir_argument
from skel2mjcf.cli.status import EXIT_BAD_INPUT
from skel2mjcf.io.motion_meshes import MESH_FORMATS, frame_step
from skel2mjcf.validation import InputError

#: Progress lines per export (about every 10 % of the frames).
_PROGRESS_STEPS = 10
#: Clips up to this rate (Hz) are exported whole by default: motion capture rates.
MAX_FULL_RATE_FPS = 60.0
#: The rate (Hz) faster clips are thinned to by default: smooth playback, 1/17 of the
#: meshes of a 500 fps simulation.
DEFAULT_FPS = 30.0
#: Decimal size units of console sizes.
_UNITS = ("bytes", "kB", "MB", "GB", "TB")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skel2mjcf export``."""
    parser.add_argument("clip", metavar="CLIP", help="motion file: .npz/.pkl (SKEL) or .mot")
    add_model_dir_argument(parser)
    parser.add_argument(
        "--gender", choices=("male", "female"), help="default: the clip's gender, else male"
    )
    parser.add_argument(
        "--betas", help="shape parameters (.npy/.npz/.txt, 10 values); default: the clip's"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument(
        "--format", default="obj", choices=MESH_FORMATS, help="mesh file format (default obj)"
    )
    parser.add_argument("--bones", action="store_true", help="also write the posed bones")
    frames = parser.add_mutually_exclusive_group()
    frames.add_argument("--every", type=int, metavar="N", help="write every N-th frame (1: all)")
    frames.add_argument(
        "--fps",
        type=float,
        metavar="F",
        help=f"write every n-th frame for about F frames per second (default: every frame of a "
        f"clip up to {MAX_FULL_RATE_FPS:g} fps, about {DEFAULT_FPS:g} fps of a faster one, such "
        "as a track run's simulated.npz at 500 fps)",
    )


def format_size(nbytes: float) -> str:
    """``nbytes`` in decimal units (``828 MB``, ``4.7 kB``), for the console."""
    power = min(int(np.log10(max(nbytes, 1.0)) // 3), len(_UNITS) - 1)
    value = nbytes / 1000.0**power
    digits = 1 if power > 0 and value < 100 else 0
    return f"{value:.{digits}f} {_UNITS[power]}"


def frame_step_of(args: argparse.Namespace, clip_fps: float) -> int:
    """Every how many frames of a clip at ``clip_fps`` Hz one is written (``--every``,
    ``--fps`` or the default, see the module docstring); InputError for a bad option."""
    if args.every is not None:
        if args.every < 1:
            raise InputError(f"--every must be at least 1, got {args.every}")
        return args.every
    if args.fps is not None:
        try:
            return frame_step(clip_fps, args.fps)
        except ValueError as exc:
            raise InputError(f"--fps: {exc}") from None
    return frame_step(clip_fps, DEFAULT_FPS) if clip_fps > MAX_FULL_RATE_FPS else 1


def _frames_line(args: argparse.Namespace, n_frames: int, clip_fps: float, step: int) -> str:
    """What the export writes: how many of the clip's frames, at which rate."""
    kept = len(range(0, n_frames, step))
    rate = f"{clip_fps / step:.3g} fps"
    if step > 1:
        rate = f"1 frame in {step}, {rate} of the clip's {clip_fps:g}"
        if args.every is None and args.fps is None:
            rate += "; --every 1 writes them all"
    return f"exporting {kept} of {n_frames} frames of {args.clip} ({rate})"


def _progress_printer(n_frames: int) -> Callable[[int, int, int], None]:
    """``progress(done, total, written)`` for :func:`~skel2mjcf.io.motion_meshes.export_motion` of
    ``n_frames``: the estimated size after the first frame, then a line about every 10 % of
    the frames."""
    every = max(1, n_frames // _PROGRESS_STEPS)

    def progress(done: int, total: int, written: int) -> None:
        if done == 1:
            print(f"about {format_size(written * total)} in all ({format_size(written)} per "
                  "frame)", flush=True)  # fmt: skip
        if done % every == 0 or done == total:
            print(f"posed {done}/{total} frames", flush=True)

    return progress


def run(args: argparse.Namespace) -> int:
    """Read the clip, build the body, pose the kept frames through MuJoCo, write the meshes."""
    from skel2mjcf.io.betas import BetasError, load_betas
    from skel2mjcf.io.motion_meshes import export_motion
    from skel2mjcf.mjcf import build_from_model
    from skel2mjcf.motion import MotionFileError, read_motion
    from skel2mjcf.skel.model import ModelFileError
    from skel2mjcf.skel.source import load_model

    try:
        clip = read_motion(args.clip)
        step = frame_step_of(args, clip.fps)
        betas = load_betas(args.betas)[0] if args.betas else np.asarray(clip.subject_betas)
        gender = args.gender or clip.gender or "male"
        model = load_model(args.model_dir, gender)
        built = build_from_model(betas, model=model, root="free", bones=args.bones,
                      collision=None, actuators="none")  # fmt: skip
    except (BetasError, MotionFileError, ModelFileError, ValueError, OSError) as exc:
        print(f"skel2mjcf export: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{_frames_line(args, clip.n_frames, clip.fps, step)}; {gender}, {model.source}")
    poses, trans = clip.poses[::step], clip.trans[::step]
    try:
        written = export_motion(built, poses, trans, args.out, fmt=args.format, bones=args.bones,
                                progress=_progress_printer(len(poses)))  # fmt: skip
    except OSError as exc:
        print(f"skel2mjcf export: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    size = format_size(sum(path.stat().st_size for path in written))
    print(f"wrote {len(written)} files ({size}) to {args.out}")
    return 0
