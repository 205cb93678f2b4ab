"""The stand-in's skinning weights."""

from __future__ import annotations

import numpy as np

from skel2mjcf.skel.forward import SkelReference


def test_skin_weights(synthetic_model):
    w = synthetic_model.skin_weights
    assert np.all(w >= 0.0)
    assert np.allclose(w.sum(axis=1), 1.0)
    assert (w > 0).sum(axis=1).max() <= 4
    v = synthetic_model.skin_template_v
    # the fingertip follows the hand, the top of the head the head, the toe tip the toes
    assert w[5906].argmax() == 18 and w[414].argmax() == 13
    assert w[np.argmax(v[:, 2] - 10 * np.abs(v[:, 0] + 0.13)), 5] > 0.5


def test_weights_are_smooth_over_the_mesh(synthetic_model):
    w = synthetic_model.skin_weights
    f = synthetic_model.skin_template_f
    jump = np.abs(w[f[:, 0]] - w[f[:, 1]]).max(axis=1)
    assert np.quantile(jump, 0.99) < 0.35


def test_posing_the_knee_moves_only_the_leg(synthetic_model):
    reference = SkelReference(synthetic_model)
    poses = np.zeros((1, 46))
    poses[0, 6] = 1.2  # right knee
    moved = (
        np.linalg.norm(
            reference.forward(poses, np.zeros(10)).skin_verts[0] - synthetic_model.skin_template_v,
            axis=1,
        )
        > 1e-3
    )
    assert np.all(synthetic_model.skin_template_v[moved, 1] < -0.25)
    assert np.all(synthetic_model.skin_template_v[moved, 0] < 0.02)
