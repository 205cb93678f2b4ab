"""Checks on the licensed SKEL model files, when the user has them.

Point ``SKEL2MJCF_MODEL_DIR`` at the folder holding ``skel_male.pkl`` / ``skel_female.pkl``
to run these; without it they skip (the files are licensed and never shipped).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from pose_layouts import to_body_models_pose

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import MODEL_DIR_ENV
from skel2mjcf.skel.skeleton import DOF_RANGES
from skel2mjcf.skel.source import load_model

MODEL_DIR = os.environ.get(MODEL_DIR_ENV)


def _real_file(gender: str) -> Path:
    if not MODEL_DIR:
        pytest.skip(f"licensed SKEL files not available: set {MODEL_DIR_ENV} to run this")
    path = Path(MODEL_DIR) / f"skel_{gender}.pkl"
    if not path.is_file():
        pytest.skip(f"licensed SKEL files not available: {path} does not exist")
    return path


@pytest.mark.parametrize("gender", ["male", "female"])
def test_real_file_loads_and_poses(gender: str) -> None:
    model = load_model(_real_file(gender), gender)
    assert not model.is_synthetic
    ref = SkelReference(model)
    rest = ref.forward(np.zeros(46), np.zeros(10))
    np.testing.assert_allclose(rest.skin_verts[0], model.skin_template_v, atol=1e-12)
    poses = np.random.default_rng(0).uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], (4, 46))
    out = ref.forward(poses, np.zeros(10))
    assert np.all(np.isfinite(out.skin_verts)) and np.all(np.isfinite(out.skel_verts))


@pytest.mark.parametrize("gender", ["male", "female"])
def test_real_file_matches_body_models(gender: str) -> None:
    path = _real_file(gender)
    skel = pytest.importorskip(
        "body_models.skel.numpy",
        reason="body-models is not installed (pip install skel2mjcf[compare])",
    )
    theirs = skel.SKEL(model_path=path, gender=gender)
    ours = SkelReference(load_model(path, gender))
    rng = np.random.default_rng(1)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], (3, 46))
    betas = rng.normal(size=(3, 10))
    body, head = to_body_models_pose(poses)
    expected = theirs.forward_vertices(body, head, shape=betas)
    got = ours.forward(poses, betas, skeleton_mesh=False).skin_verts
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
