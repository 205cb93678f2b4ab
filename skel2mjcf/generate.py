"""The main command: ``skel2mjcf --betas b.npy [options]`` writes one model folder per β row.

Every input is checked before anything is built or written: a bad β file, model file,
option value, model name or an existing output folder (without ``--force``) prints a clear
message on stderr and exits with status 2, writing nothing. For an (N, 10) β file the N
models ``<name>_000 ...`` are generated in a process pool (``--jobs``, default
min(N, CPU count)), one progress line each. After generation the match report against the
numpy reference and the falling-body physics check are printed (skip both: ``--no-report``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from skel2mjcf.betas_io import BetasError, load_betas
from skel2mjcf.cli_args import add_model_dir_argument
from skel2mjcf.mjcf.actuators import ACTUATOR_KINDS
from skel2mjcf.mjcf.collision import COLLISION_KINDS
from skel2mjcf.mjcf.inertia import DEFAULT_DENSITY, format_mass_fraction_table
from skel2mjcf.mjcf.kinematic_tree import ROOTS
from skel2mjcf.model import GENDERS, MODEL_DIR_ENV, ModelFileError, SkelModel
from skel2mjcf.model_source import load_model
from skel2mjcf.validation import InputError
from skel2mjcf.write import check_name

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the generation options to ``parser``."""
    parser.add_argument(
        "--betas", metavar="FILE", help="shape parameters: .npy/.npz/.txt, (10,) or (N, 10)"
    )
    parser.add_argument("--gender", choices=GENDERS, default="male")
    add_model_dir_argument(parser)
    parser.add_argument("--out", metavar="DIR", default="out", help="output folder (out)")
    parser.add_argument(
        "--name", help="model name (default: the β file's name); N models get _000, _001 ..."
    )
    parser.add_argument("--root", choices=ROOTS, default="free", help="free-floating or fixed")
    parser.add_argument(
        "--density", type=float, default=DEFAULT_DENSITY, help="body density in kg/m^3 (1000)"
    )
    parser.add_argument("--mass", type=float, metavar="KG", help="scale to this total mass")
    parser.add_argument("--collision", choices=COLLISION_KINDS, default="capsules")
    parser.add_argument(
        "--self-collision", action="store_true", help="let body parts collide with each other"
    )
    parser.add_argument("--actuators", choices=ACTUATOR_KINDS, default="motor")
    parser.add_argument(
        "--no-report", action="store_true", help="skip the match report and the physics check"
    )
    parser.add_argument(
        "--report-poses", type=int, default=100, metavar="N", help="poses in the match report"
    )
    parser.add_argument("--jobs", type=int, metavar="N", help="parallel processes")
    parser.add_argument("--force", action="store_true", help="replace existing model folders")


@dataclass(frozen=True)
class Job:
    """One model to generate (everything a worker process needs, picklable)."""

    index: int
    name: str
    betas: np.ndarray
    gender: str
    model_source: str | None
    out: str
    options: dict
    report_poses: int | None
    force: bool


@dataclass(frozen=True)
class JobResult:
    """What a worker reports back: the folder, timings and the printed summaries."""

    index: int
    name: str
    seconds: float
    path: str = ""
    total_mass_kg: float = 0.0
    height_m: float = 0.0
    mass_table: str = ""
    report_text: str | None = None
    report_passed: bool | None = None
    drift_line: str | None = None
    drift_m: float | None = None
    drift_passed: bool | None = None
    error: str | None = None


def _check_positive(value: float | None, what: str) -> None:
    if value is not None and not (np.isfinite(value) and value > 0):
        raise InputError(f"{what} must be a positive number, got {value}")


@lru_cache(maxsize=4)
def _model(source: str | None, gender: str) -> SkelModel:
    return load_model(source, gender)


def prepare_jobs(args: argparse.Namespace) -> tuple[list[Job], SkelModel]:
    """Validate ``args`` and turn them into jobs; raises :class:`InputError`."""
    if not args.betas:
        raise InputError("--betas FILE is required (a .npy, .npz or .txt file of β)")
    _check_positive(args.density, "--density")
    _check_positive(args.mass, "--mass")
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    if args.report_poses < 1:
        raise InputError(f"--report-poses must be at least 1, got {args.report_poses}")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            betas = load_betas(args.betas)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
    except BetasError as exc:
        raise InputError(str(exc)) from None
    try:
        model = _model(args.model_dir, args.gender)
    except (ModelFileError, OSError) as exc:
        raise InputError(str(exc)) from None
    base = args.name or Path(args.betas).stem
    try:
        check_name(base)
    except ValueError as exc:
        raise InputError(f"--name: {exc}") from None
    n = len(betas)
    width = max(3, len(str(n - 1)))
    names = [base] if n == 1 else [f"{base}_{i:0{width}d}" for i in range(n)]
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    existing = [name for name in names if (out / name).exists()]
    if existing and not args.force:
        shown = ", ".join(str(out / e) for e in existing[:3]) + (
            " ..." if len(existing) > 3 else ""
        )
        raise InputError(f"{shown} already exist(s); use --force to replace")
    options = {
        "root": args.root,
        "collision": args.collision,
        "self_collision": args.self_collision,
        "actuators": args.actuators,
        "density": args.density,
        "mass": args.mass,
    }
    source = args.model_dir
    jobs = [
        Job(i, name, betas[i], args.gender, source, str(out), options,
            None if args.no_report else args.report_poses, args.force)
        for i, name in enumerate(names)
    ]  # fmt: skip
    return jobs, model


