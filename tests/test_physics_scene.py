"""Options, keyframes and scene: the stand keyframe puts the lowest collision geom on z = 0.

Standing is checked with MuJoCo's own narrow phase (``mj_geomDistance`` to a floor plane),
not with the geometry the project used to place the body."""

import mujoco
import numpy as np
import pytest
from floor_gap import floor_gap

from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.scene import TIMESTEP, scene_xml


@pytest.fixture(scope="module")
def free_model(random_model):
    return build_from_model(np.zeros(10), model=random_model, skin=False, bones=False).compile()


def _gap(built, qpos: np.ndarray) -> float:
    """:func:`floor_gap` of ``built`` at ``qpos`` over an added plane z = 0."""
    spec = built.spec.copy()
    spec.worldbody.add_geom(name="gap_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 1])
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return floor_gap(model, data, model.geom("gap_floor").id)


def test_options(free_model, random_model):
    assert free_model.opt.timestep == TIMESTEP
    # motors only: no velocity-dependent force, semi-implicit Euler is exact and cheaper
    assert free_model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    servo = build_from_model(
        np.zeros(10), model=random_model, skin=False, bones=False, actuators="position"
    )
    assert servo.compile().opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_rest_and_stand_keyframes(random_model):
    built = build_from_model(np.zeros(10), model=random_model, skin=False, bones=False)
    model = built.compile()
    rest, stand = model.key("rest"), model.key("stand")
    np.testing.assert_array_equal(rest.qpos, model.qpos0)
    assert _gap(built, stand.qpos) == pytest.approx(0.0, abs=1e-9)
    assert _gap(built, rest.qpos) != pytest.approx(0.0, abs=1e-3)
    for j in range(model.njnt):  # the stand pose respects every hinge range
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            q = stand.qpos[model.jnt_qposadr[j]]
            lo, hi = model.jnt_range[j]
            assert lo - 1e-12 <= q <= hi + 1e-12, model.joint(j).name


def test_fixed_root_is_moved_to_stand(random_model):
    built = build_from_model(
        np.zeros(10), model=random_model, skin=False, bones=False, root="fixed"
    )
    assert _gap(built, built.compile().key("stand").qpos) == pytest.approx(0.0, abs=1e-9)


def test_scene_includes_body_and_floor(tmp_path, free_model):
    body = mujoco.MjSpec()
    b = body.worldbody.add_body(name="ball", pos=[0, 0, 1])
    b.add_freejoint()
    b.add_geom(size=[0.1, 0, 0])
    (tmp_path / "ball.xml").write_text(body.to_xml())
    (tmp_path / "scene.xml").write_text(scene_xml("ball.xml", "ball"))
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    floor = model.geom("floor")
    assert model.geom_type[floor.id] == mujoco.mjtGeom.mjGEOM_PLANE
    data = mujoco.MjData(model)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert data.qpos[2] == pytest.approx(0.1, abs=2e-3)  # the ball rests on the floor
