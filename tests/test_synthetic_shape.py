"""The stand-in's shape space and its NNLS joint regressor."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.synthetic import meshcheck, recipe, shape


def _unit(k: int, value: float) -> np.ndarray:
    beta = np.zeros(10)
    beta[k] = value
    return beta


@pytest.fixture(scope="module")
def reference(synthetic_model) -> SkelReference:
    return SkelReference(synthetic_model)


def _stature(verts: np.ndarray) -> float:
    return float(np.ptp(verts[:, 1]))


def _mass(reference, beta) -> float:
    verts = reference.shaped_vertices(beta)[0]
    return 1000.0 * meshcheck.signed_volume(verts, reference.model.skin_template_f)


def test_beta0_is_stature(reference):
    rest = _stature(reference.model.skin_template_v)
    for value, sign in ((2.0, 1.0), (-2.0, -1.0)):
        change = _stature(reference.shaped_vertices(_unit(0, value))[0]) - rest
        assert 0.06 < sign * change < 0.10, f"beta0={value}: stature changes {change:.3f} m"


def test_beta1_is_girth(reference):
    rest = _mass(reference, np.zeros(10))
    for value, sign in ((2.0, 1.0), (-2.0, -1.0)):
        change = _mass(reference, _unit(1, value)) / rest - 1.0
        assert 0.12 < sign * change < 0.30, f"beta1={value}: mass changes {change:+.1%}"
        stature = _stature(reference.shaped_vertices(_unit(1, value))[0])
        assert abs(stature - _stature(reference.model.skin_template_v)) < 0.015


def test_every_direction_changes_the_body(reference):
    dirs = reference.model.shapedirs
    for k in range(10):
        largest = np.linalg.norm(dirs[:, :, k], axis=1).max()
        assert 0.002 < largest < 0.06, f"beta{k}: largest displacement {largest:.4f} m/unit"
    gram = np.abs(np.corrcoef(dirs.reshape(-1, 10).T))
    assert np.all(gram[~np.eye(10, dtype=bool)] < 0.95), "two shape directions coincide"


def test_regressor_is_sparse_convex(reference):
    reg = reference.model.J_regressor_osim
    assert np.all(reg >= 0.0)
    assert np.allclose(reg.sum(axis=1), 1.0)
    counts = (reg > 0).sum(axis=1)
    assert counts.min() >= 4 and counts.max() <= 80


def test_regressor_reproduces_the_recipe_joints(reference):
    """Regressed joints match the recipe's joint centres within 5 mm for random β."""
    model = reference.model
    _, joint_dirs = shape.shape_directions(
        model.gender, model.skin_template_v, model.skin_template_f
    )
    joints0 = recipe.body(model.gender).joints
    betas = np.random.default_rng(7).uniform(-2.0, 2.0, size=(40, 10))
    expected = joints0[None] + np.einsum("jcb,sb->sjc", joint_dirs, betas)
    error = np.linalg.norm(reference.rest_joints(betas) - expected, axis=-1)
    assert error.max() < 0.005, f"worst joint error {1000 * error.max():.1f} mm"


def test_shape_directions_follow_the_recipe(synthetic_male):
    """The linear shape space matches the recipe's own surface for a small β."""
    from skel2mjcf.synthetic import implicit

    beta = 0.2 * np.random.default_rng(2).uniform(-1.0, 1.0, 10)
    verts = SkelReference(synthetic_male).shaped_vertices(beta)[0]
    prims = recipe.body("male", beta).primitives
    assert np.abs(implicit.field(prims, verts)).max() < 0.003


def _lengths(reference, beta) -> dict[str, float]:
    """Right-side segment lengths between rest joints, m."""
    joints = reference.rest_joints(np.asarray(beta)[None])[0]
    pairs = {"thigh": (1, 2), "shank": (2, 3), "foot": (4, 5), "upper_arm": (15, 16),
             "forearm": (16, 18)}  # fmt: skip
    return {k: float(np.linalg.norm(joints[b] - joints[a])) for k, (a, b) in pairs.items()}


@pytest.mark.parametrize(
    ("k", "longer", "shorter", "kept"),
    [
        (9, "shank", "thigh", ("upper_arm", "forearm", "foot")),  # knee height
        (7, "upper_arm", "forearm", ("thigh", "shank", "foot")),  # elbow position
        (8, "foot", None, ("thigh", "shank", "upper_arm", "forearm")),  # foot length
    ],
)
def test_segment_proportions_have_their_own_directions(reference, k, longer, shorter, kept):
    """A subject's thigh : shank and upper arm : forearm ratios, and foot length, differ from
    the mean body's: each has a direction that moves it alone, about 3 % per unit."""
    rest, moved = _lengths(reference, np.zeros(10)), _lengths(reference, _unit(k, 1.0))
    assert 0.025 < moved[longer] / rest[longer] - 1.0 < 0.035
    if shorter is not None:
        assert moved[shorter] < rest[shorter]
        total = rest[longer] + rest[shorter]
        assert moved[longer] + moved[shorter] == pytest.approx(total, rel=0.003)
    for name in kept:
        assert moved[name] == pytest.approx(rest[name], rel=0.003), name
