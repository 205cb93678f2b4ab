"""The knee and the ankle as OpenSim moves them: bodies under SKEL's bones coupled to a hinge.

SKEL's knee and ankle are hinges. Rajagopal 2016's and gait2392's tibiae also translate with
flexion (the femoral condyles roll and glide) and turn about their own axis, and the
calibrated hinge axes are not OpenSim's (on the stand-in fitted to Rajagopal 2016 the knee's
11° apart, the ankle's 5.8°). The muscles that cross such a joint take their moment arms
about it from how the bone beyond it moves.

So for each joint of :data:`JOINT_ENDS`, where OpenSim's distal bone moves otherwise than
SKEL's relative to the proximal one, a coupled body ``<bone>_<joint>``
(:func:`end_body_name`, :mod:`skel2mjcf.muscles.coupled_bodies`) hangs from the SKEL bone
and carries its path points and wrap surfaces of the muscles that cross the joint
(:func:`follows_the_joint`). Its frame is OpenSim's bone frame placed by the proximal
bone's map (:mod:`skel2mjcf.muscles.placement`), so that in the proximal bone's frame
these points are where OpenSim's are, scaled like its own points, at every angle of the
joint's DOF: with the SKEL bone's frame at DOF angle ``s`` in the proximal bone's
(``R(s)``, ``o(s)``) and OpenSim's bone frame mapped there (``M(θ)``, ``o'(θ)``,
``θ = ±s``), the body sits at ``R(s)ᵀ·(o'(θ) - o(s))`` turned by
``Q(s) = R(s)ᵀ·M(θ)·M(0)ᵀ·R(0)``: three slides along the bone's axes, then three hinges
about the body's x, y and z axes (``Q``'s intrinsic XYZ angles), each a quartic of the
DOF, the other DOFs at the neutral pose. The bone's other points and surfaces (of muscles
that do not cross the joint, or on the tibia below its middle, or of the muscles that go on
to the toes) stay on the SKEL bone.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.opensim_fit import SIDES, Mapping
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.muscles.coupled_bodies import (
    CoupledBody,
    Motion,
    add_coupled_body,
    coordinate_sign,
    dof_samples,
    remap,
)
from skel2mjcf.muscles.osim_muscles import OsimMuscle
from skel2mjcf.muscles.placement import BodyPlacement
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES

_EULER = "XYZ"  # intrinsic: the order MuJoCo composes a body's hinges in


@dataclass(frozen=True)
class JointEnd:
    """A joint whose distal end follows OpenSim (module doc), for one side: its name, the
    SKEL bone above it whose map places the points, the SKEL bone that carries the body,
    the DOF it follows, the SKEL bones at or below it (a muscle with a point on another
    bone crosses it), how far along the carrying bone's span (its placement's
    :meth:`~skel2mjcf.muscles.placement.BodyPlacement.along`) a point still follows it,
    and the SKEL bones beyond the carrying one whose own joints would part them from it (a
    muscle with a point there keeps its points on the SKEL bone)."""

    joint: str
    proximal: str
    bone: str
    dof: str
    below: frozenset[str]
    reach: float
    beyond: frozenset[str] = frozenset()


def _joint_ends() -> tuple[JointEnd, ...]:
    out = []
    for s in SIDES:
        shank = frozenset(f"{b}_{s}" for b in ("tibia", "talus", "calcn", "toes"))
        # the tibia's upper half; all of the calcaneus (it has no span)
        out.append(JointEnd("knee", f"femur_{s}", f"tibia_{s}", f"knee_angle_{s}", shank, 0.5))
        # not the toe muscles: the toes turn on the SKEL calcaneus, not on the ankle's body
        out.append(JointEnd("ankle", f"tibia_{s}", f"calcn_{s}", f"ankle_angle_{s}",
                            shank - {f"tibia_{s}"}, 1.0, frozenset({f"toes_{s}"})))  # fmt: skip
    return tuple(out)


#: The joints whose distal ends follow OpenSim: both knees (the tibia) and both ankles (the
#: calcaneus, beyond SKEL's subtalar joint, which keeps its own hinge).
JOINT_ENDS = _joint_ends()


@dataclass(frozen=True)
class EndPlacement:
    """Where a joint end's points go: the joint and the placement on its body."""

    end: JointEnd
    placement: BodyPlacement


def end_body_name(bone: str, joint: str) -> str:
    """The MuJoCo body under SKEL ``bone`` that carries its end at ``joint``."""
    return f"{bone}_{joint}"


