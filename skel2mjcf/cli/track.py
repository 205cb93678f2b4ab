"""``skel2mjcf track``: track SKEL motion clips with physics and write ``report.json``.

For each clip (``.pkl``/``.npz`` SKEL motions or OpenSim ``.mot``; given as files, folders,
glob patterns or list files, :mod:`skel2mjcf.tracking.inputs`) and each mode (with
residual root assistance, without, or both) the body of the clip's β (or ``--betas``) is
built with motor actuators, put on a floor and driven to follow the clip
(:func:`skel2mjcf.tracking.tracker.track`). Results go to ``OUT/<clip>/<mode>/report.json``
(see :mod:`skel2mjcf.tracking.metrics`) with ``grf.csv`` (per-foot ground reaction force
per frame) and the simulated motion as a SKEL clip, ``simulated.npz`` (for ``skel2mjcf
export``), with ``--plot`` a PNG of the errors and ground forces over time,
with ``--video`` an mp4 (or PNG frames). The scene holds the clip's props besides the floor
(``--props auto``, the default: the boxes and seats ``convert`` wrote into the clip, or for a
clip without any record of them those found in it as it is; ``none``: the floor alone,
:mod:`skel2mjcf.convert.props`). Each run's folder is written atomically
(:func:`skel2mjcf.io.outputs.atomic_folder`); clips whose names collide get distinct folders.
The results are in place before the pictures are drawn (the video in a child process, so
that even a crashing GL driver cannot take them): a picture that fails is recorded in
``report.json`` (``plot_error``, ``video_error``) and the run still counts as done.
``--video`` picks an OpenGL backend before any work (:func:`skel2mjcf.viz.render.check_gl_backend`)
and without one ends with status 3.
The runs go through :func:`skel2mjcf.cli.batch.run_batch` (``--jobs``, ``--executor``,
``--resume``, ``--retries``), one progress line per run and per simulated second, then
the table of runs done, skipped, retried and failed and the tracking summary (success
rate, mean joint error, real-time factor: :mod:`.summary`) of the runs done or skipped.
``--demo`` tracks the bundled synthetic walk in both modes and plots them together.
Optional packages (matplotlib, imageio-ffmpeg) are checked before any work starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache, partial
from pathlib import Path

import numpy as np

from skel2mjcf.cli.args import add_batch_arguments, add_model_dir_argument, check_batch_arguments
from skel2mjcf.cli.batch import Outcome, exit_status, format_table, run_batch, say_remade
from skel2mjcf.cli.convert import add_conversion_arguments, options_from_args
from skel2mjcf.cli.extras import missing
from skel2mjcf.cli.status import EXIT_BAD_INPUT, EXIT_NO_GL
from skel2mjcf.convert.pipeline import ConversionOptions, load_clip_for_tracking
from skel2mjcf.convert.props import PROP_OPTIONS
from skel2mjcf.io.betas import load_betas
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.io.outputs import atomic_folder, file_digest, stamp, unique_names
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.motion.clip import Prop
from skel2mjcf.skel.model import GENDERS
from skel2mjcf.skel.source import load_model
from skel2mjcf.tracking.controller import Gains
from skel2mjcf.tracking.inputs import ClipListError, find_clips
from skel2mjcf.tracking.lqr import LqrSettings
from skel2mjcf.tracking.lqr_planner import LqrPlanner
from skel2mjcf.tracking.planner import Planner
from skel2mjcf.validation import InputError
from skel2mjcf.viz.render import RenderUnavailable, check_gl_backend
from skel2mjcf.viz.video import SceneFactory, write_video_in_child

DEMO_CLIP = demo_walk_path()
MODES = {True: "residual", False: "no_residual"}
#: ``--planner`` name -> the planner made from the parsed options.
PLANNERS = {"lqr": lambda args: LqrPlanner(LqrSettings(threads=args.threads))}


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
    planner: Planner | None = None
    consistent: bool = False
    conversion: ConversionOptions = field(default_factory=ConversionOptions)
    props: str = "auto"
    made_by: dict | None = None  # its stamp (:func:`run_stamp`), which --resume compares


#: The fields of a :class:`Job` that :func:`run_stamp` does not take as they are: where the
#: clip lies and the run goes (not what it writes), the clip, planner and conversion (taken
#: by content and settings), and the stamp itself.
NOT_STAMPED = ("clip_path", "name", "out_dir", "force", "planner", "conversion", "made_by")


def run_stamp(job: Job) -> dict:
    """What makes ``job``'s outputs (:func:`skel2mjcf.io.outputs.stamp`): the clip's and
    the ``--osim`` model's contents, every option of the run and the planner's settings,
    not where the clip lies or the run is written."""
    conversion = dataclasses.asdict(job.conversion)
    if job.conversion.osim is not None:
        conversion["osim"] = file_digest(job.conversion.osim)
    options = {f.name: getattr(job, f.name) for f in dataclasses.fields(job)
               if f.name not in NOT_STAMPED}  # fmt: skip
    return stamp(
        command="track", clip=file_digest(job.clip_path), conversion=conversion,
        planner=None if job.planner is None else job.planner.report(), **options,
    )  # fmt: skip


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
        help="write tracking.mp4 (needs OpenGL: without MUJOCO_GL and a display, EGL or else "
        "OSMesa; and the video extra: imageio-ffmpeg, without it PNG frames)",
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
        "--planner", choices=tuple(PLANNERS), default="lqr",
        help="how the motors alone carry the body (without residual): lqr, the time-varying "
        "LQR around the residual-assisted run",
    )  # fmt: skip
    parser.add_argument(
        "--threads", type=int, default=LqrSettings.threads, metavar="T",
        help=f"threads of the planner's linearization ({LqrSettings.threads})",
    )  # fmt: skip
    parser.add_argument(
        "--props", choices=PROP_OPTIONS, default="auto",
        help="auto (default): put the clip's boxes and seats in the scene (those convert "
        "wrote into it, else those found in it as it is); none: the floor alone",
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


def _planner(args: argparse.Namespace) -> Planner:
    """The planner of ``--planner`` for the runs without residual."""
    try:
        return PLANNERS[args.planner](args)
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
    modes = [args.residual] if args.residual is not None else (
        [True, False] if args.demo else [False]
    )  # fmt: skip
    plot = _optional_outputs(args)
    jobs = [
        Job(str(clip), name, beta, args.gender, args.model_dir, mode,
            str(Path(args.out) / name / MODES[mode]), args.duration, args.strength,
            args.omega, args.toe_contact, args.balance, args.root_smoothing,
            plot, args.video, args.force, None if mode else planner, args.consistent,
            conversion, args.props)
        for clip, name, beta in zip(clips, unique_names(clips), betas, strict=True)
        for mode in modes
    ]  # fmt: skip
    jobs = [replace(j, made_by=run_stamp(j)) for j in jobs]
    existing = [j.out_dir for j in jobs if Path(j.out_dir).exists()]
    if args.resume:
        say_remade([Path(j.out_dir) for j in jobs], [j.made_by for j in jobs])
        jobs = [replace(j, force=True) if j.out_dir in existing else j for j in jobs]
    elif existing and not args.force:
        shown = ", ".join(existing[:3]) + (" ..." if len(existing) > 3 else "")
        raise InputError(f"{shown} already exist(s); use --force to replace or --resume")
    return jobs


@lru_cache(maxsize=4)
def _built(betas: tuple[float, ...], gender: str, model_dir: str | None,
           strength: float | None, visuals: bool, mass: float | None = None):  # fmt: skip
    from skel2mjcf.mjcf import build_from_model

    model = load_model(model_dir, gender)
    return build_from_model(np.array(betas), model=model, strength=strength, skin=visuals,
                            bones=visuals, mass=mass)  # fmt: skip


def _print_now(line: str) -> None:
    print(line, flush=True)


def run_job(job: Job) -> dict:
    """Track one clip in one mode and write its output folder; returns the report.

    The results (``report.json``, ``grf.csv``, ``simulated.npz``) are in their final place
    before the plot and the video are drawn, so neither can lose them; the folder is then
    replaced by one with the pictures added. A picture that fails is recorded in the report
    (``plot_error``, ``video_error``) and printed as one line on stderr: the run is done,
    not failed, so the batch runner does not track it again."""
    from skel2mjcf.convert.props import activity_phases, props_for_tracking
    from skel2mjcf.tracking.metrics import supports_report, tracking_report
    from skel2mjcf.tracking.tracker import track

    clip, mass = load_clip_for_tracking(job.clip_path, job.conversion)
    gender = job.gender or clip.gender or "male"
    betas = job.betas if job.betas is not None else tuple(clip.subject_betas)
    built = _built(betas, gender, job.model_dir, job.strength, False, mass)
    clip = props_for_tracking(clip, job.props, built.skel_model)
    result = track(clip, built, residual=job.residual, gains=Gains(omega=job.omega),
                   duration=job.duration, toe_contact=job.toe_contact, balance=job.balance,
                   root_smoothing=job.root_smoothing, planner=job.planner,
                   consistent=job.consistent, progress=_print_now)  # fmt: skip
    report = tracking_report(result)
    report.update(supports_report(result, clip.props, activity_phases(clip, built.skel_model)))
    report["gender"] = gender
    report["betas"] = [float(b) for b in betas]
    report["subject_mass_kg"] = mass
    out = Path(job.out_dir)
    with atomic_folder(out, force=job.force, made_by=job.made_by) as tmp:
        _write_results(tmp, job, built, result, report)
    if job.plot or job.video:
        scene = partial(_video_scene, betas, gender, job.model_dir, job.strength, mass,
                        job.toe_contact, clip.props)  # fmt: skip
        _add_pictures(job, out, report, result, scene)
    return report


def _write_results(folder: Path, job: Job, built, result, report: dict) -> None:
    """Write a run's results into ``folder``: ground forces, simulated motion (with the
    motor torques of each step as applied, N·m, and the motors' names), report."""
    from skel2mjcf.tracking.metrics import write_grf_csv

    write_grf_csv(result, folder / "grf.csv")
    poses, trans = built.mapping.skel_from_qpos(result.qpos)
    simulated = MotionClip(poses, trans, np.array(report["betas"]), 1.0 / result.dt,
                           report["gender"], f"simulated tracking of {job.clip_path}")  # fmt: skip
    torques = {"motor_torques": np.clip(result.torque, *result.torque_limits.T),
               "motor_names": np.array(result.actuator_names)}  # fmt: skip
    write_skel_motion(simulated, folder / "simulated.npz", torques)
    _write_report(folder, report)


