"""Speed of the default tracker (no residual, the time-varying LQR) against plain physics.

For each clip (default: the bundled walk; any motion file ``skel2mjcf track`` reads, e.g. a
converted OpenSim trial), in one process and one run:

1. **Plain physics**: ``mujoco.mj_step`` of the same scene model (floor, 2 ms steps) from
   the clip's first pose, zero controls, restarted every 0.5 s of simulated time;
   ``--physics-steps`` steps (default 5000), best of three rounds. Its wall time per
   second of simulated motion is the unit the tracker is measured in.
2. **Tracking**: :func:`skel2mjcf.tracking.track` with ``LqrPlanner(LqrSettings(threads=
   --threads, stride=--stride))``, its wall time split into stages: the reference and
   its residual reduction passes (``followed_path``, ``offset_reference`` and the
   reference's own residual; ``reference_motion`` in versions before the split), the
   residual-assisted closed loop, the LQR's linearization and Riccati recursion, its
   closed-loop trials, and the final closed loop.

It prints, per clip, the wall time per second of motion, that over plain physics's (the
ratio, which other load on the machine changes less than the wall time), the stages, the
error, whether it fell, and the regulator kept; the machine's load average
(``os.getloadavg``) before and after each clip; and the longest wall-time gap between two
progress lines.

Run:  ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/tracking_speed.py
[CLIP ...] [--threads 2] [--stride K] [--physics-steps 5000]``
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np

from skel2mjcf.convert.pipeline import clip_mass
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.motion import read_motion
from skel2mjcf.skel.source import load_model
from skel2mjcf.tracking import LqrPlanner, lqr_planner, tracker, tracking_report
from skel2mjcf.tracking.lqr import LqrSettings

RESTART_S = 0.5  # s of simulated time between restarts of the plain physics run
#: The functions whose wall time is summed into each stage (module, attribute, stage).
TIMED = (
    (tracker, "reference_motion", "reference"),  # the one-stage reference of earlier versions
    (tracker, "followed_path", "reference"),
    (tracker, "offset_reference", "reference"),
    (tracker, "reference_residual", "reference"),
    (lqr_planner, "LqrPolicy", "linearization and Riccati"),
)


def plain_physics_seconds(model: mujoco.MjModel, qpos: np.ndarray, steps: int) -> float:
    """Wall time (s) of ``steps`` plain ``mj_step`` calls per second of simulated motion
    (best of three rounds), from ``qpos`` at rest with zero controls."""
    data = mujoco.MjData(model)
    restart = max(1, round(RESTART_S / model.opt.timestep))
    best = np.inf
    for _ in range(3):
        begin = time.perf_counter()
        for i in range(steps):
            if i % restart == 0:
                mujoco.mj_resetData(model, data)
                data.qpos[:] = qpos
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - begin)
    return best / (steps * model.opt.timestep)


def timed(stages: dict[str, float], stage: str, inner: Callable) -> Callable:
    """``inner`` with its wall time added to ``stages[stage]``."""

    def wrapper(*args, **kwargs):
        begin = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            stages[stage] += time.perf_counter() - begin

    return wrapper


def measure(path: str, settings: LqrSettings, physics_steps: int) -> None:
    """Track the clip at ``path`` and print its speed against plain physics."""
    clip = read_motion(path)
    built = build_from_model(clip.subject_betas, model=load_model(None, clip.gender or "male"),
                             skin=False, bones=False, mass=clip_mass(path))  # fmt: skip
    model, _ = tracker.scene_model(built)
    qpos0 = built.mapping.qpos_from_skel(clip.poses[:1], clip.trans[:1])[0]
    print(f"{path}: {clip.duration:.2f} s of motion; load average before "
          f"{os.getloadavg()[0]:.2f}", flush=True)  # fmt: skip
    physics = plain_physics_seconds(model, qpos0, physics_steps)
    stages: dict[str, float] = defaultdict(float)
    present = [(module, name, stage) for module, name, stage in TIMED if hasattr(module, name)]
    originals = [(module, name, getattr(module, name)) for module, name, _ in present]
    for module, name, stage in present:
        setattr(module, name, timed(stages, stage, getattr(module, name)))
    trial = lqr_planner.StabilizedRun._trial
    lqr_planner.StabilizedRun._trial = timed(stages, "LQR closed-loop trials", trial)
    lines: list[float] = []

    def progress(line: str) -> None:
        lines.append(time.perf_counter())
        print(f"  | {line}", flush=True)

    try:
        begin = time.perf_counter()
        result = tracker.track(clip, built, residual=False, progress=progress,
                               planner=LqrPlanner(settings))  # fmt: skip
        wall = time.perf_counter() - begin
    finally:
        for module, name, original in originals:
            setattr(module, name, original)
        lqr_planner.StabilizedRun._trial = trial
    report = tracking_report(result)
    assisted = result.assisted.wall_time
    planned = stages["linearization and Riccati"] + stages["LQR closed-loop trials"]
    stages["residual-assisted closed loop"] = assisted - stages["reference"]
    stages["final closed loop"] = wall - assisted - planned
    per_second = wall / clip.duration
    gaps = np.diff([begin, *lines, begin + wall])
    print(f"  plain physics: {physics:.3f} s wall per s of motion "
          f"({1.0 / (model.opt.timestep * physics):.0f} steps/s)")  # fmt: skip
    print(f"  tracking: {wall:.1f} s wall, {per_second:.2f} s per s of motion, "
          f"{per_second / physics:.0f}x plain physics")  # fmt: skip
    for stage, seconds in stages.items():
        print(f"    {stage:32s} {seconds:6.1f} s ({100 * seconds / wall:4.1f} %)")
    print(f"  mean joint error {report['mean_joint_error_mm']:.1f} mm, fell: {report['fell']}, "
          f"regulator kept {report['planner_choice']['kept']}; longest gap between progress "
          f"lines {gaps.max():.1f} s; load average after {os.getloadavg()[0]:.2f}",
          flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("clips", nargs="*", help="motion files (default: the bundled walk)")
    parser.add_argument("--threads", type=int, default=2, help="LQR threads (2)")
    parser.add_argument("--stride", type=int, default=None,
                        help="steps between the LQR's linearizations (LqrSettings')")  # fmt: skip
    parser.add_argument("--physics-steps", type=int, default=5000,
                        help="plain physics steps per round (5000)")  # fmt: skip
    args = parser.parse_args(argv)
    settings = LqrSettings(threads=args.threads)
    if args.stride is not None:
        settings = replace(settings, stride=args.stride)
    for path in args.clips or [str(demo_walk_path())]:
        measure(path, settings, args.physics_steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
