"""``skel2mjcf activations``: muscle activations that reproduce a tracking run's torques.

``skel2mjcf activations TRACK_RUN_DIR --muscles MODEL.osim [--muscle-set legs|all]
[--out DIR]`` reads the folder a ``skel2mjcf track`` run wrote (``report.json``: the
body's β and gender; ``simulated.npz``: the simulated motion, one frame per step, with
the motor torques of each step, ``motor_torques`` N·m and ``motor_names``; ``grf.csv``
for the plot), builds that body with the OpenSim model's muscles and solves static
optimisation per step (:mod:`skel2mjcf.muscles.static_optimization`) on the DOFs the
muscles cross. Writes into ``DIR`` (default ``TRACK_RUN_DIR/activations``, atomically):
``activations.csv`` (time s, one column per muscle, 0..1), ``reserves.csv`` (the reserve
torque, N·m, on each crossed DOF), ``summary.json`` and, with the ``plot`` extra,
``activations.png``. ``--no-passive`` leaves the muscles' passive forces out.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from skel2mjcf.cli.args import add_model_dir_argument, add_muscle_arguments
from skel2mjcf.cli.status import EXIT_BAD_INPUT, EXIT_OK
from skel2mjcf.validation import InputError

RUN_FILES = ("report.json", "simulated.npz")
TORQUE_KEYS = ("motor_torques", "motor_names")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skel2mjcf activations``."""
    parser.add_argument("run_dir", metavar="TRACK_RUN_DIR", help="a skel2mjcf track run's folder")
    add_muscle_arguments(parser)
    add_model_dir_argument(parser)
    parser.add_argument("--out", help="output folder (default: TRACK_RUN_DIR/activations)")
    parser.add_argument("--force", action="store_true", help="replace an existing output folder")
    parser.add_argument(
        "--no-passive", action="store_true",
        help="leave the muscles' passive forces out (MuJoCo's rigid tendon lets stretched "
        "fibres pull far harder than OpenSim's compliant one: see docs/muscles.md)",
    )  # fmt: skip


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """A CSV's header names and its rows (N, columns)."""
    with path.open() as handle:
        header = handle.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _check_run(run_dir: Path) -> None:
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such folder")
    absent = [name for name in RUN_FILES if not (run_dir / name).is_file()]
    if absent:
        raise InputError(f"{run_dir}: not a skel2mjcf track run ({', '.join(absent)} missing)")


def _motor_torques(path: Path) -> tuple[list[str], np.ndarray]:
    """The motors' names and torques (T, nu) N·m recorded in a run's ``simulated.npz``."""
    with np.load(path) as data:
        if not all(key in data for key in TORQUE_KEYS):
            raise InputError(f"{path}: no motor torques (written by skel2mjcf track from this "
                             "version on: track the clip again)")  # fmt: skip
        return [str(n) for n in data["motor_names"]], np.asarray(data["motor_torques"], float)


def _torques_on(dofs: tuple[str, ...], names: list[str], torques: np.ndarray) -> np.ndarray:
    """The torques (T, D) N·m of the motors on ``dofs``."""
    absent = [d for d in dofs if d not in names]
    if absent:
        raise InputError(f"the run has no motor on {', '.join(absent)}, crossed by muscles")
    return torques[:, [names.index(d) for d in dofs]]


