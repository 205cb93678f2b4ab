"""The numpy SKEL reference: identities, geometry of single DOFs, batching and input checks.

Agreement of every output with a second implementation is in ``test_reference_by_hand.py``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.forward import (
    SkelReference,
    axis_angle_rotation,
    pelvis_angles,
    pelvis_rotation,
    scapula_offset,
    spine_offset,
)
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_JOINT, DOF_RANGES
from skel2mjcf.validation import InputError


def random_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    return rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(count, 46))


# ------------------------------------------------------------------------------ identities
def test_rest_pose_identities(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    beta = np.random.default_rng(2).normal(size=10)
    out = ref.forward(np.zeros(46), beta)
    np.testing.assert_allclose(out.skin_verts[0], ref.shaped_vertices(beta)[0], atol=1e-12)
    np.testing.assert_allclose(out.joints[0], ref.rest_joints(beta)[0], atol=1e-12)
    np.testing.assert_allclose(out.skel_verts[0], ref.aligned_skeleton(beta)[0], atol=1e-12)
    np.testing.assert_allclose(
        out.local_rotations[0], np.broadcast_to(np.eye(3), (24, 3, 3)), atol=1e-14
    )
    np.testing.assert_allclose(out.joints_ori[0], ref.bone_orientations(beta)[0], atol=1e-12)


def test_rotations_are_orthonormal(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    rng = np.random.default_rng(3)
    out = ref.forward(random_poses(rng, 8), rng.normal(size=10), skin=False, skeleton_mesh=False)
    for rot in (out.local_rotations, out.joints_ori, out.joint_transforms[..., :3, :3]):
        np.testing.assert_allclose(
            rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)


@pytest.mark.parametrize("dof", [6, 7, 13, 32, 33])  # knees, an ankle, elbow, pronation
def test_single_hinge_moves_child_on_circle(random_model: SkelModel, dof: int) -> None:
    """One hinge DOF swings the child joint on a circle about the DOF axis through the joint."""
    ref = SkelReference(random_model)
    beta = np.zeros(10)
    joint = int(DOF_JOINT[dof])
    child = int(random_model.children[joint])
    axis = ref.dof_axes(beta)[0, dof]
    axis_unit = axis / np.linalg.norm(axis)
    rest = ref.rest_joints(beta)[0]
    centre, start = rest[joint], rest[child] - rest[joint]
    radial = start - axis_unit * (start @ axis_unit)
    for angle in (0.3, -0.7, 1.2):
        q = np.zeros(46)
        q[dof] = angle
        moved = ref.forward(q, beta, skin=False, skeleton_mesh=False).joints[0, child] - centre
        moved_radial = moved - axis_unit * (moved @ axis_unit)
        assert moved @ axis_unit == pytest.approx(start @ axis_unit, abs=1e-12)
        assert np.linalg.norm(moved_radial) == pytest.approx(np.linalg.norm(radial), abs=1e-12)
        turned = np.arctan2(np.cross(radial, moved_radial) @ axis_unit, radial @ moved_radial)
        assert turned == pytest.approx(angle * np.linalg.norm(axis), abs=1e-10)


def test_axis_angle_matches_scipy() -> None:
    rng = np.random.default_rng(4)
    axes, angles = rng.normal(size=(20, 3)), rng.uniform(-3, 3, size=20)
    expected = Rotation.from_rotvec(axes * angles[:, None]).as_matrix()
    np.testing.assert_allclose(axis_angle_rotation(axes, angles), expected, atol=1e-14)
    np.testing.assert_allclose(axis_angle_rotation(axes[0], 0.0), np.eye(3), atol=0)


# ------------------------------------------------------------------ spine and scapula offsets
def test_spine_small_angle_branch_is_continuous() -> None:
    length = 0.12
    below = spine_offset(np.array([1e-5 * (1 - 1e-9)]), 0.0, length)
    above = spine_offset(np.array([1e-5 * (1 + 1e-9)]), 0.0, length)
    np.testing.assert_allclose(below, above, atol=1e-15)
    x = length / 1e-5 * (1 - np.cos(1e-5))
    assert below[0, 0] == pytest.approx(-x, rel=1e-6)


def test_spine_offset_is_an_arc() -> None:
    """The child end of a bent constant-curvature segment keeps its arc chord geometry."""
    length, alpha = 0.2, 0.6
    offset = spine_offset(alpha, 0.0, length)
    end = offset + np.array([0.0, 2 * length, 0.0])  # C(α, 0) itself
    chord = np.hypot(end[0], end[1] - length)  # the unbent extension part adds y = l
    assert chord == pytest.approx(2 * length / alpha * np.sin(alpha / 2), rel=1e-12)


def test_offsets_vanish_at_rest() -> None:
    np.testing.assert_allclose(spine_offset(0.0, 0.0, 0.3), 0.0, atol=1e-15)
    for side in ("r", "l"):
        np.testing.assert_allclose(scapula_offset(side, 0.0, 0.0, 0.3, 0.2), 0.0, atol=1e-15)
    with pytest.raises(ValueError, match="side"):
        scapula_offset("x", 0.0, 0.0, 0.3, 0.2)


def test_scapula_elevation_moves_on_an_ellipse() -> None:
    """At zero abduction the scapula joint traces the ellipse x²/(w/4)² + y²/(h/2)² = 1."""
    width, height = 0.32, 0.25
    elevation = np.linspace(-0.4, -0.1, 7)
    for side, sign in (("r", -1.0), ("l", 1.0)):
        rest = np.array(
            [sign * (width / 4) * np.cos(np.pi / 4), (height / 2) * np.sin(np.pi / 4), 0]
        )
        point = scapula_offset(side, 0.0, elevation, width, height) + rest
        np.testing.assert_allclose(
            (point[:, 0] / (width / 4)) ** 2 + (point[:, 1] / (height / 2)) ** 2, 1.0, atol=1e-12
        )
        np.testing.assert_allclose(point[:, 2], 0.0, atol=1e-15)


def test_spine_and_scapula_joints_translate_in_forward(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    beta = np.zeros(10)
    rest = ref.forward(np.zeros(46), beta, skin=False, skeleton_mesh=False)
    for dof, joint in ((17, 11), (21, 12), (24, 13), (26, 14), (37, 19)):
        q = np.zeros(46)
        q[dof] = 0.3
        out = ref.forward(q, beta, skin=False, skeleton_mesh=False)
        assert np.linalg.norm(out.joints[0, joint] - rest.joints[0, joint]) > 1e-4
    for dof in (19, 22, 25, 28, 38):  # twists and upward rotations do not move their joint
        q = np.zeros(46)
        q[dof] = 0.3
        joint = int(DOF_JOINT[dof])
        out = ref.forward(q, beta, skin=False, skeleton_mesh=False)
        np.testing.assert_allclose(out.joints[0, joint], rest.joints[0, joint], atol=1e-14)


# ------------------------------------------------------------------------- batching, input
def test_batch_equals_per_sample(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    rng = np.random.default_rng(6)
    poses, betas, trans = random_poses(rng, 5), rng.normal(size=(5, 10)), rng.normal(size=(5, 3))
    batch = ref.forward(poses, betas, trans)
    for b in range(5):
        single = ref.forward(poses[b : b + 1], betas[b], trans[b : b + 1])
        for key in ("joints", "joints_ori", "skin_verts", "skel_verts", "joint_transforms"):
            np.testing.assert_allclose(getattr(batch, key)[b], getattr(single, key)[0], atol=1e-13)


def test_long_batches_blend_in_chunks(random_model: SkelModel) -> None:
    """More frames than one blending chunk holds (76 at 6890 vertices) give the same result
    as frames posed one by one; one β for all, and one β per frame."""
    ref = SkelReference(random_model)
    rng = np.random.default_rng(12)
    poses, betas = random_poses(rng, 100), rng.normal(size=(100, 10))
    shared = ref.forward(poses, betas[0], skeleton_mesh=False)
    each = ref.forward(poses, betas, skeleton_mesh=False)
    for b in (0, 77, 99):
        alone = ref.forward(poses[b], betas[b], skeleton_mesh=False).skin_verts[0]
        np.testing.assert_allclose(each.skin_verts[b], alone, atol=1e-13)
        alone = ref.forward(poses[b], betas[0], skeleton_mesh=False).skin_verts[0]
        np.testing.assert_allclose(shared.skin_verts[b], alone, atol=1e-13)


def test_float32_inputs_are_computed_in_float64(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    poses = random_poses(np.random.default_rng(7), 3)
    out32 = ref.forward(poses.astype(np.float32), np.zeros(10, np.float32))
    out64 = ref.forward(poses.astype(np.float32).astype(np.float64), np.zeros(10))
    assert out32.skin_verts.dtype == np.float64
    np.testing.assert_array_equal(out32.skin_verts, out64.skin_verts)


@pytest.mark.parametrize(
    ("poses", "betas", "trans", "message"),
    [
        (np.zeros((2, 45)), np.zeros(10), None, r"poses must have shape \(B, 46\)"),
        (np.zeros((2, 46)), np.zeros(9), None, r"betas must have shape"),
        (np.zeros((2, 46)), np.zeros((3, 10)), None, "betas has 3 rows but poses have 2"),
        (np.zeros((2, 46)), np.zeros(10), np.zeros((2, 2)), "trans must have shape"),
        (np.full((2, 46), np.nan), np.zeros(10), None, "poses contains NaN"),
        (np.zeros((2, 46)), np.full(10, np.inf), None, "betas contains NaN or Inf"),
        ([["a"] * 46], np.zeros(10), None, "poses must be numeric"),
    ],
)
def test_bad_inputs_raise_clear_errors(random_model, poses, betas, trans, message) -> None:
    with pytest.raises(InputError, match=message):
        SkelReference(random_model).forward(poses, betas, trans)


def test_pose_correctives_switch(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    poses = random_poses(np.random.default_rng(8), 2)
    on = ref.forward(poses, np.zeros(10), skeleton_mesh=False)
    off = ref.forward(poses, np.zeros(10), skeleton_mesh=False, pose_correctives=False)
    assert np.abs(on.skin_verts - off.skin_verts).max() > 1e-4  # the random model has posedirs
    np.testing.assert_allclose(on.joints, off.joints, atol=0)


def test_pelvis_rotation_matches_forward_and_inverts(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    rng = np.random.default_rng(9)
    betas = rng.normal(size=(4, 10))
    poses = np.zeros((4, 46))
    poses[:, :3] = rng.uniform(-1.2, 1.2, size=(4, 3))
    axes = ref.dof_axes(betas)[:, :3]  # per-frame axes (4, 3, 3)
    rotation = pelvis_rotation(axes, poses[:, :3])
    out = ref.forward(poses, betas, skin=False, skeleton_mesh=False)
    np.testing.assert_allclose(rotation, out.local_rotations[:, 0], atol=1e-13)
    np.testing.assert_allclose(pelvis_angles(axes, rotation), poses[:, :3], atol=1e-12)


def test_pelvis_angles_invert_nearly_orthogonal_axes() -> None:
    """Axes orthogonal and unit only to ~1e-3 (float32 model files give ~1e-7) still invert
    to round-off: the Newton steps after the orthonormal first guess do that."""
    rng = np.random.default_rng(10)
    axes = Rotation.random(5, random_state=3).as_matrix() + rng.normal(scale=1e-3, size=(5, 3, 3))
    axes *= rng.uniform(0.9, 1.1, size=(5, 3, 1))
    angles = rng.uniform(-1.2, 1.2, size=(5, 3))
    rotation = pelvis_rotation(axes, angles)
    np.testing.assert_allclose(pelvis_angles(axes, rotation), angles, atol=1e-10, rtol=0)


def test_rotation_helpers_compute_in_float64() -> None:
    rng = np.random.default_rng(11)
    axes = rng.normal(size=(4, 3, 3)).astype(np.float32)
    angles = rng.uniform(-1, 1, size=(4, 3)).astype(np.float32)
    wide_axes, wide_angles = axes.astype(np.float64), angles.astype(np.float64)
    np.testing.assert_array_equal(
        axis_angle_rotation(axes[:, 0], angles[:, 0]),
        axis_angle_rotation(wide_axes[:, 0], wide_angles[:, 0]),
    )
    rotation = pelvis_rotation(axes, angles)
    np.testing.assert_array_equal(rotation, pelvis_rotation(wide_axes, wide_angles))
    np.testing.assert_array_equal(
        pelvis_angles(axes, rotation.astype(np.float32)),
        pelvis_angles(wide_axes, rotation.astype(np.float32).astype(np.float64)),
    )


def test_more_frames_than_one_corrective_group(random_model: SkelModel) -> None:
    """A batch longer than one group of corrective products (152 float64 frames of a
    6890-vertex skin) with one β and translation per frame: every frame, the first and last
    of each group included, as when posed alone."""
    ref = SkelReference(random_model)
    rng = np.random.default_rng(13)
    count = 160
    poses, betas, trans = (
        random_poses(rng, count),
        rng.normal(size=(count, 10)),
        rng.normal(size=(count, 3)),
    )
    out = ref.forward(poses, betas, trans, skeleton_mesh=False)
    for b in (0, 1, 151, 152, 153, count - 1):
        alone = ref.forward(poses[b], betas[b], trans[b : b + 1], skeleton_mesh=False)
        np.testing.assert_allclose(out.skin_verts[b], alone.skin_verts[0], atol=1e-13)


def test_one_shape_repeated_over_the_batch(random_model: SkelModel) -> None:
    """The same non-zero β on every row is computed once and gives what each row alone gives."""
    ref = SkelReference(random_model)
    rng = np.random.default_rng(14)
    poses, beta = random_poses(rng, 3), rng.normal(size=10)
    out = ref.forward(poses, np.tile(beta, (3, 1)))
    for b in range(3):
        alone = ref.forward(poses[b], beta)
        for key in ("joints", "rest_joints", "v_shaped", "skin_verts", "skel_verts"):
            np.testing.assert_allclose(getattr(out, key)[b], getattr(alone, key)[0], atol=1e-13)


def test_parts_not_asked_for_are_none(random_model: SkelModel) -> None:
    out = SkelReference(random_model).forward(
        np.zeros(46), np.zeros(10), skin=False, skeleton_mesh=False
    )
    assert out.v_shaped is None and out.skin_verts is None and out.skel_verts is None
    assert out.joints.shape == (1, 24, 3)


def test_world_dof_axes_per_shape(random_model: SkelModel) -> None:
    """One β per frame: each frame's axes are its own shape's; the transforms of
    :meth:`forward` passed in change nothing."""
    ref = SkelReference(random_model)
    rng = np.random.default_rng(15)
    poses, betas = random_poses(rng, 3), rng.normal(size=(3, 10))
    axes = ref.world_dof_axes(betas, poses)
    given = ref.world_dof_axes(betas, poses, ref.forward(poses, betas).joint_transforms)
    np.testing.assert_allclose(given, axes, atol=1e-14)
    for b in range(3):
        np.testing.assert_allclose(axes[b], ref.world_dof_axes(betas[b], poses[b])[0], atol=1e-14)
    assert np.abs(axes[0] - axes[1]).max() > 1e-3


def test_corrected_vertices_per_shape(random_model: SkelModel) -> None:
    ref = SkelReference(random_model)
    rng = np.random.default_rng(16)
    poses, betas = random_poses(rng, 2), rng.normal(size=(2, 10))
    both = ref.corrected_vertices(poses, betas)
    for b in range(2):
        np.testing.assert_allclose(
            both[b], ref.corrected_vertices(poses[b], betas[b])[0], atol=1e-14
        )


_POSE_HELPERS = {
    "world_dof_axes": lambda ref, poses, betas: ref.world_dof_axes(betas, poses),
    "corrected_vertices": lambda ref, poses, betas: ref.corrected_vertices(poses, betas),
}


@pytest.mark.parametrize("helper", sorted(_POSE_HELPERS))
@pytest.mark.parametrize(
    ("poses", "betas", "message"),
    [
        (np.zeros((2, 45)), np.zeros(10), r"poses must have shape \(B, 46\)"),
        (np.zeros((2, 46)), np.zeros((3, 10)), "betas has 3 rows but poses have 2"),
        (np.zeros((2, 46)), np.zeros(11), r"betas must have shape"),
    ],
)
def test_pose_helpers_refuse_bad_inputs(random_model, helper, poses, betas, message) -> None:
    with pytest.raises(InputError, match=message):
        _POSE_HELPERS[helper](SkelReference(random_model), poses, betas)


def test_translation_rows_must_match_the_poses(random_model: SkelModel) -> None:
    with pytest.raises(InputError, match="trans has 3 rows but poses have 2"):
        SkelReference(random_model).forward(np.zeros((2, 46)), np.zeros(10), np.zeros((3, 3)))
