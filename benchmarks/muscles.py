"""MuJoCo muscle-tendon units of a SKEL body against OpenSim's own, per muscle and DOF.

Usage (the model file stays outside the repository; the public Rajagopal 2016 and
gait2392 models work):

    python benchmarks/muscles.py MODEL.osim [--betas b.npy] [--muscle-set legs|all]
        [--side r] [--nodes 25] [--poses fit|named|bone] [--json out.json]

Builds the body (the bundled stand-in) with the SKEL shape fitted to the OpenSim model
(``--fit-betas``'s β, unless ``--betas`` is given) and its muscles (``--muscles``), then,
for each coordinate of one side's hip, knee, ankle and subtalar joints (and the lumbar
joint where the model has it), on a grid of ``--nodes`` values over 90 % of the
coordinate's OpenSim range with every other coordinate at 0:

* OpenSim: MTU length ``Muscle.getLength`` and moment arm ``computeMomentArm``, checked
  by central differences of ``getLength`` (step :data:`STEP` rad; the patella's coupler
  follows the knee);
* MuJoCo: tendon lengths ``ten_length`` and moment arms ``-∂L/∂c`` about the same OpenSim
  coordinate (whatever the angle conventions) by central differences over the SKEL poses
  of ``c ± STEP``. ``--poses fit``: the poses the OpenSim conversion fits to the
  coordinates (:func:`skel2mjcf.convert.opensim_fit.fit_opensim_motion`, each node as
  its own three-frame motion), as a converted motion would pose the body; ``--poses
  named``: SKEL's calibrated neutral pose with the DOF of the coordinate's name moved by
  the same angle (the sign where the two joint axes agree), the same joint angles;
  ``--poses bone``: for a coordinate of a joint SKEL moves with several DOFs (the hip),
  that joint's DOFs solved so that SKEL's bone turns from the neutral pose as OpenSim's
  does (the same bone motion, whatever the two models' axes; a one-DOF joint as
  ``named``).

Locked coordinates (Rajagopal's subtalar and mtp) are left out, and so are grid nodes
where the SKEL pose is at or past a bound of SKEL's joint ranges (the body cannot follow
there; counted).

Printed: per muscle–coordinate pair that OpenSim's moment arm says is crossed
(``|r| > 1 mm`` somewhere on the grid), moment-arm RMSE and max error (mm), sign agreement
and the share of nodes within max(2 mm, 10 %); per coordinate the median of the pairs;
MTU length RMSE per muscle; per coordinate the isometric torque curves at full activation,
``Σ r·F`` over the muscles pulling it up and over those pulling it down (OpenSim: tendon
force with fibre and tendon in equilibrium; MuJoCo: the muscle's force at rest); the
build time with and without muscles; and ``--simulate``
seconds of random excitation of every muscle on a floor (MuJoCo warnings, NaN).
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from skel2mjcf.checks.physics import scene_model
from skel2mjcf.convert.betas_fit import fit_betas
from skel2mjcf.convert.fit import vee_skew
from skel2mjcf.convert.frames import rotations_to_skel, to_skel
from skel2mjcf.convert.opensim_fit import Mapping, calibrate, fit_opensim_motion
from skel2mjcf.io.betas import load_betas
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.osim_muscles import OsimMuscleModel
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_JOINT, DOF_NAMES, DOF_RANGES
from skel2mjcf.skel.source import load_model

STEP = 0.01  # rad, OpenSim's finite-difference check
EXCITATION_PERIOD = 0.1  # s
BOUND_TOL = 1e-3  # rad
CROSSED_MM = 1.0
JOINT_COORDINATES = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle",
                     "ankle_angle", "subtalar_angle")  # fmt: skip
TRUNK_COORDINATES = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")


def _grid(source: OsimMuscleModel, coordinate: str, nodes: int) -> np.ndarray:
    """``nodes`` increasing values over 90 % of ``coordinate``'s range (a smooth motion,
    as the conversion's fit expects)."""
    lo, hi = source.coordinate_range(coordinate)
    mid, half = 0.5 * (lo + hi), 0.45 * (hi - lo)
    return np.linspace(mid - half, mid + half, nodes)


def _fitted_node(reference, betas, source: OsimMuscleModel, coordinate: str, value: float):
    """SKEL poses (3, 46) fitted to ``coordinate`` at ``value - STEP``, ``value``,
    ``value + STEP`` (the others 0): one short motion per node, which the conversion's fit
    solves smoothly (over a whole sweep its frames differ by ~0.01 rad)."""
    values = {name: np.zeros(3) for name in source.kinematics.defaults}
    values[coordinate] = value + np.array([-STEP, 0.0, STEP])
    return fit_opensim_motion(reference, betas, source.kinematics, values).solution.poses


