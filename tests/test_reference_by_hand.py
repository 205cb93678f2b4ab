"""Every output of the reference against a second implementation written from the math
document alone (``tests/skel_by_hand.py``), on the stand-in and on random SKEL-format files.

The random files have random geometry, so every vertex-measured bone scale and both
branches of the thorax-depth minimum are exercised, and non-zero pose correctives.
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import numpy as np
import pytest
import skel_by_hand
from random_model import random_model_dict

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_RANGES
from skel2mjcf.skel.source import load_model

ATOL = 1e-10  # both sides compute in float64: agreement to round-off


def _poses(rng: np.random.Generator) -> np.ndarray:
    """The rest pose, a pose inside the ranges, a large pose, and spine angles small
    enough for the small-angle arc branch."""
    inside = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1])
    large = rng.uniform(-2.0, 2.0, size=46)
    tiny = rng.uniform(-1.0, 1.0, size=46)
    tiny[[17, 18, 20, 21, 23, 24]] = [3e-6, -7e-6, 0.0, 9e-6, -2e-6, 5e-6]
    return np.stack([np.zeros(46), inside, large, tiny])


def _model_dict(model: SkelModel) -> dict:
    return {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}


def _compare(ref: SkelReference, raw: dict, seed: int) -> None:
    rng = np.random.default_rng(seed)
    poses = _poses(rng)
    betas = 1.5 * rng.normal(size=(len(poses), 10))
    trans = rng.normal(size=(len(poses), 3))
    with_c = ref.forward(poses, betas, trans)
    without = ref.forward(poses, betas, trans, pose_correctives=False)
    for b in range(len(poses)):
        hand = skel_by_hand.forward(raw, poses[b], betas[b], trans[b])
        beta = betas[b]
        ours = {
            "v_shaped": with_c.v_shaped[b],
            "rest_joints": with_c.rest_joints[b],
            "bone_orientations": ref.bone_orientations(beta)[0],
            "dof_axes": ref.dof_axes(beta)[0],
            "spine_arc_lengths": ref.spine_arc_lengths(beta)[0],
            "scapula_dims": ref.scapula_dims(beta)[0],
            "bone_scales": ref.bone_scales(beta)[0],
            "local_rotations": with_c.local_rotations[b],
            "joint_transforms": with_c.joint_transforms[b],
            "joints": with_c.joints[b],
            "joints_ori": with_c.joints_ori[b],
            "skin_verts": with_c.skin_verts[b],
            "skin_verts_no_correctives": without.skin_verts[b],
            "aligned_skeleton": ref.aligned_skeleton(beta)[0],
            "skel_verts": with_c.skel_verts[b],
        }
        np.testing.assert_allclose(ref.shaped_vertices(beta)[0], hand["v_shaped"], atol=ATOL)
        np.testing.assert_allclose(ref.rest_joints(beta)[0], hand["rest_joints"], atol=ATOL)
        for key, value in ours.items():
            np.testing.assert_allclose(value, hand[key], atol=ATOL, rtol=0, err_msg=key)


@pytest.mark.parametrize("gender", ["male", "female"])
def test_stand_in_matches_by_hand(gender: str) -> None:
    model = load_model(None, gender)
    _compare(SkelReference(model), _model_dict(model), seed=3)


@pytest.mark.parametrize("seed", [11, 12])
def test_random_skel_file_matches_by_hand(tmp_path: Path, seed: int) -> None:
    """A random model written as an official-format pickle, read back by the loader for the
    reference and by plain ``pickle`` for the second implementation."""
    path = tmp_path / "skel_male.pkl"
    with open(path, "wb") as handle:
        pickle.dump(random_model_dict(seed=seed, num_skel_verts=400 + 37 * seed), handle)
    with open(path, "rb") as handle:
        raw = pickle.load(handle)
    ref = SkelReference(load_model(path))
    _compare(ref, raw, seed=seed)


def test_random_file_exercises_correctives_and_scale_quirks() -> None:
    """The random files reach what the comparison above must cover: correctives that move the
    skin, head and hand scales that differ per axis, and a thorax minimum that picks each of
    its two vertex pairs for some β."""
    raw = random_model_dict(seed=11)
    rng = np.random.default_rng(0)
    q = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1])
    out = skel_by_hand.forward(raw, q, rng.normal(size=10), np.zeros(3))
    assert np.abs(out["skin_verts"] - out["skin_verts_no_correctives"]).max() > 1e-3
    assert np.ptp(out["bone_scales"][13]) > 1e-3 and np.ptp(out["bone_scales"][18][:2]) > 1e-3
    picks = set()
    template, dirs = raw["skin_template_v"], raw["shapedirs"][:, :, :10]
    for beta in 3.0 * rng.normal(size=(40, 10)):
        shaped = template + dirs @ beta
        chest, sternum = (
            (shaped[3027, 2] - shaped[v, 2]) / (template[3027, 2] - template[v, 2])
            for v in (3495, 3506)
        )
        picks.add(bool(chest < sternum))
    assert picks == {True, False}
