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
from skel2mjcf.skeleton import NUM_JOINTS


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
README_MASS_PERCENT = {
    "head+neck": (7.03, 6.48), "trunk": (40.54, 38.65), "upper arm": (2.97, 3.08),
    "forearm": (1.51, 1.52), "hand": (0.67, 0.62), "thigh": (15.21, 16.37),
    "shank": (4.80, 4.87), "foot": (1.06, 0.98),
}  # fmt: skip


def test_synthetic_body_mass_split_is_the_readme_table(synthetic_model):
    """The stand-in's segment masses are the README's table (to its rounding), and the
    differences to de Leva (1996) the README states hold: trunk 2.9-3.9 points lighter,
    thighs 1.0-1.6 points heavier, every other segment within 0.6 points."""
    segs = segment_inertias(synthetic_model, np.zeros(10))
    male = synthetic_model.gender == "male"
    column = "de_leva_male" if male else "de_leva_female"
    for row in mass_fraction_table(segs):
        claimed = README_MASS_PERCENT[row["segment"]][0 if male else 1]
        assert row["model_percent"] == pytest.approx(claimed, abs=0.006), row
        difference = row["model_percent"] - row[column]
        if row["segment"] == "trunk":
            assert -3.95 <= difference <= -2.85, row
        elif row["segment"] == "thigh":
            assert 0.95 <= difference <= 1.65, row
        else:
            assert abs(difference) <= 0.6, row
    for s in segs:
        assert s.mass > 0 and np.all(np.linalg.eigvalsh(s.inertia) > 0)