def _axis_sign(source: OsimMuscleModel, reference, betas, neutral, coordinate: str) -> float:
    """+1 where OpenSim's ``coordinate`` turns its body the way the SKEL DOF of the same
    name does at SKEL's neutral pose ``neutral``, else -1."""
    kinematics = source.kinematics
    body = next(b for b in kinematics.bodies if coordinate in kinematics.coordinates_moving(b))
    values = {c: np.zeros(2) for c in kinematics.defaults}
    values[coordinate] = np.array([STEP, -STEP])
    turned = kinematics.body_poses((body,), values).rotations[:, 0]
    axis = to_skel(vee_skew(turned[0] @ turned[1].T))
    skel = reference.world_dof_axes(np.asarray(betas)[None], neutral[None])[0]
    return 1.0 if float(axis @ skel[DOF_NAMES.index(coordinate)]) >= 0 else -1.0


def _named_node(neutral: np.ndarray, coordinate: str, sign: float, value: float) -> np.ndarray:
    """SKEL poses (3, 46): the neutral pose with the DOF named like ``coordinate`` moved by
    ``sign · (value - STEP, value, value + STEP)``."""
    poses = np.repeat(neutral[None], 3, axis=0)
    poses[:, DOF_NAMES.index(coordinate)] += sign * (value + np.array([-STEP, 0.0, STEP]))
    return poses


def _bone_node(reference, betas, neutral, source: OsimMuscleModel, coordinate: str, value):
    """SKEL poses (3, 46) for ``coordinate`` at ``value - STEP``, ``value``, ``value + STEP``
    (``--poses bone``): the DOFs of the SKEL joint of the coordinate's name solved (least
    squares on the rotation's angle) so that SKEL's bone turns in the world from the neutral
    pose ``neutral`` as OpenSim's bone does from its neutral pose; the named pose for a
    one-DOF joint."""
    dof = DOF_NAMES.index(coordinate)
    joint = DOF_JOINT[dof]
    dofs = [k for k in range(len(DOF_NAMES)) if DOF_JOINT[k] == joint]
    if len(dofs) == 1:
        return _named_node(neutral, coordinate, _axis_sign(source, reference, betas, neutral,
                                                           coordinate), value)  # fmt: skip
    kinematics = source.kinematics
    body = next(b for b in kinematics.bodies if coordinate in kinematics.coordinates_moving(b))
    values = {c: np.zeros(4) for c in kinematics.defaults}
    values[coordinate] = np.concatenate([[0.0], value + np.array([-STEP, 0.0, STEP])])
    turned = rotations_to_skel(kinematics.body_poses((body,), values).rotations[:, 0])

    def bone(poses: np.ndarray) -> np.ndarray:
        out = reference.forward(poses, betas, skin=False, skeleton_mesh=False)
        return out.joint_transforms[:, joint, :3, :3]

    start = bone(neutral[None])[0]
    poses = np.repeat(neutral[None], 3, axis=0)
    guess = neutral[dofs]
    for row, now in enumerate(turned[1:]):
        target = now @ turned[0].T @ start

        def error(x: np.ndarray, row: int = row, target: np.ndarray = target) -> np.ndarray:
            pose = poses[row].copy()
            pose[dofs] = x
            return Rotation.from_matrix(bone(pose[None])[0].T @ target).as_rotvec()

        guess = least_squares(error, guess, xtol=1e-14, ftol=1e-14, gtol=1e-14).x
        poses[row, dofs] = guess
    return poses


def _reached(poses: np.ndarray, coordinate: str) -> np.ndarray:
    """Frames (N,) where the SKEL joint of the DOF named like ``coordinate`` is inside
    SKEL's ranges: at or past a bound the SKEL body cannot follow the OpenSim coordinate
    (gait2392's hip extends to -90°, SKEL's to -30°), so those nodes are left out."""
    if coordinate not in DOF_NAMES:
        return np.ones(len(poses), dtype=bool)
    joint = DOF_JOINT[DOF_NAMES.index(coordinate)]
    dofs = [k for k in range(len(DOF_NAMES)) if DOF_JOINT[k] == joint]
    lo, hi = DOF_RANGES[dofs, 0], DOF_RANGES[dofs, 1]
    moved = poses[:, dofs]
    return np.all((moved > lo + BOUND_TOL) & (moved < hi - BOUND_TOL), axis=1)


