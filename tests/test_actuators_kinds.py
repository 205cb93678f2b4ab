"""Actuators: one per hinge DOF, strengths from the cited table, never on slides."""

import mujoco
import numpy as np
import pytest

from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.actuators import (
    POSITION_ERROR_AT_PEAK,
    STRENGTH_TABLE,
    add_actuators,
    dof_strength,
    strength_rows,
)
from skel2mjcf.skel.skeleton import DOF_NAMES


def test_every_dof_has_a_strength_and_a_source():
    for dof in DOF_NAMES:
        assert min(dof_strength(dof)) > 0
    for group, positive, negative, cmu, source in strength_rows():
        assert positive > 0 and negative > 0 and cmu >= 0 and source, group
    # (positive, negative): knee flexion / extension, ankle dorsi- / plantarflexion
    assert dof_strength("knee_angle_r") == dof_strength("knee_angle_l") == (98.8, 285.6)
    assert dof_strength("ankle_angle_l") == (44.3, 127.6)
    assert dof_strength("hip_flexion_r") == (157.3, 175.7)
    assert dof_strength("lumbar_extension") == (449.8, 449.8)  # the mean of the two
    assert dof_strength("elbow_flexion_l") == (101.4, 69.9)
    assert dof_strength("shoulder_l_y") == (47.1, 47.1) == STRENGTH_TABLE["shoulder_y"][:2]
    assert dof_strength("knee_angle_r", 0.5) == pytest.approx((49.4, 142.8))
    assert dof_strength("knee_angle_r", {"knee_angle_r": 10.0}) == (10.0, 10.0)
    assert dof_strength("knee_angle_r", {"knee_angle_r": (5.0, 20.0)}) == (5.0, 20.0)
    with pytest.raises(KeyError):
        dof_strength("tail_wag")
    with pytest.raises(ValueError, match="positive"):
        dof_strength("knee_angle_r", {"knee_angle_r": 0.0})


def test_strong_directions_push_the_body_up():
    """The stance directions (hip and knee extension, plantarflexion) move the SKEL
    coordinates down: in the reference, lowering each straightens the leg or lifts the
    heel, so the strong side of the table is the one that carries the body."""
    from skel2mjcf.skel.forward import SkelReference
    from skel2mjcf.skel.skeleton import JOINT_NAMES
    from skel2mjcf.skel.source import load_model

    reference = SkelReference(load_model(None, "male"))
    betas = np.zeros((1, 10))

    def joint(dof: str, angle: float, body: str) -> np.ndarray:
        poses = np.zeros((1, len(DOF_NAMES)))
        poses[0, DOF_NAMES.index(dof)] = angle
        out = reference.forward(poses, betas, skin=False, skeleton_mesh=False)
        return out.joints[0, JOINT_NAMES.index(body)]

    # SKEL world: y up, the body faces +z; 0.3 rad each way from a bent pose
    knee_bent = joint("knee_angle_r", 0.6, "talus_r") - joint("knee_angle_r", 0.9, "talus_r")
    assert knee_bent[2] > 0.05  # lowering knee_angle (extension) swings the foot forward
    heel = joint("ankle_angle_r", -0.3, "toes_r") - joint("ankle_angle_r", 0.0, "toes_r")
    assert heel[1] < -0.02  # lowering ankle_angle (plantarflexion) points the toes down
    thigh = joint("hip_flexion_r", -0.3, "tibia_r") - joint("hip_flexion_r", 0.0, "tibia_r")
    assert thigh[2] < -0.05  # lowering hip_flexion (extension) swings the knee back
    for dof in ("knee_angle_r", "ankle_angle_r", "hip_flexion_r"):
        positive, negative = dof_strength(dof)
        assert negative > positive, dof


@pytest.fixture(scope="module")
def motor_model(random_model):
    return build_from_model(np.zeros(10), model=random_model, skin=False, bones=False).compile()


def test_motor_one_per_hinge_none_on_slides(motor_model):
    model = motor_model
    hinges = [
        model.joint(j).name for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]  # fmt: skip
    assert model.nu == len(hinges) == 43  # free root: the pelvis DOFs are the free joint
    for a in range(model.nu):
        joint = model.actuator_trnid[a, 0]
        assert model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_HINGE
        name = model.actuator(a).name
        assert model.joint(joint).name == name
        positive, negative = dof_strength(name)
        gear = model.actuator_gear[a, 0]
        assert gear == pytest.approx(max(positive, negative))
        np.testing.assert_allclose(model.actuator_ctrlrange[a] * gear, [-negative, positive])


def test_position_servo_and_none(random_model):
    model = build_from_model(
        np.zeros(10), model=random_model, skin=False, bones=False, actuators="position",
        root="fixed",
    ).compile()  # fmt: skip
    assert model.nu == 46
    for a in range(model.nu):
        name = model.actuator(a).name
        positive, negative = dof_strength(name)
        kp = model.actuator_gainprm[a, 0]
        assert kp == pytest.approx(max(positive, negative) / POSITION_ERROR_AT_PEAK)
        assert model.actuator_biasprm[a, 1] == pytest.approx(-kp)
        np.testing.assert_allclose(model.actuator_forcerange[a], [-negative, positive])
        np.testing.assert_allclose(
            model.actuator_ctrlrange[a], model.jnt_range[model.actuator_trnid[a, 0]]
        )
    none = build_from_model(
        np.zeros(10), model=random_model, skin=False, bones=False, actuators="none"
    )
    assert none.compile().nu == 0


def test_refuses_slides_and_unknown_kind():
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b")
    body.add_joint(name="s", type=mujoco.mjtJoint.mjJNT_SLIDE)
    body.add_geom(size=[0.1, 0, 0])
    with pytest.raises(ValueError, match="not a hinge"):
        add_actuators(spec, ["s"])
    with pytest.raises(KeyError):
        add_actuators(spec, ["missing"])
    with pytest.raises(ValueError, match="unknown actuator kind"):
        add_actuators(spec, ["s"], kind="muscle")
