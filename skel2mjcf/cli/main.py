"""The ``skel2mjcf`` command line.

``skel2mjcf --betas b.npy ...`` generates MuJoCo models (the main job); a few
subcommands (``skel2mjcf track ...``, ``skel2mjcf render ...``, ``skel2mjcf export ...``)
do the rest. Each command lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence

from skel2mjcf.cli.status import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE
from skel2mjcf.version import __version__

#: Subcommand name -> (module, one-line help).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "activations": (
        "skel2mjcf.cli.activations",
        "muscle activations (static optimisation) reproducing a track run's joint torques",
    ),
    "convert": (
        "skel2mjcf.cli.convert",
        "fit an OpenSim motion (.mot/.sto + .osim) to SKEL and write a SKEL clip",
    ),
    "dataset": (
        "skel2mjcf.cli.dataset",
        "expert rollouts of motion clips in dm_control's Track task, as one HDF5 file",
    ),
    "export": (
        "skel2mjcf.cli.export",
        "one mesh file per frame of a motion: SKEL's skin posed through MuJoCo",
    ),
    "render": ("skel2mjcf.cli.render", "PNG pictures of a generated body in given poses"),
    "track": (
        "skel2mjcf.cli.track",
        "track a SKEL motion clip with physics and write report.json",
    ),
}

_EPILOG = """\
model files:
  Without --model-dir (or the SKEL2MJCF_MODEL_DIR environment variable) every command uses
  the bundled synthetic stand-in, skel2mjcf's own openly licensed body model in the SKEL
  file format. It is not SKEL. The licensed skel_male.pkl / skel_female.pkl files come from
  https://skel.is.tue.mpg.de and are never redistributed.

subcommands:
{subcommands}
"""


def _main_parser() -> argparse.ArgumentParser:
    listing = "\n".join(f"  {name:<10} {text}" for name, (_, text) in SUBCOMMANDS.items())
    parser = argparse.ArgumentParser(
        prog="skel2mjcf",
        description="Generate MuJoCo (MJCF) models of SKEL bodies from shape parameters β.",
        epilog=_EPILOG.format(subcommands=listing or "  (none)"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"skel2mjcf {__version__}")
    parser.add_argument(
        "--write-synthetic",
        metavar="DIR",
        help="write the synthetic stand-in model files (skel_male.pkl, skel_female.pkl and "
        ".obj meshes) to DIR and exit",
    )
    from skel2mjcf.cli import generate

    generate.add_arguments(parser)
    return parser


def _write_synthetic(directory: str) -> int:
    from skel2mjcf.synthetic import write_synthetic_files

    try:
        written = write_synthetic_files(directory)
    except OSError as exc:
        print(f"skel2mjcf: error: --write-synthetic {directory}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``skel2mjcf`` console script; returns the exit status.

    SIGINT / SIGTERM stop any running batch (no worker is left) and end the command with one
    line and status 130 / 143; a closed stdout (``| head``) ends it quietly with status 141.
    """
    from skel2mjcf.cli.batch import Interrupted, handle_interrupts, report_interrupt

    try:
        with handle_interrupts():
            return _dispatch(list(sys.argv[1:] if argv is None else argv))
    except Interrupted as exc:
        return report_interrupt(exc, "skel2mjcf")
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE


def console_main() -> None:
    """The ``skel2mjcf`` console script (and ``python -m skel2mjcf.cli.main``): :func:`main`,
    then exit with its status.

    After a Ray run the process ends without interpreter teardown, once its output is
    flushed: Ray's C++ threads can crash the teardown once the local instance is gone
    (SIGSEGV after an interrupted run, so status -11 instead of 143). Nothing is lost:
    every output folder is written atomically and complete by then."""
    status = main()
    if "ray" in sys.modules:
        import logging

        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(status)
    sys.exit(status)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that flushing at exit cannot raise again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] in SUBCOMMANDS:
        module_name, text = SUBCOMMANDS[argv[0]]
        module = importlib.import_module(module_name)
        parser = argparse.ArgumentParser(prog=f"skel2mjcf {argv[0]}", description=text)
        module.add_arguments(parser)
        return int(module.run(parser.parse_args(argv[1:])) or 0)
    args = _main_parser().parse_args(argv)
    if args.write_synthetic:
        return _write_synthetic(args.write_synthetic)
    from skel2mjcf.cli import generate

    return int(generate.run(args) or 0)


if __name__ == "__main__":
    console_main()
