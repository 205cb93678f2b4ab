"""``skel2mjcf export``: one mesh file per frame of a motion, SKEL's exact posed skin.

The clip (a SKEL ``.npz``/``.pkl`` motion, an OpenSim ``.mot``, or the ``simulated.npz``
a ``skel2mjcf track`` run writes) is posed through MuJoCo with the corrective-exact skin
(:mod:`skel2mjcf.export`): ``OUT/skin_00000.obj`` ... in SKEL's vertex order, SKEL world
frame (Y up), metres; with ``--bones`` also ``OUT/bones_00000.obj`` ... (the posed
skeleton mesh). The body has the clip's β unless ``--betas`` gives one.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from skel2mjcf.cli_args import add_model_dir_argument
from skel2mjcf.export import MESH_FORMATS

EXIT_BAD_INPUT = 2
#: Progress lines per export (about every 10 % of the frames).
_PROGRESS_STEPS = 10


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


def run(args: argparse.Namespace) -> int:
    """Read the clip, build the body, pose every frame through MuJoCo and write the meshes."""
    from skel2mjcf.betas_io import BetasError, load_betas
    from skel2mjcf.export import export_motion
    from skel2mjcf.mjcf import build
    from skel2mjcf.model import ModelFileError
    from skel2mjcf.model_source import load_model
    from skel2mjcf.motion import MotionFileError, read_motion

    try:
        clip = read_motion(args.clip)
        betas = load_betas(args.betas)[0] if args.betas else np.asarray(clip.subject_betas)
        gender = args.gender or clip.gender or "male"
        model = load_model(args.model_dir, gender)
        built = build(betas, model=model, root="free", bones=args.bones,
                      collision=None, actuators="none")  # fmt: skip
    except (BetasError, MotionFileError, ModelFileError, ValueError, OSError) as exc:
        print(f"skel2mjcf export: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    every = max(1, clip.n_frames // _PROGRESS_STEPS)

    def progress(done: int, total: int) -> None:
        if done % every == 0 or done == total:
            print(f"posed {done}/{total} frames", flush=True)

    print(f"exporting {clip.n_frames} frames of {args.clip} ({gender}, {model.source})")
    try:
        written = export_motion(built, clip.poses, clip.trans, args.out, fmt=args.format,
                                bones=args.bones, progress=progress)  # fmt: skip
    except OSError as exc:
        print(f"skel2mjcf export: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {len(written)} files to {args.out}")
    return 0
