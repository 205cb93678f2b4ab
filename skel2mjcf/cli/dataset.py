"""``skel2mjcf dataset``: expert rollouts of motion clips in ``Track``, as one HDF5 file.

For each clip (files, folders, glob patterns or list files, as for ``skel2mjcf track``) the
body of its β and gender is built, the physics tracker plans the clip and acts as the
expert policy of a ``Track`` environment of that clip
(:class:`skel2mjcf.dm_control.ExpertPolicy`, at ``--control-timestep``), and ``--rollouts``
episodes are run with Gaussian action noise ``--noise``. Observations (dm_control's
names), actions, the expert's mean actions, rewards and the clip's β go to ``--out`` in the
layout of :mod:`skel2mjcf.dm_control.dataset`; the file appears only once complete. One
progress line per clip and per rollout (return, normalized by its maximum of 1 per step,
and episode length). Needs ``h5py`` (``pip install 'skel2mjcf[dataset]'``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from skel2mjcf.cli.args import add_model_dir_argument
from skel2mjcf.cli.extras import missing
from skel2mjcf.cli.status import EXIT_BAD_INPUT
from skel2mjcf.validation import InputError

_PREFIX = "skel2mjcf dataset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from skel2mjcf.mjcf.scene import PHYSICS_PRESETS

    parser.add_argument(
        "clips",
        nargs="+",
        metavar="CLIP",
        help="SKEL clips (.npz/.pkl), folders, glob patterns or list files",
    )
    parser.add_argument(
        "--out", required=True, type=Path, metavar="FILE.h5", help="the dataset file to write"
    )
    parser.add_argument(
        "--rollouts", type=int, default=4, metavar="N", help="noisy expert episodes per clip (4)"
    )
    parser.add_argument(
        "--noise",
        type=float,
        default=0.01,
        metavar="SIGMA",
        help="standard deviation of the action noise, in action units (0.01)",
    )
    parser.add_argument(
        "--control-timestep",
        type=float,
        default=0.01,
        metavar="S",
        help="the environment's control timestep (0.01 s, the expert's)",
    )
    parser.add_argument(
        "--random-start",
        action="store_true",
        help="start each episode on a random frame (default: the first)",
    )
    parser.add_argument(
        "--physics",
        choices=tuple(PHYSICS_PRESETS),
        default="exact",
        help="the body's physics preset (exact)",
    )
    parser.add_argument(
        "--refinements",
        type=int,
        default=2,
        metavar="N",
        help="iLQR steps that refine the expert's control-rate regulator (2)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of starts and noise (0)")
    parser.add_argument("--force", action="store_true", help="replace an existing file")
    add_model_dir_argument(parser)


def _check(args: argparse.Namespace) -> str | None:
    """The one-line problem with ``args``, or None."""
    absent = missing("dataset")
    if absent:
        return absent
    if args.refinements < 0:
        return f"--refinements must be >= 0, got {args.refinements}"
    if args.rollouts < 1:
        return f"--rollouts must be at least 1, got {args.rollouts}"
    if not args.noise >= 0:
        return f"--noise must be >= 0, got {args.noise}"
    if not args.control_timestep > 0:
        return f"--control-timestep must be positive, got {args.control_timestep}"
    if args.out.exists() and not args.force:
        return f"--out {args.out} exists (pass --force to replace it)"
    if not args.out.parent.is_dir():
        return f"--out {args.out}: no folder {args.out.parent}"
    return None


def _say(line: str) -> None:
    print(line, flush=True)


def run(args: argparse.Namespace) -> int:
    """Run the ``dataset`` command; returns the exit status (0, or 2 on bad input or a clip
    the expert cannot act on: then no file is written)."""
    from skel2mjcf.api import build
    from skel2mjcf.dm_control import ExpertPolicy, SkelWalker, load_clips, make_environment
    from skel2mjcf.dm_control.dataset import ClipRollouts, expert_rollout, write_rollouts

    problem = _check(args)
    if problem is None:
        try:
            clips = load_clips(args.clips)
        except (InputError, ValueError) as exc:
            problem = str(exc)
    if problem is not None:
        print(f"{_PREFIX}: error: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()

    def rollouts_of_each_clip():
        for k, clip in enumerate(clips):
            name = f"clip {k + 1}/{len(clips)} {clip.source}"
            _say(f"{name}: planning ({clip.duration:.2f} s of motion)")
            built = build(clip.subject_betas, clip.gender or "male", model_dir=args.model_dir,
                          physics=args.physics, skin=False, bones=False)  # fmt: skip
            env = make_environment("track", SkelWalker(built=built), clip,
                                   control_timestep=args.control_timestep,
                                   random_start=args.random_start,
                                   random_state=int(rng.integers(2**31)))  # fmt: skip
            expert = ExpertPolicy(clip, env, built=built, refinements=args.refinements,
                                  progress=_say)  # fmt: skip
            rollouts = []
            for r in range(args.rollouts):
                rollout = expert_rollout(expert, args.noise, rng)
                rollouts.append(rollout)
                ending = "strayed" if rollout.terminated_early else "to the end"
                _say(f"{name}: rollout {r + 1}/{args.rollouts}: return "
                     f"{rollout.rewards.sum():.1f} ({rollout.normalized_return:.3f} of its "
                     f"maximum), {rollout.steps}/{rollout.max_steps} steps ({ending}), "
                     f"{time.perf_counter() - start:.0f} s wall")  # fmt: skip
            yield ClipRollouts(expert, rollouts)

    try:
        path = write_rollouts(args.out, rollouts_of_each_clip, args.noise)
    except ValueError as exc:  # a clip the expert cannot act on (props, a diverged plan)
        print(f"{_PREFIX}: error: {exc} (nothing written)", file=sys.stderr)
        return EXIT_BAD_INPUT
    _say(f"wrote {path}")
    return 0