def _bone_frames(
    built: BuiltModel, end: JointEnd, s: np.ndarray, neutral: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The SKEL bone's origin (K, 3) and axes (K, 3, 3) in the proximal bone's frame at DOF
    angles ``s``, the other DOFs at the neutral pose."""
    model = built.spec.compile()
    data = mujoco.MjData(model)
    poses = np.repeat(neutral[None], len(s), axis=0)
    poses[:, DOF_NAMES.index(end.dof)] = s
    origins, axes = np.empty((len(s), 3)), np.empty((len(s), 3, 3))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        frame = data.body(end.proximal).xmat.reshape(3, 3)
        axes[row] = frame.T @ data.body(end.bone).xmat.reshape(3, 3)
        origins[row] = frame.T @ (data.body(end.bone).xpos - data.body(end.proximal).xpos)
    return origins, axes


def add_joint_ends(
    built: BuiltModel,
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    placements: dict[str, BodyPlacement],
    neutral: np.ndarray,
) -> list[CoupledBody]:
    """Add a body (see module doc) for each joint of :data:`JOINT_ENDS` whose two OpenSim
    bodies are in ``placements``, whose DOF is an OpenSim coordinate, and whose distal bone
    moves otherwise than SKEL's relative to the proximal one; rebuilds ``built.mapping`` and
    the keyframes. ``neutral``: SKEL's pose (46,) matching the OpenSim model's neutral
    pose."""
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    planned = []  # every joint's motion first: the SKEL bones are posed before any body is added
    for end in JOINT_ENDS:
        osim_bone, osim_proximal = mapping.bodies.get(end.bone), mapping.bodies.get(end.proximal)
        if osim_bone not in placements or osim_proximal not in placements:
            continue
        if end.dof not in kinematics.defaults:
            continue
        s = dof_samples(end.dof)
        values = {c: np.zeros(len(s)) for c in kinematics.defaults}
        values[end.dof] = coordinate_sign(end.dof, kinematics, axes) * s
        poses = kinematics.body_poses((osim_bone,), values)
        proximal_map = placements[osim_proximal]
        origins = np.array([proximal_map.position(p) for p in poses.origins[:, 0]])
        frames = np.array([proximal_map.orientation(r) for r in poses.rotations[:, 0]])
        skel_origins, skel_axes = _bone_frames(built, end, s, neutral)
        at_zero = int(np.flatnonzero(s == 0.0)[0])
        offsets = np.einsum("kji,kj->ki", skel_axes, origins - skel_origins)
        turns = np.swapaxes(skel_axes, 1, 2) @ frames @ frames[at_zero].T @ skel_axes[at_zero]
        angles = Rotation.from_matrix(turns).as_euler(_EULER)
        name = end_body_name(end.bone, end.joint)
        motions = [Motion(f"{name}_t{i}", np.eye(3)[i], offsets[:, i], True) for i in range(3)]
        motions += [Motion(f"{name}_r{i}", np.eye(3)[i], angles[:, i], False) for i in range(3)]
        planned.append((osim_bone, name, end.bone, offsets[at_zero], end.dof, s, motions))
    out = [b for b in (add_coupled_body(built, *plan) for plan in planned) if b is not None]
    remap(built, out)
    return out


def joint_end_of(body: CoupledBody) -> JointEnd:
    """The joint of a body :func:`add_joint_ends` added."""
    return next(e for e in JOINT_ENDS if end_body_name(e.bone, e.joint) == body.body)


def end_carriers(ends: list[CoupledBody]) -> dict[str, tuple[str, str]]:
    """The ``carriers`` of :func:`skel2mjcf.muscles.placement.body_placements` that place
    the OpenSim bones' points on the joint-end bodies by the proximal bones' maps."""
    return {b.osim_body: (joint_end_of(b).proximal, b.body) for b in ends}


def point_placement(
    muscle: OsimMuscle, body: str, ground: np.ndarray, placements: dict[str, BodyPlacement],
    ends: dict[str, EndPlacement],
) -> BodyPlacement:  # fmt: skip
    """The placement of a path point or wrap surface centre of ``muscle`` on OpenSim body
    ``body`` at ``ground`` (neutral pose, m): its body's, or a joint-end body's (``ends``,
    by OpenSim body) where it :func:`follows_the_joint`."""
    placement, end = placements[body], ends.get(body)
    if end is not None and follows_the_joint(muscle, ground, placements, placement, end.end):
        return end.placement
    return placement


def follows_the_joint(
    muscle: OsimMuscle, ground: np.ndarray, placements: dict[str, BodyPlacement],
    bone: BodyPlacement, end: JointEnd,
) -> bool:  # fmt: skip
    """Whether a path point or wrap surface centre of ``muscle`` on the OpenSim body placed
    by ``bone``, at ``ground`` (OpenSim ground, neutral pose, m), goes on the body of joint
    end ``end``: the muscle crosses the joint (a point on a bone above it), has no point
    beyond the carrying bone, and ``ground`` lies within the end's reach along the bone."""
    bodies = {placements[p.body].body for p in muscle.points}
    crosses = bool(bodies - end.below) and not bodies & end.beyond
    return crosses and bone.along(ground) < end.reach
