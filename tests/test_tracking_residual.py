"""Ground forces, the residual's bounds, residual reduction of the reference, diverged runs
and the many-clip summary."""

from __future__ import annotations

import numpy as np
import pytest
from tracking_fixtures import standing_clip, walk, walk_body

from skel2mjcf.motion import MotionClip
from skel2mjcf.tracking import track, tracking_report
from skel2mjcf.tracking.consistency import OFFSET_COST, root_correction
from skel2mjcf.tracking.controller import RESIDUAL_FORCE_CAP, capped_residual
from skel2mjcf.tracking.metrics import MEASURED_KEYS
from skel2mjcf.tracking.summary import summary_rows, summary_table


def test_standing_ground_forces_carry_the_body_weight() -> None:
    """Quiet stance: the floor's force on the two feet adds up to the body weight and is
    shared between them (the stand keyframe is nearly symmetric)."""
    report = tracking_report(track(standing_clip(0.5), walk_body(), residual=False))
    force = report["ground_force_bw"]
    assert force["mean_total"] == pytest.approx(1.0, abs=0.02)
    series = report["per_frame"]["ground_force_bw"]
    right, left = np.mean(series["right"][10:]), np.mean(series["left"][10:])
    assert right == pytest.approx(0.5, abs=0.1) and left == pytest.approx(0.5, abs=0.1)


def test_residual_is_capped_at_one_body_weight() -> None:
    weight = 700.0
    big = capped_residual(np.array([3000.0, 0.0, 4000.0, 0.0, 0.0, 10.0]), weight)
    assert np.linalg.norm(big[:3]) == pytest.approx(RESIDUAL_FORCE_CAP * weight)
    assert big[0] / big[2] == pytest.approx(3000.0 / 4000.0)  # direction kept
    assert big[5] == 10.0  # torque under its own cap
    small = np.array([10.0, -20.0, 30.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(capped_residual(small, weight), small)


def test_root_correction_cancels_a_sinusoidal_residual() -> None:
    """A horizontal residual ``F = m·A·sin(ωt)``: the least-squares offset is
    ``D·sin(ωt)`` with ``D = A·ω²/(ω⁴ + c)`` (c the offset cost), to 10 % of D away from
    the ends."""
    mass, gravity, dt, n = 70.0, 9.81, 0.002, 2001
    omega, amplitude = 2 * np.pi, 0.5  # m/s², well under the clip
    times = np.arange(n) * dt
    force = np.zeros((n, 3))
    force[:, 1] = mass * amplitude * np.sin(omega * times)
    force[:, 2] = 100.0  # vertical residual: left alone
    offset = root_correction(force, times, mass, gravity, dt, n)
    size = amplitude * omega**2 / (omega**4 + OFFSET_COST)
    middle = slice(500, 1500)
    np.testing.assert_allclose(offset[middle, 1], size * np.sin(omega * times[middle]),
                               atol=0.1 * size)  # fmt: skip
    assert np.all(offset[:, [0, 2]] == 0.0)


def test_consistent_reference_has_a_smaller_residual() -> None:
    report = tracking_report(track(walk(), walk_body(), residual=True, duration=0.5,
                                   consistent=True))  # fmt: skip
    before = report["raw_reference_residual_force_pct_bw"]["mean"]
    after = report["reference_residual_force_pct_bw"]["mean"]
    # measured: 13.5 -> 2.1 % BW, and 3.3 % BW applied with a 7.6 mm joint error
    assert after < 0.25 * before
    assert report["residual_force_mean_pct_bw"] < 5.0
    assert report["mean_joint_error_mm"] < 15.0 and not report["fell"]
    assert 0.0 < report["max_root_offset_mm"] < 100.0


def _spinning_clip() -> MotionClip:
    """A clip whose pelvis turns 1 rad per frame at 1000 fps: 1000 rad/s from the start."""
    body = walk_body()
    stand = standing_clip(0.01, fps=1000.0)
    poses = np.array(stand.poses[:1].repeat(6, axis=0))
    poses[:, 1] += np.arange(6)  # pelvis rotation
    return MotionClip(poses, stand.trans[:1].repeat(6, axis=0), body.betas, 1000.0,
                      body.gender, "spinning")  # fmt: skip


def test_diverged_run_reports_no_numbers() -> None:
    result = track(_spinning_clip(), walk_body(), residual=True)
    report = tracking_report(result)
    assert report["diverged"] and report["fell"] and not report["metrics_valid"]
    for key in MEASURED_KEYS:
        assert report[key] is None, key


def test_summary_of_many_runs() -> None:
    def run(residual, fell, error, seconds, wall):
        return {"residual_assistance": residual, "fell": fell, "diverged": error is None,
                "mean_joint_error_mm": error, "seconds_tracked": seconds,
                "wall_time_per_motion_second": wall}  # fmt: skip

    reports = [run(False, False, 20.0, 4.0, 2.0), run(False, True, 60.0, 1.0, 2.0),
               run(False, True, None, 0.5, 4.0), run(True, False, 7.0, 2.0, 0.5)]  # fmt: skip
    rows = {row["mode"]: row for row in summary_rows(reports)}
    assert rows["no residual"]["clips"] == 3
    assert rows["no residual"]["success_rate"] == pytest.approx(1 / 3)
    assert rows["no residual"]["mean_joint_error_mm"] == pytest.approx(40.0)
    assert rows["no residual"]["real_time_factor"] == pytest.approx(5.5 / 12.0)
    assert rows["residual"]["real_time_factor"] == pytest.approx(2.0)
    table = summary_table(reports)
    assert "33%" in table and "40.0" in table and "2.00x" in table
