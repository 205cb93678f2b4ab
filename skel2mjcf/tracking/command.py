"""``skel2mjcf track``: track SKEL motion clips with physics and write ``report.json``.

For each clip (``.pkl``/``.npz`` SKEL motions or OpenSim ``.mot``; given as files, folders,
glob patterns or list files, :mod:`skel2mjcf.tracking.inputs`) and each mode (with
residual root assistance, without, or both) the body of the clip's β (or ``--betas``) is
built with motor actuators, put on a floor and driven to follow the clip
(:func:`skel2mjcf.tracking.tracker.track`). Results go to ``OUT/<clip>/<mode>/report.json``
(see :mod:`skel2mjcf.tracking.metrics`) with ``grf.csv`` (per-foot ground reaction force
per frame) and the simulated motion as a SKEL clip, ``simulated.npz`` (for ``skel2mjcf
export``), with ``--plot`` a PNG of the errors and ground forces over time,
with ``--video`` an mp4 (or PNG frames). Each run's folder is written atomically
(:func:`skel2mjcf.outputs.atomic_folder`); clips whose names collide get distinct folders.
The runs go through :func:`skel2mjcf.batch.run_batch` (``--jobs``, ``--executor``,
``--resume``, ``--retries``), one progress line per run and per simulated second, then
the table of runs done, skipped, retried and failed and the tracking summary (success
rate, mean joint error, real-time factor: :mod:`.summary`) of the runs done or skipped.
``--demo`` tracks the bundled synthetic walk in both modes and plots them together.
Optional packages (matplotlib, imageio-ffmpeg) are checked before any work starts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from skel2mjcf.batch import Outcome, exit_status, format_table, run_batch
from skel2mjcf.betas_io import load_betas
from skel2mjcf.bundled import demo_walk_path
from skel2mjcf.cli_args import add_batch_arguments, add_model_dir_argument, check_batch_arguments
from skel2mjcf.convert.command import add_conversion_arguments, options_from_args
from skel2mjcf.convert.pipeline import ConversionOptions, load_clip_for_tracking
from skel2mjcf.extras import missing
from skel2mjcf.model import GENDERS
from skel2mjcf.model_source import load_model
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.outputs import atomic_folder, is_complete, unique_names
from skel2mjcf.tracking.beam import BeamSettings
from skel2mjcf.tracking.controller import Gains
from skel2mjcf.tracking.inputs import ClipListError, find_clips
from skel2mjcf.tracking.lqr import LqrSettings
from skel2mjcf.tracking.mpc import PlannerSettings
from skel2mjcf.tracking.placement import PlacementGains
from skel2mjcf.validation import InputError

DEMO_CLIP = demo_walk_path()
MODES = {True: "residual", False: "no_residual"}
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class Job:
    """One tracking run: a clip, the body to build, the mode and where to write."""

    clip_path: str
    name: str
    betas: tuple[float, ...] | None
    gender: str | None
    model_dir: str | None
    residual: bool
    out_dir: str
    duration: float | None
    strength: float | None
    omega: float
    toe_contact: bool
    balance: bool | None
    root_smoothing: float
    plot: bool
    video: bool
    force: bool
    planner: PlannerSettings | BeamSettings | LqrSettings | None = None
    consistent: bool = False
    placement: bool = False
    conversion: ConversionOptions = field(default_factory=ConversionOptions)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``track`` options to ``parser``."""
    parser.add_argument(
        "clips", nargs="*", metavar="CLIP",
        help=".pkl, .npz or .mot motions; folders (searched recursively), glob patterns "
        "('data/**/*.mot') or list files (.txt, one path per line)",
    )  # fmt: skip
    parser.add_argument("--betas", metavar="FILE", help="β of the body (default: the clip's)")
    parser.add_argument("--gender", choices=GENDERS, help="default: the clip's, else male")
    add_model_dir_argument(parser)
    parser.add_argument(
        "--residual", action=argparse.BooleanOptionalAction, default=None,
        help="assist the body with the residual root wrench the contacts cannot supply "
        "(default: off, the motors alone carry the body; --demo runs both modes)",
    )  # fmt: skip
    parser.add_argument("--out", metavar="DIR", default="out/track", help="(out/track)")
    parser.add_argument("--demo", action="store_true", help="track the bundled synthetic walk")
    parser.add_argument(
        "--plot", action="store_true", help="write errors.png (the plot extra: matplotlib)"
    )
    parser.add_argument(
        "--video", action="store_true",
        help="write tracking.mp4 (needs OpenGL and the video extra: imageio-ffmpeg; without "
        "it, PNG frames)",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, metavar="S", help="track only the first S s")
    parser.add_argument(
        "--strength", type=float, metavar="X", help="scale the motors' peak torques by X"
    )
    parser.add_argument(
        "--omega", type=float, default=Gains.omega,
        help=f"feedback bandwidth in rad/s ({Gains.omega:g})",
    )  # fmt: skip
    parser.add_argument(
        "--toe-contact", action=argparse.BooleanOptionalAction, default=True,
        help="let the toe boxes touch the floor (default: on)",
    )  # fmt: skip
    parser.add_argument(
        "--balance", action=argparse.BooleanOptionalAction, default=None,
        help="shift the followed root sideways over the planted feet (default: only "
        "without residual)",
    )  # fmt: skip
    parser.add_argument(
        "--root-smoothing", type=float, default=0.0, metavar="S",
        help="low-pass the followed root translation over S seconds (0: off)",
    )  # fmt: skip
    parser.add_argument(
        "--consistent", action="store_true",
        help="first move the followed root so that the clip's own residual falls (RRA-like)",
    )  # fmt: skip
    parser.add_argument(
        "--foot-placement", action="store_true",
        help="balance feedback without residual: aim the swing foot by the centre of mass "
        "error and keep the stance leg on the planted foot (greedy controller only)",
    )  # fmt: skip
    parser.add_argument(
        "--planner", choices=("lqr", "greedy", "sampling", "beam"),
        help="without residual: time-varying LQR around the residual-assisted run (lqr, the "
        "default), greedy inverse dynamics, predictive-sampling MPC, or an offline beam "
        "search over the whole clip (SAMCON-like); with residual only greedy",
    )  # fmt: skip
    parser.add_argument(
        "--samples", type=int, metavar="N",
        help=f"rollouts per MPC replan ({PlannerSettings.samples}) or per beam window "
        f"({BeamSettings.samples})",
    )  # fmt: skip
    parser.add_argument("--horizon", type=float, default=PlannerSettings.horizon,
                        help=f"MPC horizon in s ({PlannerSettings.horizon:g})")  # fmt: skip
    for flag, kind, text in (("survivors", int, "states kept per window"),
                             ("window", float, "window length in s"),
                             ("seed", int, "seed of the sampling noise")):  # fmt: skip
        default = getattr(BeamSettings, flag)
        parser.add_argument(f"--{flag}", type=kind, default=default,
                            help=f"beam: {text} ({default:g})")  # fmt: skip
    parser.add_argument(
        "--threads", type=int, default=BeamSettings.threads, metavar="T",
        help=f"threads of the sampling and beam planners' rollouts and of the LQR's "
        f"linearization ({BeamSettings.threads})",
    )  # fmt: skip
    add_conversion_arguments(parser, body=False)
    add_batch_arguments(parser, jobs_default=1)


