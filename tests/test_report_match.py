"""The match report: MuJoCo poses the model as the numpy reference does, to the targets."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from built_models import BETA_SET, built

from skel2mjcf.checks.match_report import TARGETS, match_report
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.skin import skin_vertices
from skel2mjcf.skel.forward import SkelReference

N_POSES = 20


@pytest.mark.parametrize("gender", ["male", "female"])
@pytest.mark.parametrize("beta_key", list(BETA_SET))
def test_targets_met(gender: str, beta_key: str) -> None:
    report = match_report(built(gender, beta_key), n_poses=N_POSES, seed=1)
    assert report.joint_position_m <= 1e-9
    assert report.joint_orientation_rad <= 1e-8
    assert report.skin_vertex_m <= 1e-6
    assert report.rigid_bone_vertex_m <= 1e-6
    assert report.blended_bone_vertex_m <= 1e-6
    assert report.max_coupling_fit_m <= 2e-5
    assert report.roundtrip_pose_rad <= 1e-9 and report.roundtrip_trans_m <= 1e-9
    assert report.display_skin_m <= 1e-6  # README: 3.8e-7 m worst (100 poses), target 1e-5
    assert report.passed


@pytest.mark.parametrize("gender", ["male", "female"])
def test_fixed_root_lifted_by_keyframes(gender: str) -> None:
    """Full build (collision, actuators, keyframes) with a pinned pelvis moved to stand."""
    b = built(gender, "+2e0", "fixed", full=True)
    assert np.abs(b.mapping.fixed_trans).max() > 1e-3  # the stand keyframe lifted the root
    report = match_report(b, n_poses=N_POSES)
    assert report.passed, report.format_table()


def test_rest_skin_is_the_shaped_template() -> None:
    """At qpos0 MuJoCo's skin is Rx90·v_shaped (the bind frame is the rest pose)."""
    b = built("female", "-2e1")
    model = b.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    option = mujoco.MjvOption()
    scene = mujoco.MjvScene(model, maxgeom=100)
    verts = skin_vertices(model, data, scene, option)[0]
    v_shaped = SkelReference(b.skel_model).shaped_vertices(b.betas)[0]
    np.testing.assert_allclose(verts, v_shaped @ SKEL_TO_MUJOCO.T, atol=1e-6)


def test_report_output() -> None:
    report = match_report(built("male", "zero"), n_poses=5)
    data = report.to_dict()
    json.dumps(data)
    assert data["passed"] and data["n_poses"] == 5
    assert set(TARGETS) <= set(data["targets"])
    assert len(data["coupling_fit_m"]) == 20
    table = report.format_table()
    for label in ("joint position", "joint orientation (deg)", "skin vertex", "bone vertex",
                  "corrective display skin"):  # fmt: skip
        assert label in table
    # the stand-in's correctives move its skin away from plain LBS; the display skin keeps up
    assert not report.posedirs_zero and report.corrective_skin_m > 1e-3
    assert report.display_skin_m < TARGETS["display_skin_m"]
    with pytest.raises(ValueError, match="n_poses"):
        match_report(built("male", "zero"), n_poses=0)


@pytest.mark.parametrize("gender", ["male", "female"])
def test_correctives_move_the_skin_as_the_readme_says(gender: str) -> None:
    """README: plain MuJoCo skinning misses the stand-in's correctives by up to 7.5 cm over
    the report's 100 poses (0.074 m male, 0.075 m female)."""
    report = match_report(built(gender, "zero"), n_poses=100)
    assert report.corrective_skin_m == pytest.approx(0.0745, abs=0.0015)
    assert report.display_skin_m <= 1e-6


def test_report_detects_a_wrong_model() -> None:
    """A perturbed hinge axis must show up as joint errors far above the targets."""
    b = built("male", "random")
    wrong = b.spec.copy()
    wrong.joint("knee_angle_r").axis = np.asarray(wrong.joint("knee_angle_r").axis) + [0, 1e-3, 0]
    broken = type(b)(wrong, b.mapping, b.skel_model, b.betas, b.options, b.couplings, b.bone_split)
    report = match_report(broken, n_poses=5)
    assert report.joint_position_m > 1e-6 and not report.passed
