"""Residual reduction: the filtered root path, the planned contacts, the residual that is left."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from tracking_fixtures import standing_clip, walk_body

from skel2mjcf.tracking.consistency import DIVERGED, ROOT_FILTER, followed_pass, root_filter
from skel2mjcf.tracking.controller import RESIDUAL_TIME, TrackingController, capped_residual
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.reference import PLANTED_HEIGHT, reference_motion
from skel2mjcf.tracking.tracker import scene_model


def test_root_filter_smooths_a_speed_jump_and_keeps_a_steady_walk() -> None:
    dt, n = 0.002, 1001
    times = np.arange(n) * dt
    steady = np.stack([0.1 * times, np.full(n, 0.9), 1.5 * times], axis=1)  # SKEL (x, y, z)
    assert np.abs(root_filter(steady, dt)).max() < 1e-12  # a straight line is left alone
    kinked = steady.copy()
    kinked[:, 2] += 0.2 * np.maximum(times - 1.0, 0.0)  # forward speed jumps by 0.2 m/s
    offset = root_filter(kinked, dt)
    assert np.all(offset[:, 2] == 0.0)  # the height is not filtered
    # MuJoCo y is SKEL -z; the filtered path is the clip's plus the offset
    filtered = kinked[:, 2] - offset[:, 1]
    jump = np.abs(np.diff(kinked[:, 2], 2)).max() / dt**2
    assert np.abs(np.diff(filtered, 2)).max() / dt**2 < 0.05 * jump
    # the change is local: within 4 widths of the jump, a few mm at most
    far = np.abs(times - 1.0) > 4 * ROOT_FILTER
    assert np.abs(offset[far]).max() < 1e-4 and np.abs(offset).max() < 0.003


def test_the_last_pass_is_followed_unless_it_diverged() -> None:
    assert followed_pass([7.5, 5.6, 4.4, 3.7, 3.3, 3.1]) == 5  # converging: the last
    assert followed_pass([1.0, 0.8, 0.9, 0.8, 1.0, 0.9]) == 5  # a small rise is kept
    # a rise past DIVERGED times the lowest: the lowest pass's, the first of equals
    assert followed_pass([18.1, 16.1, 14.7, 20.0, 16.2, 37.8]) == 2
    assert followed_pass([2.0, 1.0, 1.0, DIVERGED * 1.0 + 1e-9]) == 1
    assert followed_pass([2.0]) == 0
    with pytest.raises(ValueError):
        followed_pass([])


def test_planned_contacts_are_the_clips_not_the_lifted_references() -> None:
    body = walk_body()
    model, floor = scene_model(body)
    plain = reference_motion(standing_clip(0.1), body, model, model.opt.timestep)
    layout = ModelLayout.from_model(model, body.mapping)
    data = mujoco.MjData(model)
    data.qpos[:] = plain.qpos[0]
    mujoco.mj_forward(model, data)
    hover = 2 * PLANTED_HEIGHT  # the reference lifted by 1 cm: its feet hover above the floor

    def planned(lift: float) -> int:
        ref = dataclasses.replace(plain, clearance=plain.clearance + hover,
                                  lift=plain.lift + lift)  # fmt: skip
        return len(TrackingController(model, layout, ref, floor).planned_contacts(data, 0))

    assert planned(0.0) == 0  # the clip itself has the feet 1 cm up: no load on them
    assert planned(hover) > 0  # lifted by the reference only: the feet carry the body
    assert planned(hover) == len(TrackingController(model, layout, plain, floor)
                                 .planned_contacts(data, 0))  # fmt: skip


def test_residual_never_pulls_down_and_follows_a_step_through_its_low_pass() -> None:
    weight = 700.0
    np.testing.assert_array_equal(capped_residual(np.array([10.0, -5.0, -300.0, 1, 2, 3]),
                                                  weight), [10.0, -5.0, 0.0, 1, 2, 3])  # fmt: skip
    body = walk_body()
    model, floor = scene_model(body)
    reference = reference_motion(standing_clip(0.1), body, model, model.opt.timestep)
    controller = TrackingController(model, ModelLayout.from_model(model, body.mapping),
                                    reference, floor)  # fmt: skip
    step = np.array([50.0, 0.0, 100.0, 0.0, 0.0, 5.0])
    rate = model.opt.timestep / RESIDUAL_TIME
    first = controller.applied_residual(step)
    np.testing.assert_allclose(first, rate * step, rtol=1e-12)
    for _ in range(round(10 * RESIDUAL_TIME / model.opt.timestep)):
        applied = controller.applied_residual(step)
    # after ten time constants, within 1e-4 of the step; never beyond it
    np.testing.assert_allclose(applied, step, rtol=1e-4)
    assert np.all(applied <= step)
