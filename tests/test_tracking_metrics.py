"""Foot skating in ``report.json``: the run's total and the figure per stance, and the summary
of many runs."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.tracking.metrics import MIN_STANCE_S, STANCE_GAP_S, foot_skating, stances
from skel2mjcf.tracking.summary import summary_rows, summary_table

DT = 0.002


def _contact(*runs: tuple[float, float], seconds: float = 2.0) -> np.ndarray:
    """Whether a foot touches the floor at each step: True over each ``(start, stop)`` s."""
    times = np.arange(round(seconds / DT)) * DT
    return np.any([(start <= times) & (times < stop) for start, stop in runs], axis=0)


def test_stances_bridge_flicker_and_drop_touches() -> None:
    gap, touch = 0.4 * STANCE_GAP_S, 0.5 * MIN_STANCE_S
    contact = _contact((0.0, 0.3), (0.3 + gap, 0.6), (0.8, 0.8 + touch), (1.0, 1.5))
    assert [(a * DT, b * DT) for a, b in stances(contact, DT)] == [
        pytest.approx((0.0, 0.6)),
        pytest.approx((1.0, 1.5)),
    ]
    # a gap just longer than the bridge splits the stance
    split = _contact((0.0, 0.3), (0.3 + 1.5 * STANCE_GAP_S, 0.6))
    assert len(stances(split, DT)) == 2


def test_skating_total_and_per_stance() -> None:
    """Right foot: two stances sliding 10 mm/s for 0.5 s (5 mm each) and a touch sliding
    0.1 m/s for 0.04 s (4 mm, in the total only); left foot: one stance sliding 2 mm."""
    slip = np.full((1000, 2), np.nan)  # 2 s
    slip[0:250, 0] = 0.01
    slip[500:750, 0] = 0.01
    slip[850:870, 0] = 0.1
    slip[100:600, 1] = 0.002
    skating = foot_skating(slip, DT)
    assert skating["total_mm"] == {"right": pytest.approx(14.0), "left": pytest.approx(2.0)}
    assert skating["per_stance_mm"] == {"stances": 3, "mean": pytest.approx(4.0),
                                        "max": pytest.approx(5.0)}  # fmt: skip
    none = foot_skating(np.full((10, 2), np.nan), DT)
    assert none["per_stance_mm"] == {"stances": 0, "mean": 0.0, "max": 0.0}


def _report(residual: bool, skating: dict | None) -> dict:
    report = {"residual_assistance": residual, "fell": False, "diverged": False,
              "mean_joint_error_mm": 10.0, "seconds_tracked": 1.0,
              "wall_time_per_motion_second": 1.0}  # fmt: skip
    if skating is not None:
        report["foot_skating_per_stance_mm"] = skating
    return report


def test_summary_weighs_skating_by_stances() -> None:
    """Two runs of 2 and 6 stances (mean 8 and 4 mm): 5 mm per stance; a report written
    before the figure existed counts for the rest, not for skating."""
    reports = [_report(True, {"stances": 2, "mean": 8.0, "max": 9.0}),
               _report(True, {"stances": 6, "mean": 4.0, "max": 7.0}),
               _report(True, None), _report(False, None)]  # fmt: skip
    rows = {row["mode"]: row for row in summary_rows(reports)}
    assert rows["residual"]["skating_mm_per_stance"] == pytest.approx(5.0)
    assert rows["residual"]["clips"] == 3
    assert rows["no residual"]["skating_mm_per_stance"] is None
    table = summary_table(reports).splitlines()
    assert "skating mm/stance" in table[0]
    assert "5.0" in table[1] and table[2].split()[-2] == "-"
