"""Tracking the bundled walk (or a clip) with each controller: accuracy, falls, speed.

Run:  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/tracking_mpc.py \\
          [CLIP] [--duration S] [--samples N] [--horizon S] [--noise RAD] [--replan K] \\
          [--threads T] [--survivors K] [--window S] [--beam-samples N] \\
          [--modes greedy,placement,consistent,residual,residual-consistent,lqr,mpc,beam,rollout]

Modes (each on the same clip and body, one after the other):

- ``greedy``: the inverse-dynamics controller without residual;
- ``placement``: the same with foot-placement balance feedback (``PlacementGains()``);
- ``consistent``: the same on the residual-reduced reference (``consistent=True``);
- ``residual``: the residual assist; ``residual-consistent``: on the residual-reduced
  reference;
- ``lqr``: the time-varying LQR around the ``residual-consistent`` run (no residual;
  --threads linearize);
- ``mpc``: predictive sampling over servo rollouts (no residual; --samples, --horizon,
  --noise, --replan, --threads);
- ``beam``: the offline beam search over servo rollouts (no residual; --survivors,
  --window, --beam-samples rollouts per window, --threads);
- ``rollout``: the raw ``mujoco.rollout`` rate of the planning model (steps per second of
  --samples rollouts of --horizon s, --threads threads), the planner's budget.

Per mode: time tracked (fall or not), mean joint-position error and per body group, the
reference's own residual before and after the residual reduction, the residual applied,
and the wall time per second of motion (its inverse is the real-time factor). Timings
depend on what else runs on the machine: compare modes within one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import mujoco.rollout
import numpy as np

from skel2mjcf.bundled import demo_walk_path
from skel2mjcf.mjcf import build
from skel2mjcf.model_source import load_model
from skel2mjcf.motion import read_motion
from skel2mjcf.tracking import track, tracking_report
from skel2mjcf.tracking.beam import BeamSettings
from skel2mjcf.tracking.lqr import LqrSettings
from skel2mjcf.tracking.mpc import PlannerSettings
from skel2mjcf.tracking.placement import PlacementGains
from skel2mjcf.tracking.servo import servo_model
from skel2mjcf.tracking.tracker import scene_model, scene_spec

MODES = ("greedy", "placement", "consistent", "residual", "residual-consistent", "lqr", "mpc",
         "beam", "rollout")  # fmt: skip


def rollout_rate(built, settings: PlannerSettings) -> float:
    """Simulation steps per wall-clock second of ``settings.samples`` rollouts of the
    planning model from its ``stand`` keyframe (median of 5 batches)."""
    model, _ = scene_model(built)
    servo = servo_model(scene_spec(built), model)
    data = mujoco.MjData(servo.model)
    data.qpos[:] = servo.model.key("stand").qpos
    mujoco.mj_forward(servo.model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(servo.model, spec))
    mujoco.mj_getState(servo.model, data, state, spec)
    steps = round(settings.horizon / servo.model.opt.timestep)
    controls = np.repeat(data.qpos[servo.model.jnt_qposadr[servo.model.actuator_trnid[:, 0]]]
                         [None, None], settings.samples, axis=0).repeat(steps, axis=1)  # fmt: skip
    datas = [mujoco.MjData(servo.model) for _ in range(settings.threads)]
    times = []
    with mujoco.rollout.Rollout(nthread=settings.threads) as runner:
        for _ in range(6):
            start = time.perf_counter()
            runner.rollout([servo.model], datas, state[None], controls)
            times.append(time.perf_counter() - start)
    return settings.samples * steps / float(np.median(times[1:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("clip", nargs="?", default=str(demo_walk_path()))
    parser.add_argument("--duration", type=float, help="track only the first S s")
    parser.add_argument("--samples", type=int, default=PlannerSettings.samples)
    parser.add_argument("--horizon", type=float, default=PlannerSettings.horizon)
    parser.add_argument("--noise", type=float, default=PlannerSettings.noise)
    parser.add_argument("--replan", type=int, default=PlannerSettings.replan_steps)
    parser.add_argument("--threads", type=int, default=PlannerSettings.threads)
    parser.add_argument("--survivors", type=int, default=BeamSettings.survivors)
    parser.add_argument("--window", type=float, default=BeamSettings.window)
    parser.add_argument("--beam-samples", type=int, default=BeamSettings.samples)
    parser.add_argument("--modes", default=",".join(MODES))
    args = parser.parse_args()
    modes = args.modes.split(",")
    clip = read_motion(args.clip)
    built = build(clip.subject_betas, model=load_model(None, clip.gender or "male"),
                  skin=False, bones=False)  # fmt: skip
    settings = PlannerSettings(samples=args.samples, horizon=args.horizon, noise=args.noise,
                               replan_steps=args.replan, threads=args.threads)  # fmt: skip
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"MuJoCo {mujoco.__version__}; clip {clip.source}, {clip.duration:.2f} s")  # fmt: skip
    runs = {
        "greedy": {"residual": False},
        "placement": {"residual": False, "placement": PlacementGains()},
        "consistent": {"residual": False, "consistent": True},
        "residual": {"residual": True},
        "residual-consistent": {"residual": True, "consistent": True},
        "lqr": {"residual": False, "planner": LqrSettings(threads=args.threads)},
        "mpc": {"residual": False, "planner": settings},
        "beam": {"residual": False, "planner": BeamSettings(
            survivors=args.survivors, samples=args.beam_samples, window=args.window,
            threads=args.threads)},
    }  # fmt: skip
    for mode in modes:
        if mode == "rollout":
            rate = rollout_rate(built, settings)
            print(f"rollout: {settings.samples} x {args.horizon:g} s, {settings.threads} "
                  f"threads: {rate:,.0f} steps/s")  # fmt: skip
            continue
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
