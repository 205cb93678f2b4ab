"""Collision geoms: fits on analytic point sets, kinds, contact bits and exclusions."""

import mujoco
import numpy as np
import pytest
import trimesh

from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.collision import (
    COLLISION_GROUP,
    FLOOR_ONLY,
    FOOT_BOX_JOINTS,
    SELF_COLLIDING,
    CollisionFitWarning,
    fit_capsule,
    fit_collision_geoms,
    fit_foot_box,
)
from skel2mjcf.skel.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS


def _quat_axis(quat, column):
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)[:, column]


def test_capsule_fit_recovers_axis_radius_and_length():
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    mesh = trimesh.creation.capsule(height=0.4, radius=0.05, count=[48, 48])
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
    mesh.apply_translation([0.1, 0.2, 0.3])
    points = mesh.sample(20000, seed=1)
    geom = fit_capsule(points, 2)
    assert geom.type == "capsule" and geom.joint == 2
    assert abs(_quat_axis(geom.quat, 2) @ axis) == pytest.approx(1.0, abs=1e-4)
    assert geom.size[0] == pytest.approx(0.05, rel=0.05)
    assert geom.size[1] == pytest.approx(0.2, rel=0.05)
    np.testing.assert_allclose(geom.pos, [0.1, 0.2, 0.3], atol=2e-3)
    a, b = geom.fromto[:3], geom.fromto[3:]
    np.testing.assert_allclose(0.5 * (a + b), geom.pos, atol=1e-12)
    assert np.linalg.norm(b - a) == pytest.approx(2 * geom.size[1], rel=1e-9)


def test_foot_box_bottom_is_the_sole_and_heading_is_recovered():
    yaw = 0.3
    mesh = trimesh.creation.box(extents=[0.1, 0.06, 0.26])
    rot = trimesh.transformations.rotation_matrix(yaw, [0, 1, 0])
    mesh.apply_transform(rot)
    mesh.apply_translation([-0.1, 0.03 + 0.01, 0.05])
    points = mesh.sample(20000, seed=2)
    geom = fit_foot_box(points, 4)
    assert geom.type == "box"
    up = _quat_axis(geom.quat, 1)
    fwd = _quat_axis(geom.quat, 2)
    np.testing.assert_allclose(up, [0, 1, 0], atol=1e-12)
    assert fwd[2] > 0
    assert abs(fwd @ rot[:3, 2]) == pytest.approx(1.0, abs=1e-3)
    bottom = geom.pos[1] - geom.size[1]
    assert bottom == pytest.approx(points[:, 1].min(), abs=1e-12)
    assert bottom == pytest.approx(0.01, abs=1e-6)
    assert geom.size[0] == pytest.approx(0.05, abs=2e-3)
    assert geom.size[2] == pytest.approx(0.13, abs=2e-3)


def _blob_points():
    rng = np.random.default_rng(3)
    centres = rng.normal(scale=0.5, size=(NUM_JOINTS, 3))
    owner = np.repeat(np.arange(NUM_JOINTS), 60)
    points = centres[owner] + rng.normal(scale=0.03, size=(len(owner), 3))
    return points, owner


def test_kinds():
    points, owner = _blob_points()
    capsules = fit_collision_geoms(points, owner, "capsules")
    assert len(capsules) == NUM_JOINTS
    for g in capsules:
        assert g.type == ("box" if g.joint in FOOT_BOX_JOINTS else "capsule")
    hulls = fit_collision_geoms(points, owner, "hulls")
    assert len(hulls) == NUM_JOINTS
    for g in hulls:
        pts = points[owner == g.joint]
        hull = trimesh.Trimesh(g.vertices, g.faces)
        assert hull.is_watertight and hull.volume > 0
        # every point inside or on the hull: behind every face plane
        rel = pts[:, None, :] - hull.triangles[None, :, 0]
        assert np.all(np.einsum("pfk,fk->pf", rel, hull.face_normals) <= 1e-9)
    few = fit_collision_geoms(points[:5], owner[:5], "capsules")
    assert few == []
    with pytest.raises(ValueError, match="unknown collision kind"):
        fit_collision_geoms(points, owner, "spheres")


@pytest.mark.parametrize("spread", [0.0, 1e-9])  # exactly or nearly flat
def test_flat_body_gets_no_hull_and_a_warning_naming_it(spread):
    points, owner = _blob_points()
    knee = owner == 2
    points = points.copy()
    points[knee, 2] = spread * points[knee, 2]  # the tibia's points in one (near) plane
    with pytest.warns(CollisionFitWarning, match="^tibia_r: no collision hull") as record:
        hulls = fit_collision_geoms(points, owner, "hulls")
    assert [w.category for w in record] == [CollisionFitWarning]  # no numpy warning besides
    assert sorted(g.joint for g in hulls) == [j for j in range(NUM_JOINTS) if j != 2]


@pytest.fixture(scope="module")
def floor_only(random_model):
    return build_from_model(np.zeros(10), model=random_model, skin=False, bones=False).compile()


def test_floor_only_contact_bits(floor_only):
    body_geoms = [g for g in range(floor_only.ngeom) if floor_only.geom_bodyid[g] > 0]
    assert body_geoms
    for g in body_geoms:
        bits = (floor_only.geom_contype[g], floor_only.geom_conaffinity[g])
        assert bits == FLOOR_ONLY
        assert floor_only.geom_group[g] == COLLISION_GROUP
    # two body geoms never match; a default (1, 1) floor matches every body geom
    t, a = FLOOR_ONLY
    assert not (t & a) and (t & 1 or 1 & a)


def test_self_collision_excludes_parents_and_rest_contacts(random_model):
    built = build_from_model(
        np.zeros(10), model=random_model, skin=False, bones=False, self_collision=True
    )
    model = built.compile()
    body_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0]
    assert all(
        (model.geom_contype[g], model.geom_conaffinity[g]) == SELF_COLLIDING for g in body_geoms
    )
    excluded = set()
    for e in range(model.nexclude):
        signature = model.exclude_signature[e]
        b1, b2 = signature >> 16, signature & 0xFFFF
        excluded.add(tuple(sorted((model.body(b1).name, model.body(b2).name))))
    for i in range(1, NUM_JOINTS):
        assert tuple(sorted((JOINT_NAMES[i], JOINT_NAMES[PARENTS[i]]))) in excluded
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0  # nothing touches at the rest pose once excluded