def _mujoco_lengths(built, poses: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Tendon lengths (N, M) m at SKEL ``poses`` (N, 46), and the muscles' pull (N, M) N
    at full activation, at rest."""
    model = built.compile()
    data = mujoco.MjData(model)
    ids = [model.tendon(n).id for n in names]
    actuators = [model.actuator(n).id for n in names]
    lengths, pulls = np.empty((len(poses), len(names))), np.empty((len(poses), len(names)))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses)):
        data.qpos[:] = qpos
        data.act[:] = 1.0
        mujoco.mj_forward(model, data)
        lengths[row] = data.ten_length[ids]
        pulls[row] = -data.actuator_force[actuators]
    return lengths, pulls


def _torques(arms: np.ndarray, pulls: np.ndarray) -> np.ndarray:
    """Σ r·F (N·m) over the muscles with positive and with negative moment arms: (N, 2)."""
    moments = arms * pulls
    return np.stack([np.sum(moments * (arms > 0), 1), np.sum(moments * (arms < 0), 1)], 1)


def _random_excitation(built, seconds: float, seed: int = 0) -> tuple[int, bool]:
    """Simulate ``built`` on a floor from its ``stand`` keyframe for ``seconds`` with every
    muscle's excitation drawn anew in [0, 1] each :data:`EXCITATION_PERIOD` s, the reserve
    motors off: (MuJoCo warnings raised, whether the state went NaN)."""
    model = scene_model(built.spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    muscles = np.flatnonzero(model.actuator_trntype == mujoco.mjtTrn.mjTRN_TENDON)
    rng = np.random.default_rng(seed)
    period = round(EXCITATION_PERIOD / model.opt.timestep)
    for step in range(round(seconds / model.opt.timestep)):
        if step % period == 0:
            data.ctrl[muscles] = rng.uniform(0.0, 1.0, len(muscles))
        mujoco.mj_step(model, data)
    warnings = int(sum(w.number for w in data.warning))
    return warnings, not bool(np.all(np.isfinite(data.qpos)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("osim")
    parser.add_argument("--betas")
    parser.add_argument("--muscle-set", default="legs", choices=("legs", "all"))
    parser.add_argument("--side", default="r", choices=("r", "l"))
    parser.add_argument("--nodes", type=int, default=25)
    parser.add_argument(
        "--poses", default="fit", choices=("fit", "named", "bone"),
        help="fit: the OpenSim conversion's fit of the coordinates; named: SKEL's neutral "
        "pose with the DOF named like the coordinate moved; bone: the hip's DOFs solved "
        "to turn the femur as OpenSim's turns (fit)",
    )  # fmt: skip
    parser.add_argument("--simulate", type=float, default=2.0, metavar="S",
                        help="seconds of random muscle excitation (2)")  # fmt: skip
    parser.add_argument("--json")
    args = parser.parse_args()

    skel = load_model(None, "male")
    reference = SkelReference(skel)
    source = OsimMuscleModel(args.osim)
    betas = load_betas(args.betas)[0] if args.betas else fit_betas(reference, source.kinematics)
    start = time.perf_counter()
    built = build_from_model(betas, skel)
    plain_s = time.perf_counter() - start
    start = time.perf_counter()
    summary = add_muscles(built, args.osim, args.muscle_set)
    muscles_s = time.perf_counter() - start
    print(summary.format_line())
    print(f"build {plain_s:.2f} s, muscles {muscles_s:.2f} s more; β = {np.round(betas, 3)}")
    warnings, nan = _random_excitation(built, args.simulate)
    print(f"{args.simulate:g} s of random excitation: {warnings} MuJoCo warnings, NaN: {nan}")

    neutral = calibrate(reference, betas, source.kinematics, Mapping.of(source.kinematics))[0]
    names = [p.name for p in summary.parameters if p.name.endswith(f"_{args.side}")]
    names += [p.name for p in summary.parameters if not p.name.endswith(("_r", "_l"))]
    wanted = [f"{c}_{args.side}" for c in JOINT_COORDINATES] + list(TRUNK_COORDINATES)
    coordinates = [c for c in wanted if c in source.kinematics.coordinates and not source.locked(c)]
    rows, per_coord, length_sq, unreached, torque = [], {c: [] for c in coordinates}, [], {}, {}
    for c in coordinates:
        grid = _grid(source, c, args.nodes)
        if args.poses == "named" and c in DOF_NAMES:
            sign = _axis_sign(source, reference, betas, neutral, c)
            poses = np.stack([_named_node(neutral, c, sign, v) for v in grid])
        elif args.poses == "bone" and c in DOF_NAMES:
            poses = np.stack([_bone_node(reference, betas, neutral, source, c, v) for v in grid])
        else:
            poses = np.stack([_fitted_node(reference, betas, source, c, v) for v in grid])
        ends, pulls = _mujoco_lengths(built, poses.reshape(-1, poses.shape[-1]), names)
        ends = ends.reshape(len(grid), 3, -1)
        mj, r_mj = ends[:, 1], -(ends[:, 2] - ends[:, 0]) / (2 * STEP)
        pull_mj = pulls.reshape(len(grid), 3, -1)[:, 1]
        osim_len = np.empty_like(mj)
        r_os, r_fd, pull_os = np.empty_like(mj), np.empty_like(mj), np.empty_like(mj)
        for row, value in enumerate(grid):
            ends = []
            for offset in (STEP, -STEP):
                source.pose({c: value + offset})
                ends.append([source.length(name) for name in names])
            r_fd[row] = -(np.array(ends[0]) - np.array(ends[1])) / (2 * STEP)
            source.pose({c: value})
            osim_len[row] = [source.length(name) for name in names]
            r_os[row] = [source.moment_arm(name, c) for name in names]
            pull_os[row] = source.isometric_forces(names)
        reached = np.all([_reached(p, c) for p in poses], axis=1)
        unreached[c] = int(np.sum(~reached))
        if not np.any(reached):
            continue
        kept = (mj, osim_len, r_mj, r_os, r_fd, pull_mj, pull_os)
        mj, osim_len, r_mj, r_os, r_fd, pull_mj, pull_os = (a[reached] for a in kept)
        crossing = np.max(np.abs(r_os), axis=0) * 1000 >= CROSSED_MM
        if np.any(crossing):
            torque[c] = (_torques(r_os[:, crossing], pull_os[:, crossing]),
                         _torques(r_mj[:, crossing], pull_mj[:, crossing]))  # fmt: skip
        length_sq.append((mj - osim_len) ** 2)
        for j, name in enumerate(names):
            if np.max(np.abs(r_os[:, j])) * 1000 < CROSSED_MM:
                continue
            err = 1000 * (r_mj[:, j] - r_os[:, j])
            within = np.abs(err) <= np.maximum(2.0, 100 * np.abs(r_os[:, j]))
            row = {
                "muscle": name, "coordinate": c,
                "rmse_mm": float(np.sqrt(np.mean(err**2))), "max_mm": float(np.max(np.abs(err))),
                "sign": float(np.mean(np.sign(r_mj[:, j]) == np.sign(r_os[:, j]))),
                "within": float(np.mean(within)),
                "fd_check_mm": float(1000 * np.max(np.abs(r_fd[:, j] - r_os[:, j]))),
            }  # fmt: skip
            rows.append(row)
            per_coord[c].append(row)
    length_rmse = 1000 * np.sqrt(np.mean(np.concatenate(length_sq), axis=0))

    print(f"\n{'muscle':<16}{'coordinate':<20}{'RMSE mm':>9}{'max mm':>9}{'sign':>7}"
          f"{'within':>8}{'OpenSim FD':>11}")  # fmt: skip
    for r in rows:
        print(f"{r['muscle']:<16}{r['coordinate']:<20}{r['rmse_mm']:9.2f}{r['max_mm']:9.2f}"
              f"{r['sign']:7.2f}{r['within']:8.2f}{r['fd_check_mm']:11.3f}")  # fmt: skip
    print(f"\n{'coordinate':<20}{'pairs':>6}{'median RMSE mm':>16}{'nodes within':>14}"
          f"{'nodes left out':>16}")  # fmt: skip
    for c, pairs in per_coord.items():
        if pairs:
            within = np.mean([p["within"] for p in pairs])
            median = np.median([p["rmse_mm"] for p in pairs])
            print(f"{c:<20}{len(pairs):6d}{median:16.2f}{within:14.2f}{unreached[c]:16d}")
    print("\nΣ r·F at full activation (N·m), muscles pulling the coordinate up | down:")
    print(f"{'coordinate':<20}{'peak OpenSim':>14}{'peak MuJoCo':>13}{'RMSE':>8}"
          f"{'peak OpenSim':>15}{'peak MuJoCo':>13}{'RMSE':>8}")  # fmt: skip
    for c, (osim_t, mj_t) in torque.items():
        cells = ""
        for k, pick in ((0, np.max), (1, np.min)):
            rmse = np.sqrt(np.mean((mj_t[:, k] - osim_t[:, k]) ** 2))
            cells += f"{pick(osim_t[:, k]):{14 + k}.0f}{pick(mj_t[:, k]):13.0f}{rmse:8.0f}"
        print(f"{c:<20}{cells}")
    print(
        f"\nMTU length RMSE over the grid (mm): median {np.median(length_rmse):.1f}, "
        f"max {np.max(length_rmse):.1f} ({names[int(np.argmax(length_rmse))]})"
    )
    if args.json:
        with open(args.json, "w") as f:
            lengths = dict(zip(names, length_rmse.tolist(), strict=True))
            torques = {c: {"opensim": o.tolist(), "mujoco": m.tolist()}
                       for c, (o, m) in torque.items()}  # fmt: skip
            record = {"pairs": rows, "length_rmse_mm": lengths, "torques_nm": torques,
                      "build_s": plain_s, "muscles_s": muscles_s}  # fmt: skip
            json.dump(record, f, indent=2)


if __name__ == "__main__":
    main()
