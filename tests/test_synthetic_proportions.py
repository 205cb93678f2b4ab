"""Human proportions of the stand-in at β = 0: stature, segment lengths, mass."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.synthetic import meshcheck
from skel2mjcf.synthetic.recipe import SEGMENT_FRACTIONS, STATURE

# (segment, joint a, joint b) measured between the model's regressed rest joints
_SEGMENTS = (("upper_arm", 15, 16), ("forearm", 16, 18), ("thigh", 1, 2), ("shank", 2, 3))


def _stature(model) -> float:
    return float(np.ptp(model.skin_template_v[:, 1]))


def test_stature(synthetic_model):
    assert _stature(synthetic_model) == pytest.approx(STATURE[synthetic_model.gender], abs=0.01)


@pytest.mark.parametrize(("segment", "a", "b"), _SEGMENTS)
def test_segment_lengths_match_the_table(synthetic_model, segment, a, b):
    joints = synthetic_model.J_regressor_osim @ synthetic_model.skin_template_v
    height = _stature(synthetic_model)
    for pair in ((a, b), (a + 5, b + 5)):  # right side, then left side
        length = np.linalg.norm(joints[pair[0]] - joints[pair[1]])
        assert length / height == pytest.approx(SEGMENT_FRACTIONS[segment], rel=0.01)


def test_hand_and_foot_lengths(synthetic_model):
    v = synthetic_model.skin_template_v
    height = _stature(synthetic_model)
    hand = v[5670, 0] - v[5906, 0]
    foot = np.ptp(v[(v[:, 0] < -0.05) & (v[:, 1] < v[:, 1].min() + 0.06), 2])
    assert hand / height == pytest.approx(SEGMENT_FRACTIONS["hand"], rel=0.011)
    assert foot / height == pytest.approx(SEGMENT_FRACTIONS["foot"], rel=0.011)


def test_mass_at_water_density(synthetic_model):
    model = synthetic_model
    volume = meshcheck.signed_volume(model.skin_template_v, model.skin_template_f)
    assert 65.0 <= 1000.0 * volume <= 85.0