def _betas(path: str | None, n_clips: int) -> list[tuple[float, ...] | None]:
    if path is None:
        return [None] * n_clips
    rows = load_betas(path)
    if len(rows) == 1:
        return [tuple(rows[0])] * n_clips
    if len(rows) != n_clips:
        raise InputError(f"{path}: {len(rows)} β rows for {n_clips} clips (give 1 or one per clip)")
    return [tuple(row) for row in rows]


def _optional_outputs(args: argparse.Namespace) -> bool:
    """Check the optional packages before any work; returns whether to plot.

    ``--plot`` without matplotlib is an input error; ``--demo`` (which plots by default)
    then skips the plot with a note; ``--video`` without imageio-ffmpeg writes PNG frames.
    """
    plot = args.plot or args.demo
    problem = missing("plot") if plot else None
    if problem and args.plot:
        raise InputError(f"--plot: {problem}")
    if problem:
        print(f"note: skipping the plot: {problem}")
        plot = False
    if args.video and missing("video"):
        print(f"note: --video writes PNG frames, not an mp4: {missing('video')}")
    return plot


def _planner(args: argparse.Namespace) -> PlannerSettings | BeamSettings | LqrSettings | None:
    """The settings of ``--planner`` for the runs without residual (None: greedy; default:
    the LQR); an explicit planner other than greedy sets ``args.residual`` off."""
    name = args.planner or "lqr"
    if name == "greedy":
        return None
    if args.planner is not None:
        if args.residual:
            raise InputError(f"--planner {name} tracks without residual: add --no-residual")
        args.residual = False
    samples = {} if args.samples is None else {"samples": args.samples}
    try:
        if name == "lqr":
            return LqrSettings(threads=args.threads)
        if name == "sampling":
            return PlannerSettings(horizon=args.horizon, threads=args.threads, **samples)
        return BeamSettings(survivors=args.survivors, window=args.window, seed=args.seed,
                            threads=args.threads, **samples)  # fmt: skip
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def make_jobs(args: argparse.Namespace) -> list[Job]:
    """Check the inputs and list the runs; raises :class:`InputError` on bad input."""
    try:
        clips = [DEMO_CLIP] if args.demo else find_clips(args.clips)
    except ClipListError as exc:
        raise InputError(str(exc)) from None
    if not clips:
        raise InputError("give at least one CLIP, or --demo")
    problem = check_batch_arguments(args)
    if problem:
        raise InputError(problem)
    if args.duration is not None and args.duration <= 0:
        raise InputError(f"--duration must be positive, got {args.duration}")
    if args.strength is not None and args.strength <= 0:
        raise InputError(f"--strength must be positive, got {args.strength}")
    if args.omega <= 0:
        raise InputError(f"--omega must be positive, got {args.omega}")
    if args.root_smoothing < 0:
        raise InputError(f"--root-smoothing must be >= 0, got {args.root_smoothing}")
    if args.model_dir is not None and not Path(args.model_dir).is_dir():
        raise InputError(f"--model-dir {args.model_dir}: no such folder")
    betas = _betas(args.betas, len(clips))
    try:
        conversion = options_from_args(args, body=False)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    planner = _planner(args)
    if args.foot_placement and (args.residual or planner is not None):
        raise InputError("--foot-placement feeds the greedy controller without residual: "
                         "add --planner greedy and leave out --residual")  # fmt: skip
    modes = [args.residual] if args.residual is not None else (
        [True, False] if args.demo else [False]
    )  # fmt: skip
    plot = _optional_outputs(args)
    jobs = [
        Job(str(clip), name, beta, args.gender, args.model_dir, mode,
            str(Path(args.out) / name / MODES[mode]), args.duration, args.strength,
            args.omega, args.toe_contact, args.balance, args.root_smoothing,
            plot, args.video, args.force, None if mode else planner, args.consistent,
            args.foot_placement and not mode, conversion)
        for clip, name, beta in zip(clips, unique_names(clips), betas, strict=True)
        for mode in modes
    ]  # fmt: skip
    existing = [j.out_dir for j in jobs if Path(j.out_dir).exists()]
    if args.resume:
        existing = [d for d in existing if not is_complete(d)]
        jobs = [replace(j, force=True) if j.out_dir in existing else j for j in jobs]
    elif existing and not args.force:
        shown = ", ".join(existing[:3]) + (" ..." if len(existing) > 3 else "")
        raise InputError(f"{shown} already exist(s); use --force to replace or --resume")
    return jobs


