"""Bodies that follow a hinge: MuJoCo bodies whose joints are coupled to one of SKEL's DOFs.

OpenSim moves some bodies and points with a joint through functions of its angle: Rajagopal
2016's patella on a coordinate coupled to the knee, its tibia (and gait2392's), which
translates and turns with flexion where SKEL's knee is a hinge, gait2392's moving path
points. MuJoCo follows such a motion with the builder's coupled joints
(:mod:`skel2mjcf.mjcf.couplings`): a body with slides along its parent's axes and hinges,
each held to the SKEL hinge by a quartic joint equality (``polycoef``, fitted by
:func:`~skel2mjcf.mjcf.couplings.fit_quartic` over the DOF's range), the spine's mechanism.
The pose mapping fills these joints from the DOF's angle with the same quartics (so
kinematic poses and the constrained simulation agree), and the keyframes are rebuilt with
them. The functions are sampled from OpenSim's own kinematics at angles ``θ_osim = ±q``
(the sign where the two models' axes agree, :func:`coordinate_sign`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from skel2mjcf.convert.frames import to_skel
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.mjcf.assemble import (
    OFFSET_BODY_INERTIA,
    OFFSET_BODY_MASS,
    SLIDE_ARMATURE,
    BuiltModel,
    stand_poses,
)
from skel2mjcf.mjcf.couplings import FIT_MARGIN, CoupledSlide, fit_quartic
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.mjcf.scene import add_keyframes
from skel2mjcf.muscles.placement import BodyPlacement
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES

#: Samples of a DOF's range for a coupled body's motion.
SAMPLES = 121
#: Smallest range of motion (m or rad over the knee range) that gets a joint.
MOVES = 1e-4


@dataclass(frozen=True)
class CoupledBody:
    """One body coupled to a SKEL hinge: the OpenSim body it follows, the MuJoCo body, the
    MuJoCo body it hangs from, its joints (as coupled slides: the mapping fills them) and
    each joint's worst quartic error against OpenSim's motion over the DOF's range (m for
    the slides, rad for the hinges)."""

    osim_body: str
    body: str
    parent: str
    joints: tuple[CoupledSlide, ...]
    fit_errors: tuple[float, ...]


@dataclass(frozen=True)
class Motion:
    """One joint of a coupled body: its name, axis (the body's frame), its values over the
    DOF's samples (m for a slide, rad for a hinge) and whether it slides."""

    name: str
    axis: np.ndarray
    values: np.ndarray
    slide: bool


def coordinate_sign(coordinate: str, kinematics: OpenSimModel, axes: np.ndarray) -> float:
    """+1 where OpenSim's ``coordinate`` turns its body the way the SKEL DOF of the same
    name does, else -1. ``axes``: SKEL's DOF axes (46, 3) of the body."""
    body = next(
        (b for b in kinematics.bodies if coordinate in kinematics.coordinates_moving(b)), None
    )
    axis = None if body is None else kinematics.rotation_axis(body)
    if axis is None:
        return 1.0
    return 1.0 if float(to_skel(axis) @ axes[DOF_NAMES.index(coordinate)]) >= 0 else -1.0


def dof_samples(dof: str) -> np.ndarray:
    """SKEL angles (K,) rad of DOF ``dof`` over its range widened for the quartic fit, 0
    among them."""
    lo, hi = DOF_RANGES[DOF_NAMES.index(dof)]
    margin = 2 * FIT_MARGIN * (hi - lo)
    return np.union1d(np.linspace(lo - margin, hi + margin, SAMPLES), [0.0])


def mapped_motion(
    osim_body: str, dof: str, kinematics: OpenSimModel, axes: np.ndarray,
    placement: BodyPlacement,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """OpenSim body ``osim_body`` as the coordinate named like SKEL DOF ``dof`` moves it
    (the other coordinates at the neutral pose's zeros), placed by ``placement``: SKEL
    angles (K,; 0 among them, :func:`dof_samples`), the body's origin (K, 3) and axes
    (K, 3, 3) in ``placement``'s MuJoCo body frame. ``axes``: SKEL's DOF axes (46, 3)."""
    s = dof_samples(dof)
    values = {c: np.zeros(len(s)) for c in kinematics.defaults}
    values[dof] = coordinate_sign(dof, kinematics, axes) * s
    poses = kinematics.body_poses((osim_body,), values)
    origins = np.array([placement.position(p) for p in poses.origins[:, 0]])
    frames = np.array([placement.orientation(r) for r in poses.rotations[:, 0]])
    return s, origins, frames


def _coupled(
    name: str, joint: int, axis: np.ndarray, dof: int, s: np.ndarray, values: np.ndarray,
    hinge_scale: float,
) -> tuple[CoupledSlide, object]:  # fmt: skip
    """The coupled joint (its exact values: the quartic MuJoCo enforces) and its fit."""
    zero = float(np.interp(0.0, s, values))
    sampled = CoupledSlide(
        name, joint, axis, ((dof, 1.0),), lambda x: np.interp(x, s, values) - zero
    )
    fit = fit_quartic(sampled, hinge_scale)
    return replace(sampled, offset=fit.evaluate), fit


def add_coupled_body(
    built: BuiltModel, osim_body: str, name: str, parent: str, pos: np.ndarray, dof: str,
    s: np.ndarray, motions: list[Motion], bone: str | None = None,
) -> CoupledBody | None:  # fmt: skip
    """Add body ``name`` under MuJoCo body ``parent`` at ``pos`` (the parent's frame, m)
    with a joint for each of ``motions`` (sampled at SKEL angles ``s`` of DOF ``dof``) that
    moves more than :data:`MOVES`, each coupled to ``dof``'s hinge; None (nothing added)
    where none moves. ``bone``: the SKEL bone the body rides on (default ``parent``)."""
    moving = [m for m in motions if np.ptp(m.values) >= MOVES]
    if not moving:
        return None
    spec = built.spec
    body = spec.body(parent).add_body(name=name, pos=pos)
    body.mass, body.ipos, body.inertia = OFFSET_BODY_MASS, [0, 0, 0], [OFFSET_BODY_INERTIA] * 3
    k = DOF_NAMES.index(dof)
    scale = float(built.mapping.hinge_scale[k])
    bone_index = JOINT_NAMES.index(bone or parent)
    joints, errors = [], []
    for motion in moving:
        if motion.slide:
            body.add_joint(default=spec.find_default("coupled_slide"), name=motion.name,
                           axis=motion.axis, type=mujoco.mjtJoint.mjJNT_SLIDE)  # fmt: skip
        else:
            body.add_joint(name=motion.name, axis=motion.axis, type=mujoco.mjtJoint.mjJNT_HINGE,
                           armature=SLIDE_ARMATURE)  # fmt: skip
        joint, fit = _coupled(motion.name, bone_index, motion.axis, k, s, motion.values, scale)
        equality = spec.add_equality(
            default=spec.find_default("coupling"), name=f"{motion.name}_coupling",
            type=mujoco.mjtEq.mjEQ_JOINT, name1=motion.name, name2=dof,
        )  # fmt: skip
        equality.data[:5] = fit.polycoef
        joints.append(joint)
        errors.append(float(fit.max_error))
    return CoupledBody(osim_body, name, parent, tuple(joints), tuple(errors))


def remap(built: BuiltModel, bodies: list[CoupledBody]) -> None:
    """Rebuild the pose mapping with the coupled bodies' joints, and the keyframes for the
    new qpos."""
    if not bodies:
        return
    old = built.mapping
    joints = [j for b in bodies for j in b.joints]

    def remapped() -> PoseMapping:
        return PoseMapping.from_model(
            built.spec.compile(), old.root, old.dof_axes, old.root_joint,
            list(old.slides) + joints,
        )  # fmt: skip

    built.mapping = remapped()
    keys = list(built.spec.keys)
    if keys:
        for key in keys:
            built.spec.delete(key)
        add_keyframes(built.spec, built.mapping.qpos_from_skel(stand_poses()[None])[0])
        built.mapping = remapped()
