"""The knee and the ankle as OpenSim moves them: bodies under SKEL's bones coupled to a hinge.

SKEL's knee and ankle are hinges. Rajagopal 2016's and gait2392's tibiae also translate with
flexion (the femoral condyles roll and glide) and turn about their own axis, and the
calibrated hinge axes are not OpenSim's (on the stand-in fitted to Rajagopal 2016 the knee's
11° apart, the ankle's 5.8°). The muscles that cross such a joint take their moment arms
about it from how the bone beyond it moves.

So for each joint of :data:`JOINT_ENDS`, where OpenSim's distal bone moves otherwise than
SKEL's relative to the proximal one, a coupled body ``<bone>_<joint>``
(:func:`end_body_name`, :mod:`skel2mjcf.muscles.coupled_bodies`) hangs from the SKEL bone,
or, for the calcaneus of the muscles that cross both the knee and the ankle, from the
knee's body, and carries the bone's path points and wrap surfaces of the muscles that
cross the joint (:func:`follows_the_joint`). Its frame is OpenSim's bone frame placed by
the proximal bone's map (:mod:`skel2mjcf.muscles.placement`), so that in the proximal
bone's frame these points are where OpenSim's are, scaled like its own points, at every
angle of the joint's DOF: with the frame of the body it hangs from at DOF angle ``s`` in
the proximal bone's (``R(s)``, ``o(s)``) and OpenSim's bone frame mapped there (``M(θ)``,
``o'(θ)``, ``θ = ±s``), the body sits at ``R(s)ᵀ·(o'(θ) - o(s))`` turned by
``Q(s) = R(s)ᵀ·M(θ)·M(0)ᵀ·R(0)``: three slides along that body's axes, then three hinges
about its own x, y and z axes (``Q``'s intrinsic XYZ angles), each a quartic of the DOF,
the other DOFs at the neutral pose. The bone's other points and surfaces (of muscles that
do not cross the joint, or on the tibia below its middle, or of the muscles that go on to
the toes) stay on the SKEL bone.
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
    mapped_motion,
    remap,
)
from skel2mjcf.muscles.osim_muscles import OsimMuscle
from skel2mjcf.muscles.placement import BodyPlacement
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES

_EULER = "XYZ"  # intrinsic: the order MuJoCo composes a body's hinges in


def end_body_name(bone: str, joint: str) -> str:
    """The MuJoCo body that carries SKEL ``bone``'s end at ``joint``."""
    return f"{bone}_{joint}"


@dataclass(frozen=True)
class JointEnd:
    """A joint whose distal end follows OpenSim (module doc), for one side: its name, the
    SKEL bone above it whose map places the points, the SKEL bone whose OpenSim body's
    points ride on the end's body, the DOF it follows, the SKEL bones at or below it (a
    muscle with a point on another bone crosses it), how far along the bone's span (its
    placement's :meth:`~skel2mjcf.muscles.placement.BodyPlacement.along`) a point still
    follows it, the bones a muscle's points must all lie on to follow it (None: any), and
    the MuJoCo body the end's body hangs from (None: ``bone``)."""

    joint: str
    proximal: str
    bone: str
    dof: str
    below: frozenset[str]
    reach: float
    within: frozenset[str] | None = None
    parent: str | None = None

    @property
    def carrier(self) -> str:
        """The MuJoCo body the end's body hangs from."""
        return self.parent or self.bone


def _joint_ends() -> tuple[JointEnd, ...]:
    out = []
    for s in SIDES:
        tibia, calcn, ankle = f"tibia_{s}", f"calcn_{s}", f"ankle_angle_{s}"
        shank = frozenset((tibia, f"talus_{s}", calcn, f"toes_{s}"))
        # the tibia's upper half; all of the calcaneus (it has no span)
        out.append(JointEnd("knee", f"femur_{s}", tibia, f"knee_angle_{s}", shank, 0.5))
        # the muscles that cross the ankle only, not to the toes (they turn on the SKEL
        # calcaneus, not on this body)
        out.append(JointEnd("ankle", tibia, calcn, ankle, shank - {tibia}, 1.0,
                            frozenset((tibia, f"talus_{s}", calcn))))  # fmt: skip
        # the muscles that cross the knee and the ankle: the calcaneus under the knee's
        # body, as OpenSim's calcaneus moves relative to OpenSim's tibia
        out.append(JointEnd("knee", f"femur_{s}", calcn, ankle, shank, 1.0,
                            parent=end_body_name(tibia, "knee")))  # fmt: skip
    return tuple(out)


#: The joints whose distal ends follow OpenSim: both knees (the tibia), both ankles (the
#: calcaneus, beyond SKEL's subtalar joint, which keeps its own hinge) and, for the muscles
#: that cross both (the gastrocnemii), the calcaneus under each knee's body.
JOINT_ENDS = _joint_ends()


@dataclass(frozen=True)
class EndPlacement:
    """Where a joint end's points go: the joint and the placement on its body."""

    end: JointEnd
    placement: BodyPlacement


