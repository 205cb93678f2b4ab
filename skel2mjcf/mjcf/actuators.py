"""Joint actuators: one per rotational SKEL DOF (never on the coupled slides).

Strength per DOF = peak isometric joint torque (N·m) in each direction: ``positive``
drives the joint coordinate up, ``negative`` drives it down (SKEL's signs: hip, knee,
elbow and wrist flexion and ankle dorsiflexion are positive). The two directions of a
joint's main action come from the whole-body torque-muscle set of a young (18-25) elite
male gymnast: the ``GymnastWholeBody`` table (``maxIsometricTorque``) of RBDL's muscle
addon, ``addons/muscle/Millard2016TorqueMuscle.cc`` (M. Millard, RBDL). A joint is much
stronger one way than the other (knee extension 285.6 N·m, flexion 98.8 N·m), and the
stronger direction is the one that carries the body in stance and pushes it off: a mean
of the two would leave running short of knee extension and give the dorsiflexors three
times their strength.

The spine (lumbar and thorax extension) and the shoulder (whose SKEL axes are not
anatomical directions) take the mean of the two. With the trunk's flexion at the table's
211.7 N·m, the greedy controller's feedback on the heavy trunk saturated it, and its
residual-assisted run of the gait2392 RRA walk went 130 mm off the clip instead of 19 mm.
DOFs the table lacks use the force limit of the corresponding joint of dm_control's CMU
humanoid (V2020 position actuators, ``dm_control/locomotion/walkers/cmu_humanoid.py``),
the same both ways, which is also listed as a cross-check for every DOF.

Kinds: ``motor`` (gear = the stronger direction's torque, ``ctrlrange`` =
``[-negative, positive] / gear``, i.e. ctrl is the fraction of the stronger direction's
peak torque), ``position`` (PD servo, target = joint angle within the joint range, kp
reaches the stronger peak torque at 0.5 rad error, kv = 0.1 s·kp, force clamped to
``[-negative, positive]``) or ``none``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import NamedTuple

import mujoco

from skel2mjcf.skel.skeleton import sideless_key

ACTUATOR_KINDS = ("motor", "position", "none")
SOURCE_GYMNAST = (
    "RBDL muscle addon, Millard2016TorqueMuscle.cc, GymnastWholeBody maxIsometricTorque "
    "(young elite male gymnast)"
)
SOURCE_GYMNAST_MEAN = SOURCE_GYMNAST + "; mean of the two directions"
SOURCE_CMU = (
    "dm_control CMU humanoid V2020 position-actuator force limit of the corresponding joint "
    "(dm_control/locomotion/walkers/cmu_humanoid.py, _POSITION_ACTUATORS_V2020)"
)
SOURCE_CHOSEN = "chosen: twice the hip extension strength (both hips act on the pelvis)"


class Strength(NamedTuple):
    """Peak torques (N·m) of one DOF: ``positive`` drives its coordinate up, ``negative``
    down; where they come from; the CMU humanoid's force limit of the corresponding joint
    (N·m, 0: none) as a cross-check."""

    positive: float
    negative: float
    source: str
    cmu: float


def _same(value: float, source: str, cmu: float) -> Strength:
    return Strength(value, value, source, cmu)


# Gymnast values (extension/flexion): hip 175.7/157.3, knee 285.6/98.8, ankle
# (plantar/dorsiflexion) 127.6/44.3, shoulder ext/flex 127.4/91.1, horizontal add/abd
# 128.5/94.7, int/ext rot 43.6/50.5, elbow 69.9/101.4, wrist 15.6/39.2, ulnar/radial
# deviation 13.5/13.0, pronation/supination 23.8/31.4, lumbar 687.9/211.7.
# CMU joints: femur rx/ry/rz, tibia rx, foot rx/rz, toes rx, lowerback and thorax rx
# (flexion), ry (twist), rz (bending), upperneck, clavicle, humerus, radius rx, wrist ry
# (forearm rotation), hand rx/rz.
#: The spine keeps the mean of its two directions (see the module docstring).
_LUMBAR = _same(449.8, SOURCE_GYMNAST_MEAN + " (lumbar extension/flexion)", 300.0)
STRENGTH_TABLE: dict[str, Strength] = {
    "pelvis_tilt": _same(2 * 175.7, SOURCE_CHOSEN, 0.0),
    "pelvis_list": _same(2 * 175.7, SOURCE_CHOSEN, 0.0),
    "pelvis_rotation": _same(2 * 175.7, SOURCE_CHOSEN, 0.0),
    "hip_flexion": Strength(157.3, 175.7, SOURCE_GYMNAST + " (flexion, extension)", 300.0),
    "hip_adduction": _same(200.0, SOURCE_CMU, 200.0),
    "hip_rotation": _same(200.0, SOURCE_CMU, 200.0),
    "knee_angle": Strength(98.8, 285.6, SOURCE_GYMNAST + " (flexion, extension)", 160.0),
    "ankle_angle": Strength(44.3, 127.6, SOURCE_GYMNAST + " (dorsi-, plantarflexion)", 120.0),
    "subtalar_angle": _same(50.0, SOURCE_CMU, 50.0),
    "mtp_angle": _same(20.0, SOURCE_CMU, 20.0),
    "lumbar_bending": _same(200.0, SOURCE_CMU, 200.0),
    "lumbar_extension": _LUMBAR,
    "lumbar_twist": _same(180.0, SOURCE_CMU, 180.0),
    "thorax_bending": _same(200.0, SOURCE_CMU, 200.0),
    "thorax_extension": _LUMBAR,
    "thorax_twist": _same(80.0, SOURCE_CMU, 80.0),
    "head_bending": _same(60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "head_extension": _same(60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "head_twist": _same(60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "scapula_abduction": _same(80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "scapula_elevation": _same(80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "scapula_upward_rot": _same(80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "shoulder_x": _same(111.6, SOURCE_GYMNAST_MEAN + " (horizontal adduction/abduction)", 120.0),
    "shoulder_y": _same(47.1, SOURCE_GYMNAST_MEAN + " (internal/external rotation)", 120.0),
    "shoulder_z": _same(109.3, SOURCE_GYMNAST_MEAN + " (flexion/extension)", 120.0),
    "elbow_flexion": Strength(101.4, 69.9, SOURCE_GYMNAST + " (flexion, extension)", 90.0),
    "pro_sup": _same(27.6, SOURCE_GYMNAST_MEAN + " (pronation/supination)", 20.0),
    "wrist_flexion": Strength(39.2, 15.6, SOURCE_GYMNAST + " (flexion, extension)", 20.0),
    "wrist_deviation": _same(13.3, SOURCE_GYMNAST_MEAN, 20.0),
}
POSITION_ERROR_AT_PEAK = 0.5  # rad: a position servo reaches the peak torque at this error
KV_PER_KP = 0.1  # s: kv = 0.1·kp


def dof_strength(
    dof: str, strength: float | Mapping[str, float | tuple[float, float]] | None = None
) -> tuple[float, float]:
    """Peak torques (positive, negative), N·m, for ``dof``: the table's, scaled by a float
    ``strength``, or replaced by ``strength[dof]`` when ``strength`` is a mapping holding
    the DOF (one value for both directions, or a (positive, negative) pair)."""
    if isinstance(strength, Mapping) and dof in strength:
        given = strength[dof]
        values = (float(given), float(given)) if isinstance(given, int | float) else given
    else:
        entry = STRENGTH_TABLE[sideless_key(dof, STRENGTH_TABLE)]
        scale = float(strength) if isinstance(strength, int | float) else 1.0
        values = (scale * entry.positive, scale * entry.negative)
    positive, negative = (float(v) for v in values)
    if positive <= 0 or negative <= 0:
        raise ValueError(f"strength of {dof!r} must be positive, got {values}")
    return positive, negative


def add_actuators(
    spec: mujoco.MjSpec,
    hinge_joint_names: Iterable[str],
    kind: str = "motor",
    strength: float | Mapping[str, float | tuple[float, float]] | None = None,
) -> list[str]:
    """Add one actuator named after each hinge joint (a SKEL DOF name) to ``spec``.

    Returns the actuator names. ``kind`` is ``motor``, ``position`` or ``none``;
    ``strength`` scales (float) or overrides per DOF (mapping, N·m) the table
    (:func:`dof_strength`).
    Position targets are limited to the joint's range.
    """
    if kind not in ACTUATOR_KINDS:
        raise ValueError(f"unknown actuator kind {kind!r}; choose from {ACTUATOR_KINDS}")
    names = []
    if kind == "none":
        return names
    for dof in hinge_joint_names:
        joint = spec.joint(dof)
        if joint is None:
            raise KeyError(f"spec has no joint {dof!r}")
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint {dof!r} is not a hinge; actuators go on hinges only")
        positive, negative = dof_strength(dof, strength)
        peak = max(positive, negative)
        act = spec.add_actuator(name=dof, target=dof, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if kind == "motor":
            act.set_to_motor()
            act.gear[0] = peak
            act.ctrlrange = [-negative / peak, positive / peak]
        else:
            kp = peak / POSITION_ERROR_AT_PEAK
            act.set_to_position(kp=kp, kv=KV_PER_KP * kp)
            act.ctrlrange = list(joint.range)
            act.forcerange = [-negative, positive]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        names.append(dof)
    return names


def strength_rows() -> list[tuple[str, float, float, float, str]]:
    """(DOF group, positive and negative strength N·m, CMU humanoid force limit N·m, source)
    for documentation."""
    return [(k, v.positive, v.negative, v.cmu, v.source) for k, v in STRENGTH_TABLE.items()]
