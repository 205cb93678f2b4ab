"""The stand-in's bones: one group per bone, in the bone's own frame, inside the skin."""

from __future__ import annotations

import numpy as np

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.synthetic import bones, meshcheck, recipe


def test_weights_and_names(synthetic_model):
    rigid = synthetic_model.skel_weights_rigid
    blend = synthetic_model.skel_weights
    assert set(np.unique(rigid)) == {0.0, 1.0}
    assert np.all(rigid.sum(axis=1) == 1.0)
    owner = rigid.argmax(axis=1)
    assert set(owner) == set(range(24)), "every bone has vertices"
    assert synthetic_model.bone_names == JOINT_NAMES
    assert np.allclose(blend.sum(axis=1), 1.0)
    spine = np.isin(owner, (11, 12))
    assert np.array_equal(blend[~spine], rigid[~spine])
    mixed = (blend[spine, 11] > 0.01) & (blend[spine, 12] > 0.01)
    assert mixed.sum() > 20 and np.all(blend[spine][:, [11, 12]].sum(axis=1) == 1.0)


def test_template_is_in_bone_frames(synthetic_model):
    """At β = 0 the reference aligns each bone back onto the bone built in the T pose."""
    reference = SkelReference(synthetic_model)
    aligned = reference.aligned_skeleton(np.zeros(10))[0]
    joints = reference.rest_joints(np.zeros(10))[0]
    world = np.concatenate(
        [m.vertices for m in bones.bone_meshes(recipe.body(synthetic_model.gender), joints)]
    )
    assert np.abs(aligned - world).max() < 1e-9
    owner = synthetic_model.skel_weights_rigid.argmax(axis=1)
    # each bone's template sits around its own joint (the origin of its frame)
    for i in range(24):
        local = synthetic_model.skel_template_v[owner == i]
        assert np.linalg.norm(local, axis=1).min() < 0.06, JOINT_NAMES[i]


def test_bones_inside_the_skin(synthetic_model):
    reference = SkelReference(synthetic_model)
    betas = np.vstack([np.zeros(10), np.random.default_rng(5).uniform(-2.0, 2.0, (3, 10))])
    skins = reference.shaped_vertices(betas)
    skeletons = reference.aligned_skeleton(betas)
    for beta, skin, skel in zip(betas, skins, skeletons, strict=True):
        inside = meshcheck.inside_fraction(skin, synthetic_model.skin_template_f, skel)
        assert inside >= 0.998, f"only {inside:.1%} of the bones inside at beta={beta.round(2)}"