def _write_report(folder: Path, report: dict) -> None:
    """Write ``report`` as ``folder/report.json`` (both phases of a run's folder)."""
    (folder / "report.json").write_text(json.dumps(report, indent=1) + "\n")


def _video_scene(betas: tuple[float, ...], gender: str, model_dir: str | None,
                 strength: float | None, mass: float | None, toe_contact: bool,
                 props: tuple[Prop, ...]):  # fmt: skip
    """The tracking scene of a run's body with skin and bones, and the skin's correctives:
    what the video draws, made in the video's own process (:func:`write_video_in_child`)."""
    from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
    from skel2mjcf.tracking.tracker import scene_model

    built = _built(betas, gender, model_dir, strength, True, mass)
    model, _ = scene_model(built, toe_contact, props)
    return model, CorrectiveSkin(built, model)


def _add_pictures(job: Job, out: Path, report: dict, result, scene: SceneFactory) -> None:
    """Replace the finished folder ``out`` by a copy with the plot and the video the job
    asks for, and its report saying where they are or why they are not."""
    from skel2mjcf.viz.tracking_plot import plot_reports

    with atomic_folder(out, force=True, made_by=job.made_by) as tmp:
        shutil.copytree(out, tmp, dirs_exist_ok=True)
        if job.plot:
            plot = tmp / "errors.png"
            _draw(job, report, "plot", plot,
                  lambda: plot_reports({MODES[job.residual]: report}, plot))  # fmt: skip
        if job.video:
            video, fps = tmp / "tracking.mp4", 1.0 / result.dt
            _draw(job, report, "video", video,
                  lambda: write_video_in_child(scene, result.qpos, fps, video))  # fmt: skip
        _write_report(tmp, report)


