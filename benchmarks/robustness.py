"""Does a tracking result hold under small changes of its inputs? The success table.

Run:  OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/robustness.py CLIP... \\
          [--duration S] [--only NAME,...] [--threads T] [--json OUT.json]

Each ``CLIP`` is a SKEL clip (``.npz``/``.pkl``, e.g. the bundled walk
``skel2mjcf/data/motions/synthetic_walk.npz``) or ``MOTION.mot,MODEL.osim[,BELT]``: an
OpenSim trial with the model it was solved on and its treadmill's speed (m/s; default:
``auto``), converted with ``--fit-betas`` as ``skel2mjcf convert`` would. Each clip is
tracked without residual (the default mode of ``skel2mjcf track``: the time-varying LQR,
props ``auto``) unperturbed and with each perturbation of :data:`PERTURBATIONS`:

* **belt ±5 %**: the clip's speed over the ground ±5 %: the belt added by the conversion
  (the given or detected one) changed by ±5 % of the speed the clip then travels at (a clip
  on the ground gets a belt of ±5 % of its own speed);
* **stature ±2 cm**: an OpenSim trial converted again with ``--stature`` of the fitted
  stature ±2 cm; a SKEL clip's β moved to the nearest shape that much taller or shorter;
* **β + N(0, 0.1²)**: every β of the clip plus Gaussian noise (seed 0);
* **seed**: the tracker has no random state of its own, so another seed draws a constant
  offset N(0, (0.5°)²) for each joint angle of the clip (not the root);
* **friction ±20 %**: the floor's sliding friction (MuJoCo's default 1, which the floor's
  priority makes that of every foot contact) ±20 %. The floor's ``solref`` is a constant of
  the tracker that no public option changes, so it is not perturbed.

A run succeeds when it does not fall, tracks the whole span and its MPJPE is at most 20 %
above the unperturbed run's (a smaller error is no failure). One row per clip and
perturbation: fell, seconds tracked, MPJPE and its change, the mean pelvis (root) error
(a body that keeps its feet but falls behind or drifts has a large one), success; then the
success count per clip. The load average is
printed with each row: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from skel2mjcf.convert.betas_fit import betas_with_stature, stature
from skel2mjcf.convert.pipeline import (
    AUTO,
    ConversionOptions,
    convert_motion,
    load_clip_for_tracking,
)
from skel2mjcf.convert.props import props_for_tracking
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.scene import FLOOR_NAME
from skel2mjcf.motion import MotionClip
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_RANGES, NUM_BETAS
from skel2mjcf.skel.source import load_model
from skel2mjcf.tracking.lqr import LqrSettings
from skel2mjcf.tracking.lqr_planner import LqrPlanner
from skel2mjcf.tracking.metrics import tracking_report
from skel2mjcf.tracking.tracker import track

#: MuJoCo's default sliding friction, the floor's unless perturbed.
FLOOR_FRICTION = 1.0
#: Allowed relative increase of MPJPE over the unperturbed run.
MPJPE_TOLERANCE = 0.2
BETA_NOISE = 0.1
POSE_JITTER_RAD = np.deg2rad(0.5)


@dataclass(frozen=True)
class Perturbation:
    """One change of the inputs: ``belt`` (relative change of the clip's speed over the
    ground), ``stature_m`` (m), ``beta_noise`` (σ of the noise added to β), ``seed`` (of the
    noise; a seed with no β noise jitters the joint angles) and ``friction`` (relative
    change of the floor's friction)."""

    name: str
    belt: float = 0.0
    stature_m: float = 0.0
    beta_noise: float = 0.0
    seed: int | None = None
    friction: float = 0.0


PERTURBATIONS = (
    Perturbation("none"),
    Perturbation("belt -5 %", belt=-0.05),
    Perturbation("belt +5 %", belt=0.05),
    Perturbation("stature -2 cm", stature_m=-0.02),
    Perturbation("stature +2 cm", stature_m=0.02),
    Perturbation("β + N(0, 0.1²)", beta_noise=BETA_NOISE, seed=0),
    Perturbation("seed 1", seed=1),
    Perturbation("friction -20 %", friction=-0.2),
    Perturbation("friction +20 %", friction=0.2),
)


@dataclass(frozen=True)
class Source:
    """Where a clip comes from: a SKEL clip (``osim`` None) or an OpenSim trial with its
    model and belt speed (m/s or :data:`AUTO`)."""

    path: str
    osim: str | None = None
    belt: float | str = AUTO

    @classmethod
    def parse(cls, text: str) -> Source:
        parts = text.split(",")
        if len(parts) == 1:
            return cls(parts[0])
        belt = float(parts[2]) if len(parts) > 2 else AUTO
        return cls(parts[0], parts[1], belt)

    @property
    def name(self) -> str:
        return Path(self.path).stem


@dataclass(frozen=True)
class Prepared:
    """A clip ready to track: the clip, the subject's mass (kg, or None: the body's own)
    and the floor friction to track it on."""

    clip: MotionClip
    mass: float | None
    friction: float = FLOOR_FRICTION


def ground_speed(report: dict) -> float:
    """The clip's speed over the ground after its conversion (m/s): the pelvis's own travel
    plus the belt added."""
    treadmill = report["treadmill"]
    return treadmill["pelvis_travel_speed_m_s"] + (treadmill["belt_speed_m_s"] or 0.0)


def perturbed_belt(report: dict, change: float) -> float:
    """The belt (m/s) that changes the clip's ground speed by ``change`` (relative)."""
    return (report["treadmill"]["belt_speed_m_s"] or 0.0) + change * ground_speed(report)


def jittered(clip: MotionClip, seed: int) -> MotionClip:
    """``clip`` with a constant offset N(0, (0.5°)²) on each joint angle (not the root's
    three), kept inside the DOFs' ranges."""
    rng = np.random.default_rng(seed)
    poses = clip.poses.copy()
    poses[:, 3:] = np.clip(
        poses[:, 3:] + rng.normal(0.0, POSE_JITTER_RAD, poses.shape[1] - 3),
        DOF_RANGES[3:, 0], DOF_RANGES[3:, 1],
    )  # fmt: skip
    return clip.replace(poses=poses)


def noisy_betas(clip: MotionClip, sigma: float, seed: int) -> MotionClip:
    """``clip`` with N(0, σ²) added to each β."""
    rng = np.random.default_rng(seed)
    return clip.replace(betas=np.asarray(clip.subject_betas) + rng.normal(0.0, sigma, NUM_BETAS))


def prepare(source: Source, perturbation: Perturbation, reference: SkelReference) -> Prepared:
    """The clip of ``source`` with ``perturbation`` applied (see the module doc)."""
    friction = FLOOR_FRICTION * (1.0 + perturbation.friction)
    if source.osim is None:
        clip, mass = load_clip_for_tracking(source.path, ConversionOptions())
        if perturbation.belt:
            moved_as_is = ConversionOptions(treadmill_speed=0.0, floor="keep", lowpass_hz=0.0)
            report = convert_motion(source.path, moved_as_is)[1]
            changed = ConversionOptions(treadmill_speed=perturbation.belt * ground_speed(report),
                                        floor="keep", lowpass_hz=0.0)  # fmt: skip
            clip = convert_motion(source.path, changed)[0]
        if perturbation.stature_m:
            tall = stature(reference, clip.subject_betas) + perturbation.stature_m
            clip = clip.replace(betas=betas_with_stature(reference, clip.subject_betas, tall))
    else:
        options = ConversionOptions(osim=source.osim, fit_betas=True,
                                    treadmill_speed=source.belt)  # fmt: skip
        clip, report = convert_motion(source.path, options)
        if perturbation.belt:
            belt = perturbed_belt(report, perturbation.belt)
            clip, _ = convert_motion(source.path, replace(options, treadmill_speed=belt))
        if perturbation.stature_m:
            tall = report["stature_m"] + perturbation.stature_m
            clip, _ = convert_motion(source.path, replace(options, stature_m=tall))
        mass = report["mass_kg"]
    if perturbation.beta_noise:
        clip = noisy_betas(clip, perturbation.beta_noise, perturbation.seed or 0)
    elif perturbation.seed is not None:
        clip = jittered(clip, perturbation.seed)
    return Prepared(clip, mass, friction)


def run(prepared: Prepared, duration: float | None, threads: int) -> dict:
    """Track ``prepared`` as ``skel2mjcf track --no-residual`` would; its report."""
    clip = prepared.clip
    gender = clip.gender or "male"
    model = load_model(None, gender)
    built = build_from_model(np.asarray(clip.subject_betas), model=model, skin=False,
                             bones=False, mass=prepared.mass)  # fmt: skip
    built.spec.worldbody.add_geom(
        name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
        friction=[prepared.friction, 0.005, 0.0001],
    )  # fmt: skip
    clip = props_for_tracking(clip, "auto", built.skel_model)
    result = track(clip, built, residual=False, duration=duration,
                   planner=LqrPlanner(LqrSettings(threads=threads)))  # fmt: skip
    return tracking_report(result)


def succeeded(report: dict, baseline: dict | None) -> bool:
    """No fall or divergence, the whole span tracked, MPJPE at most 20 % above
    ``baseline``'s (the unperturbed run itself: no fall and the whole span)."""
    whole = report["seconds_tracked"] >= report["clip_duration_s"] - 2 * report["timestep_s"]
    held = not report["fell"] and not report["diverged"] and whole
    if baseline is None:
        return held
    change = report["mean_joint_error_mm"] / baseline["mean_joint_error_mm"] - 1.0
    return held and change <= MPJPE_TOLERANCE


def row(clip: str, perturbation: str, report: dict, baseline: dict | None, wall: float) -> str:
    """One markdown row."""
    mpjpe = report["mean_joint_error_mm"]
    change = (
        "–" if baseline is None else f"{100 * (mpjpe / baseline['mean_joint_error_mm'] - 1):+.0f} %"
    )
    fell = "no" if not report["fell"] else f"at {report['fall_time_s']:.2f} s"
    ok = "yes" if succeeded(report, baseline) else "**no**"
    return (f"| {clip} | {perturbation} | {fell} | {report['seconds_tracked']:.2f} / "
            f"{report['clip_duration_s']:.2f} | {mpjpe:.1f} | {change} | "
            f"{report['root_position_error_mm']['mean']:.0f} | {ok} | {wall:.0f} | "
            f"{os.getloadavg()[0]:.1f} |")  # fmt: skip


HEADER = ("| clip | perturbation | fell | tracked (s) | MPJPE (mm) | vs none | root (mm) | "
          "success | wall (s) | load |\n|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("clips", nargs="+", help="CLIP.npz or MOTION.mot,MODEL.osim[,BELT]")
    parser.add_argument("--duration", type=float, help="track only the first S s")
    parser.add_argument("--only", help="comma-separated perturbation names")
    parser.add_argument("--threads", type=int, default=2, help="threads of the planner")
    parser.add_argument("--json", help="write every report's summary here")
    args = parser.parse_args()
    chosen = [p for p in PERTURBATIONS if not args.only or p.name in args.only.split(",")]
    if chosen[0].name != "none":
        chosen.insert(0, PERTURBATIONS[0])
    reference = SkelReference(load_model(None, "male"))
    print(f"load average at the start: {os.getloadavg()}", flush=True)
    rows, summaries, counts = [], [], {}
    for text in args.clips:
        source = Source.parse(text)
        baseline = None
        for perturbation in chosen:
            start = time.perf_counter()
            report = run(prepare(source, perturbation, reference), args.duration, args.threads)
            wall = time.perf_counter() - start
            line = row(source.name, perturbation.name, report, baseline, wall)
            print(line, flush=True)
            rows.append(line)
            summaries.append({"clip": source.name, "perturbation": perturbation.name,
                              **{k: report[k] for k in ("fell", "seconds_tracked",
                                                        "clip_duration_s", "mean_joint_error_mm",
                                                        "root_position_error_mm")},
                              "success": succeeded(report, baseline)})  # fmt: skip
            if baseline is None:
                baseline = report
            else:
                done, total = counts.get(source.name, (0, 0))
                counts[source.name] = (done + succeeded(report, baseline), total + 1)
    span = f"the first {args.duration:g} s" if args.duration else "whole clips"
    print(f"\nload average at the end: {os.getloadavg()}; tracked: {span}\n")
    print(HEADER)
    print("\n".join(rows))
    print()
    for name, (done, total) in counts.items():
        print(f"{name}: {done} of {total} perturbations succeed")
    if args.json:
        Path(args.json).write_text(json.dumps(summaries, indent=1) + "\n")


if __name__ == "__main__":
    main()
