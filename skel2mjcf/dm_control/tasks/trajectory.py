"""A SKEL motion clip as a reference trajectory of one walker, at the control rate.

The trajectory is the tracker's reference
(:func:`skel2mjcf.tracking.reference.reference_motion`, the package's one reference
pipeline): the clip interpolated by cubic splines at ``1/dt`` Hz, mapped to the walker's
kinematic-model ``qpos`` (coupled slides exact), kept out of the floor (toes bent and the
body lifted where a collision geom would sink in) or raised by a fixed height, with
velocities by central differences on the configuration manifold. Each state is posed with
``mj_kinematics`` on a separate ``MjData`` for the reference body poses, centre of mass and
appendages.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.motion import MotionClip
from skel2mjcf.tracking.reference import reference_motion


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Reference features per frame (N frames, ``dt`` s apart; world frame, metres).

    ``qpos`` (N, nq) / ``qvel`` (N, nv): kinematic-model state; ``joints`` /
    ``joints_vel`` (N, J): the walker's observable hinges (SKEL DOF order, rad, rad/s);
    ``body_pos`` (N, B, 3) / ``body_quat`` (N, B, 4): the 24 SKEL bodies (SKEL joint
    order); ``com`` (N, 3): whole-body centre of mass; ``appendages`` (N, A, 3): hands,
    feet and head relative to the pelvis in the pelvis frame.
    """

    dt: float
    qpos: np.ndarray
    qvel: np.ndarray
    joints: np.ndarray
    joints_vel: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    com: np.ndarray
    appendages: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.qpos.shape[0])


def reference_trajectory(
    walker: SkelWalker,
    clip: MotionClip,
    dt: float,
    height_offset: float | str = "auto",
) -> ReferenceTrajectory:
    """The reference of ``clip`` for ``walker`` every ``dt`` seconds.

    ``height_offset``: ``'auto'`` keeps every collision geom out of the floor frame by
    frame, as the tracker does; a number of metres raises the clip's own root path by that
    much instead.
    """
    model = walker.kinematic_model
    if isinstance(height_offset, str) and height_offset != "auto":
        raise ValueError(f"height_offset={height_offset!r}: expected a number or 'auto'")
    auto = height_offset == "auto"
    reference = reference_motion(clip, walker, model, dt, out_of_floor=auto)
    qpos, qvel = np.array(reference.qpos), reference.qvel
    if not auto:
        qpos[:, model.joint(FREE_JOINT_NAME).qposadr[0] + 2] += float(height_offset)

    bodies = [model.body(b.name).id for b in walker.skel_bodies]
    appendage_ids = [model.body(b.name).id for b in walker.end_effectors + (walker.head,)]
    root = model.body(walker.root_body.name).id
    joint_q = [model.joint(j.name).qposadr[0] for j in walker.observable_joints]
    joint_v = [model.joint(j.name).dofadr[0] for j in walker.observable_joints]

    data = mujoco.MjData(model)
    n = len(qpos)
    body_pos, body_quat = np.zeros((n, len(bodies), 3)), np.zeros((n, len(bodies), 4))
    com, appendages = np.zeros((n, 3)), np.zeros((n, len(appendage_ids), 3))
    for t in range(n):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        body_pos[t], body_quat[t] = data.xpos[bodies], data.xquat[bodies]
        com[t] = data.subtree_com[root]
        rot = data.xmat[root].reshape(3, 3)
        appendages[t] = (data.xpos[appendage_ids] - data.xpos[root]) @ rot
    return ReferenceTrajectory(
        dt, qpos, qvel, qpos[:, joint_q], qvel[:, joint_v], body_pos, body_quat, com,
        appendages,
    )  # fmt: skip
