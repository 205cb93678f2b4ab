"""Run a dm_control environment of a generated SKEL body (the synthetic stand-in by default).

    python examples/dm_control_env.py                       # Stand, random actions
    python examples/dm_control_env.py --task track          # follow the bundled walk
    python examples/dm_control_env.py --task corridor --actions zero --steps 100
    MUJOCO_GL=egl python examples/dm_control_env.py --frame stand.png

Prints the observation and action specs, runs ``--steps`` control steps of random or zero
actions (resetting when an episode ends) and reports rewards and speed. ``--frame`` saves
a rendered frame, which needs an OpenGL backend: set ``MUJOCO_GL=egl`` (Debian package
``libegl1``) or ``MUJOCO_GL=osmesa`` (``libosmesa6``); without one the frame is skipped.
Writing PNG uses matplotlib (``.npy`` otherwise).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from skel2mjcf.dm_control import TASK_NAMES, SkelWalker, make_environment
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_motion

BUNDLED_WALK = demo_walk_path()


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=TASK_NAMES, default="stand")
    parser.add_argument("--motion", type=Path, default=BUNDLED_WALK,
                        help="motion clip for --task track (.npz/.pkl/.mot)")  # fmt: skip
    parser.add_argument("--betas", type=Path, help=".npy file with the 10 shape parameters")
    parser.add_argument("--gender", choices=("male", "female"), default="male")
    parser.add_argument("--actions", choices=("random", "zero"), default="random")
    parser.add_argument("--steps", type=int, default=200, help="control steps to run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frame", type=Path, help="save a rendered frame here (.png or .npy)")
    return parser.parse_args()


def _print_specs(env) -> None:
    print("observations:")
    for name, spec in env.observation_spec().items():
        print(f"  {name:<45} {spec.shape} {spec.dtype}")
    action = env.action_spec()
    print(f"actions: {action.shape} in [{action.minimum.min():g}, {action.maximum.max():g}]")
    print("  " + ", ".join(action.name.split("\t")))


def _save_frame(env, walker: SkelWalker, path: Path) -> None:
    """Render the walker from a free camera 3 m away; skip when no OpenGL backend loads."""
    from dm_control.mujoco.engine import MovableCamera

    physics = env.physics
    try:
        camera = MovableCamera(physics, height=480, width=640)
        lookat = physics.bind(walker.root_body).xpos
        camera.set_pose(lookat, distance=3.0, azimuth=120.0, elevation=-15.0)
        pixels = camera.render()
    except Exception as exc:  # no GL backend (dm_control raises several kinds)
        print(f"no frame: OpenGL rendering is unavailable ({exc}); set MUJOCO_GL=egl or osmesa")
        return
    if path.suffix.lower() == ".png":
        import matplotlib.pyplot as plt

        plt.imsave(path, pixels)
    else:
        np.save(path, pixels)
    print(f"saved frame {path} ({pixels.shape[1]}x{pixels.shape[0]})")


def main() -> int:
    args = _arguments()
    clip = read_motion(args.motion) if args.task == "track" else None
    if clip is not None:
        walker = SkelWalker(betas=clip.subject_betas, gender=clip.gender or args.gender)
    else:
        betas = np.load(args.betas) if args.betas else None
        walker = SkelWalker(betas=betas, gender=args.gender)
    env = make_environment(args.task, walker, clip, random_state=args.seed)
    _print_specs(env)

    rng = np.random.default_rng(args.seed)
    spec = env.action_spec()
    rewards, episodes = [], 1
    env.reset()
    start = time.perf_counter()
    for _ in range(args.steps):
        if args.actions == "random":
            action = rng.uniform(spec.minimum, spec.maximum)
        else:
            action = np.zeros(spec.shape)
        timestep = env.step(action)
        rewards.append(timestep.reward)
        if timestep.last():
            env.reset()
            episodes += 1
    elapsed = time.perf_counter() - start
    rewards = np.asarray(rewards)
    print(f"{args.steps} steps ({args.actions} actions) in {elapsed:.2f} s: "
          f"{args.steps / elapsed:.0f} steps/s, {episodes} episode(s)")  # fmt: skip
    print(f"reward: mean {rewards.mean():.3f}, min {rewards.min():.3f}, max {rewards.max():.3f}")
    if args.frame:
        _save_frame(env, walker, args.frame)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
