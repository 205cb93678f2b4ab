"""SKEL (q, trans) <-> MuJoCo qpos: round trips, axis-norm scaling, input errors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import built
from scipy.spatial.transform import Rotation

from skel2mjcf.checks.match_report import random_poses
from skel2mjcf.mjcf.couplings import CoupledSlide
from skel2mjcf.mjcf.kinematic_tree import OFFSET_JOINTS, SKEL_TO_MUJOCO, add_kinematic_tree
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.skel.forward import axis_angle_rotation
from skel2mjcf.skel.skeleton import DOF_JOINT, JOINT_NAMES, NUM_DOFS
from skel2mjcf.validation import InputError


@pytest.mark.parametrize("root", ["free", "fixed"])
@pytest.mark.parametrize("gender", ["male", "female"])
def test_round_trip(root: str, gender: str) -> None:
    mapping = built(gender, "random", root).mapping
    poses, trans = random_poses(200, seed=2)
    qpos = mapping.qpos_from_skel(poses, trans)
    assert qpos.shape == (200, mapping.nq)
    back, back_trans = mapping.skel_from_qpos(qpos)
    np.testing.assert_allclose(back, poses, atol=1e-12, rtol=0)
    expected_trans = trans if root == "free" else np.tile(mapping.fixed_trans, (200, 1))
    np.testing.assert_allclose(back_trans, expected_trans, atol=1e-12, rtol=0)
    np.testing.assert_allclose(mapping.qpos_from_skel(back, back_trans), qpos, atol=1e-12)


def test_free_root_pose() -> None:
    """Free joint = (Rx90·(J_0 + trans), Rx90·R_pelvis), R_pelvis = R(a2,q2)R(a1,q1)R(a0,q0)."""
    mapping = built("male", "+2e1").mapping
    poses, trans = random_poses(4, seed=9)
    qpos = mapping.qpos_from_skel(poses, trans)
    rot = np.eye(3)
    for dof in range(3):
        rot = axis_angle_rotation(mapping.dof_axes[dof], poses[:, dof]) @ rot
    quat = Rotation.from_matrix(SKEL_TO_MUJOCO @ rot).as_quat()[:, [3, 0, 1, 2]]
    same = np.minimum(np.abs(qpos[:, 3:7] - quat).max(1), np.abs(qpos[:, 3:7] + quat).max(1))
    assert same.max() < 1e-12
    np.testing.assert_allclose(qpos[:, :3], (mapping.root_joint + trans) @ SKEL_TO_MUJOCO.T)


def _tree(
    joints: np.ndarray,
    axes: np.ndarray,
    root: str,
    *,
    lift: np.ndarray | None = None,
    slides: tuple[CoupledSlide, ...] = (),
) -> mujoco.MjModel:
    """A bare kinematic tree (unit masses) at rest joints ``joints`` with DOF axes ``axes``,
    the pelvis body moved by ``lift`` (MuJoCo world, m), and a slide joint on the offset
    body of each of ``slides``."""
    spec = mujoco.MjSpec()
    tree = add_kinematic_tree(spec, joints, axes, root=root)
    if lift is not None:
        tree.bodies[0].pos = np.asarray(tree.bodies[0].pos) + lift
    for slide in slides:
        tree.offset_bodies[slide.joint].add_joint(
            name=slide.name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=slide.axis
        )
    for body in tree.bodies + list(tree.offset_bodies.values()):
        body.mass, body.ipos, body.inertia = 1.0, [0.0, 0.0, 0.0], [0.01] * 3
    return spec.compile()


def _assert_one_dof_joints(
    model: mujoco.MjModel, data: mujoco.MjData, axes: np.ndarray, pose: np.ndarray
) -> None:
    """After ``mj_kinematics``, each one-DOF joint turns by ``R(a, q)`` in its parent: the
    body world rotations are Rx90·G, so parentᵀ·child is the SKEL local rotation."""
    for j in (2, 3, 16, 17):
        (dof,) = np.flatnonzero(DOF_JOINT == j)
        body = model.body(JOINT_NAMES[j])
        parent = data.xmat[int(body.parentid[0])].reshape(3, 3)
        local = parent.T @ data.xmat[body.id].reshape(3, 3)
        np.testing.assert_allclose(local, axis_angle_rotation(axes[dof], pose[dof]), atol=1e-12)


@pytest.mark.parametrize(("skew", "refused"), [(0.0, False), (1e-4, False), (0.05, True)])
def test_pelvis_axes_far_from_orthonormal_are_refused(skew: float, refused: bool) -> None:
    """A free root needs the pelvis axes' directions orthonormal (their lengths may differ):
    within the tolerance 1e-3 they are accepted, a 3° skew is refused."""
    axes = Rotation.random(NUM_DOFS, random_state=6).apply([0.0, 0.0, 1.0])
    axes[:3] = Rotation.random(random_state=2).as_matrix() * [[1.4], [0.7], [1.1]]
    axes[1] += skew * axes[0] / 1.4
    joints = np.random.default_rng(5).normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    model = _tree(joints, axes, "free")
    if refused:
        with pytest.raises(
            ValueError,
            match=r"^the pelvis DOF axes are far from orthonormal: no Euler decomposition$",
        ):
            PoseMapping.from_model(model, "free", axes, joints[0], [])
    else:
        mapping = PoseMapping.from_model(model, "free", axes, joints[0], [])
        assert mapping.free_adr == 0 and np.all(mapping.hinge_adr[:3] == -1)


def test_non_unit_axes_scale_the_hinge_angle() -> None:
    """SKEL rotates by q·|a| about a/|a|: with axes of norm ≠ 1 the mapping and ranges scale."""
    rng = np.random.default_rng(4)
    axes = Rotation.random(NUM_DOFS, random_state=4).apply([0.0, 0.0, 1.0])
    axes *= rng.uniform(0.5, 1.5, size=(NUM_DOFS, 1))
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    model = _tree(joints, axes, "fixed")
    mapping = PoseMapping.from_model(model, "fixed", axes, joints[0], [])
    poses = rng.uniform(-1.0, 1.0, size=(3, NUM_DOFS))
    data = mujoco.MjData(model)
    for pose, qpos in zip(poses, mapping.qpos_from_skel(poses), strict=True):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        _assert_one_dof_joints(model, data, axes, pose)
    back, back_trans = mapping.skel_from_qpos(mapping.qpos_from_skel(poses, np.ones((3, 3))))
    np.testing.assert_allclose(back, poses, atol=1e-12)
    # a fixed root pins the pelvis at its rest place: trans is ignored, and read back as 0
    np.testing.assert_allclose(back_trans, 0.0, atol=1e-12)
    assert mapping.fixed_trans.shape == (3,)


@pytest.mark.parametrize("root", ["fixed", "free"])
def test_input_errors(root: str) -> None:
    rng = np.random.default_rng(8)
    axes = np.tile(np.eye(3), (16, 1))[:NUM_DOFS]
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    mapping = PoseMapping.from_model(_tree(joints, axes, root), root, axes, joints[0], [])
    for bad, message in (
        (np.zeros((2, 45)), r"poses must have shape \(B, 46\)"),
        (np.full((1, 46), np.nan), "poses contains NaN"),
    ):
        with pytest.raises(InputError, match=message):
            mapping.qpos_from_skel(bad)
    for bad, message in (
        (np.zeros((3, 3)), "trans has 3 rows but poses have 2"),
        (np.zeros((2, 4)), r"trans must have shape \(B, 3\)"),
        (np.full((2, 3), np.inf), "trans contains NaN"),
    ):
        with pytest.raises(InputError, match=message):
            mapping.qpos_from_skel(np.zeros((2, 46)), bad)
    with pytest.raises(InputError, match=rf"qpos must have shape \(B, {mapping.nq}\)"):
        mapping.skel_from_qpos(np.zeros((1, mapping.nq + 1)))


@pytest.mark.parametrize("skew", [0.0, 1e-7, 1e-4])
def test_pelvis_angles_for_nearly_orthonormal_axes(skew: float) -> None:
    """The inverse recovers the pelvis angles exactly also when the pelvis axes are neither
    unit nor exactly orthogonal (as in a float32 model file), up to the gimbal limit."""
    rng = np.random.default_rng(0)
    axes = np.tile([1.0, 0.0, 0.0], (NUM_DOFS, 1))
    frame = Rotation.random(random_state=1).as_matrix()
    axes[:3] = frame.T[[2, 0, 1]] + rng.normal(scale=skew, size=(3, 3))
    axes[:3] *= [[1.0], [1.0 + 1e-6], [0.999]]
    mapping = PoseMapping(
        nq=7, root="free", hinge_adr=np.full(NUM_DOFS, -1),
        hinge_scale=np.linalg.norm(axes, axis=1), dof_axes=axes, root_joint=rng.normal(size=3),
        free_adr=0, slides=(), slide_adr=np.zeros(0, dtype=int), fixed_trans=np.zeros(3),
    )  # fmt: skip
    poses = np.zeros((300, NUM_DOFS))
    poses[:, :3] = rng.uniform(-1.0, 1.0, size=(300, 3)) * 0.999 * np.pi / 2
    trans = rng.normal(size=(300, 3))
    qpos = mapping.qpos_from_skel(poses, trans)
    back, back_trans = mapping.skel_from_qpos(qpos)
    np.testing.assert_allclose(back[:, :3], poses[:, :3], atol=1e-11, rtol=0)
    np.testing.assert_allclose(back_trans, trans, atol=1e-12, rtol=0)
    # the free joint holds the pelvis centre J_0 + trans, turned into MuJoCo's Z-up world
    np.testing.assert_allclose(qpos[:, :3], (mapping.root_joint + trans) @ SKEL_TO_MUJOCO.T)
    np.testing.assert_allclose(np.linalg.norm(qpos[:, 3:7], axis=1), 1.0, atol=1e-12)


def _orthonormal_pelvis_axes(seed: int) -> np.ndarray:
    """Random DOF axes of norms 0.5-1.5, the pelvis axes orthogonal (norms 1.4, 0.7, 1.1)."""
    rng = np.random.default_rng(seed)
    axes = Rotation.random(NUM_DOFS, random_state=seed).apply([0.0, 0.0, 1.0])
    axes *= rng.uniform(0.5, 1.5, size=(NUM_DOFS, 1))
    axes[:3] = Rotation.random(random_state=seed + 1).as_matrix() * [[1.4], [0.7], [1.1]]
    return axes


def test_free_root_poses_every_body() -> None:
    """With a free root, MuJoCo's kinematics of ``qpos_from_skel`` put the pelvis at
    ``Rx90·(J_0 + trans)`` turned by ``Rx90·R(a2,q2)R(a1,q1)R(a0,q0)``, and every one-DOF
    joint at ``R(a, q)`` in its parent; the inverse gives back poses and trans."""
    rng = np.random.default_rng(11)
    axes = _orthonormal_pelvis_axes(11)
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    model = _tree(joints, axes, "free")
    mapping = PoseMapping.from_model(model, "free", axes, joints[0], [])
    np.testing.assert_array_equal(mapping.fixed_trans, np.zeros(3))
    poses = rng.uniform(-1.0, 1.0, size=(3, NUM_DOFS))
    trans = rng.normal(size=(3, 3))
    data = mujoco.MjData(model)
    pelvis = model.body(JOINT_NAMES[0]).id
    for pose, shift, qpos in zip(poses, trans, mapping.qpos_from_skel(poses, trans), strict=True):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[pelvis], SKEL_TO_MUJOCO @ (joints[0] + shift))
        rot = np.eye(3)
        for dof in range(3):
            rot = axis_angle_rotation(axes[dof], pose[dof]) @ rot
        world = data.xmat[pelvis].reshape(3, 3)
        np.testing.assert_allclose(world, SKEL_TO_MUJOCO @ rot, atol=1e-12)
        _assert_one_dof_joints(model, data, axes, pose)
    back, back_trans = mapping.skel_from_qpos(mapping.qpos_from_skel(poses, trans))
    np.testing.assert_allclose(back, poses, atol=1e-12)
    np.testing.assert_allclose(back_trans, trans, atol=1e-12)
    # no trans: the pelvis centre stays at its rest place
    np.testing.assert_allclose(
        mapping.qpos_from_skel(poses)[:, :3], np.tile(SKEL_TO_MUJOCO @ joints[0], (3, 1))
    )


def test_lifted_fixed_root_is_read_as_trans() -> None:
    """A fixed root pinned away from its rest place (here lifted by 0.3 m along MuJoCo's z,
    SKEL's y) reads back as that ``trans`` for every frame."""
    rng = np.random.default_rng(12)
    axes = _orthonormal_pelvis_axes(12)
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    model = _tree(joints, axes, "fixed", lift=np.array([0.0, 0.0, 0.3]))
    mapping = PoseMapping.from_model(model, "fixed", axes, joints[0], [])
    np.testing.assert_allclose(mapping.fixed_trans, [0.0, 0.3, 0.0], atol=1e-15)
    poses = rng.uniform(-1.0, 1.0, size=(4, NUM_DOFS))
    back, back_trans = mapping.skel_from_qpos(mapping.qpos_from_skel(poses))
    np.testing.assert_allclose(back, poses, atol=1e-12)
    np.testing.assert_allclose(back_trans, np.tile([0.0, 0.3, 0.0], (4, 1)), atol=1e-15)


def test_coupled_slides_take_their_exact_values() -> None:
    """Each coupled slide gets ``offset(Σ c·q)``: in MuJoCo's kinematics its offset body
    sits that far from its rest place in the parent, along the slide axis."""
    rng = np.random.default_rng(13)
    axes = _orthonormal_pelvis_axes(13)
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    first, second = OFFSET_JOINTS[:2]
    slides = (
        CoupledSlide("slide_a", first, np.array([0.0, 1.0, 0.0]), ((4, 1.0), (7, -0.5)),
                     lambda s: 0.1 * np.sin(s)),
        CoupledSlide("slide_b", second, np.array([0.6, 0.0, 0.8]), ((9, 2.0),),
                     lambda s: 0.05 * s**2),
    )  # fmt: skip
    model = _tree(joints, axes, "free", slides=slides)
    mapping = PoseMapping.from_model(model, "free", axes, joints[0], list(slides))
    poses = rng.uniform(-1.0, 1.0, size=(3, NUM_DOFS))
    values = np.stack(
        [0.1 * np.sin(poses[:, 4] - 0.5 * poses[:, 7]), 0.05 * (2.0 * poses[:, 9]) ** 2], axis=1
    )
    data = mujoco.MjData(model)
    for qpos, value in zip(mapping.qpos_from_skel(poses), values, strict=True):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        for slide, v in zip(slides, value, strict=True):
            body = model.body(JOINT_NAMES[slide.joint]).parentid[0]  # the offset body
            parent = model.body_parentid[body]
            rest = data.xpos[parent] + data.xmat[parent].reshape(3, 3) @ model.body_pos[body]
            shift = data.xmat[body].reshape(3, 3) @ slide.axis * v
            np.testing.assert_allclose(data.xpos[body] - rest, shift, atol=1e-12)
    back, _ = mapping.skel_from_qpos(mapping.qpos_from_skel(poses))
    np.testing.assert_allclose(back, poses, atol=1e-12)
