"""The stand-in's pose correctives: fitted to its own recipe, small on disk, and they bring
the posed skin back to the recipe's posed shape (the numbers in README.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skel2mjcf.io.bundled import synthetic_correctives_path
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import GENDERS
from skel2mjcf.skel.skeleton import DOF_NAMES
from skel2mjcf.synthetic import correctives, meshcheck, recipe
from skel2mjcf.synthetic.model_dict import load_correctives, load_skin_mesh

KNEE, ELBOW, SHOULDER = 2, 16, 15


def _pose(dof: str, angle: float) -> np.ndarray:
    pose = np.zeros(46)
    pose[DOF_NAMES.index(dof)] = angle
    return pose


def _without_correctives(model):
    return dataclasses.replace(model, posedirs=np.zeros_like(model.posedirs))


def _near(model, joint: int) -> np.ndarray:
    centre = SkelReference(model).rest_joints(np.zeros(10))[0, joint]
    radius = correctives.CORRECTED_JOINTS[joint]
    return np.linalg.norm(model.skin_template_v - centre, axis=1) < radius


def _volume_change_ml(model, pose: np.ndarray) -> float:
    posed = SkelReference(model).forward(pose, np.zeros(10), skeleton_mesh=False).skin_verts[0]
    faces = model.skin_template_f
    rest = meshcheck.signed_volume(model.skin_template_v, faces)
    return (meshcheck.signed_volume(posed, faces) - rest) * 1e6


@pytest.mark.parametrize("gender", GENDERS)
def test_stored_correctives_are_small_and_sparse(gender: str) -> None:
    assert synthetic_correctives_path(gender).stat().st_size < 1_000_000
    blocks = load_correctives(gender)
    assert set(blocks) == set(correctives.CORRECTED_JOINTS)
    assert all(0 < len(ids) < 1000 and np.any(dirs) for ids, dirs in blocks.values())


@pytest.mark.parametrize(
    ("dof", "degrees", "joint", "plain_mm", "corrected_mm"),
    [
        ("knee_angle_r", 120.0, KNEE, (11.68, 51.18), (2.72, 38.20)),
        ("elbow_flexion_r", 120.0, ELBOW, (8.18, 38.95), (1.35, 27.91)),
        ("shoulder_r_y", np.degrees(1.2), SHOULDER, (3.66, 20.86), (0.36, 2.91)),
    ],
)
def test_correctives_bring_the_skin_to_the_posed_recipe(
    synthetic_male, dof, degrees, joint, plain_mm, corrected_mm
) -> None:
    """Mean / max distance (mm) of the skin near the joint to the recipe's posed skin,
    plain LBS against LBS + correctives (male stand-in)."""
    body = recipe.body("male")
    pose = _pose(dof, np.radians(degrees))
    near = _near(synthetic_male, joint)
    for model, expected in ((_without_correctives(synthetic_male), plain_mm),
                            (synthetic_male, corrected_mm)):  # fmt: skip
        dist = correctives.recipe_distance(model, body, pose)[near] * 1e3
        assert (dist.mean(), dist.max()) == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize(
    ("dof", "plain_ml", "corrected_ml"),
    [("knee_angle_r", -653.5, -252.3), ("elbow_flexion_r", -339.5, -66.7)],
)
def test_correctives_restore_volume_at_120_degrees(synthetic_male, dof, plain_ml, corrected_ml):
    """Whole-skin volume change (ml) at 120° of flexion, plain LBS vs with correctives."""
    pose = _pose(dof, np.radians(120.0))
    assert _volume_change_ml(_without_correctives(synthetic_male), pose) == pytest.approx(
        plain_ml, rel=0.02
    )
    assert _volume_change_ml(synthetic_male, pose) == pytest.approx(corrected_ml, rel=0.02)


def test_forearm_pronation_has_no_pose_feature(synthetic_male) -> None:
    """SKEL's feature layout drops the radius (its SMPL slot is 0): pronation can't be
    corrected, so the correctives leave it exactly as plain LBS."""
    ref = SkelReference(synthetic_male)
    pose = _pose("pro_sup_r", 1.0)
    offsets = ref.corrected_vertices(pose, np.zeros(10)) - ref.shaped_vertices(np.zeros(10))
    assert np.abs(offsets).max() < 1e-12  # round-off of R = M·I·Mᵀ at the other joints
    with pytest.raises(ValueError, match="no pose features"):
        correctives.feature_columns(17)


def test_refitting_one_joint_reproduces_the_stored_block() -> None:
    from skel2mjcf.synthetic.rebuild import fit_correctives

    verts, faces = load_skin_mesh("female")
    ids, dirs = fit_correctives("female", verts, faces, joints=(KNEE,))[KNEE]
    stored_ids, stored_dirs = load_correctives("female")[KNEE]
    np.testing.assert_array_equal(ids, stored_ids)
    np.testing.assert_allclose(dirs, stored_dirs, atol=1e-6, rtol=1e-5)  # stored as float32