def run_job(job: Job) -> JobResult:
    """Build, check and write one model (runs in a worker process)."""
    from skel2mjcf.mjcf import build
    from skel2mjcf.physics_check import falling_drift_check
    from skel2mjcf.report import match_report
    from skel2mjcf.write import model_summary, write_model_folder

    start = time.perf_counter()
    try:
        model = _model(job.model_source, job.gender)
        built = build(job.betas, model=model, name=job.name, **job.options)
        checks = {}
        if job.report_poses is not None:
            report = match_report(built, n_poses=job.report_poses)
            drift = falling_drift_check(built)
            checks = {
                "report_text": report.format_table(),
                "report_passed": report.passed,
                "drift_line": drift.format_line(),
                "drift_m": drift.max_drift_m,
                "drift_passed": drift.passed,
            }
        path = write_model_folder(
            built, job.out, job.name, force=job.force,
            report=None if not checks else {"match": report.to_dict(), "physics": drift.to_dict()},
            report_text=None if not checks else checks["report_text"] + "\n" + checks["drift_line"],
        )  # fmt: skip
        summary = model_summary(built.compile())
    except Exception as exc:  # reported per model; the batch goes on
        error = f"{type(exc).__name__}: {exc}"
        return JobResult(job.index, job.name, time.perf_counter() - start, error=error)
    return JobResult(
        job.index,
        job.name,
        time.perf_counter() - start,
        path=str(path),
        total_mass_kg=summary["total_mass_kg"],
        height_m=summary["height_m"],
        mass_table=format_mass_fraction_table(summary["segment_mass_table"]),
        **checks,
    )


def _progress_line(result: JobResult, done: int, total: int) -> str:
    head = f"[{done}/{total}] {result.name}:"
    if result.error:
        return f"{head} FAILED ({result.error})"
    line = (
        f"{head} wrote {result.path} ({result.seconds:.2f} s, {result.total_mass_kg:.1f} kg, "
        f"{result.height_m:.3f} m"
    )
    if result.report_passed is not None:
        line += (
            f", match {'ok' if result.report_passed else 'FAILED'}, slide drift "
            f"{result.drift_m:.2e} m {'ok' if result.drift_passed else 'FAILED'}"
        )
    return line + ")"


def _print_single(result: JobResult) -> None:
    if result.error:
        print(f"error: {result.name}: {result.error}", file=sys.stderr)
        return
    print(f"wrote {result.path} in {result.seconds:.2f} s")
    print(f"total mass {result.total_mass_kg:.2f} kg, height {result.height_m:.3f} m")
    print(result.mass_table)
    if result.report_text:
        print(result.report_text)
        print(result.drift_line)


def run_jobs(jobs: list[Job], n_workers: int) -> list[JobResult]:
    """Run ``jobs`` (in a process pool when there are several), printing progress."""
    if len(jobs) == 1:
        return [run_job(jobs[0])]
    results = []
    with ProcessPoolExecutor(max_workers=n_workers) as pool:
        for done, result in enumerate(pool.map(run_job, jobs), start=1):
            print(_progress_line(result, done, len(jobs)), flush=True)
            results.append(result)
    return results


def run(args: argparse.Namespace) -> int:
    """Generate the models asked for by ``args``; returns the exit status (0, 1 or 2)."""
    try:
        jobs, model = prepare_jobs(args)
    except InputError as exc:
        print(f"skel2mjcf: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if model.is_synthetic:
        print(
            f"note: no --model-dir and no ${MODEL_DIR_ENV}: using the synthetic stand-in "
            "(skel2mjcf's own body model, not SKEL)"
        )
    else:
        print(f"model: {model.source}")
    n_workers = min(len(jobs), args.jobs or os.cpu_count() or 1)
    start = time.perf_counter()
    results = run_jobs(jobs, n_workers)
    if len(results) == 1:
        _print_single(results[0])
    else:
        failed = [r for r in results if r.error]
        print(
            f"{len(results) - len(failed)} of {len(results)} models written to {args.out} in "
            f"{time.perf_counter() - start:.1f} s ({n_workers} processes)"
        )
        checked = [r for r in results if r.report_passed is not None]
        if checked:
            worst = max(checked, key=lambda r: r.drift_m or 0.0)
            print(f"match report of {checked[0].name}:\n{checked[0].report_text}")
            print(f"worst physics check ({worst.name}): {worst.drift_line}")
    if any(r.error for r in results):
        return EXIT_FAILED
    if any(r.report_passed is False or r.drift_passed is False for r in results):
        return EXIT_FAILED
    return 0
