"""The perturbations of ``benchmarks/robustness.py``: each changes its input by the stated
amount and nothing else, and the same seed gives the same change."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from skel2mjcf.convert.betas_fit import betas_with_stature, stature
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_motion
from skel2mjcf.skel.forward import SkelReference

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "robustness.py"


@pytest.fixture(scope="module")
def robustness():
    spec = importlib.util.spec_from_file_location("robustness", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


@pytest.mark.parametrize("change", [-0.02, 0.02])
def test_stature_shift_changes_only_the_height_asked_for(synthetic_male, change) -> None:
    """±2 cm of stature, to 0.1 mm, with a small shape change (|Δβ| < 1)."""
    reference = SkelReference(synthetic_male)
    betas = np.linspace(-0.5, 0.5, 10)
    before = stature(reference, betas)
    moved = betas_with_stature(reference, betas, before + change)
    assert abs(stature(reference, moved) - before - change) < 1e-4
    assert 0.0 < np.linalg.norm(moved - betas) < 1.0


def test_seed_and_beta_noise_are_reproducible_and_of_the_stated_size(robustness) -> None:
    """The seed's joint-angle offset is constant over time, leaves the root alone, is of
    σ ≈ 0.5° (all within 4σ) and differs between seeds; β noise is N(0, 0.1²)-sized."""
    clip = read_motion(demo_walk_path())
    one, again, two = (robustness.jittered(clip, s) for s in (1, 1, 2))
    offset = one.poses - clip.poses
    np.testing.assert_array_equal(one.poses, again.poses)
    np.testing.assert_array_equal(offset[:, :3], 0.0)
    inside = np.ptp(offset[:, 3:], axis=0) < 1e-12  # constant, except where a range clips
    assert inside.mean() > 0.8
    assert np.abs(offset[0, 3:]).max() <= 4 * robustness.POSE_JITTER_RAD
    assert 0.3 < np.degrees(offset[0, 3:][inside].std()) < 0.8
    assert not np.allclose(one.poses, two.poses)
    noisy = robustness.noisy_betas(clip, robustness.BETA_NOISE, 0)
    delta = np.asarray(noisy.subject_betas) - np.asarray(clip.subject_betas)
    np.testing.assert_array_equal(delta, robustness.noisy_betas(clip, 0.1, 0).subject_betas
                                  - np.asarray(clip.subject_betas))  # fmt: skip
    assert 0.0 < np.abs(delta).max() < 0.4


def test_belt_change_is_relative_to_the_speed_over_the_ground(robustness) -> None:
    """A treadmill clip (belt 1.0 m/s, pelvis drifting 0.02 m/s) at +5 % gets a belt of
    1.0 + 0.05·1.02; a clip on the ground (1.3 m/s, no belt) at -5 % a belt of -0.065."""
    treadmill = {"treadmill": {"belt_speed_m_s": 1.0, "pelvis_travel_speed_m_s": 0.02}}
    ground = {"treadmill": {"belt_speed_m_s": None, "pelvis_travel_speed_m_s": 1.3}}
    assert robustness.perturbed_belt(treadmill, 0.05) == pytest.approx(1.0 + 0.05 * 1.02)
    assert robustness.perturbed_belt(ground, -0.05) == pytest.approx(-0.065)
    names = [p.name for p in robustness.PERTURBATIONS]
    assert names[0] == "none" and len(set(names)) == len(names) == 9
