"""Re-expressing a clip in another world frame (e.g. a Z-up clip in SKEL's Y-up world).

SKEL poses the body as ``x_world = G(q) x + trans``, where the root transform is the
pelvis joint ``[R_pelvis(q0, q1, q2), J0]`` with ``J0`` the rest pelvis position (it
depends on β) and ``R_pelvis = R(a2, q2)·R(a1, q1)·R(a0, q0)`` built with the pelvis DOF
axes ``a_k = M_0·(z, x, y)`` of the model. Rotating the whole world by ``W`` is therefore
exactly a change of the pelvis angles and of ``trans``:

* ``R_pelvis(q') = W · R_pelvis(q)``, solved by the reference's
  :func:`skel2mjcf.skel.forward.pelvis_angles`;
* ``trans' = W·(J0 + trans) - J0``.

Both need the model's pelvis axes and rest pelvis joint, which is why this conversion
takes a model (the default is :func:`skel2mjcf.skel.source.load_model`'s, i.e. the user's SKEL
files when ``SKEL2MJCF_MODEL_DIR`` is set, else the synthetic stand-in). Every other DOF
is relative to its parent and does not change.
"""

from __future__ import annotations

import numpy as np

from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.resample import unwrap_pelvis
from skel2mjcf.skel.forward import SkelReference, pelvis_angles, pelvis_rotation
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.source import load_model

#: Rotation by -90° about X: maps a Z-up world (AMASS) to SKEL's Y-up world.
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def rotate_world(
    clip: MotionClip, rotation: np.ndarray, model: SkelModel | None = None
) -> MotionClip:
    """The same motion seen in a world rotated by ``rotation`` (3, 3): every posed point
    ``x`` becomes ``rotation · x`` (exactly, for the given model), the clip's props with them."""
    rotation = np.asarray(rotation, dtype=np.float64)
    if rotation.shape != (3, 3) or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9):
        raise ValueError(f"rotation must be a (3, 3) rotation matrix, got {rotation!r}")
    if model is None:
        model = load_model(None, clip.gender or "male")
    reference = SkelReference(model)
    betas = clip.frame_betas if clip.betas.ndim == 2 else clip.betas[None]
    axes = reference.dof_axes(betas)[:, :3]  # (B, 3, 3): tilt, list and rotation axes
    pelvis_rest = reference.rest_joints(betas)[:, 0]  # (B, 3), J0
    poses = np.array(clip.poses)
    turned = rotation @ pelvis_rotation(axes, clip.poses[:, :3])
    poses[:, :3] = pelvis_angles(axes, turned)
    trans = (clip.trans + pelvis_rest) @ rotation.T - pelvis_rest
    props = None if clip.props is None else tuple(p.rotated(rotation) for p in clip.props)
    return clip.replace(poses=unwrap_pelvis(poses), trans=trans, props=props)


def z_up_to_y_up(clip: MotionClip, model: SkelModel | None = None) -> MotionClip:
    """A clip recorded in a Z-up world, re-expressed in SKEL's Y-up world."""
    return rotate_world(clip, Z_UP_TO_Y_UP, model)
