"""Actuators: one per hinge DOF, strengths from the cited table, never on slides."""

import mujoco
import numpy as np
import pytest

from skel2mjcf.mjcf import build
from skel2mjcf.mjcf.actuators import (
    POSITION_ERROR_AT_PEAK,
    STRENGTH_TABLE,
    add_actuators,
    dof_strength,
    strength_rows,
)
from skel2mjcf.skeleton import DOF_NAMES


def test_every_dof_has_a_strength_and_a_source():
    for dof in DOF_NAMES:
        assert dof_strength(dof) > 0
    for group, value, cmu, source in strength_rows():
        assert value > 0 and cmu >= 0 and source, group
    assert dof_strength("knee_angle_r") == dof_strength("knee_angle_l") == pytest.approx(192.2)
    assert dof_strength("shoulder_l_y") == STRENGTH_TABLE["shoulder_y"][0]
    assert dof_strength("knee_angle_r", 0.5) == pytest.approx(96.1)
    assert dof_strength("knee_angle_r", {"knee_angle_r": 10.0}) == 10.0
    with pytest.raises(KeyError):
        dof_strength("tail_wag")
    with pytest.raises(ValueError, match="positive"):
        dof_strength("knee_angle_r", {"knee_angle_r": 0.0})


@pytest.fixture(scope="module")
def motor_model(random_model):
    return build(np.zeros(10), model=random_model, skin=False, bones=False).compile()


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
        assert model.actuator_gear[a, 0] == pytest.approx(dof_strength(name))
        np.testing.assert_array_equal(model.actuator_ctrlrange[a], [-1, 1])


def test_position_servo_and_none(random_model):
    model = build(
        np.zeros(10), model=random_model, skin=False, bones=False, actuators="position",
        root="fixed",
    ).compile()  # fmt: skip
    assert model.nu == 46
    for a in range(model.nu):
        name = model.actuator(a).name
        tau = dof_strength(name)
        kp = model.actuator_gainprm[a, 0]
        assert kp == pytest.approx(tau / POSITION_ERROR_AT_PEAK)
        assert model.actuator_biasprm[a, 1] == pytest.approx(-kp)
        np.testing.assert_allclose(model.actuator_forcerange[a], [-tau, tau])
        np.testing.assert_allclose(
            model.actuator_ctrlrange[a], model.jnt_range[model.actuator_trnid[a, 0]]
        )
    none = build(np.zeros(10), model=random_model, skin=False, bones=False, actuators="none")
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
