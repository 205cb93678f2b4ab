"""The kinematic skeleton of the MJCF model: one body per SKEL joint, one hinge per DOF.

Frames. Every body's rest frame is aligned with the SKEL world frame (Y up, facing +Z,
left +X, metres); a single fixed rotation at the root, :data:`SKEL_TO_MUJOCO` (+90° about
X), turns SKEL's +Y into MuJoCo's +Z. So in the model's rest pose (``qpos0``) a point ``p``
of the SKEL rest body sits at ``SKEL_TO_MUJOCO · p`` in the MuJoCo world, and the body
``pos`` of joint ``i`` is ``J_i - J_parent(i)``.

Joints. SKEL composes a joint's local rotation as ``R(a_n, q_n)···R(a_1, q_1)`` about the
axes ``M_i·a_k`` (``dof_axes``), while MuJoCo composes the joints of a body as
``R(j1)·R(j2)···``: the hinges are therefore listed in reverse DOF order. SKEL's ``R(a, q)``
is the axis-angle ``q·a`` without re-normalising ``a``, so the MuJoCo hinge angle is
``q·|a|`` about ``a/|a|`` (:attr:`KinematicTree.hinge_scale`); its range scales the same way.

The spine and scapula joints also translate (in the parent's frame, before they rotate):
their slides live on an intermediate body ``<joint>_offset`` between the parent and the SKEL
body, because MuJoCo allows at most 6 DOF per body. :mod:`.couplings` adds those slides.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.skel.skeleton import (
    DOF_NAMES,
    DOF_RANGES,
    JOINT_DOFS,
    JOINT_NAMES,
    PARENTS,
    SCAPULA_JOINTS,
    SPINE_JOINTS,
)

#: Rotation from the SKEL world frame (Y up) to the MuJoCo world frame (Z up): +90° about X.
SKEL_TO_MUJOCO = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: The same rotation as a MuJoCo quaternion (w, x, y, z).
SKEL_TO_MUJOCO_QUAT = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
#: SKEL joints that translate: their slides sit on an intermediate ``<joint>_offset`` body.
OFFSET_JOINTS = SPINE_JOINTS + SCAPULA_JOINTS
#: Name of the free joint of the root body (``root='free'``).
FREE_JOINT_NAME = "root"
ROOTS = ("free", "fixed")


def offset_body_name(joint: int) -> str:
    """Name of the intermediate body that carries the slides of a translating SKEL joint."""
    return f"{JOINT_NAMES[joint]}_offset"


@dataclass
class KinematicTree:
    """Handles to the bodies of the skeleton, by SKEL joint index.

    ``bodies[i]`` is the body of SKEL joint ``i`` (named ``JOINT_NAMES[i]``);
    ``offset_bodies[i]`` the intermediate body of a translating joint (spine, scapula).
    ``hinge_scale[k] = |M_i·a_k|``: MuJoCo hinge angle = SKEL angle × ``hinge_scale[k]``.
    ``hinge_dofs`` lists the SKEL DOFs that are hinges (all 46, or 43 with a free root).
    """

    bodies: list[mujoco.MjsBody]
    offset_bodies: dict[int, mujoco.MjsBody]
    hinge_scale: np.ndarray
    hinge_dofs: tuple[int, ...]


def hinge_scales(dof_axes: np.ndarray) -> np.ndarray:
    """``|M_i·a_k|`` per DOF, shape (46,): the factor from SKEL angle to MuJoCo hinge angle."""
    return np.linalg.norm(np.asarray(dof_axes, dtype=float), axis=-1)


def add_kinematic_tree(
    spec: mujoco.MjSpec,
    rest_joints: np.ndarray,
    dof_axes: np.ndarray,
    *,
    root: str = "free",
    hinge_class: mujoco.MjsDefault | None = None,
) -> KinematicTree:
    """Add the 24 SKEL bodies and their hinges to ``spec.worldbody``.

    ``rest_joints`` (24, 3) are the rest joint centres ``J`` and ``dof_axes`` (46, 3) the
    axes ``M_i·a_k`` for one β, both in the SKEL world frame. With ``root='free'`` the
    pelvis gets a free joint (its 3 SKEL DOFs are represented by the free joint's rotation);
    with ``root='fixed'`` the pelvis is welded to the world and keeps its 3 hinges.
    Bodies get no inertia here (see :mod:`.assemble`).
    """
    if root not in ROOTS:
        raise ValueError(f"root={root!r}: expected one of {', '.join(ROOTS)}")
    rest_joints = np.asarray(rest_joints, dtype=float)
    dof_axes = np.asarray(dof_axes, dtype=float)
    if rest_joints.shape != (len(JOINT_NAMES), 3):
        raise ValueError(f"rest_joints has shape {rest_joints.shape}, expected (24, 3)")
    if dof_axes.shape != (len(DOF_NAMES), 3):
        raise ValueError(f"dof_axes has shape {dof_axes.shape}, expected (46, 3)")
    scale = hinge_scales(dof_axes)
    if np.any(scale < 1e-6):
        raise ValueError("dof_axes contains a zero-length axis")

    bodies: list[mujoco.MjsBody] = []
    offset_bodies: dict[int, mujoco.MjsBody] = {}
    hinge_dofs: list[int] = []
    for joint, name in enumerate(JOINT_NAMES):
        parent = PARENTS[joint]
        if parent < 0:
            body = spec.worldbody.add_body(
                name=name, pos=SKEL_TO_MUJOCO @ rest_joints[0], quat=SKEL_TO_MUJOCO_QUAT
            )
            if root == "free":
                body.add_freejoint(name=FREE_JOINT_NAME)
                bodies.append(body)
                continue
        else:
            holder = bodies[parent]
            pos = rest_joints[joint] - rest_joints[parent]
            if joint in OFFSET_JOINTS:
                holder = holder.add_body(name=offset_body_name(joint), pos=pos)
                offset_bodies[joint] = holder
                pos = np.zeros(3)
            body = holder.add_body(name=name, pos=pos)
        for dof in reversed(JOINT_DOFS[joint]):
            body.add_joint(
                default=hinge_class,
                name=DOF_NAMES[dof],
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=dof_axes[dof] / scale[dof],
                range=DOF_RANGES[dof] * scale[dof],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
        hinge_dofs.extend(JOINT_DOFS[joint])
        bodies.append(body)
    return KinematicTree(bodies, offset_bodies, scale, tuple(sorted(hinge_dofs)))
