"""Joint actuators: one per rotational SKEL DOF (never on the coupled slides).

Strength per DOF = peak isometric joint torque (N·m), the mean of the two directions of
the joint's main action (a MuJoCo motor is symmetric; for the ankle and the hip flexion
the stronger one, plantarflexion and extension, which carry the body in stance and push it
off), from the whole-body torque-muscle
set of a young (18-25) elite male gymnast: the ``GymnastWholeBody`` table
(``maxIsometricTorque``) of RBDL's muscle addon, ``addons/muscle/Millard2016TorqueMuscle.cc``
(M. Millard, RBDL). DOFs that table has no direction for use the force limit of the
corresponding joint of dm_control's CMU humanoid (V2020 position actuators,
``dm_control/locomotion/walkers/cmu_humanoid.py``), which is also listed as a cross-check
for every DOF.

Kinds: ``motor`` (gear = strength, ctrl in [-1, 1], i.e. ctrl is the fraction of peak
torque), ``position`` (PD servo, target = joint angle within the joint range, kp reaches
the peak torque at 0.5 rad error, kv = 0.1 s·kp, force clamped to the strength) or ``none``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import mujoco

from skel2mjcf.skeleton import sideless_key

ACTUATOR_KINDS = ("motor", "position", "none")
SOURCE_GYMNAST = (
    "RBDL muscle addon, Millard2016TorqueMuscle.cc, GymnastWholeBody maxIsometricTorque "
    "(young elite male gymnast); mean of the two directions"
)
SOURCE_GYMNAST_MAX = (
    "RBDL muscle addon, Millard2016TorqueMuscle.cc, GymnastWholeBody maxIsometricTorque "
    "(young elite male gymnast); the stronger direction (ankle plantarflexion, hip "
    "extension), the one stance and push-off load"
)
SOURCE_CMU = (
    "dm_control CMU humanoid V2020 position-actuator force limit of the corresponding joint "
    "(dm_control/locomotion/walkers/cmu_humanoid.py, _POSITION_ACTUATORS_V2020)"
)
SOURCE_CHOSEN = "chosen: twice the hip flexion/extension strength (both hips act on the pelvis)"

# (strength N·m, source, CMU humanoid V2020 force limit N·m of the corresponding joint)
# Gymnast values (ext, flex): hip 175.7/157.3, knee 285.6/98.8, ankle 127.6/44.3,
# shoulder ext/flex 127.4/91.1, horizontal add/abd 128.5/94.7, int/ext rot 43.6/50.5,
# elbow 69.9/101.4, wrist ext/flex 15.6/39.2, ulnar/radial deviation 13.5/13.0,
# pronation/supination 23.8/31.4, lumbar 687.9/211.7.
# CMU joints: femur rx/ry/rz, tibia rx, foot rx/rz, toes rx, lowerback and thorax rx
# (flexion), ry (twist), rz (bending), upperneck, clavicle, humerus, radius rx, wrist ry
# (forearm rotation), hand rx/rz.
_HIP = (175.7, SOURCE_GYMNAST_MAX, 300.0)
STRENGTH_TABLE: dict[str, tuple[float, str, float]] = {
    "pelvis_tilt": (2 * _HIP[0], SOURCE_CHOSEN, 0.0),
    "pelvis_list": (2 * _HIP[0], SOURCE_CHOSEN, 0.0),
    "pelvis_rotation": (2 * _HIP[0], SOURCE_CHOSEN, 0.0),
    "hip_flexion": _HIP,
    "hip_adduction": (200.0, SOURCE_CMU, 200.0),
    "hip_rotation": (200.0, SOURCE_CMU, 200.0),
    "knee_angle": (192.2, SOURCE_GYMNAST, 160.0),
    "ankle_angle": (127.6, SOURCE_GYMNAST_MAX, 120.0),
    "subtalar_angle": (50.0, SOURCE_CMU, 50.0),
    "mtp_angle": (20.0, SOURCE_CMU, 20.0),
    "lumbar_bending": (200.0, SOURCE_CMU, 200.0),
    "lumbar_extension": (449.8, SOURCE_GYMNAST, 300.0),
    "lumbar_twist": (180.0, SOURCE_CMU, 180.0),
    "thorax_bending": (200.0, SOURCE_CMU, 200.0),
    "thorax_extension": (449.8, SOURCE_GYMNAST + " (lumbar values)", 300.0),
    "thorax_twist": (80.0, SOURCE_CMU, 80.0),
    "head_bending": (60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "head_extension": (60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "head_twist": (60.0, SOURCE_CMU + " (upper neck)", 60.0),
    "scapula_abduction": (80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "scapula_elevation": (80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "scapula_upward_rot": (80.0, SOURCE_CMU + " (clavicle)", 80.0),
    "shoulder_x": (111.6, SOURCE_GYMNAST + " (horizontal adduction/abduction)", 120.0),
    "shoulder_y": (47.1, SOURCE_GYMNAST + " (internal/external rotation)", 120.0),
    "shoulder_z": (109.3, SOURCE_GYMNAST + " (flexion/extension)", 120.0),
    "elbow_flexion": (85.6, SOURCE_GYMNAST, 90.0),
    "pro_sup": (27.6, SOURCE_GYMNAST + " (pronation/supination)", 20.0),
    "wrist_flexion": (27.4, SOURCE_GYMNAST, 20.0),
    "wrist_deviation": (13.3, SOURCE_GYMNAST, 20.0),
}
POSITION_ERROR_AT_PEAK = 0.5  # rad: a position servo reaches the peak torque at this error
KV_PER_KP = 0.1  # s: kv = 0.1·kp


def dof_strength(dof: str, strength: float | Mapping[str, float] | None = None) -> float:
    """Peak torque (N·m) for ``dof``: the table value, scaled by a float ``strength`` or
    replaced by ``strength[dof]`` when ``strength`` is a mapping holding the DOF."""
    if isinstance(strength, Mapping) and dof in strength:
        value = float(strength[dof])
    else:
        value = STRENGTH_TABLE[sideless_key(dof, STRENGTH_TABLE)][0]
        if isinstance(strength, int | float):
            value *= float(strength)
    if value <= 0:
        raise ValueError(f"strength of {dof!r} must be positive, got {value}")
    return value


def add_actuators(
    spec: mujoco.MjSpec,
    hinge_joint_names: Iterable[str],
    kind: str = "motor",
    strength: float | Mapping[str, float] | None = None,
) -> list[str]:
    """Add one actuator named after each hinge joint (a SKEL DOF name) to ``spec``.

    Returns the actuator names. ``kind`` is ``motor``, ``position`` or ``none``;
    ``strength`` scales (float) or overrides per DOF (mapping, N·m) the table.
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
        tau = dof_strength(dof, strength)
        act = spec.add_actuator(name=dof, target=dof, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if kind == "motor":
            act.set_to_motor()
            act.gear[0] = tau
            act.ctrlrange = [-1.0, 1.0]
        else:
            kp = tau / POSITION_ERROR_AT_PEAK
            act.set_to_position(kp=kp, kv=KV_PER_KP * kp)
            act.ctrlrange = list(joint.range)
            act.forcerange = [-tau, tau]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        names.append(dof)
    return names


def strength_rows() -> list[tuple[str, float, float, str]]:
    """(DOF group, strength N·m, CMU humanoid force limit N·m, source) for documentation."""
    return [(k, v[0], v[2], v[1]) for k, v in STRENGTH_TABLE.items()]