def _draw(job: Job, report: dict, kind: str, target: Path, draw: Callable[[], Path]) -> None:
    """Run ``draw``, which writes the picture ``target`` (or beside it) in the folder that
    becomes ``job.out_dir``, and record in ``report`` where it will be (``report[kind]``)
    or, when it fails, why (``kind_error``, also one line on stderr; nothing of the picture
    is left)."""
    try:
        report[kind] = str(Path(job.out_dir) / draw().relative_to(target.parent))
    except Exception as exc:
        target.unlink(missing_ok=True)
        report[f"{kind}_error"] = _one_line(exc)
        print(f"skel2mjcf track: {job.name} [{MODES[job.residual]}]: no {kind}: "
              f"{report[f'{kind}_error']}", file=sys.stderr, flush=True)  # fmt: skip


def _one_line(exc: Exception) -> str:
    """``Type: message`` of ``exc`` on one line."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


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
    line += "".join(f"; no {kind} (see stderr)" for kind in ("plot", "video")
                    if f"{kind}_error" in report)  # fmt: skip
    return line


def run(args: argparse.Namespace) -> int:
    """Run the ``track`` command; returns the exit status (0, 1 when some runs failed, 2 on
    bad input, :data:`~skel2mjcf.cli.status.EXIT_NO_GL` for ``--video`` without OpenGL).

    Raises :class:`skel2mjcf.cli.batch.Interrupted` on SIGINT/SIGTERM (the CLI reports it)."""
    try:
        jobs = make_jobs(args)
    except InputError as exc:
        print(f"skel2mjcf track: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.video:
        try:  # before any work; the workers and the renderers inherit the choice
            check_gl_backend()
        except RenderUnavailable as exc:
            print(f"skel2mjcf track: {exc}", file=sys.stderr)
            return EXIT_NO_GL
    outcomes = run_batch(
        run_job, jobs, [f"{j.name} {MODES[j.residual]}" for j in jobs],
        [Path(j.out_dir) for j in jobs],
        describe=lambda outcome: _progress(jobs[outcome.index], outcome),
        executor=args.executor, jobs=min(args.jobs, len(jobs), os.cpu_count() or 1),
        retries=args.retries, resume=args.resume, ray_address=args.ray_address,
        stamps=[j.made_by for j in jobs],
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
        _plot_demo(reports, Path(args.out) / DEMO_CLIP.stem / "errors.png")
    return exit_status(outcomes)


def _plot_demo(reports: dict[str, dict], path: Path) -> None:
    """The demo's plot of both modes together; a failure is one line on stderr."""
    from skel2mjcf.viz.tracking_plot import plot_reports

    try:
        print(f"wrote {plot_reports(reports, path)}")
    except Exception as exc:
        print(f"skel2mjcf track: no plot of both modes: {_one_line(exc)}", file=sys.stderr)
