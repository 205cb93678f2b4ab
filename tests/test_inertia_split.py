"""Segment inertias from the sampled skin volume: analytic bodies, conservation, de Leva."""

import numpy as np
import pytest
import trimesh

from skel2mjcf.mjcf.inertia import (
    DE_LEVA_MASS_PERCENT,
    MIN_SEGMENT_MASS,
    inertias_from_mesh,
    mass_fraction_table,
    mass_fractions_from_masses,
    nearest_segment,
    segment_inertias,
    volume_cells,
)
from skel2mjcf.skel.skeleton import NUM_JOINTS


def test_cells_fill_a_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.3)
    sphere.apply_translation([0.1, -0.2, 0.05])
    cells = volume_cells(sphere.vertices, sphere.faces, spacing=0.01)
    assert cells.volumes.sum() == pytest.approx(sphere.volume, rel=2e-3)
    com = cells.volumes @ cells.centres / cells.volumes.sum()
    np.testing.assert_allclose(com, [0.1, -0.2, 0.05], atol=5e-4)
    assert np.all(cells.sizes[:, 1] <= 0.01 + 1e-12)


def _capsule_body(r=0.1, h=0.6):
    """A capsule along z, its halves z < 0 and z > 0 dominated by joints 0 and 1."""
    cap = trimesh.creation.capsule(height=h, radius=r, count=[64, 64])
    weights = np.zeros((len(cap.vertices), NUM_JOINTS))
    weights[:, 1] = cap.vertices[:, 2] > 0
    weights[:, 0] = 1.0 - weights[:, 1]
    joints = np.zeros((NUM_JOINTS, 3))
    joints[:, 2] = np.linspace(-1, 1, NUM_JOINTS)
    return cap, weights, joints


def test_capsule_halves_match_analytic_values():
    r, h, rho = 0.1, 0.6, 1000.0
    cap, weights, joints = _capsule_body(r, h)
    segs = inertias_from_mesh(
        cap.vertices, cap.faces, weights, joints, density=rho, split="weights", spacing=0.005
    )
    v_cyl, v_hemi = np.pi * r * r * h / 2, 2.0 / 3.0 * np.pi * r**3
    mass = rho * (v_cyl + v_hemi)
    z_com = (v_cyl * h / 4 + v_hemi * (h / 2 + 3 * r / 8)) / (v_cyl + v_hemi)
    i_axis = rho * (v_cyl * r * r / 2 + v_hemi * 2 * r * r / 5)
    for seg, sign in ((segs[0], -1), (segs[1], 1)):
        assert seg.mass == pytest.approx(mass, rel=0.01)
        np.testing.assert_allclose(seg.com, [0, 0, sign * z_com], atol=2e-3)
        assert seg.inertia[2, 2] == pytest.approx(i_axis, rel=0.02)
        assert abs(seg.inertia[0, 1]) < 1e-3 * i_axis
    whole = rho * cap.volume
    assert sum(s.mass for s in segs[:2]) == pytest.approx(whole, rel=1e-9)  # conserved


def test_nearest_segment_matches_brute_force():
    rng = np.random.default_rng(0)
    points, starts, ends = (
        rng.normal(size=(500, 3)),
        rng.normal(size=(7, 3)),
        rng.normal(size=(7, 3)),
    )
    dist = []
    for s, e in zip(starts, ends, strict=True):
        t = np.clip((points - s) @ (e - s) / ((e - s) @ (e - s)), 0, 1)
        dist.append(np.linalg.norm(points - s - t[:, None] * (e - s), axis=1))
    np.testing.assert_array_equal(nearest_segment(points, starts, ends), np.argmin(dist, axis=0))


def test_nearest_segment_breaks_ties_at_a_shared_joint_along_the_segments():
    """Two segments meeting at a joint are equally near to points beyond it: a point goes to
    the segment whose extension it lies along, not to whichever argmin's round-off prefers."""
    starts = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    ends = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])  # an L: up, then along +x
    points = np.array([[-0.1, 1.5, 0.0], [0.3, 1.4, 0.0], [-0.3, 0.7, 0.0], [-0.4, 1.1, 0.0]])
    np.testing.assert_array_equal(nearest_segment(points, starts, ends), [0, 1, 0, 1])
    # the same points with the segments listed the other way round
    np.testing.assert_array_equal(nearest_segment(points, starts[::-1], ends[::-1]), [1, 0, 1, 0])


