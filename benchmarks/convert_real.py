"""Check ``skel2mjcf convert`` on real OpenSim results against the model's own kinematics.

Usage (files outside the repository; the public OpenSim example pipelines work):

    python benchmarks/convert_real.py MOTION.mot MODEL.osim [--treadmill] [--fit-betas]
        [--static STATIC.trc]

Prints (and with ``--json`` writes) what the conversion must get right:

* the direction of each thigh, shank, upper arm and forearm (joint centre to joint
  centre) of the converted clip against the OpenSim model's forward kinematics of the
  *unfiltered* file, after one global rotation (Kabsch over all frames and segments);
* the knee range and every DOF inside SKEL's ranges; arm direction from straight down;
* the lowest foot skin point of each step (it should touch y = 0 within 1 cm);
* with ``--treadmill``: the stance foot's direction of motion against its heel-to-toe
  line, and its speed after ``--treadmill-speed`` at the estimated belt speed;
* peak root acceleration after filtering; conversion wall and CPU time, in all and per
  1000 frames (the synthetic stand-in, built once per process, is built before and timed
  on its own: ``stand_in_seconds``), with the load average;
* with ``--fit-betas``: segment lengths and stature of the fitted body against the model
  (``--static``: a static-trial .trc whose ``Top.Head`` marker gives the measured height).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.frames import to_skel
from skel2mjcf.convert.opensim_fit import LONG_BONES, Mapping
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.convert.pipeline import ConversionOptions, convert_motion
from skel2mjcf.convert.postprocess import foot_heights, step_lows, treadmill_guess
from skel2mjcf.motion.opensim_table import read_table, rotations_in_degrees
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES
from skel2mjcf.skel.source import load_model

SEGMENTS = ("thigh", "shank", "upper_arm", "forearm")


def _file_coordinates(path: str, model: OpenSimModel) -> dict[str, np.ndarray]:
    table = read_table(path, model.coordinates).evenly_sampled()  # as convert reads it
    degrees = rotations_in_degrees(table, list(model.rotational), None)
    return {
        c: np.deg2rad(table.column(c)) if degrees and c in model.rotational else table.column(c)
        for c in table.columns
        if c in model.coordinates
    }


def direction_errors(clip, model: OpenSimModel, mapping: Mapping, values, reference) -> dict:
    """Per segment: angle (deg) between SKEL's and OpenSim's direction, mean and max,
    after the one rotation that best aligns all of them."""
    names = tuple(mapping.bodies.values())
    poses = model.body_poses(names, values)
    centre = {j: to_skel(poses.centres[:, poses.index(b)]) for j, b in mapping.bodies.items()}
    joints = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                               skeleton_mesh=False).joints  # fmt: skip
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    skel, osim, labels = [], [], []
    for name, a, b in LONG_BONES:
        if name.rsplit("_", 1)[0] in SEGMENTS and {a, b} <= set(mapping.bodies):
            d_s = joints[:, index[b]] - joints[:, index[a]]
            d_o = centre[b] - centre[a]
            skel.append(d_s / np.linalg.norm(d_s, axis=-1, keepdims=True))
            osim.append(d_o / np.linalg.norm(d_o, axis=-1, keepdims=True))
            labels.append(name)
    s, o = np.concatenate(skel), np.concatenate(osim)
    rotation, _ = Rotation.align_vectors(o, s)
    n = clip.n_frames
    out = {"global_rotation_deg": float(np.degrees(rotation.magnitude()))}
    aligned = rotation.apply(s)
    for k, name in enumerate(labels):
        cos = np.clip(np.sum(aligned[k * n : (k + 1) * n] * o[k * n : (k + 1) * n], -1), -1, 1)
        angle = np.degrees(np.arccos(cos))
        out[name] = {"mean_deg": float(angle.mean()), "max_deg": float(angle.max())}
    return out


def floor_contact(clip, model) -> dict:
    """Lowest foot skin point of each step, m (0 = touching the floor). The steps are the
    floor fit's own (a foot within 3 cm of the clip's lowest point for 0.1 s or more), so
    a step that floats above the floor counts too."""
    lows = [float(v) for v in step_lows(foot_heights(clip, model), clip.fps)[1]]
    return {"steps": len(lows), "step_lowest_m": lows,
            "worst_step_lowest_m": max(lows, key=abs) if lows else None,
            "mean_abs_step_lowest_m": float(np.mean(np.abs(lows))) if lows else None}  # fmt: skip


def static_height(path: str) -> float:
    """Mean height of the ``Top.Head`` marker in a .trc static trial, m (Y up, mm)."""
    lines = open(path).read().splitlines()
    names = lines[3].split("\t")
    column = 2 + 3 * [n for n in names[2:] if n].index("Top.Head") + 1
    heights = [float(line.split("\t")[column]) for line in lines[5:] if line.strip()]
    return float(np.mean(heights)) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("motion")
    parser.add_argument("osim")
    parser.add_argument("--treadmill", action="store_true")
    parser.add_argument("--fit-betas", action="store_true")
    parser.add_argument("--static", help="static-trial .trc with a Top.Head marker")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    # no belt first, so the floor and the stance foot are measured as the file has them
    options = ConversionOptions(osim=args.osim, fit_betas=args.fit_betas, treadmill_speed=0.0)
    start = time.perf_counter()
    model = load_model(None, "male")
    stand_in = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    clip, report = convert_motion(args.motion, options)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    result = {"motion": args.motion, "frames": clip.n_frames, "fps": clip.fps,
              "stand_in_seconds": stand_in, "convert_seconds": wall, "convert_cpu_seconds": cpu,
              "seconds_per_1000_frames": 1000.0 * wall / clip.n_frames,
              "cpu_seconds_per_1000_frames": 1000.0 * cpu / clip.n_frames,
              "fit_seconds": report["fit_seconds"], "load_average": os.getloadavg()[0]}  # fmt: skip
    reference = SkelReference(model)
    osim = OpenSimModel(args.osim)
    mapping = Mapping.of(osim)
    values = _file_coordinates(args.motion, osim)
    result["directions"] = direction_errors(clip, osim, mapping, values, reference)
    knees = clip.poses[:, [DOF_NAMES.index("knee_angle_r"), DOF_NAMES.index("knee_angle_l")]]
    result["knee_deg"] = [float(np.degrees(knees.min())), float(np.degrees(knees.max()))]
    inside = (clip.poses[:, 3:] >= DOF_RANGES[3:, 0] - 1e-9) & (
        clip.poses[:, 3:] <= DOF_RANGES[3:, 1] + 1e-9
    )
    result["all_dofs_in_range"] = bool(inside.all())
    result["clipped_dofs_frames"] = report["clipped_dofs_frames"]
    if mapping.has_arm("r"):
        joints = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                                   skeleton_mesh=False).joints  # fmt: skip
        arm = joints[:, 16] - joints[:, 15]
        down = np.degrees(np.arccos(-arm[:, 1] / np.linalg.norm(arm, axis=-1)))
        result["upper_arm_from_down_deg"] = [float(down.mean()), float(down.max())]
    result["floor"] = floor_contact(clip, model)
    result["peak_root_acceleration_m_s2"] = report["peak_root_acceleration_m_s2"]
    result["treadmill"] = report["treadmill"]
    if args.treadmill:
        belt = -report["treadmill"]["stance_foot_speed_m_s"]
        moved, _ = convert_motion(args.motion, replace(options, treadmill_speed=belt))
        result["treadmill"]["belt_speed_used_m_s"] = belt
        result["treadmill"]["stance_foot_speed_with_belt_m_s"] = treadmill_guess(
            moved, model
        ).stance_foot_speed
    if args.fit_betas:
        result["fitted_lengths_error_pct"] = {
            k: v["error_pct"] for k, v in report["fitted_lengths"].items()
        }
        result["stature_m"] = report["stature_m"]
        result["opensim_stature_m"] = report["opensim_stature_m"]
        if args.static:
            result["static_top_head_m"] = static_height(args.static)
    print(json.dumps(result, indent=1))
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(result, handle, indent=1)


if __name__ == "__main__":
    main()
