"""The summary of many tracking runs, in the shape the field reports tracking.

Per mode (residual, no residual): how many clips, the success rate (the share tracked to
the end without a fall or a divergence), the mean joint-position error (MPJPE, mm, mean
over the runs with valid metrics, the tracked part of each), the foot skating per stance
(mm, the mean over every stance of the runs, from their ``foot_skating_per_stance_mm``;
reports written before that figure existed are left out) and the real-time factor
(simulated seconds per wall-clock second over all runs; above 1 is faster than real time).
PHC (Luo et al. 2023), for example, reports success rate and MPJPE on AMASS.
"""

from __future__ import annotations

from collections.abc import Iterable


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _skating_per_stance(runs: list[dict]) -> float | None:
    """The mean distance slid per stance (mm) over every stance of ``runs``."""
    figures = [r["foot_skating_per_stance_mm"] for r in runs
               if r.get("foot_skating_per_stance_mm") is not None]  # fmt: skip
    count = sum(f["stances"] for f in figures)
    return sum(f["mean"] * f["stances"] for f in figures) / count if count else None


def summary_rows(reports: Iterable[dict]) -> list[dict]:
    """One row per mode of ``reports`` (``report.json`` dictionaries): ``mode``, ``clips``,
    ``success_rate`` (0-1), ``mean_joint_error_mm`` and ``skating_mm_per_stance`` (None
    without a valid run) and ``real_time_factor``."""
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
            "mean_joint_error_mm": _mean(errors),
            "skating_mm_per_stance": _skating_per_stance(runs),
            "real_time_factor": simulated / wall if wall > 0 else None,
        })  # fmt: skip
    return rows


def summary_table(reports: Iterable[dict]) -> str:
    """:func:`summary_rows` as a fixed-width text table."""
    lines = [f"{'mode':<12} {'clips':>5} {'success':>8} {'MPJPE mm':>9} "
             f"{'skating mm/stance':>17} {'real time':>10}"]  # fmt: skip
    for row in summary_rows(reports):
        error, skating = row["mean_joint_error_mm"], row["skating_mm_per_stance"]
        factor = row["real_time_factor"]
        lines.append(
            f"{row['mode']:<12} {row['clips']:>5} {100 * row['success_rate']:>7.0f}% "
            f"{'-' if error is None else f'{error:.1f}':>9} "
            f"{'-' if skating is None else f'{skating:.1f}':>17} "
            f"{'-' if factor is None else f'{factor:.2f}x':>10}"
        )
    return "\n".join(lines)
