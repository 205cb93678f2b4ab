"""A patella that follows the knee: a MuJoCo body whose joints are coupled to the knee hinge.

Rajagopal 2016 and its family hang each patella from the femur on a joint of its own whose
coordinate a ``CoordinateCouplerConstraint`` makes a function of the knee angle. MuJoCo
does the same with the builder's coupled slides (:mod:`skel2mjcf.mjcf.couplings`): a body
``patella_<side>`` under the SKEL femur, with up to three slides along the femur body's
axes and one hinge (about the patella's own rotation axis, taken from OpenSim), each held
to the knee hinge by a quartic joint equality (``polycoef``, fitted by
:func:`~skel2mjcf.mjcf.couplings.fit_quartic` over SKEL's knee range) — the spine's
mechanism. The functions come from OpenSim's own kinematics: the patella's origin and
orientation in the femur's frame at knee angles ``θ_osim = ±q_knee`` (the sign where the
two models' knee axes agree), placed on the SKEL femur like a femur point
(:mod:`skel2mjcf.muscles.placement`) and taken relative to the knee at 0. The pose
mapping fills the patella joints from the knee angle with the same quartics (so kinematic
poses and the constrained simulation agree), and the keyframes are rebuilt with them.

A patella whose joint is not coupled to one knee coordinate that SKEL has stays a rider
on the tibia (:data:`skel2mjcf.muscles.placement.RIDERS`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.frames import to_skel
from skel2mjcf.convert.opensim_fit import Mapping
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
from skel2mjcf.muscles.placement import RIDERS, BodyPlacement
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES

#: Samples of the knee range for the patella's motion.
KNEE_SAMPLES = 121
#: Smallest range of motion (m or rad over the knee range) that gets a joint.
MOVES = 1e-4


@dataclass(frozen=True)
class CoupledPatella:
    """One coupled patella: the OpenSim body, the MuJoCo body, the femur it hangs from
    (a SKEL bone), its joints (as coupled slides: the mapping fills them) and each joint's
    worst quartic error against OpenSim's motion over SKEL's knee range (m for the slides
    ``_t<axis>``, rad for the hinge ``_r``)."""

    osim_body: str
    body: str
    femur: str
    joints: tuple[CoupledSlide, ...]
    fit_errors: tuple[float, ...]


def _knee_of(osim_body: str, kinematics: OpenSimModel) -> str | None:
    """The one knee coordinate (a SKEL DOF name) that drives ``osim_body``'s joint, or None."""
    drivers = set()
    for coordinate in kinematics.coordinates_moving(osim_body):
        coupler = kinematics.couplers.get(coordinate)
        if coupler is None:
            return None
        drivers |= set(coupler.independent)
    knee = drivers.pop() if len(drivers) == 1 else None
    return knee if knee in DOF_NAMES else None


def _knee_sign(knee: str, tibia: str, kinematics: OpenSimModel, axes: np.ndarray) -> float:
    """+1 where OpenSim's knee coordinate turns the tibia the way SKEL's does, else -1."""
    axis = kinematics.rotation_axis(tibia)
    if axis is None:
        return 1.0
    return 1.0 if float(to_skel(axis) @ axes[DOF_NAMES.index(knee)]) >= 0 else -1.0


