"""The falling-body check: coupled slides stay on their exact values; broken models fail it."""

import copy

import mujoco
import numpy as np
import pytest

from skel2mjcf.checks.physics import DRIFT_TARGET, falling_drift_check
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.collision import FOOT_BOX_JOINTS
from skel2mjcf.mjcf.scene import geom_lowest_z
from skel2mjcf.skel.skeleton import JOINT_NAMES


@pytest.fixture(scope="module")
def synthetic_built(synthetic_male):
    return build_from_model(np.zeros(10), model=synthetic_male)


def test_synthetic_body_falls_without_drift(synthetic_built):
    check = falling_drift_check(synthetic_built, seconds=5.0)
    assert check.steps == 2500
    assert not check.nan and check.warnings == {}
    assert check.max_drift_m < DRIFT_TARGET, check.format_line()
    assert check.final_root_height_m < 0.5  # it did fall down
    assert check.passed and check.to_dict()["passed"]


def test_a_wrong_coupling_is_caught(synthetic_built):
    broken = copy.copy(synthetic_built)
    broken.spec = synthetic_built.spec.copy()
    eq = broken.spec.equality("thorax_offset_y_bending_coupling")
    eq.data[2] *= 3.0  # the quartic's x² term no longer matches the exact offset
    check = falling_drift_check(broken, seconds=1.0)
    assert check.max_drift_m > DRIFT_TARGET
    assert check.worst_slide == "thorax_offset_y_bending"
    assert not check.passed


def test_stand_keyframe_puts_all_four_foot_boxes_on_the_floor(synthetic_built):
    model = synthetic_built.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = model.key("stand").qpos
    mujoco.mj_kinematics(model, data)
    for j in FOOT_BOX_JOINTS:
        g = model.geom(f"{JOINT_NAMES[j]}_collision").id
        assert geom_lowest_z(model, data, g) == pytest.approx(0.0, abs=1e-6)
    for g in range(model.ngeom):
        if model.geom_contype[g] or model.geom_conaffinity[g]:
            assert geom_lowest_z(model, data, g) > -1e-6, model.geom(g).name
