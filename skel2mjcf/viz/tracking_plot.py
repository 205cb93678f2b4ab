"""A picture of a tracking run: errors, residual and ground forces over time (PNG).

matplotlib is an optional dependency (``pip install skel2mjcf[plot]``); it is imported
only here, with a clear error when it is missing.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError(
            "plotting tracking errors needs matplotlib: pip install 'skel2mjcf[plot]'"
        ) from exc
    return plt


def plot_reports(reports: Mapping[str, dict], path: str | Path) -> Path:
    """Plot the per-frame series of one or more ``report.json`` dicts (label -> report):
    mean joint error and root error (mm), residual force (% body weight) and vertical
    ground reaction force per foot (body weights) over time. Diverged runs, whose series
    are invalid, are left out."""
    plt = _pyplot()
    figure, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for label, report in reports.items():
        frames = report["per_frame"]
        if frames is None:
            continue
        times = frames["time_s"]
        axes[0].plot(times, frames["joint_error_mm"], label=label)
        axes[1].plot(times, frames["root_error_mm"], label=label)
        axes[2].plot(times, frames["residual_force_pct_bw"], label=label)
        for side, style in (("right", "-"), ("left", "--")):
            axes[3].plot(times, frames["ground_force_bw"][side], style, label=f"{label} {side}")
        if report["fell"]:
            for axis in axes:
                axis.axvline(report["fall_time_s"], color="k", linestyle=":", linewidth=1)
    axes[0].set_ylabel("mean joint error (mm)")
    axes[1].set_ylabel("root error (mm)")
    axes[2].set_ylabel("residual force (% BW)")
    axes[3].set_ylabel("vertical GRF (BW)")
    axes[3].set_xlabel("time (s)")
    axes[0].legend()
    axes[3].legend(fontsize="small")
    first = next(iter(reports.values()))
    axes[0].set_title(f"tracking {first['source']}")
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
