"""A SKEL motion clip as a reference trajectory of one walker, at the control rate.

The clip is resampled to ``1/dt`` Hz, turned into the walker's kinematic-model ``qpos``
with the pose mapping (coupled slides exact), optionally lifted so its lowest collision
point over the whole clip touches the floor, and posed with ``mj_kinematics`` on a
separate ``MjData`` to get the reference body poses, centre of mass and appendages.
Velocities are the motion module's central differences on the configuration manifold
(:func:`skel2mjcf.motion.replay.differentiate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.motion import MotionClip
from skel2mjcf.motion.replay import differentiate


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

    ``height_offset``: metres added to the root height, or ``'auto'`` to put the clip's
    lowest collision point (over all frames) on z = 0.
    """
    model = walker.kinematic_model
    clip = clip.resampled(1.0 / dt)
    qpos = walker.mapping.qpos_from_skel(clip.poses, clip.trans)
    free = model.joint(FREE_JOINT_NAME).qposadr[0]
    if height_offset == "auto":
        height_offset = -min(lowest_collision_z(model, q) for q in qpos)
    elif isinstance(height_offset, str):
        raise ValueError(f"height_offset={height_offset!r}: expected a number or 'auto'")
    qpos[:, free + 2] += float(height_offset)
    qvel, _ = differentiate(model, qpos, 1.0 / dt)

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
