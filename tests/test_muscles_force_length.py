"""The force-length fit of a MuJoCo muscle to OpenSim's static forces (no opensim needed):
MuJoCo's own curves, and the fit recovering a known shape."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from skel2mjcf.muscles.osim_muscles import OsimMuscle
from skel2mjcf.muscles.parameters import (
    FPMAX,
    LMAX,
    active_curve,
    fit_force_length,
    muscle_parameters,
    passive_curve,
)


def _muscle(optimal: float = 0.05, slack: float = 0.25, pennation: float = 0.2) -> OsimMuscle:
    return OsimMuscle(
        name="calf", kind="Millard2012EquilibriumMuscle", max_isometric_force=1000.0,
        optimal_fiber_length=optimal, tendon_slack_length=slack, pennation_at_optimal=pennation,
        max_contraction_velocity=10.0, time_constants=(0.01, 0.04), points=(), wraps=(),
        neutral_length=slack + optimal,
    )  # fmt: skip


@pytest.mark.parametrize(("lmax", "fpmax"), [(LMAX, FPMAX), (2.1, 0.4)])
def test_curves_are_mujocos(lmax: float, fpmax: float) -> None:
    """``active_curve`` and ``passive_curve`` equal MuJoCo's ``mju_muscleGain`` and
    ``mju_muscleBias`` (at rest speed, unit force, L0 = 1, LT = 0) to 1e-12."""
    lengths = np.linspace(0.2, 2.6, 481)
    prm = np.array([0.5, 1.5, 1.0, 200.0, 0.5, lmax, 1.5, fpmax, 1.2])
    span = np.array([0.5, 1.5])
    gain = [-mujoco.mju_muscleGain(x, 0.0, span, 0.0, prm) for x in lengths]
    bias = [-mujoco.mju_muscleBias(x, span, 0.0, prm) for x in lengths]
    np.testing.assert_allclose(active_curve(lengths, lmax), gain, atol=1e-12)
    np.testing.assert_allclose(passive_curve(lengths, lmax, fpmax), bias, atol=1e-12)


def test_fit_recovers_a_shape_and_scales_with_the_body() -> None:
    """Forces made by MuJoCo's curves with an optimal length 30 % longer and a tendon 12 mm
    longer than the mapping's, ``lmax`` 2.0 and ``fpmax`` 0.6 (a compliant tendon's share
    of the stretch, as a rigid tendon sees it) are fitted back within 1 % (the mapping's
    pull is weak), to a force error under 1 % of ``F_max`` (the mapping's 20 % and more);
    on a body 10 % larger the lengths scale, the curve shape does not."""
    muscle = _muscle()
    cos = np.cos(muscle.pennation_at_optimal)
    force = muscle.max_isometric_force * cos
    truth = np.array([1.3 * muscle.optimal_fiber_length * cos, muscle.tendon_slack_length + 0.012,
                      2.0, 0.6])  # fmt: skip
    lengths = truth[1] + truth[0] * np.linspace(0.6, 1.9, 40)
    fibre = (lengths - truth[1]) / truth[0]
    rest = force * passive_curve(fibre, truth[2], truth[3])
    active = force * active_curve(fibre, truth[2]) + rest
    fit = fit_force_length(muscle, lengths, active, rest)
    np.testing.assert_allclose([fit.optimal_length, fit.tendon_length, fit.lmax, fit.fpmax],
                               truth, rtol=0.01)  # fmt: skip
    assert fit.rms_after < 0.01 < 0.2 < fit.rms_before
    params = muscle_parameters(muscle, 1.1 * muscle.neutral_length, (0.29, 0.4), fit)
    assert params.optimal_length == pytest.approx(1.1 * fit.optimal_length)
    assert params.tendon_length == pytest.approx(1.1 * fit.tendon_length)
    assert (params.lmax, params.fpmax) == (fit.lmax, fit.fpmax)
    plain = muscle_parameters(muscle, muscle.neutral_length, (0.29, 0.4))
    assert plain.optimal_length == pytest.approx(muscle.optimal_fiber_length * cos)
    assert (plain.lmax, plain.fpmax, plain.fit) == (LMAX, FPMAX, None)


def test_samples_opensim_could_not_solve_are_dropped() -> None:
    """A non-finite sample (OpenSim's equilibrium failed there) is left out of the fit."""
    muscle = _muscle()
    lengths = np.linspace(0.28, 0.33, 20)
    cos = np.cos(muscle.pennation_at_optimal)
    fibre = (lengths - muscle.tendon_slack_length) / (muscle.optimal_fiber_length * cos)
    force = muscle.max_isometric_force * cos
    rest = force * passive_curve(fibre, LMAX, FPMAX)
    active = force * active_curve(fibre, LMAX) + rest
    active[3], rest[7] = np.nan, np.inf
    fit = fit_force_length(muscle, lengths, active, rest)
    assert np.isfinite(fit.rms_after) and fit.rms_after < 1e-3
