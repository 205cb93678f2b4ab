"""The summary of many tracking runs, in the shape the field reports tracking.

Per mode (residual, no residual): how many clips, the success rate (the share tracked to
the end without a fall or a divergence), the mean joint-position error (MPJPE, mm, mean
over the runs with valid metrics, the tracked part of each) and the real-time factor
(simulated seconds per wall-clock second over all runs; above 1 is faster than real time).
PHC (Luo et al. 2023), for example, reports success rate and MPJPE on AMASS.
"""

from __future__ import annotations

from collections.abc import Iterable


def summary_rows(reports: Iterable[dict]) -> list[dict]:
    """One row per mode of ``reports`` (``report.json`` dictionaries): ``mode``, ``clips``,
    ``success_rate`` (0-1), ``mean_joint_error_mm`` (None without a valid run) and
    ``real_time_factor``."""
    by_mode: dict[str, list[dict]] = {}
    for report in reports:
        mode = "residual" if report["residual_assistance"] else "no residual"
        by_mode.setdefault(mode, []).append(report)
    rows = []
    for mode, runs in by_mode.items():
        success = [not r["fell"] and not r["diverged"] for r in runs]
        errors = [r["mean_joint_error_mm"] for r in runs if r["mean_joint_error_mm"] is not None]
        simulated = sum(r["seconds_tracked"] for r in runs)
        wall = sum(r["wall_time_per_motion_second"] * r["seconds_tracked"] for r in runs)
        rows.append({
            "mode": mode,
            "clips": len(runs),
            "success_rate": sum(success) / len(runs),
            "mean_joint_error_mm": sum(errors) / len(errors) if errors else None,
            "real_time_factor": simulated / wall if wall > 0 else None,
        })  # fmt: skip
    return rows


def summary_table(reports: Iterable[dict]) -> str:
    """:func:`summary_rows` as a fixed-width text table."""
    lines = [f"{'mode':<12} {'clips':>5} {'success':>8} {'MPJPE mm':>9} {'real time':>10}"]
    for row in summary_rows(reports):
        error = row["mean_joint_error_mm"]
        factor = row["real_time_factor"]
        lines.append(
            f"{row['mode']:<12} {row['clips']:>5} {100 * row['success_rate']:>7.0f}% "
            f"{'-' if error is None else f'{error:.1f}':>9} "
            f"{'-' if factor is None else f'{factor:.2f}x':>10}"
        )
    return "\n".join(lines)
