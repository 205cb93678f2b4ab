"""The offline beam search over servo rollouts, and the swing clearance of its reference."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from tracking_fixtures import walk, walk_body

from skel2mjcf.cli import main
from skel2mjcf.motion.contact import true_runs
from skel2mjcf.tracking import track, tracking_report
from skel2mjcf.tracking.balance import LegSolver
from skel2mjcf.tracking.beam import STATE_SPEC, BeamSettings
from skel2mjcf.tracking.clearance import lifted_swing
from skel2mjcf.tracking.placement import FOOT, SIDES, swing_phases
from skel2mjcf.tracking.reference import reference_motion
from skel2mjcf.tracking.servo import servo_model
from skel2mjcf.tracking.tracker import scene_model, scene_spec

SLICE = 0.3  # s of the walk searched by these tests
#: Few rollouts, so that a search takes a few seconds.
SMALL = {"survivors": 2, "samples": 8, "threads": 1}


@functools.cache
def _searched(seed: int = 0, **settings):
    return track(walk(), walk_body(), residual=False, duration=SLICE,
                 planner=BeamSettings(seed=seed, **SMALL, **settings))  # fmt: skip


def test_replaying_the_chosen_controls_reproduces_the_searched_states() -> None:
    """The reported run is the tracker's own simulation of the chosen controls from the
    clip's first state; it matches the states the search stitched together from its
    windows' rollouts exactly (the solver's warm start is off, so a window's rollout
    depends on its start state alone)."""
    result = _searched()
    plan = result.plan
    assert result.fall_step is None
    assert result.n_steps == len(plan.states) == len(plan.controls) + 1
    nq = result.qpos.shape[1]
    assert np.array_equal(result.qpos, plan.states[:, 1 : 1 + nq])
    # and a plain mj_step loop on a fresh servo model does the same
    model, _ = scene_model(walk_body())
    servo = servo_model(scene_spec(walk_body()), model, BeamSettings.omega)
    servo.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART
    data = mujoco.MjData(servo.model)
    mujoco.mj_setState(servo.model, data, plan.states[0], STATE_SPEC)
    for control in plan.controls:
        data.ctrl[:] = control
        mujoco.mj_step(servo.model, data)
    np.testing.assert_array_equal(data.qpos, plan.states[-1, 1 : 1 + nq])


def test_search_never_ends_worse_than_its_nominal_plan_and_applies_no_force() -> None:
    """The chosen history costs at most what the fixed nominal plan does (measured over
    0.3 s with 8 rollouts per window: 0.0095 against 0.0283, joints 24.4 mm mean), and
    nothing but the motors and the floor acts."""
    result = _searched()
    assert result.plan.cost <= result.plan.nominal_cost
    assert np.isfinite(result.plan.cost)
    report = tracking_report(result)
    assert report["residual_force_mean_pct_bw"] == 0.0
    assert not report["residual_assistance"]
    assert np.all(result.residual == 0.0)
    assert "beam search" in report["controller"]
    assert report["mean_joint_error_mm"] < 35.0


def test_search_is_deterministic_for_a_seed() -> None:
    same, other = _searched(0), _searched(1)
    again = track(walk(), walk_body(), residual=False, duration=SLICE,
                  planner=BeamSettings(seed=0, **SMALL))  # fmt: skip
    np.testing.assert_array_equal(again.plan.controls, same.plan.controls)
    assert not np.array_equal(other.plan.controls, same.plan.controls)


def test_swing_clearance_raises_only_the_swing_foot() -> None:
    """At mid-swing the lifted reference's swing foot is at least about ``clearance`` above
    the floor; planted frames and the clip's body positions stay as they were."""
    built = walk_body()
    model, _ = scene_model(built)
    clip = walk().slice(0, round(1.2 * walk().fps) + 1)
    reference = reference_motion(clip, built, model, model.opt.timestep)
    lifted = lifted_swing(reference, model, built.mapping, 0.03)
    np.testing.assert_array_equal(lifted.body_pos, reference.body_pos)
    phases = swing_phases(reference, model)
    skimming = 0
    for side, name in enumerate(SIDES):
        feet = [model.body(f"{b}_{name}").id for b in FOOT]
        lowest = reference.clearance[:, feet].min(axis=1)
        # mid-swing, where the clip's foot comes within 1 cm of the floor (in the swings
        # that start and end within the clip)
        inside = np.zeros(reference.n_steps, dtype=bool)
        for start, stop in true_runs(~np.isnan(phases[side])):
            inside[start:stop] = 0 < start and stop < reference.n_steps
        low = np.flatnonzero(inside & (np.abs(phases[side] - 0.5) < 0.1) & (lowest < 0.01))
        skimming += low.size
        raised = lifted.clearance[low][:, feet].min(axis=1)
        assert np.all(raised > 0.03 * np.sin(np.pi * 0.4) - 0.005)
        leg = LegSolver(model, built.mapping, name).adr
        for start, stop in true_runs(np.isnan(phases[side])):  # well inside stance
            far = np.arange(start + 30, stop - 30)
            assert np.all(np.abs(lifted.qpos[far][:, leg] - reference.qpos[far][:, leg]) < 1e-3)
    assert skimming > 0  # the clip's own swing feet skim the floor
    assert lifted_swing(reference, model, built.mapping, 0.0) is reference


def test_beam_settings_refuse_nonsense(tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match="samples"):
        BeamSettings(survivors=4, samples=6)
    with pytest.raises(ValueError, match="window"):
        BeamSettings(window=0.0)
    with pytest.raises(ValueError, match="residual"):
        track(walk(), walk_body(), residual=True, planner=BeamSettings())
    argv = ["track", "--demo", "--planner", "beam", "--residual", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "--no-residual" in capsys.readouterr().err
    argv = ["track", "--demo", "--no-residual", "--planner", "beam", "--survivors", "0",
            "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 2
    assert "survivors" in capsys.readouterr().err
