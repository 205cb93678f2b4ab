"""The fast paths of the numpy SKEL reference: skin weights blended by vertex blocks over
only their bones, the skeleton mesh posed by gathering its vertices by bone, and the
``dtype=np.float32`` forward pass.

Agreement of the float64 outputs with a second implementation is in
``test_reference_by_hand.py``; these tests pin what that comparison does not: every kind of
bone-mesh vertex against dense blending, and the float32 error against float64.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.blending import BlockWeights, BoneMeshPlan, blend_transforms
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_RANGES, NUM_JOINTS
from skel2mjcf.validation import InputError

#: The float32 forward pass stays this close to float64 (m), as its docstring states.
FLOAT32_ATOL_M = 1e-5


def _random_transforms(rng: np.random.Generator, batch: int) -> np.ndarray:
    """(batch, 24, 3, 4) affine transforms: random rotations times per-axis scales, and
    translations of about a metre."""
    rot = Rotation.random(batch * NUM_JOINTS, random_state=rng).as_matrix()
    rot = rot.reshape(batch, NUM_JOINTS, 3, 3) * rng.uniform(0.8, 1.2, (batch, NUM_JOINTS, 1, 3))
    trans = rng.normal(size=(batch, NUM_JOINTS, 3, 1))
    return np.concatenate([rot, trans], axis=-1)


def _dense_blend(weights: np.ndarray, transforms: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``Σ_i weights[v, i] · transforms[b, i] · [points[b, v]; 1]`` (B, V, 3), the dense way."""
    per_vertex = np.einsum("vi,birc->bvrc", weights, transforms)
    return np.einsum("bvrc,bvc->bvr", per_vertex[..., :3], points) + per_vertex[..., 3]


def _regional_weights(rng: np.random.Generator) -> np.ndarray:
    """(500, 24) skin-like weights: four regions of consecutive vertices, each mixing two to
    four of its own bones, then one vertex of weight on a far bone (a block must take it
    in), and a few rows with a single weight."""
    weights = np.zeros((500, NUM_JOINTS))
    for first, bones in ((0, [0, 1, 2]), (150, [3, 4]), (260, [11, 12, 13, 14]), (400, [20, 21])):
        rows = slice(first, first + 100)
        weights[rows, bones] = rng.dirichlet(np.ones(len(bones)), size=100)
    weights[300, 23] = 0.3  # a far bone inside the third region
    weights[100:150, 5] = 1.0
    weights[360:400, 7] = 1.0
    return weights


def test_block_weights_blend_like_dense_weights() -> None:
    """Blocks keep every nonzero weight (and only bones that weigh on them), cover every
    vertex once, skip most zero weights, and blend to dense LBS within round-off."""
    rng = np.random.default_rng(4)
    weights = _regional_weights(rng)
    blocks = BlockWeights.build(weights.T)
    starts = [first for first, *_ in blocks.blocks]
    stops = [stop for _, stop, *_ in blocks.blocks]
    assert starts[0] == 0 and stops[-1] == len(weights) and starts[1:] == stops[:-1]
    dense = np.zeros_like(weights.T)
    for first, stop, bones, block in blocks.blocks:
        assert np.all(np.any(weights[first:stop, bones] != 0.0, axis=0))
        dense[bones, first:stop] = block
    np.testing.assert_array_equal(dense, weights.T)
    stored = sum(block.size for *_, block in blocks.blocks)
    assert stored < 0.3 * weights.size
    transforms = _random_transforms(rng, 3)
    points = rng.normal(size=(3, len(weights), 3))
    offset = rng.normal(size=(3, 3))
    ours = blend_transforms(blocks, transforms, points.transpose(0, 2, 1), offset)
    expected = _dense_blend(weights, transforms, points) + offset[:, None]
    np.testing.assert_allclose(ours.transpose(0, 2, 1), expected, atol=1e-13, rtol=0)
    points_single = points.transpose(0, 2, 1).astype(np.float32)
    single = blend_transforms(blocks.astype(np.float32), transforms, points_single)
    assert single.dtype == np.float32
    np.testing.assert_allclose(single.transpose(0, 2, 1), expected - offset[:, None], atol=1e-5)


