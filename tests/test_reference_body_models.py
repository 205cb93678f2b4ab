"""Cross-check against the independent SKEL implementation of the ``body-models`` package.

Optional: skipped when ``body-models`` (Apache-2.0, PyPI) is not installed. It reads the same
file format, so it is fed the same file the project's reference reads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import skel_by_hand
from pose_layouts import to_body_models_pose
from random_model import random_model_dict

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import write_model_file
from skel2mjcf.skel.skeleton import DOF_RANGES
from skel2mjcf.skel.source import load_model

body_models_skel = pytest.importorskip(
    "body_models.skel.numpy", reason="body-models is not installed (pip install skel2mjcf[compare])"
)


def test_matches_body_models_on_the_same_file(tmp_path: Path) -> None:
    path = write_model_file(random_model_dict(seed=5), tmp_path / "skel_male.pkl")
    theirs = body_models_skel.SKEL(model_path=path, gender="male")
    ours = SkelReference(load_model(path))
    rng = np.random.default_rng(0)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(4, 46))
    betas = rng.normal(size=(4, 10))
    body, head = to_body_models_pose(poses)
    out = ours.forward(poses, betas)
    identity = theirs.prepare_identity(betas)
    np.testing.assert_allclose(identity["rest_vertices"], out.v_shaped, atol=1e-6, rtol=0)
    np.testing.assert_allclose(identity["rest_joints"], out.rest_joints, atol=1e-6, rtol=0)
    # body-models keeps some arrays in float32: agreement to well under a micrometre.
    skin = theirs.forward_vertices(body, head, shape=betas)
    np.testing.assert_allclose(skin, out.skin_verts, atol=1e-6, rtol=0)
    transforms = theirs.forward_skeleton(body, head, shape=betas)
    np.testing.assert_allclose(transforms[..., :3, 3], out.joints, atol=1e-6, rtol=0)
    np.testing.assert_allclose(
        transforms[..., :3, :3], out.joint_transforms[..., :3, :3], atol=1e-6, rtol=0
    )
    # body-models has no skeleton mesh: pose the aligned bones with its joint transforms,
    # X_i = G_i · Translate(-J_i), and compare with the reference's posed skeleton mesh.
    model = load_model(path)
    aligned = ours.aligned_skeleton(betas)
    for b in range(len(poses)):
        moves = []
        for i in range(24):
            move = np.array(transforms[b, i], dtype=np.float64)
            move[:3, 3] -= move[:3, :3] @ out.rest_joints[b, i]
            moves.append(move)
        posed = skel_by_hand.blend(model.skel_weights, moves, aligned[b])
        np.testing.assert_allclose(posed, out.skel_verts[b], atol=1e-6, rtol=0)
