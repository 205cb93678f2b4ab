"""A skin added by ``add_lbs_skin`` moves, in MuJoCo, as linear blend skinning computed by
hand from MuJoCo's body poses: ``Σ_i w_i · X_i · X_i(bind)⁻¹ · v``."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO, add_kinematic_tree
from skel2mjcf.mjcf.skin import WEIGHT_EPS, add_lbs_skin, skin_vertices
from skel2mjcf.skel.skeleton import JOINT_NAMES, NUM_DOFS, NUM_JOINTS

NUM_VERTS = 80


def _spec(rng: np.random.Generator) -> tuple[mujoco.MjSpec, np.ndarray]:
    joints = rng.normal(scale=0.2, size=(NUM_JOINTS, 3))
    axes = Rotation.random(NUM_DOFS, random_state=4).apply([0.0, 0.0, 1.0])
    spec = mujoco.MjSpec()
    tree = add_kinematic_tree(spec, joints, axes, root="fixed")
    for body in tree.bodies + list(tree.offset_bodies.values()):
        body.mass, body.ipos, body.inertia = 1.0, [0.0, 0.0, 0.0], [0.01] * 3
    return spec, joints


def _weights(rng: np.random.Generator) -> np.ndarray:
    """Three random bones per vertex among bones 0-19 (20-23 stay unused)."""
    weights = np.zeros((NUM_VERTS, NUM_JOINTS))
    for v in range(NUM_VERTS):
        weights[v, rng.choice(20, size=3, replace=False)] = rng.uniform(0.1, 1.0, size=3)
    return weights / weights.sum(axis=1, keepdims=True)


def test_mujoco_skin_is_blend_skinning_by_hand() -> None:
    rng = np.random.default_rng(3)
    spec, joints = _spec(rng)
    verts = rng.normal(scale=0.3, size=(NUM_VERTS, 3))
    faces = rng.integers(0, NUM_VERTS, size=(50, 3))
    weights = _weights(rng)
    skin = add_lbs_skin(spec, "lbs", verts, faces, weights, joints, group=2, rgba=(1, 0, 0, 1))
    assert list(skin.rgba) == [1, 0, 0, 1]
    # a second skin (default group, no inflation) of the same vertices, a third inflated one
    add_lbs_skin(spec, "second", verts, faces, weights, joints)
    add_lbs_skin(spec, "inflated", verts, faces, weights, joints, inflate=0.002)
    model = spec.compile()
    assert [model.skin(n).id for n in ("lbs", "second", "inflated")] == [0, 1, 2]
    assert list(model.skin_group) == [2, 0, 0] and model.skin_bonenum[0] == 20
    np.testing.assert_allclose(model.skin_inflate, [0.0, 0.0, 0.002], rtol=1e-6)
    data = mujoco.MjData(model)
    data.qpos[:] = rng.uniform(-0.8, 0.8, size=model.nq)
    mujoco.mj_kinematics(model, data)
    option = mujoco.MjvOption()
    option.skingroup[:] = 1
    posed, second, _ = skin_vertices(model, data, mujoco.MjvScene(model, maxgeom=100), option)
    # bind pose: body i at SKEL_TO_MUJOCO·J_i with rotation SKEL_TO_MUJOCO (the rest frame)
    bind = verts @ SKEL_TO_MUJOCO.T
    expected = np.zeros_like(bind)
    for i, name in enumerate(JOINT_NAMES):
        body = model.body(name).id
        rot = data.xmat[body].reshape(3, 3) @ SKEL_TO_MUJOCO.T
        moved = (bind - SKEL_TO_MUJOCO @ joints[i]) @ rot.T + data.xpos[body]
        expected += weights[:, i : i + 1] * moved
    assert np.abs(expected - bind).max() > 0.05  # the pose moves the skin
    np.testing.assert_allclose(posed, expected, atol=2e-6)  # MuJoCo's skin is float32
    np.testing.assert_allclose(second, expected, atol=2e-6)


def test_bad_weights_are_refused() -> None:
    rng = np.random.default_rng(4)
    spec, joints = _spec(rng)
    verts, faces = rng.normal(size=(NUM_VERTS, 3)), np.zeros((1, 3), dtype=int)
    weights = _weights(rng)
    with pytest.raises(ValueError, match=r"skin 'a': weights \(80, 23\) for 80 vertices"):
        add_lbs_skin(spec, "a", verts, faces, weights[:, :23], joints)
    weights[5] = 0.0
    with pytest.raises(ValueError, match="skin 'b': some vertices have no positive weight"):
        add_lbs_skin(spec, "b", verts, faces, weights, joints)


def test_weights_at_the_threshold_are_dropped() -> None:
    """Weights at or below ``WEIGHT_EPS`` bind nothing: a vertex whose weights sum to exactly
    ``WEIGHT_EPS`` is refused, and a weight of exactly ``WEIGHT_EPS`` makes no bone and no
    bone-vertex pair. Faces given as whole-number floats are stored as the same indices."""
    rng = np.random.default_rng(5)
    spec, joints = _spec(rng)
    verts = rng.normal(size=(NUM_VERTS, 3))
    faces = rng.integers(0, NUM_VERTS, size=(30, 3))
    weights = _weights(rng)
    unbound = weights.copy()
    unbound[7] = 0.0
    unbound[7, 0] = WEIGHT_EPS
    with pytest.raises(ValueError, match="some vertices have no positive weight"):
        add_lbs_skin(spec, "unbound", verts, faces, unbound, joints)
    (used,) = np.flatnonzero(weights[0] > 0.0)[:1]
    pairs = int(np.count_nonzero(weights))  # every positive weight here is ≫ WEIGHT_EPS
    weights[0, 22] = WEIGHT_EPS  # bone 22 is otherwise unused
    weights[1:, used] = np.where(weights[1:, used] > 0.0, weights[1:, used], WEIGHT_EPS)
    add_lbs_skin(spec, "skin", verts, faces.astype(float), weights, joints)
    model = spec.compile()
    assert model.skin_bonenum[0] == 20  # bones 0-19 only
    assert int(model.skin_bonevertnum.sum()) == pairs
    np.testing.assert_array_equal(model.skin_face.reshape(-1, 3), faces)


def test_posed_vertices_are_a_copy() -> None:
    """The vertices returned for one pose stay as they were when the scene is updated again
    (MuJoCo reuses the scene's buffer)."""
    rng = np.random.default_rng(6)
    spec, joints = _spec(rng)
    verts = rng.normal(scale=0.3, size=(NUM_VERTS, 3))
    add_lbs_skin(spec, "s", verts, np.zeros((1, 3), dtype=int), _weights(rng), joints)
    model = spec.compile()
    data = mujoco.MjData(model)
    scene, option = mujoco.MjvScene(model, maxgeom=10), mujoco.MjvOption()
    mujoco.mj_kinematics(model, data)
    (rest,) = skin_vertices(model, data, scene, option)
    # at qpos0 every body is at its bind pose: the skin is its bind-frame vertices
    np.testing.assert_allclose(rest, verts @ SKEL_TO_MUJOCO.T, atol=2e-6)
    data.qpos[:] = 0.5
    mujoco.mj_kinematics(model, data)
    (posed,) = skin_vertices(model, data, scene, option)
    assert np.abs(posed - rest).max() > 0.05
    np.testing.assert_allclose(rest, verts @ SKEL_TO_MUJOCO.T, atol=2e-6)
