"""How hard a push the LQR tracker takes: the bundled walk (or a clip), pushed at the pelvis.

Run:  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/lqr_push.py [CLIP] \\
          [--times 1.0,1.5,2.0,2.5] [--forces 50,100,200,300,400] [--push-duration 0.1]

The residual-assisted run of the clip is recorded once and the time-varying LQR around it is
computed once (:mod:`skel2mjcf.tracking.lqr`, its first regulator, which holds the walk).
Then the closed loop (no residual) is run again for each push: a horizontal force on the
pelvis, forward, backward, to the right or to the left of the body's heading at the start
(MuJoCo world +y, -y, -x, +x: SKEL's z forward, x left), of each size in ``--forces`` (N)
for ``--push-duration`` s starting at each of ``--times`` (s). Per direction and time it
prints the largest push tried that the body takes without a fall over the rest of the clip
(pelvis or head above half their reference height), as an impulse (N·s) and relative to the
body weight, and the mean joint error of that run. The unpushed run comes first.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.motion import read_motion
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.skel.source import load_model
from skel2mjcf.tracking import track
from skel2mjcf.tracking.falls import PELVIS, fallen
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.lqr import LqrPolicy, LqrSettings, Nominal
from skel2mjcf.tracking.tracker import scene_model

DIRECTIONS = {"forward": (0.0, 1.0), "backward": (0.0, -1.0), "right": (-1.0, 0.0),
              "left": (1.0, 0.0)}  # fmt: skip


def closed_loop(model, layout, policy: LqrPolicy, reference, push: np.ndarray,
                window: tuple[int, int]) -> tuple[bool, float]:  # fmt: skip
    """Runs the LQR closed loop from the nominal's first state with the world force
    ``push`` (3,) N on the pelvis during the steps of ``window``; returns whether the body
    fell and its mean joint error (mm) over the steps run."""
    data = mujoco.MjData(model)
    nominal = policy.nominal
    data.qpos[:], data.qvel[:] = nominal.qpos[0], nominal.qvel[0]
    pelvis = model.body(JOINT_NAMES[PELVIS]).id
    low, high = layout.ctrl_range.T
    errors = []
    for i in range(policy.n_steps):
        mujoco.mj_step1(model, data)
        body = data.xpos[layout.body_ids]
        errors.append(np.linalg.norm(body - reference.body_pos[i], axis=1).mean())
        if fallen(body, reference.body_pos[i]):
            return True, 1000.0 * float(np.mean(errors))
        data.ctrl[:] = np.clip(policy(data, i), low, high)
        data.xfrc_applied[pelvis, :3] = push if window[0] <= i < window[1] else 0.0
        mujoco.mj_step2(model, data)
    return False, 1000.0 * float(np.mean(errors))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("clip", nargs="?", default=str(demo_walk_path()))
    parser.add_argument("--times", default="1.0,1.5,2.0,2.5")
    parser.add_argument("--forces", default="50,100,200,300,400")
    parser.add_argument("--push-duration", type=float, default=0.1)
    args = parser.parse_args()
    clip = read_motion(args.clip)
    built = build_from_model(clip.subject_betas, model=load_model(None, clip.gender or "male"),
                  skin=False, bones=False)  # fmt: skip
    model, _ = scene_model(built)
    layout = ModelLayout.from_model(model, built.mapping)
    assisted = track(clip, built, residual=True, consistent=True)
    nominal = Nominal.from_run(assisted.qpos, assisted.qvel, assisted.ctrl, assisted.residual,
                               layout)  # fmt: skip
    policy = LqrPolicy(model, layout, nominal, LqrSettings())  # the first set of weights
    weight = layout.mass * float(np.linalg.norm(model.opt.gravity))
    dt = model.opt.timestep
    fell, error = closed_loop(model, layout, policy, assisted.reference, np.zeros(3), (0, 0))
    print(f"{clip.source}: {nominal.n_steps * dt:.2f} s, body weight {weight:.0f} N; "
          f"unpushed: {'fell' if fell else 'no fall'}, {error:.1f} mm")  # fmt: skip
    forces = sorted(float(f) for f in args.forces.split(","))
    steps = round(args.push_duration / dt)
    for name, (x, y) in DIRECTIONS.items():
        for start in (float(t) for t in args.times.split(",")):
            window = (round(start / dt), round(start / dt) + steps)
            held = None
            for force in forces:
                fell, error = closed_loop(model, layout, policy, assisted.reference,
                                          force * np.array([x, y, 0.0]), window)  # fmt: skip
                if fell:
                    break
                held = (force, error)
            text = "none held" if held is None else (
                f"{held[0]:.0f} N ({held[0] * args.push_duration:.0f} N·s, "
                f"{100 * held[0] / weight:.0f} % BW), {held[1]:.1f} mm")  # fmt: skip
            print(f"{name:8s} push at {start:.1f} s: largest held {text}", flush=True)


if __name__ == "__main__":
    main()
