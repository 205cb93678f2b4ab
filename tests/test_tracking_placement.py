"""Foot-placement balance feedback: no change at the reference, the swing foot moved by Δ."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from tracking_fixtures import standing_clip, walk, walk_body

from skel2mjcf.tracking import track
from skel2mjcf.tracking.mpc import PlannerSettings
from skel2mjcf.tracking.placement import (
    FootPlacement,
    PlacementGains,
    placement_shift,
    swing_phases,
)
from skel2mjcf.tracking.reference import reference_motion
from skel2mjcf.tracking.tracker import scene_model

DT = 0.002


@functools.cache
def _setup():
    body = walk_body()
    model, _ = scene_model(body)
    reference = reference_motion(walk().slice(0, 70), body, model, DT)  # 0.58 s
    return body, model, reference


def _state_at(model, reference, step: int, com_velocity=(0.0, 0.0)) -> mujoco.MjData:
    """The reference state of ``step`` (root moved at ``com_velocity`` m/s more), after
    ``mj_step1``."""
    data = mujoco.MjData(model)
    data.qpos[:] = reference.qpos[step]
    data.qvel[:] = reference.qvel[step]
    data.qvel[:2] += com_velocity  # the free root's linear velocity is in world axes
    mujoco.mj_step1(model, data)
    return data


def test_shift_is_capture_point_and_bounded() -> None:
    gains = PlacementGains(position=1.0, velocity=0.3, max_shift=0.1)
    assert np.allclose(placement_shift([0.0, 0.0], [0.0, 0.0], gains), 0.0)
    assert np.allclose(placement_shift([0.01, -0.02], [0.1, 0.0], gains), [0.04, -0.02])
    assert np.linalg.norm(placement_shift([1.0, 1.0], [0.0, 0.0], gains)) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        PlacementGains(iterations=0)


def test_swing_phases_rise_from_lift_off_to_touchdown() -> None:
    _, model, reference = _setup()
    phases = swing_phases(reference, model)
    for foot in phases:
        swing = ~np.isnan(foot)
        assert swing.any() and (~swing).any()
        assert np.all((foot[swing] > 0) & (foot[swing] < 1))
        inside = swing[1:] & swing[:-1]
        assert np.all(np.diff(foot)[inside] > 0)
    # the two feet are never both in the air in a walk
    assert not np.any(~np.isnan(phases).any(axis=0) & np.all(~np.isnan(phases), axis=0))


def test_no_change_when_the_simulation_is_on_the_reference() -> None:
    """Without the swing clearance, a simulation on the reference gets the reference."""
    body, model, reference = _setup()
    feedback = FootPlacement(model, body.mapping, reference, PlacementGains(clearance=0.0))
    for step in range(0, 60, 3):
        qpos, qvel = feedback(_state_at(model, reference, step), step)
        assert np.abs(qpos - reference.qpos[step]).max() < 1e-4
        assert np.abs(qvel - reference.qvel[step]).max() < 1e-2


def test_swing_foot_lands_shifted_by_the_capture_offset() -> None:
    """A CoM 0.2 m/s faster sideways than the reference: the swing calcaneus is aimed
    ``velocity·0.2 m/s`` (weighted by the swing's blend) further sideways and raised to the
    clearance (weighted by ``sin(π·s)``), within 1 mm; the stance foot stays where it is."""
    body, model, reference = _setup()
    gains = PlacementGains(position=1.0, velocity=0.3, iterations=8)
    phases = swing_phases(reference, model)
    side = int(np.nanargmax(np.nanmax(phases, axis=1)))
    feet = [model.body(f"{b}_{('r', 'l')[side]}").id for b in ("calcn", "toes")]
    lowest = np.where((phases[side] > 0.3) & (phases[side] < 0.9),
                      reference.clearance[:, feet].min(axis=1), np.inf)  # fmt: skip
    step = int(np.argmin(lowest))  # mid-swing, the foot closest to the floor
    phase = phases[side, step]
    weight = phase**2 * (3 - 2 * phase)
    lift = max(gains.clearance - reference.clearance[step, feet].min(), 0.0) * np.sin(np.pi * phase)
    feedback = FootPlacement(model, body.mapping, reference, gains)
    data = _state_at(model, reference, step, (0.2, 0.0))
    qpos, _ = feedback(data, step)
    d, v = feedback.error(data, step)
    expected = weight * placement_shift(d, v, gains)
    assert expected[0] > 0.02 and lift > 0.002
    moved, original = mujoco.MjData(model), mujoco.MjData(model)
    moved.qpos[:], original.qpos[:] = qpos, reference.qpos[step]
    mujoco.mj_kinematics(model, moved)
    mujoco.mj_kinematics(model, original)
    for k, leg in enumerate(feedback.legs):
        change = moved.xpos[leg.body] - original.xpos[leg.body]
        if k == side:
            assert np.abs(change[:2] - expected).max() < 1e-3
            assert abs(change[2] - lift) < 1e-3
        else:
            assert np.abs(change).max() < 1e-3


def test_standing_with_foot_placement_tracks_as_without() -> None:
    """Standing still, both feet stay planted where the reference has them: the stance
    legs aim where they already are, so the run matches the one without feedback."""
    clip = standing_clip(0.4)
    runs = [track(clip, walk_body(), residual=False, placement=p)
            for p in (None, PlacementGains())]  # fmt: skip
    errors = [np.linalg.norm(r.body_pos - r.reference.body_pos[: r.n_steps], axis=2).mean()
              for r in runs]  # fmt: skip
    assert all(r.fall_step is None for r in runs)
    assert errors[1] < 0.005 and abs(errors[1] - errors[0]) < 0.001
    with pytest.raises(ValueError, match="greedy"):
        track(clip, walk_body(), residual=False, placement=PlacementGains(),
              planner=PlannerSettings())  # fmt: skip