def run(args: argparse.Namespace) -> int:
    """Solve and write the activations (see module doc); 0, or 2 on bad input."""
    from skel2mjcf.cli.extras import missing
    from skel2mjcf.cli.generate import check_muscles
    from skel2mjcf.io.outputs import atomic_folder
    from skel2mjcf.mjcf import build_from_model
    from skel2mjcf.motion.skel_pickle import read_skel_motion
    from skel2mjcf.muscles import add_muscles
    from skel2mjcf.muscles.static_optimization import muscle_moments, static_optimization
    from skel2mjcf.skel.source import load_model

    run_dir = Path(args.run_dir)
    out = Path(args.out) if args.out else run_dir / "activations"
    try:
        _check_run(run_dir)
        if not args.muscles:
            raise InputError("--muscles MODEL.osim is required")
        osim = check_muscles(args)
        report = json.loads((run_dir / "report.json").read_text())
        if not {"betas", "gender"} <= report.keys():
            raise InputError(f"{run_dir / 'report.json'}: no betas or gender (not a track run)")
        clip = read_skel_motion(run_dir / "simulated.npz")
        header, table = _motor_torques(run_dir / "simulated.npz")
        if len(table) != clip.n_frames:
            raise InputError(f"{len(table)} steps of motor torques, {clip.n_frames} of motion")
        if out.exists() and not args.force:
            raise InputError(f"{out} already exists (use --force to replace it)")
    except (InputError, OSError, ValueError) as exc:
        print(f"skel2mjcf activations: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    plot_problem = missing("plot")
    if plot_problem:
        print(f"skel2mjcf activations: no activations.png ({plot_problem})", file=sys.stderr)

    print(f"building the body of {run_dir} with the muscles of {Path(osim).name}", flush=True)
    built = build_from_model(np.asarray(report["betas"]), load_model(args.model_dir,
                             report["gender"]))  # fmt: skip
    lent = add_muscles(built, osim, args.muscle_set)
    print(lent.format_line(), flush=True)
    try:
        torques = _torques_on(lent.crossed, header, table)
    except InputError as exc:
        print(f"skel2mjcf activations: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    dt = 1.0 / clip.fps
    print(f"muscle forces and moment arms over {clip.n_frames} steps", flush=True)
    moments = muscle_moments(built.compile(), built.mapping, clip.poses, dt, lent.crossed)
    if args.no_passive:
        moments = replace(moments, passive=np.zeros_like(moments.passive))
    print(f"static optimisation of {len(moments.muscles)} activations per step", flush=True)
    solved = static_optimization(moments, torques)
    time = np.arange(clip.n_frames) * dt
    with atomic_folder(out, force=True) as tmp:
        _write_table(tmp / "activations.csv", time, moments.muscles, solved.activations)
        _write_table(tmp / "reserves.csv", time, moments.dofs, solved.reserves)
        summary = _summary(moments, torques, solved, osim, args.muscle_set, run_dir)
        summary["passive_forces"] = not args.no_passive
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        if not plot_problem:
            from skel2mjcf.muscles.activation_plot import plot_activations

            grf_header, grf = _read_csv(run_dir / "grf.csv") if (run_dir / "grf.csv").is_file() \
                else ([], None)  # fmt: skip
            vertical = None if grf is None else grf[:, [0, grf_header.index("right_z_bw"),
                                                        grf_header.index("left_z_bw")]]  # fmt: skip
            plot_activations(time, solved.activations, moments.muscles, vertical,
                             tmp / "activations.png")  # fmt: skip
    print(f"reserve torque RMS {summary['reserve_rms_nm']:.2f} N·m against torque RMS "
          f"{summary['torque_rms_nm']:.2f} N·m on the crossed DOFs -> {out}")  # fmt: skip
    return EXIT_OK


def _write_table(path: Path, time: np.ndarray, names: tuple[str, ...], values: np.ndarray) -> None:
    np.savetxt(path, np.column_stack([time, values]), delimiter=",", fmt="%.6g", comments="",
               header=",".join(("time_s", *names)))  # fmt: skip


def _summary(moments, torques: np.ndarray, solved, osim: str, muscle_set: str,
             run_dir: Path) -> dict:  # fmt: skip
    """``summary.json``: the inputs, each muscle's mean and peak activation and each
    crossed DOF's torque and reserve RMS (N·m)."""
    return {
        "track_run": str(run_dir),
        "muscles_source": osim,
        "muscle_set": muscle_set,
        "steps": len(torques),
        "torque_rms_nm": _rms(torques),
        "reserve_rms_nm": _rms(solved.reserves),
        "muscles": {
            name: {"mean": round(float(a.mean()), 4), "peak": round(float(a.max()), 4)}
            for name, a in zip(moments.muscles, solved.activations.T, strict=True)
        },
        "dofs": {
            dof: {"torque_rms_nm": _rms(t), "reserve_rms_nm": _rms(r)}
            for dof, t, r in zip(moments.dofs, torques.T, solved.reserves.T, strict=True)
        },
    }


def _rms(values: np.ndarray) -> float:
    return round(float(np.sqrt(np.mean(values**2))), 3)
