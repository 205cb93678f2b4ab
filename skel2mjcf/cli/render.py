"""``skel2mjcf render``: PNG pictures of a generated body in given poses.

Writes one PNG per pose with the requested views side by side, plus ``sheet.png`` with all
poses (rows) and views (columns). Poses come from a ``.npy`` of shape (P, 46) (SKEL DOF
order, radians), from frames of a motion clip, or default to a few built-in poses.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skel2mjcf.cli.args import add_model_dir_argument
from skel2mjcf.cli.status import EXIT_BAD_INPUT, EXIT_NO_GL
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES

#: Built-in poses by SKEL DOF name (radians; clipped to the joint ranges).
PRESET_POSES: dict[str, dict[str, float]] = {
    "rest": {},
    "stride": {
        "hip_flexion_r": 0.45, "knee_angle_r": 0.35, "hip_flexion_l": -0.3,
        "knee_angle_l": 0.2, "ankle_angle_l": 0.2, "shoulder_r_x": 1.3, "shoulder_l_x": 1.3,
        "elbow_flexion_r": 0.6, "elbow_flexion_l": 0.6, "lumbar_twist": 0.1,
    },
    "reach": {
        "hip_flexion_r": 1.2, "knee_angle_r": 1.6, "hip_flexion_l": 0.3,
        "lumbar_extension": -0.3, "thorax_bending": 0.2, "elbow_flexion_r": 1.5,
        "head_extension": 0.3, "wrist_flexion_r": 0.5, "shoulder_l_x": 1.0,
    },
}  # fmt: skip


def preset_pose(name: str) -> np.ndarray:
    """The (46,) SKEL pose of a preset, clipped to the joint ranges."""
    pose = np.zeros(len(DOF_NAMES))
    for dof, angle in PRESET_POSES[name].items():
        pose[DOF_NAMES.index(dof)] = angle
    return np.clip(pose, DOF_RANGES[:, 0], DOF_RANGES[:, 1])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skel2mjcf render``."""
    parser.add_argument("--betas", help="shape parameters (.npy/.npz/.txt, 10 values); default 0")
    parser.add_argument("--gender", default="male", choices=("male", "female"))
    add_model_dir_argument(parser)
    poses = parser.add_mutually_exclusive_group()
    poses.add_argument("--poses", help=".npy of SKEL poses, shape (P, 46), radians")
    poses.add_argument(
        "--preset",
        default="rest,stride,reach",
        help=f"comma-separated built-in poses from {', '.join(PRESET_POSES)} (default: all)",
    )
    parser.add_argument("--show", default="both", choices=("skin", "bones", "both"))
    parser.add_argument("--views", default="front,side", help="comma-separated: front, side")
    parser.add_argument("--size", default="480x640", help="WIDTHxHEIGHT of one view, pixels")
    parser.add_argument("--out", default="renders", help="output folder (default: renders/)")


def _poses(args: argparse.Namespace) -> tuple[list[str], np.ndarray]:
    if args.poses:
        poses = np.load(args.poses)
        if poses.ndim != 2 or poses.shape[1] != len(DOF_NAMES) or not np.isfinite(poses).all():
            raise ValueError(f"{args.poses}: expected finite SKEL poses of shape (P, 46)")
        return [f"pose_{i:03d}" for i in range(len(poses))], poses
    names = [n.strip() for n in args.preset.split(",") if n.strip()]
    unknown = [n for n in names if n not in PRESET_POSES]
    if unknown:
        raise ValueError(
            f"unknown preset(s) {', '.join(unknown)}; choose from {', '.join(PRESET_POSES)}"
        )
    return names, np.stack([preset_pose(n) for n in names])


def run(args: argparse.Namespace) -> int:
    """Build the body, pose it, render each pose and write the PNGs; returns the exit status
    (0, 2 on bad input, :data:`~skel2mjcf.cli.status.EXIT_NO_GL` when no OpenGL backend renders)."""
    import sys

    from skel2mjcf.io.betas import BetasError, load_betas
    from skel2mjcf.mjcf import build_from_model
    from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
    from skel2mjcf.skel.model import ModelFileError
    from skel2mjcf.skel.source import load_model
    from skel2mjcf.viz.render import (
        RenderUnavailable,
        check_gl_backend,
        render_qpos,
        save_png,
        tile,
    )

    try:
        rows = load_betas(args.betas) if args.betas else np.zeros((1, 10))
        if len(rows) != 1:
            raise ValueError(
                f"{args.betas}: {len(rows)} β rows; render draws one body: give a file with "
                "one row (generate all with skel2mjcf --betas, then render each)"
            )
        betas = rows[0]
        width, height = (int(v) for v in args.size.lower().split("x"))
        names, poses = _poses(args)
        check_gl_backend()  # before the work: without OpenGL there is nothing to draw
        model = load_model(args.model_dir, args.gender)
        built = build_from_model(betas, model=model, collision=None, actuators="none")
        qpos = built.mapping.qpos_from_skel(poses, np.zeros((len(poses), 3)))
        views = [v.strip() for v in args.views.split(",") if v.strip()]
        compiled = built.compile()
        images = render_qpos(compiled, qpos, show=args.show, views=views, width=width,
                             height=height, skin=CorrectiveSkin(built, compiled))  # fmt: skip
    except (BetasError, ModelFileError, ValueError, OSError) as exc:
        print(f"skel2mjcf render: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RenderUnavailable as exc:
        print(f"skel2mjcf render: {exc}", file=sys.stderr)
        return EXIT_NO_GL
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, row in zip(names, images, strict=True):
        print(f"wrote {save_png(out / f'{name}.png', tile(row[None]))}")
    print(f"wrote {save_png(out / 'sheet.png', tile(images))}")
    return 0
