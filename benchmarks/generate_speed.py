"""Generation speed and simulation speed of generated models.

Measures, on the model given by --model-dir (default: the synthetic stand-in):

1. seconds per model: build + write, without and with the match report and physics check;
2. seconds for a batch of --batch β (default 20) through ``skel2mjcf`` with ``--jobs``;
3. simulation steps per second (CPU time of this process, robust to other load) of the
   generated scene (stand keyframe, actuators off, falling onto the floor) against
   dm_control's CMU humanoid (``humanoid_CMU_V2020.xml``) dropped upright onto the same
   floor, and their ratio, in one run. "Same floor": a plane with MuJoCo's default contact
   parameters in both models (the CMU file's own default class would otherwise make the
   floor frictionless, condim 1, for its geoms); the CMU number with that inherited floor
   is printed too.

Run: ``python benchmarks/generate_speed.py [--model-dir DIR] [--batch 20] [--jobs 2]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from skel2mjcf.checks.match_report import match_report
from skel2mjcf.checks.physics import falling_drift_check, scene_model
from skel2mjcf.cli import generate
from skel2mjcf.io.model_folder import write_model_folder
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.skel.source import load_model

CMU_UPRIGHT_POS = (0.0, 0.0, 1.143)  # dm_control cmu_humanoid.py _UPRIGHT_POS_V2020
CMU_UPRIGHT_QUAT = (0.859, 1.0, 1.0, 0.859)  # _UPRIGHT_QUAT


def _add_floor(spec: mujoco.MjSpec, explicit_defaults: bool) -> None:
    floor = spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05]
    )
    if explicit_defaults:  # MuJoCo's built-in geom defaults, whatever the file's defaults say
        floor.condim = 3
        floor.friction = [1.0, 0.005, 0.0001]
        floor.solref = [0.02, 1.0]
        floor.solimp = [0.9, 0.95, 0.001, 0.5, 2.0]
        floor.priority = 0


def cmu_humanoid_scene(same_floor: bool = True) -> mujoco.MjModel:
    """dm_control's CMU humanoid (V2020) with a free joint, upright, over a floor plane.

    ``same_floor``: the floor has MuJoCo's default contact parameters (as in the generated
    scene); otherwise it inherits the CMU file's default geom class (condim 1).
    """
    import dm_control

    path = Path(dm_control.__file__).parent / "locomotion/walkers/assets/humanoid_CMU_V2020.xml"
    spec = mujoco.MjSpec.from_file(str(path))
    root = spec.body("root")
    root.add_freejoint(name="free")
    root.pos = list(CMU_UPRIGHT_POS)
    quat = np.asarray(CMU_UPRIGHT_QUAT) / np.linalg.norm(CMU_UPRIGHT_QUAT)
    root.quat = quat.tolist()
    _add_floor(spec, same_floor)
    return spec.compile()


def steps_per_second(model: mujoco.MjModel, key: str | None, seconds: float, repeats: int) -> float:
    """Best steps per CPU second of ``seconds`` simulated (ctrl 0) from keyframe ``key``."""
    data = mujoco.MjData(model)
    steps = round(seconds / model.opt.timestep)
    best = 0.0
    for _ in range(repeats):
        if key is None:
            mujoco.mj_resetData(model, data)
        else:
            mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
        start = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = max(best, steps / (time.process_time() - start))
    return best


def _timed(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model-dir", help="folder with skel_<gender>.pkl")
    parser.add_argument("--batch", type=int, default=20, help="β in the batch run (20)")
    parser.add_argument("--jobs", type=int, default=2, help="processes for the batch (2)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sim-seconds", type=float, default=5.0)
    args = parser.parse_args()

    model = load_model(args.model_dir, "male")
    betas = np.zeros(10)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:

        def plain() -> None:
            write_model_folder(build_from_model(betas, model=model), tmp, "plain", force=True)

        def checked() -> None:
            built = build_from_model(betas, model=model)
            report = match_report(built)
            drift = falling_drift_check(built)
            write_model_folder(
                built,
                tmp,
                "checked",
                force=True,
                report={"match": report.to_dict(), "physics": drift.to_dict()},
            )

        rows.append(("build + write, no report (s/model)", _timed(plain, args.repeats)))
        rows.append(
            ("build + report + physics check + write (s/model)", _timed(checked, args.repeats))
        )

        rng = np.random.default_rng(0)
        batch_file = Path(tmp) / "batch.npy"
        np.save(batch_file, rng.normal(size=(args.batch, 10)))
        gen_parser = argparse.ArgumentParser()
        generate.add_arguments(gen_parser)
        for extra, label in (([], "with report"), (["--no-report"], "no report")):
            gen_args = gen_parser.parse_args(
                [
                    "--betas",
                    str(batch_file),
                    "--out",
                    str(Path(tmp) / "batch"),
                    "--force",
                    "--jobs",
                    str(args.jobs),
                    *([] if args.model_dir is None else ["--model-dir", args.model_dir]),
                    *extra,
                ]
            )
            start = time.perf_counter()
            with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):
                generate.run(gen_args)
            total = time.perf_counter() - start
            rows.append((f"{args.batch} β, --jobs {args.jobs}, {label} (s total)", total))
            rows.append(
                (f"{args.batch} β, --jobs {args.jobs}, {label} (s/model)", total / args.batch)
            )

    ours = scene_model(build_from_model(betas, model=model).spec)
    cmu, cmu_own_floor = cmu_humanoid_scene(), cmu_humanoid_scene(same_floor=False)
    best = {"ours": 0.0, "cmu": 0.0, "cmu_own": 0.0}
    for _ in range(args.repeats):  # interleaved, so that both see the same machine load
        best["ours"] = max(best["ours"], steps_per_second(ours, "stand", args.sim_seconds, 1))
        best["cmu"] = max(best["cmu"], steps_per_second(cmu, None, args.sim_seconds, 1))
        best["cmu_own"] = max(
            best["cmu_own"], steps_per_second(cmu_own_floor, None, args.sim_seconds, 1)
        )
    rows.append((f"sim steps/CPU s, generated scene (nv={ours.nv})", best["ours"]))
    rows.append((f"sim steps/CPU s, CMU humanoid V2020, same floor (nv={cmu.nv})", best["cmu"]))
    rows.append(("sim steps/CPU s, CMU humanoid, floor from its defaults", best["cmu_own"]))
    rows.append(
        ("sim speed ratio generated / CMU, same floor (aim >= 1.0)", best["ours"] / best["cmu"])
    )
    rows.append(
        ("sim speed ratio generated / CMU, CMU-default floor", best["ours"] / best["cmu_own"])
    )

    print(f"model: {model.source}; {os.cpu_count()} CPUs")
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"{label:<{width}}  {value:10.3f}")


if __name__ == "__main__":
    main()
