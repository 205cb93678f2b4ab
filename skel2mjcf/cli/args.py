"""Command-line options shared by several ``skel2mjcf`` commands."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from skel2mjcf.skel.model import MODEL_DIR_ENV


def add_model_dir_argument(parser: argparse.ArgumentParser) -> None:
    """``--model-dir DIR``: where ``skel_<gender>.pkl`` lives (default: env var, stand-in)."""
    parser.add_argument(
        "--model-dir",
        metavar="DIR",
        help=f"folder with skel_<gender>.pkl (default: ${MODEL_DIR_ENV}, else the synthetic "
        "stand-in)",
    )


def add_muscle_arguments(parser: argparse.ArgumentParser) -> None:
    """``--muscles MODEL.osim`` and ``--muscle-set``: muscles lent by an OpenSim model."""
    from skel2mjcf.muscles.build import MUSCLE_SETS

    group = parser.add_argument_group("muscles (pip install 'skel2mjcf[opensim]')")
    group.add_argument(
        "--muscles", metavar="MODEL.osim",
        help="add the OpenSim model's muscles as MuJoCo tendons and muscle actuators; the "
        "DOFs no muscle crosses keep their --actuators (reserve actuators)",
    )  # fmt: skip
    group.add_argument(
        "--muscle-set", choices=MUSCLE_SETS, default="legs",
        help="legs: muscles on the pelvis and legs only; all: also the trunk's (legs)",
    )  # fmt: skip


def add_batch_arguments(parser: argparse.ArgumentParser, jobs_default: int | None) -> None:
    """The options of commands that run a batch of items (:mod:`skel2mjcf.cli.batch`)."""
    from skel2mjcf.cli.batch import EXECUTORS, RAY_ADDRESS_ENV

    group = parser.add_argument_group("batch")
    group.add_argument(
        "--jobs", type=int, default=jobs_default, metavar="N",
        help="parallel worker processes, one core and one BLAS thread each "
        f"(default: {jobs_default or 'one per core, at most one per item'})",
    )  # fmt: skip
    group.add_argument(
        "--executor", choices=EXECUTORS, default="local",
        help="local: a process pool on this machine; ray: one Ray task per item "
        "(pip install 'skel2mjcf[cluster]')",
    )  # fmt: skip
    group.add_argument(
        "--ray-address", metavar="ADDR",
        help=f"Ray cluster to run on (default: ${RAY_ADDRESS_ENV}, else a local Ray instance)",
    )  # fmt: skip
    group.add_argument(
        "--resume", action="store_true",
        help="skip items whose output folder is complete; redo the others",
    )  # fmt: skip
    group.add_argument(
        "--retries", type=int, default=1, metavar="N",
        help="run an item that raised again up to N times (1)",
    )  # fmt: skip
    group.add_argument("--force", action="store_true", help="replace existing output folders")


def check_batch_arguments(args: argparse.Namespace) -> str | None:
    """The one-line problem with the batch options of ``args``, or None."""
    from skel2mjcf.cli.extras import missing

    if args.jobs is not None and args.jobs < 1:
        return f"--jobs must be at least 1, got {args.jobs}"
    if args.retries < 0:
        return f"--retries must be >= 0, got {args.retries}"
    if args.resume and args.force:
        return "--resume keeps complete folders and --force replaces them: give one"
    if args.executor == "ray":
        return missing("cluster")
    return None


@contextmanager
def warnings_to_stderr() -> Iterator[None]:
    """Print the warnings raised in the block as ``warning: ...`` lines on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(f"warning: {w.message}", file=sys.stderr)