@lru_cache(maxsize=4)
def _built(betas: tuple[float, ...], gender: str, model_dir: str | None,
           strength: float | None, visuals: bool, mass: float | None = None):  # fmt: skip
    from skel2mjcf.mjcf import build

    model = load_model(model_dir, gender)
    return build(np.array(betas), model=model, strength=strength, skin=visuals, bones=visuals,
                 mass=mass)  # fmt: skip


def _print_now(line: str) -> None:
    print(line, flush=True)


def run_job(job: Job) -> dict:
    """Track one clip in one mode and write its output folder; returns the report."""
    from skel2mjcf.tracking.metrics import tracking_report, write_grf_csv
    from skel2mjcf.tracking.tracker import scene_model, track

    clip, mass = load_clip_for_tracking(job.clip_path, job.conversion)
    gender = job.gender or clip.gender or "male"
    betas = job.betas if job.betas is not None else tuple(clip.subject_betas)
    built = _built(betas, gender, job.model_dir, job.strength, job.video, mass)
    result = track(clip, built, residual=job.residual, gains=Gains(omega=job.omega),
                   duration=job.duration, toe_contact=job.toe_contact, balance=job.balance,
                   root_smoothing=job.root_smoothing, planner=job.planner,
                   consistent=job.consistent,
                   placement=PlacementGains() if job.placement else None,
                   progress=_print_now)  # fmt: skip
    report = tracking_report(result)
    report["gender"] = gender
    report["betas"] = [float(b) for b in betas]
    report["subject_mass_kg"] = mass
    out = Path(job.out_dir)
    with atomic_folder(out, force=job.force) as tmp:
        write_grf_csv(result, tmp / "grf.csv")
        poses, trans = built.mapping.skel_from_qpos(result.qpos)
        simulated = MotionClip(poses, trans, np.array(betas), 1.0 / result.dt, gender,
                               f"simulated tracking of {job.clip_path}")  # fmt: skip
        write_skel_motion(simulated, tmp / "simulated.npz")
        if job.plot:
            from skel2mjcf.tracking.plot import plot_reports

            plot_reports({MODES[job.residual]: report}, tmp / "errors.png")
            report["plot"] = str(out / "errors.png")
        if job.video:
            from skel2mjcf.corrective_skin import CorrectiveSkin
            from skel2mjcf.render import RenderUnavailable
            from skel2mjcf.tracking.video import write_video

            try:
                model, _ = scene_model(built, job.toe_contact)
                written = write_video(model, result.qpos, 1.0 / result.dt, tmp / "tracking.mp4",
                                      skin=CorrectiveSkin(built, model))  # fmt: skip
                report["video"] = str(out / written.relative_to(tmp))
            except RenderUnavailable as exc:
                report["video"] = f"not written: {exc}"
        (tmp / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def _progress(job: Job, outcome: Outcome) -> str:
    head = f"{job.name} [{MODES[job.residual]}]:"
    if outcome.status == "failed":
        return f"{head} FAILED ({outcome.error})"
    report = outcome.value
    fell = f"FELL at {report['fall_time_s']:.2f} s" if report["fell"] else "no fall"
    if report["diverged"]:
        measured = f"DIVERGED at {report['fall_time_s']:.2f} s, metrics invalid"
    else:
        measured = (
            f"mean joint error {report['mean_joint_error_mm']:.1f} mm, residual force "
            f"{report['residual_force_mean_pct_bw']:.1f}% BW mean, saturation "
            f"{report['saturation_pct']:.1f}%"
        )
    line = (
        f"{head} {report['seconds_tracked']:.2f}/{report['clip_duration_s']:.2f} s tracked "
        f"({fell}), {measured}, {report['wall_time_per_motion_second']:.2f} s wall per s "
        f"-> {job.out_dir}/report.json"
    )
    if "video" in report:
        line += f"; video: {report['video']}"
    return line


def run(args: argparse.Namespace) -> int:
    """Run the ``track`` command; returns the exit status (0, 1 when some runs failed, 2).

    Raises :class:`skel2mjcf.batch.Interrupted` on SIGINT/SIGTERM (the CLI reports it)."""
    try:
        jobs = make_jobs(args)
    except InputError as exc:
        print(f"skel2mjcf track: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    outcomes = run_batch(
        run_job, jobs, [f"{j.name} {MODES[j.residual]}" for j in jobs],
        [Path(j.out_dir) for j in jobs],
        describe=lambda outcome: _progress(jobs[outcome.index], outcome),
        executor=args.executor, jobs=min(args.jobs, len(jobs), os.cpu_count() or 1),
        retries=args.retries, resume=args.resume, ray_address=args.ray_address,
    )  # fmt: skip
    if len(outcomes) == 1 and outcomes[0].status == "done":
        print(_progress(jobs[0], outcomes[0]))
    else:
        print(format_table(outcomes))
    reports = {o.name: o.value for o in outcomes if o.status == "done"}
    reports.update({  # runs kept by --resume count in the summary too
        o.name: json.loads((Path(jobs[o.index].out_dir) / "report.json").read_text())
        for o in outcomes if o.status == "skipped"
    })  # fmt: skip
    if reports:
        from skel2mjcf.tracking.summary import summary_table

        print(summary_table(reports.values()))
    if args.demo and len(reports) > 1 and jobs[0].plot:
        from skel2mjcf.tracking.plot import plot_reports

        path = plot_reports(reports, Path(args.out) / DEMO_CLIP.stem / "errors.png")
        print(f"wrote {path}")
    return exit_status(outcomes)
