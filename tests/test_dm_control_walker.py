"""The dm_control walker of a generated body: joints, MJCF round trip, poses and sensors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import built
from dm_control import composer, mjcf
from dm_control.locomotion.arenas import floors
from floor_gap import floor_gap

import skel2mjcf
from skel2mjcf.dm_control import SkelWalker, make_environment
from skel2mjcf.dm_control.walker import TOUCH_BODIES
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES
from skel2mjcf.viz.render import RenderUnavailable, check_gl_backend


@pytest.fixture(scope="module")
def model():
    return built("male", "zero", full=True)


def _attached(model=None, folder=None) -> tuple[SkelWalker, mjcf.Physics]:
    """A walker (from a BuiltModel or a model folder) on a floor, compiled (dm_control's
    MJCF round trip)."""
    walker = SkelWalker(built=model) if folder is None else SkelWalker(model_folder=folder)
    arena = floors.Floor()
    walker.create_root_joints(arena.attach(walker))
    return walker, mjcf.Physics.from_mjcf_model(arena.mjcf_model)


def test_observable_joints_are_the_skel_dofs(model) -> None:
    walker = SkelWalker(built=model)
    assert walker.observable_dof_names == DOF_NAMES[3:]
    assert len(walker.observable_joints) == 43
    assert all(j.tag == "joint" and j.type in (None, "hinge") for j in walker.observable_joints)
    assert tuple(a.name for a in walker.actuators) == DOF_NAMES[3:]
    assert tuple(a.joint for a in walker.actuators) == walker.observable_joints
    spec = walker.action_spec
    assert spec.shape == (43,)
    # the action is the fraction of the stronger direction's peak torque: the knee's
    # extension (negative) reaches -1, its flexion 98.8 / 285.6
    knee = DOF_NAMES[3:].index("knee_angle_r")
    np.testing.assert_allclose(
        [spec.minimum[knee], spec.maximum[knee]], [-1.0, 98.8 / 285.6], rtol=1e-5
    )
    assert np.all(spec.minimum < 0) and np.all(spec.maximum > 0)
    np.testing.assert_allclose(np.maximum(-spec.minimum, spec.maximum), 1.0, rtol=1e-6)
    assert tuple(b.name for b in walker.skel_bodies) == JOINT_NAMES
    assert walker.root_body.name == "pelvis"
    assert {b.name for b in walker.end_effectors} == {"hand_r", "hand_l", "calcn_r", "calcn_l"}
    # the coupled slides are physics, not observable joints
    kinematic = walker.kinematic_model
    slide = mujoco.mjtJoint.mjJNT_SLIDE
    slides = [j for j in walker.mocap_joints if kinematic.joint(j.name).type[0] == slide]
    assert len(slides) == 20
    assert not set(slides) & set(walker.observable_joints)


def test_mjcf_round_trip_keeps_constraints_and_ranges(model) -> None:
    reference = model.compile()
    _, physics = _attached(model)
    compiled = physics.model
    assert compiled.neq == reference.neq > 0
    assert compiled.ntendon == reference.ntendon > 0
    assert compiled.nq == reference.nq and compiled.nv == reference.nv
    assert compiled.nskin == reference.nskin
    for name in DOF_NAMES[3:]:
        np.testing.assert_allclose(
            compiled.jnt_range[compiled.name2id(f"walker/{name}", "joint")],
            reference.joint(name).range, rtol=0, atol=1e-12,
        )  # fmt: skip
    np.testing.assert_allclose(compiled.eq_data, reference.eq_data, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.eq_solref, reference.eq_solref, rtol=0, atol=1e-12)


def test_kinematic_pose_matches_the_generated_model(model) -> None:
    """A SKEL pose set through the walker puts every body where plain MuJoCo puts it."""
    walker, physics = _attached(model)
    rng = np.random.default_rng(3)
    poses = rng.uniform(*DOF_RANGES.T) * 0.6
    trans = np.array([0.3, 0.1, -0.2])
    qpos = walker.mapping.qpos_from_skel(poses, trans)[0]
    walker.set_qpos(physics, qpos)
    physics.forward()
    data = mujoco.MjData(walker.kinematic_model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(walker.kinematic_model, data)
    ids = [walker.kinematic_model.body(n).id for n in JOINT_NAMES]
    np.testing.assert_allclose(physics.bind(walker.skel_bodies).xpos, data.xpos[ids], atol=1e-9)
    np.testing.assert_allclose(physics.bind(walker.skel_bodies).xmat, data.xmat[ids], atol=1e-9)


def test_upright_pose_stands_on_the_floor_facing_plus_x(model) -> None:
    walker, physics = _attached(model)
    with physics.reset_context():
        walker.reinitialize_pose(physics, np.random.RandomState(0))
    # on the floor by MuJoCo's own narrow phase: the nearest colliding geom touches the plane
    physics.forward()
    m, d = physics.model.ptr, physics.data.ptr
    plane = next(g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE)
    assert abs(floor_gap(m, d, plane)) < 1e-9
    forward = np.reshape(physics.bind(walker.root_body).xmat, (3, 3))[:, 2]  # SKEL +z
    up = np.reshape(physics.bind(walker.torso).xmat, (3, 3))[:, 1]  # SKEL +y
    np.testing.assert_allclose(forward, [1.0, 0.0, 0.0], atol=1e-9)
    assert up[2] > 0.99
    assert physics.bind(walker.head).xpos[2] > 1.3  # an adult stand-in stands


def test_sensors_and_camera(model) -> None:
    walker, physics = _attached(model)
    sensor = walker.mjcf_model.sensor
    assert len(sensor.velocimeter) == len(sensor.gyro) == len(sensor.accelerometer) == 1
    assert [s.name for s in sensor.touch] == [f"{b}_touch" for b in TOUCH_BODIES]
    assert walker.egocentric_camera.parent.name == "head"
    with physics.reset_context():
        walker.reinitialize_pose(physics, np.random.RandomState(0))
    for _ in range(10):
        physics.step()
    touch = physics.bind(sensor.touch).sensordata
    assert touch[0] + touch[1] > 50.0 and touch[2] + touch[3] > 50.0  # N, both feet loaded
    accel = physics.bind(sensor.accelerometer).sensordata
    # supported by the floor: the specific force points up the pelvis (site z = SKEL +y)
    assert accel[2] > 5.0 and accel[2] > 2.0 * np.linalg.norm(accel[:2])


def test_walker_from_a_model_folder(model, tmp_path) -> None:
    folder = skel2mjcf.write(model, tmp_path / "subject")
    walker, physics = _attached(folder=folder)
    reference = SkelWalker(built=model)
    assert walker.observable_dof_names == reference.observable_dof_names
    assert physics.model.neq == model.compile().neq
    poses = np.random.default_rng(0).uniform(*DOF_RANGES.T) * 0.5
    np.testing.assert_allclose(
        walker.mapping.qpos_from_skel(poses), model.mapping.qpos_from_skel(poses), atol=1e-9
    )


def test_bad_arguments(model) -> None:
    with pytest.raises(ValueError, match="root='free'"):
        SkelWalker(root="fixed")
    with pytest.raises(ValueError, match="at most one"):
        SkelWalker(betas=np.zeros(10), built=model)
    with pytest.raises(ValueError, match=r"model\.json"):
        SkelWalker(model_folder="/nonexistent/folder")


def test_hinge_dynamics_option(model) -> None:
    walker = SkelWalker(built=model, hinge_armature=0.05, hinge_damping=2.0)
    arena = floors.Floor()
    walker.create_root_joints(arena.attach(walker))
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    joints = physics.bind(walker.observable_joints)
    np.testing.assert_allclose(joints.armature, 0.05)
    np.testing.assert_allclose(joints.damping, 2.0)
    assert isinstance(walker, composer.Entity)


def test_egocentric_camera_looks_ahead(model) -> None:
    try:
        check_gl_backend()
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    env = make_environment("corridor", SkelWalker(built=model), random_state=0,
                           egocentric_camera=True)  # fmt: skip
    pixels = env.reset().observation["walker/egocentric_camera"].astype(float)
    assert pixels.shape == (64, 64, 3)
    # blue sky above the horizon and the grey corridor floor below it: the camera looks
    # ahead, not at the inside of the (skin-coloured, red > blue) head
    sky, floor = pixels[:16].mean(axis=(0, 1)), pixels[-8:, 24:40].mean(axis=(0, 1))
    assert sky[2] - sky[0] > 40.0
    assert abs(floor[2] - floor[0]) < 5.0 and floor.mean() < sky.mean()


def test_walker_built_from_betas_and_gender(model) -> None:
    betas = np.zeros(10)
    betas[0] = 2.0
    walker = SkelWalker(betas=betas, gender="female", name="subject")
    assert walker.gender == "female" and walker.mjcf_model.model == "subject"
    np.testing.assert_array_equal(walker.betas, betas)
    default = SkelWalker(built=model)
    own = walker.standing_qpos()[2]
    assert abs(own - default.standing_qpos()[2]) > 0.01  # another body, another pelvis height