def _motion(
    osim_body: str, knee: str, sign: float, kinematics: OpenSimModel, femur: BodyPlacement
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SKEL knee samples (K,; 0 among them), the patella origin (K, 3) and axes (K, 3, 3)
    in the MuJoCo femur body's frame."""
    lo, hi = DOF_RANGES[DOF_NAMES.index(knee)]
    margin = 2 * FIT_MARGIN * (hi - lo)
    s = np.union1d(np.linspace(lo - margin, hi + margin, KNEE_SAMPLES), [0.0])
    values = {c: np.zeros(len(s)) for c in kinematics.defaults}  # the neutral pose's zeros
    values[knee] = sign * s
    poses = kinematics.body_poses((osim_body,), values)
    origins = np.array([femur.position(p) for p in poses.origins[:, 0]])
    axes = np.array([femur.orientation(r) for r in poses.rotations[:, 0]])
    return s, origins, axes


def _coupled(
    name: str, joint: int, axis: np.ndarray, knee: int, s: np.ndarray, values: np.ndarray,
    hinge_scale: float,
) -> tuple[CoupledSlide, object]:  # fmt: skip
    """The coupled joint (its exact values: the quartic MuJoCo enforces) and its fit."""
    zero = float(np.interp(0.0, s, values))
    sampled = CoupledSlide(
        name, joint, axis, ((knee, 1.0),), lambda x: np.interp(x, s, values) - zero
    )
    fit = fit_quartic(sampled, hinge_scale)
    return replace(sampled, offset=fit.evaluate), fit


def add_coupled_patellae(
    built: BuiltModel,
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    placements: dict[str, BodyPlacement],
) -> list[CoupledPatella]:
    """Add a coupled patella body for each OpenSim patella in ``placements`` that the model
    couples to a knee (see module doc); rebuilds ``built.mapping`` and the keyframes."""
    spec = built.spec
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    slide_class = spec.find_default("coupled_slide")
    coupling_class = spec.find_default("coupling")
    out = []
    for osim_body, tibia in RIDERS.items():
        femur = tibia.replace("tibia", "femur")
        knee = _knee_of(osim_body, kinematics) if osim_body in placements else None
        if knee is None or femur not in mapping.bodies or tibia not in mapping.bodies:
            continue
        femur_placement = placements[mapping.bodies[femur]]
        sign = _knee_sign(knee, mapping.bodies[tibia], kinematics, axes)
        s, origins, frames = _motion(osim_body, knee, sign, kinematics, femur_placement)
        at_zero = int(np.flatnonzero(s == 0.0)[0])
        relative = Rotation.from_matrix(frames @ frames[at_zero].T).as_rotvec()
        turn = relative[np.argmax(np.linalg.norm(relative, axis=1))]
        hinge_axis = turn / max(np.linalg.norm(turn), 1e-12)
        name = osim_body
        body = spec.body(femur).add_body(name=name, pos=origins[at_zero])
        body.mass, body.ipos, body.inertia = OFFSET_BODY_MASS, [0, 0, 0], [OFFSET_BODY_INERTIA] * 3
        k = DOF_NAMES.index(knee)
        scale = float(built.mapping.hinge_scale[k])
        motions = [(f"{name}_t{i}", np.eye(3)[i], origins[:, i], True) for i in range(3)]
        motions.append((f"{name}_r", hinge_axis, relative @ hinge_axis, False))
        joints, errors = [], []
        for joint_name, axis, values, slide in motions:
            if np.ptp(values) < MOVES:
                continue
            if slide:
                body.add_joint(default=slide_class, name=joint_name, axis=axis,
                               type=mujoco.mjtJoint.mjJNT_SLIDE)  # fmt: skip
            else:
                body.add_joint(name=joint_name, axis=axis, type=mujoco.mjtJoint.mjJNT_HINGE,
                               armature=SLIDE_ARMATURE)  # fmt: skip
            joint, fit = _coupled(joint_name, JOINT_NAMES.index(femur), axis, k, s, values, scale)
            equality = spec.add_equality(
                default=coupling_class, name=f"{joint_name}_coupling",
                type=mujoco.mjtEq.mjEQ_JOINT, name1=joint_name, name2=knee,
            )  # fmt: skip
            equality.data[:5] = fit.polycoef
            joints.append(joint)
            errors.append(float(fit.max_error))
        out.append(CoupledPatella(osim_body, name, femur, tuple(joints), tuple(errors)))
    if out:
        _remap(built, [j for p in out for j in p.joints])
    return out


def _remap(built: BuiltModel, joints: list[CoupledSlide]) -> None:
    """Rebuild the pose mapping with the patella joints, and the keyframes for the new qpos."""
    old = built.mapping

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
