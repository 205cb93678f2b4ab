"""The stand-in's skin: a closed, oriented, non self-intersecting genus-0 body in T pose."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.synthetic import meshcheck
from skel2mjcf.synthetic.landmarks import NAMED_VERTICES


def test_topology(synthetic_model):
    faces = synthetic_model.skin_template_f
    verts = synthetic_model.skin_template_v
    assert verts.shape == (6890, 3) and faces.shape == (13776, 3)
    assert meshcheck.euler_characteristic(faces) == 2  # closed genus 0
    assert meshcheck.is_closed_and_oriented(faces)
    assert meshcheck.signed_volume(verts, faces) > 0.0  # normals point outward


def test_no_self_intersection_at_rest(synthetic_model):
    verts, faces = synthetic_model.skin_template_v, synthetic_model.skin_template_f
    assert len(meshcheck.self_intersecting_pairs(verts, faces)) == 0


def test_no_self_intersection_for_random_betas(synthetic_model):
    reference = SkelReference(synthetic_model)
    betas = np.random.default_rng(11).uniform(-2.0, 2.0, size=(2, 10))
    for beta, verts in zip(betas, reference.shaped_vertices(betas), strict=True):
        pairs = meshcheck.self_intersecting_pairs(verts, synthetic_model.skin_template_f)
        assert len(pairs) == 0, f"skin self-intersects at beta={beta.round(2)}"
        assert meshcheck.signed_volume(verts, synthetic_model.skin_template_f) > 0.03


def test_self_intersection_check_finds_a_crossing():
    """The checker itself: two crossing triangles are found, two apart ones are not."""
    verts = np.array(
        [
            [0, 0, 0],
            [1, 0, 0],
            [0, 1, 0],
            [0.2, 0.2, -1],
            [0.2, 0.2, 1],
            [0.3, 0.3, 1],
            [5, 5, 5],
            [6, 5, 5],
            [5, 6, 5],
        ],
        dtype=float,
    )
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert meshcheck.self_intersecting_pairs(verts, faces).tolist() == [[0, 1]]


def test_t_pose_frame(synthetic_model):
    """Y up, facing +Z, arms along ±X, the pelvis near the origin, feet near y = -1."""
    verts = synthetic_model.skin_template_v
    joints = synthetic_model.J_regressor_osim @ verts
    assert np.linalg.norm(joints[0]) < 0.02
    assert -1.05 < verts[:, 1].min() < -0.85
    span = np.ptp(verts[:, 0])
    assert span > 0.95 * np.ptp(verts[:, 1])  # arms straight out sideways
    assert joints[18, 0] < -0.6 and joints[23, 0] > 0.6  # right hand at -X, left at +X
    assert abs(joints[18, 1] - joints[15, 1]) < 0.03  # arms horizontal
    assert joints[5, 2] > joints[3, 2] + 0.08  # toes point forward (+Z)
    assert verts[410, 2] > verts[384, 2] + 0.15  # face in front of the back of the head


def test_arms_and_legs_are_separate(synthetic_model):
    """An armpit gap and a crotch gap: no skin between the limbs and the trunk there."""
    verts, faces = synthetic_model.skin_template_v, synthetic_model.skin_template_f
    joints = synthetic_model.J_regressor_osim @ verts
    crotch = np.array([[0.0, joints[1, 1] - 0.20, 0.0]])
    armpit = np.array([[joints[15, 0] - 0.12, joints[15, 1] - 0.10, joints[15, 2]]])
    assert not meshcheck.inside_mask(verts, faces, crotch)[0]
    assert not meshcheck.inside_mask(verts, faces, armpit)[0]
    assert meshcheck.inside_mask(verts, faces, joints[[0, 1, 12, 15]]).all()


def test_named_vertices_sit_at_their_places(synthetic_model):
    v = synthetic_model.skin_template_v
    head = v[[410, 384, 414, 196, 3708]]
    assert set(NAMED_VERTICES) == {
        410,
        384,
        414,
        196,
        3708,
        6179,
        6137,
        5670,
        5906,
        3027,
        3495,
        3506,
    }
    assert v[414, 1] == pytest.approx(v[:, 1].max())  # top of the head
    assert abs(v[410, 0]) < 0.02 and abs(v[384, 0]) < 0.02  # midline
    assert 0.15 < v[410, 2] - v[384, 2] < 0.23  # head depth
    assert 0.08 < v[414, 1] - v[384, 1] < 0.15
    assert 0.12 < v[196, 0] - v[3708, 0] < 0.18  # head width, 196 on the left (+X)
    assert np.all(head[:, 1] > v[3506, 1])
    # right hand (-X): wrist, fingertips; the little finger lower and behind the middle one
    assert v[5906, 0] == pytest.approx(v[:, 0].min(), abs=0.01)
    assert 0.15 < v[5670, 0] - v[5906, 0] < 0.22  # hand length
    assert v[6137, 1] - v[6179, 1] > 0.006
    assert v[6179, 2] < v[6137, 2] - 0.01
    assert np.linalg.norm(v[6179] - v[6137]) < 0.06
    # trunk: upper back behind, chest and sternum in front
    assert v[3495, 2] - v[3027, 2] > 0.15 and v[3506, 2] - v[3027, 2] > 0.15
    assert abs(v[3506, 0]) < 0.02 and abs(v[3027, 0]) < 0.02


def test_inside_check_itself():
    """A unit cube: its centre is inside, points beside it are not."""
    import trimesh

    box = trimesh.creation.box()
    points = np.array([[0.1, 0.05, 0.2], [2.0, 0.0, 0.0], [0.1, 3.0, 0.1], [0.0, -2.0, 0.0]])
    assert meshcheck.inside_mask(box.vertices, box.faces, points).tolist() == [
        True,
        False,
        False,
        False,
    ]
