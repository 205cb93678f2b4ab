"""Tracking the bundled walk (or a clip) with each controller: accuracy, falls, speed.

Run:  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/tracking_modes.py \\
          [CLIP] [--duration S] [--threads T] \\
          [--modes greedy,consistent,residual,residual-consistent,lqr]

Modes (each on the same clip and body, one after the other):

- ``greedy``: the inverse-dynamics controller without residual (a baseline: it falls);
- ``consistent``: the same on the residual-reduced reference (``consistent=True``);
- ``residual``: the residual assist; ``residual-consistent``: on the residual-reduced
  reference;
- ``lqr``: the LQR planner around the ``residual-consistent`` run (no residual; --threads
  linearize).

Per mode: time tracked (fall or not), mean joint-position error and per body group, the
reference's own residual before and after the residual reduction, the residual applied,
and the wall time per second of motion (its inverse is the real-time factor). Timings
depend on what else runs on the machine: compare modes within one run.
"""

from __future__ import annotations

import argparse
import os
import platform

import mujoco

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.motion import read_motion
from skel2mjcf.skel.source import load_model
from skel2mjcf.tracking import LqrPlanner, track, tracking_report
from skel2mjcf.tracking.lqr import LqrSettings

MODES = ("greedy", "consistent", "residual", "residual-consistent", "lqr")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("clip", nargs="?", default=str(demo_walk_path()))
    parser.add_argument("--duration", type=float, help="track only the first S s")
    parser.add_argument("--threads", type=int, default=LqrSettings.threads)
    parser.add_argument("--modes", default=",".join(MODES))
    args = parser.parse_args()
    modes = args.modes.split(",")
    clip = read_motion(args.clip)
    built = build_from_model(clip.subject_betas, model=load_model(None, clip.gender or "male"),
                  skin=False, bones=False)  # fmt: skip
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"MuJoCo {mujoco.__version__}; clip {clip.source}, {clip.duration:.2f} s")  # fmt: skip
    runs = {
        "greedy": {"residual": False},
        "consistent": {"residual": False, "consistent": True},
        "residual": {"residual": True},
        "residual-consistent": {"residual": True, "consistent": True},
        "lqr": {"residual": False, "planner": LqrPlanner(LqrSettings(threads=args.threads))},
    }  # fmt: skip
    for mode in modes:
        report = tracking_report(track(clip, built, duration=args.duration, progress=print,
                                       **runs[mode]))  # fmt: skip
        fell = f"fell at {report['fall_time_s']:.2f} s" if report["fell"] else "no fall"
        error = report["mean_joint_error_mm"]
        groups = report["group_mean_error_mm"] or {}
        print(
            f"{mode}: {report['seconds_tracked']:.2f}/{report['clip_duration_s']:.2f} s "
            f"({fell}{', DIVERGED' if report['diverged'] else ''}); joint error "
            f"{'-' if error is None else f'{error:.1f}'} mm ("
            + ", ".join(f"{k} {v:.0f}" for k, v in groups.items())
            + f"); reference residual {report['raw_reference_residual_force_pct_bw']['mean']:.1f}"
            f" -> {report['reference_residual_force_pct_bw']['mean']:.1f} % BW mean; residual "
            f"applied {report['residual_force_mean_pct_bw']} % BW mean; "
            f"{report['wall_time_per_motion_second']:.1f} s wall per s of motion",
            flush=True,
        )


if __name__ == "__main__":
    main()