def _carrier_frames(
    built: BuiltModel, end: JointEnd, s: np.ndarray, neutral: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The origin (K, 3) and axes (K, 3, 3) of the body the end hangs from in the proximal
    bone's frame at DOF angles ``s``, the other DOFs at the neutral pose."""
    model = built.spec.compile()
    data = mujoco.MjData(model)
    poses = np.repeat(neutral[None], len(s), axis=0)
    poses[:, DOF_NAMES.index(end.dof)] = s
    origins, axes = np.empty((len(s), 3)), np.empty((len(s), 3, 3))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        frame = data.body(end.proximal).xmat.reshape(3, 3)
        carrier = data.body(end.carrier)
        axes[row] = frame.T @ carrier.xmat.reshape(3, 3)
        origins[row] = frame.T @ (carrier.xpos - data.body(end.proximal).xpos)
    return origins, axes


def _planned(
    built: BuiltModel, end: JointEnd, kinematics: OpenSimModel, mapping: Mapping,
    placements: dict[str, BodyPlacement], neutral: np.ndarray, axes: np.ndarray,
) -> tuple | None:  # fmt: skip
    """The arguments of :func:`add_coupled_body` for ``end``, or None where the OpenSim
    model lacks its bodies or its DOF."""
    osim_bone, osim_proximal = mapping.bodies.get(end.bone), mapping.bodies.get(end.proximal)
    if osim_bone not in placements or osim_proximal not in placements:
        return None
    if end.dof not in kinematics.defaults:
        return None
    s, origins, frames = mapped_motion(
        osim_bone, end.dof, kinematics, axes, placements[osim_proximal]
    )
    carrier_origins, carrier_axes = _carrier_frames(built, end, s, neutral)
    at_zero = int(np.flatnonzero(s == 0.0)[0])
    offsets = np.einsum("kji,kj->ki", carrier_axes, origins - carrier_origins)
    turns = np.swapaxes(carrier_axes, 1, 2) @ frames @ frames[at_zero].T @ carrier_axes[at_zero]
    angles = Rotation.from_matrix(turns).as_euler(_EULER)
    name = end_body_name(end.bone, end.joint)
    motions = [Motion(f"{name}_t{i}", np.eye(3)[i], offsets[:, i], True) for i in range(3)]
    motions += [Motion(f"{name}_r{i}", np.eye(3)[i], angles[:, i], False) for i in range(3)]
    return osim_bone, name, end.carrier, offsets[at_zero], end.dof, s, motions, end.bone


def add_joint_ends(
    built: BuiltModel,
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    placements: dict[str, BodyPlacement],
    neutral: np.ndarray,
) -> list[CoupledBody]:
    """Add a body (see module doc) for each joint of :data:`JOINT_ENDS` whose two OpenSim
    bodies are in ``placements``, whose DOF is an OpenSim coordinate, whose parent body
    exists, and whose distal bone moves otherwise than its parent relative to the proximal
    bone; rebuilds ``built.mapping`` and the keyframes. ``neutral``: SKEL's pose (46,)
    matching the OpenSim model's neutral pose."""
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    out: list[CoupledBody] = []
    # the ends on SKEL's bones first, then those on their bodies; within a pass every
    # motion is sampled before any body is added (the compiled model must match the mapping)
    for on_bones in (True, False):
        ends = [
            e for e in JOINT_ENDS
            if (e.parent is None) == on_bones and built.spec.body(e.carrier) is not None
        ]  # fmt: skip
        planned = [_planned(built, e, kinematics, mapping, placements, neutral, axes) for e in ends]
        added = [add_coupled_body(built, *plan) for plan in planned if plan is not None]
        added = [b for b in added if b is not None]
        remap(built, added)
        out += added
    return out


def joint_end_of(body: CoupledBody) -> JointEnd:
    """The joint of a body :func:`add_joint_ends` added."""
    return next(e for e in JOINT_ENDS if end_body_name(e.bone, e.joint) == body.body)


def end_carriers(end: CoupledBody) -> dict[str, tuple[str, str]]:
    """The ``carriers`` of :func:`skel2mjcf.muscles.placement.body_placements` that place
    the OpenSim bone's points on a joint end's body by the proximal bone's map."""
    return {end.osim_body: (joint_end_of(end).proximal, end.body)}


def point_placement(
    muscle: OsimMuscle, body: str, ground: np.ndarray, placements: dict[str, BodyPlacement],
    ends: dict[str, tuple[EndPlacement, ...]],
) -> BodyPlacement:  # fmt: skip
    """The placement of a path point or wrap surface centre of ``muscle`` on OpenSim body
    ``body`` at ``ground`` (neutral pose, m): its body's, or that of the first joint end's
    body (``ends``, by OpenSim body) it :func:`follows <follows_the_joint>`."""
    placement = placements[body]
    for end in ends.get(body, ()):
        if follows_the_joint(muscle, ground, placements, placement, end.end):
            return end.placement
    return placement


def follows_the_joint(
    muscle: OsimMuscle, ground: np.ndarray, placements: dict[str, BodyPlacement],
    bone: BodyPlacement, end: JointEnd,
) -> bool:  # fmt: skip
    """Whether a path point or wrap surface centre of ``muscle`` on the OpenSim body placed
    by ``bone``, at ``ground`` (OpenSim ground, neutral pose, m), goes on the body of joint
    end ``end``: the muscle crosses the joint (a point on a bone above it), all its points
    lie on the end's ``within`` bones, and ``ground`` lies within the end's reach along the
    bone."""
    bodies = {placements[p.body].body for p in muscle.points}
    crosses = bool(bodies - end.below) and (end.within is None or bodies <= end.within)
    return crosses and bone.along(ground) < end.reach