def test_mass_split_does_not_move_with_round_off(synthetic_male):
    """Joint centres moved by 1e-10 m (what another BLAS or NNLS build changes) leave every
    segment's share of the body mass unchanged."""
    from skel2mjcf.skel.forward import SkelReference

    ref = SkelReference(synthetic_male)
    verts = ref.shaped_vertices(np.zeros((1, 10)))[0]
    joints = ref.rest_joints(np.zeros((1, 10)))[0]
    faces, weights = synthetic_male.skin_template_f, synthetic_male.skin_weights

    def shares(centres: np.ndarray) -> np.ndarray:
        segs = inertias_from_mesh(verts, faces, weights, centres)
        return np.array([row["model_percent"] for row in mass_fraction_table(segs)])

    base = shares(joints)
    rng = np.random.default_rng(3)
    for _ in range(2):
        moved = shares(joints + rng.normal(scale=1e-10, size=joints.shape))
        np.testing.assert_allclose(moved, base, atol=1e-9)


def test_empty_joints_total_mass_and_errors():
    cap, weights, joints = _capsule_body()
    segs = inertias_from_mesh(cap.vertices, cap.faces, weights, joints, split="weights")
    assert len(segs) == NUM_JOINTS
    for s in segs[2:]:
        assert s.mass == MIN_SEGMENT_MASS and s.volume == 0.0
        np.testing.assert_allclose(s.com, joints[s.joint])
    for s in segs:
        np.testing.assert_allclose(s.inertia, s.inertia.T, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(s.inertia) > 0)
    scaled = inertias_from_mesh(
        cap.vertices, cap.faces, weights, joints, total_mass=70.0, split="weights"
    )
    assert sum(s.mass for s in scaled) == pytest.approx(70.0, rel=1e-12)
    ratio = scaled[0].mass / segs[0].mass
    np.testing.assert_allclose(scaled[0].inertia, segs[0].inertia * ratio, rtol=1e-9)
    with pytest.raises(ValueError, match="density"):
        inertias_from_mesh(cap.vertices, cap.faces, weights, joints, density=0.0)
    with pytest.raises(ValueError, match="total mass"):
        inertias_from_mesh(cap.vertices, cap.faces, weights, joints, total_mass=-1.0)
    with pytest.raises(ValueError, match="split"):
        inertias_from_mesh(cap.vertices, cap.faces, weights, joints, split="voronoi")


def test_mass_fraction_table_averages_sides():
    masses = np.ones(NUM_JOINTS)
    masses[15], masses[20] = 2.0, 4.0  # upper arms
    rows = {r["segment"]: r for r in mass_fractions_from_masses(masses)}
    assert rows["upper arm"]["model_percent"] == pytest.approx(100 * 3.0 / masses.sum())
    assert rows["trunk"]["mass_kg"] == pytest.approx(5.0)
    assert rows["foot"]["mass_kg"] == pytest.approx(3.0)
    assert set(rows) == set(DE_LEVA_MASS_PERCENT)
    assert rows["thigh"]["de_leva_male"] == 14.16 and rows["thigh"]["de_leva_female"] == 14.78


#: The README's segment-mass table (% of body mass, β = 0): stand-in male, female.
def test_synthetic_body_mass_split_differs_from_de_leva_as_documented(synthetic_model):
    """The stand-in's segment masses differ from de Leva (1996) as docs/model.md states
    (its table and sentence are generated by docs/regenerate.py): trunk 2.9-4.0 points
    lighter, thighs 1.0-1.6 points heavier, every other segment within 0.6 points."""
    segs = segment_inertias(synthetic_model, np.zeros(10))
    column = "de_leva_male" if synthetic_model.gender == "male" else "de_leva_female"
    for row in mass_fraction_table(segs):
        difference = row["model_percent"] - row[column]
        if row["segment"] == "trunk":
            assert -4.05 <= difference <= -2.85, row
        elif row["segment"] == "thigh":
            assert 0.95 <= difference <= 1.65, row
        else:
            assert abs(difference) <= 0.6, row
    for s in segs:
        assert s.mass > 0 and np.all(np.linalg.eigvalsh(s.inertia) > 0)