def _mixed_bone_mesh(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 300-vertex bone mesh with every kind of vertex, as (template, pose weights, rigid
    alignment weights): long rigid runs (one with different pose and alignment bones), a
    short rigid run, rows that mix bones in either matrix, and one-entry rows of weight 0.5
    (not one-hot: they must be blended, not gathered)."""
    num_verts = 300
    pose_bone = np.full(num_verts, 3)
    align_bone = np.full(num_verts, 3)
    pose_bone[100:110] = align_bone[100:110] = 5  # a short run
    pose_bone[140:200], align_bone[140:200] = 7, 4  # posed by one bone, aligned to another
    pose_bone[220:] = align_bone[220:] = 1
    weights = np.zeros((num_verts, NUM_JOINTS))
    weights[np.arange(num_verts), pose_bone] = 1.0
    rigid = np.zeros((num_verts, NUM_JOINTS))
    rigid[np.arange(num_verts), align_bone] = 1.0
    mix = rng.uniform(size=30)
    weights[110:140, 3], weights[110:140, 11] = mix, 1.0 - mix  # pose rows that blend
    rigid[200:210, 3], rigid[200:210, 12] = 0.25, 0.75  # alignment rows that blend
    weights[210:220, 3] = 0.5  # one entry, not 1
    return rng.normal(scale=0.05, size=(num_verts, 3)), weights, rigid


def test_bone_mesh_plan_matches_dense_blending() -> None:
    rng = np.random.default_rng(0)
    template, weights, rigid = _mixed_bone_mesh(rng)
    plan = BoneMeshPlan.build(template, weights, rigid)
    assert [(start, stop) for start, stop, _ in plan.runs] == [(0, 100), (140, 200), (220, 300)]
    np.testing.assert_array_equal(plan.blended, np.r_[100:140, 200:220])
    batch = 5
    align, moves = _random_transforms(rng, batch), _random_transforms(rng, batch)
    offset = rng.normal(size=(batch, 3))
    aligned = _dense_blend(rigid, align, np.broadcast_to(template, (batch, *template.shape)))
    posed = _dense_blend(weights, moves, aligned) + offset[:, None]
    np.testing.assert_allclose(plan.pose(align, None).transpose(0, 2, 1), aligned, atol=1e-14)
    moved = plan.pose(align, None, offset).transpose(0, 2, 1)
    np.testing.assert_allclose(moved, aligned + offset[:, None], atol=1e-14)
    ours = plan.pose(align, moves, offset).transpose(0, 2, 1)
    np.testing.assert_allclose(ours, posed, atol=1e-13, rtol=0)
    # One alignment for every frame (one body shape) broadcasts over the poses.
    shared = _dense_blend(weights, moves, np.broadcast_to(aligned[:1], aligned.shape))
    ours = plan.pose(align[:1], moves).transpose(0, 2, 1)
    np.testing.assert_allclose(ours, shared, atol=1e-13, rtol=0)
    single = plan.astype(np.float32).pose(align, moves, offset)
    assert single.dtype == np.float32
    np.testing.assert_allclose(single.transpose(0, 2, 1), posed, atol=1e-5, rtol=0)


def test_bone_mesh_without_rigid_runs_is_blended_whole() -> None:
    """A mesh whose vertices all mix bones (no run to gather) is blended like dense LBS."""
    rng = np.random.default_rng(1)
    weights = rng.dirichlet(np.ones(NUM_JOINTS), size=40)
    template = rng.normal(size=(40, 3))
    plan = BoneMeshPlan.build(template, weights, weights)
    assert plan.runs == () and len(plan.blended) == 40
    align, moves = _random_transforms(rng, 2), _random_transforms(rng, 2)
    aligned = _dense_blend(weights, align, np.broadcast_to(template, (2, *template.shape)))
    posed = _dense_blend(weights, moves, aligned)
    np.testing.assert_allclose(plan.pose(align, moves).transpose(0, 2, 1), posed, atol=1e-12)


def test_stand_in_bone_mesh_is_gathered_by_bone(synthetic_model: SkelModel) -> None:
    """On the stand-in (as on SKEL) only the spine and rib cage mix bones: nearly every
    skeleton vertex is posed by gathering, not blending."""
    plan = SkelReference(synthetic_model)._vertex_bases().bones
    assert len(plan.blended) < 0.1 * plan.num_verts
    assert sum(stop - start for start, stop, _ in plan.runs) + len(plan.blended) == (plan.num_verts)


@pytest.mark.parametrize("shared_shape", [False, True])
def test_float32_forward_is_within_its_stated_error(
    synthetic_model: SkelModel, shared_shape: bool
) -> None:
    """Poses within DOF_RANGES and random β (one per frame, or one for all): every float32
    output is float32 and within :data:`FLOAT32_ATOL_M` of the float64 pass."""
    ref = SkelReference(synthetic_model)
    rng = np.random.default_rng(2)
    batch = 40
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(batch, 46))
    betas = 2.0 * rng.normal(size=(1 if shared_shape else batch, 10))
    trans = rng.normal(size=(batch, 3))
    wide = ref.forward(poses, betas, trans)
    single = ref.forward(poses, betas, trans, dtype=np.float32)
    for key in ("joints", "rest_joints", "v_shaped", "skin_verts", "skel_verts"):
        value = getattr(single, key)
        assert value.dtype == np.float32, key
        np.testing.assert_allclose(value, getattr(wide, key), atol=FLOAT32_ATOL_M, rtol=0)
    for key in ("joints_ori", "joint_transforms", "local_rotations"):
        value = getattr(single, key)
        assert value.dtype == np.float32, key
        np.testing.assert_allclose(value, getattr(wide, key), atol=1e-6, rtol=0, err_msg=key)
    plain = ref.forward(poses, betas, trans, pose_correctives=False, dtype=np.float32)
    wide_plain = ref.forward(poses, betas, trans, pose_correctives=False)
    np.testing.assert_allclose(plain.skin_verts, wide_plain.skin_verts, atol=FLOAT32_ATOL_M)


def test_float32_does_not_change_float64_results(random_model: SkelModel) -> None:
    """The float32 bases are separate copies: a float32 pass leaves float64 results as they
    were, bit for bit."""
    ref = SkelReference(random_model)
    rng = np.random.default_rng(3)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(3, 46))
    betas = rng.normal(size=(3, 10))
    before = ref.forward(poses, betas)
    ref.forward(poses, betas, dtype="float32")
    after = ref.forward(poses, betas)
    np.testing.assert_array_equal(before.skin_verts, after.skin_verts)
    np.testing.assert_array_equal(before.skel_verts, after.skel_verts)


@pytest.mark.parametrize("dtype", [np.float16, np.int32, "complex128", "not a dtype"])
def test_other_dtypes_are_refused(random_model: SkelModel, dtype: object) -> None:
    with pytest.raises(InputError, match="dtype must be float64 or float32"):
        SkelReference(random_model).forward(np.zeros(46), np.zeros(10), dtype=dtype)
