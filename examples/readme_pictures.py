"""Render the README's picture of generated models: two body shapes in a few poses.

Run:  MUJOCO_GL=egl python examples/readme_pictures.py [--out examples/images/models.png]

Rows: the synthetic stand-in at β = 0 (male) and a shorter, heavier female (β0 = -1, β1 = 2);
columns: the preset poses of ``skel2mjcf render`` from the front and the side, skin
translucent over the bones. Needs an offscreen OpenGL backend (see skel2mjcf.viz.render).
"""

from __future__ import annotations

import argparse

import numpy as np

from skel2mjcf import build
from skel2mjcf.cli.render import PRESET_POSES, preset_pose
from skel2mjcf.viz.render import render_qpos, save_png, tile

BODIES = (("male", np.zeros(10)), ("female", np.array([-1.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0.0])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="examples/images/models.png")
    parser.add_argument("--size", type=int, nargs=2, default=(260, 340), metavar=("W", "H"))
    args = parser.parse_args()
    poses = np.stack([preset_pose(name) for name in PRESET_POSES])
    rows = []
    for gender, betas in BODIES:
        built = build(betas, gender, collision=None, actuators="none")
        qpos = built.mapping.qpos_from_skel(poses, np.zeros((len(poses), 3)))
        images = render_qpos(
            built.compile(), qpos, width=args.size[0], height=args.size[1], distance=3.4
        )
        rows.append(images.reshape(-1, *images.shape[2:]))  # poses × views in one row
    print(f"wrote {save_png(args.out, tile(np.stack(rows)))}")


if __name__ == "__main__":
    main()
