"""Forward-pass time and peak memory of the numpy SKEL reference, next to body-models' SKEL.

Run:  python benchmarks/reference_speed.py [--model-dir DIR] [--gender male] [--repeats 5]
      [--seconds 20] [--threads 2] [--batches 1,64,1024] [--markdown]

For each batch size B, with a distinct random β per sample and poses drawn within
DOF_RANGES, on the model file in --model-dir (or $SKEL2MJCF_MODEL_DIR), else on the
synthetic stand-in written to a temporary SKEL-format file, it times:

- ours: joints only; skin (with pose correctives) + joints; the full pass (skin with
  correctives + skeleton mesh + joints), in float64 and with ``dtype=np.float32``;
- body-models' torch backend (float32, CPU; when torch is installed): ``forward_skeleton``
  (joints), ``forward_vertices`` (skin with correctives + joints) and a full pass: the same
  skin plus the skeleton mesh, which body-models does not pose. That mesh is aligned and
  posed as SKEL_MATH.md §4.9 states, by dense blending with body-models' own
  ``linear_blend_skinning`` kernel (its compact kernel is slower on this mesh) and with the
  skinning transforms body-models computed for the skin. The alignment transforms ``K_i``
  are shape-only and are handed to it precomputed, outside its time, so its full pass is a
  lower bound on what a torch full pass costs and the ratios against it are conservative;
- body-models' numpy backend (float64): joints and skin + joints;
- a floor under our float64 skin: the product of B pose-feature vectors with a float64
  corrective basis the size of ours (one row per pose feature that can be nonzero); at
  B = 1 it reads those 28 MB from memory once, which no other work of the pass can avoid.

BLAS and torch are pinned to --threads threads. The contenders of one batch size are timed
interleaved (one call of each in turn, after a warm-up call; at least --repeats rounds, more
while they fit in --seconds), so that the load of a shared machine falls on all of them
alike; each time is the best of its rounds. The 1-minute load average (os.getloadavg) is
printed before and after each row: compare ratios within one run, and only on a machine
with a core free for each thread (oversubscribed BLAS and torch threads wait for each
other). Peak memory is the largest extra memory numpy allocates during one call
(tracemalloc). Before timing, the torch full pass is checked against ours (positions agree
to float32 round-off).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from skel2mjcf.skel.forward import SkelOutput, SkelReference
from skel2mjcf.skel.model import NUM_SKIN_VERTS, model_file_candidates, write_model_file
from skel2mjcf.skel.skeleton import DOF_RANGES, SMPL_CORRESP
from skel2mjcf.skel.source import load_model

#: Largest difference (m) allowed between the torch full pass (float32) and ours.
AGREEMENT_M = 1e-4
OURS = ("joints", "skin", "full", "skin f32", "full f32")
TORCH = ("torch joints", "torch skin", "torch full")
NUMPY = ("bm-np joints", "bm-np skin")
FLOOR = "basis product"
#: Pose features the reference multiplies with its corrective basis: 9 per SMPL slot that a
#: SKEL joint writes, the pelvis's aside.
USED_FEATURES = 9 * len(set(SMPL_CORRESP.tolist()) - {0})
#: (ratio column, torch contender, our contender).
RATIOS = (
    ("torch/ours joints", "torch joints", "joints"),
    ("torch/ours skin", "torch skin", "skin"),
    ("torch/ours skin f32", "torch skin", "skin f32"),
    ("torch/ours full", "torch full", "full"),
    ("torch/ours full f32", "torch full", "full f32"),
)


def interleaved_seconds(
    runs: dict[str, Callable[[], object]], repeats: int, budget_s: float
) -> dict[str, float]:
    """Best wall time (s) of each call, after one warm-up call each. Rounds run every call
    once, in turn: at least ``repeats`` rounds, more while they fit in ``budget_s``
    (measured on the first round). On a shared machine other work only ever adds time, so
    the best round is the least disturbed one."""
    for run in runs.values():
        run()
    times: dict[str, list[float]] = {name: [] for name in runs}
    rounds, done = repeats, 0
    while done < rounds:
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
        if done == 0:
            rounds = max(repeats, int(budget_s / sum(values[0] for values in times.values())))
        done += 1
    return {name: min(values) for name, values in times.items()}


def peak_megabytes(run: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def model_file(args: argparse.Namespace, scratch: Path) -> Path:
    candidates = model_file_candidates(args.model_dir, args.gender)
    if candidates and candidates[0].is_file():
        return candidates[0]
    from skel2mjcf.synthetic import synthetic_model_dict

    return write_model_file(synthetic_model_dict(args.gender), scratch / f"skel_{args.gender}.pkl")


def body_models_pose(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """body-models' (body, head) pose layout of SKEL's 46 DOFs: the head DOFs 23-25 apart."""
    return np.concatenate([poses[:, :23], poses[:, 26:]], 1), poses[:, 23:26]


def numpy_runs(path: Path, gender: str, poses: np.ndarray, betas: np.ndarray) -> dict:
    """body-models' numpy joints and skin calls ({} if body-models is not installed)."""
    try:
        from body_models.skel.numpy import SKEL
    except ImportError:
        return {}
    model = SKEL(model_path=path, gender=gender)
    body, head = body_models_pose(poses)
    return {
        "bm-np joints": partial(model.forward_skeleton, body, head, shape=betas),
        "bm-np skin": partial(model.forward_vertices, body, head, shape=betas),
    }


def torch_runs(
    path: Path, gender: str, reference: SkelReference, poses: np.ndarray, betas: np.ndarray
) -> dict:
    """body-models' torch joints, skin and full-pass calls ({} if torch or body-models is
    missing). The full pass returns (skin, skeleton mesh), both (B, V, 3) m."""
    try:
        import torch
        from body_models._common.skinning import linear_blend_skinning
        from body_models.skel.torch import SKEL
    except ImportError:
        return {}

    def tensor(x: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))

    model = SKEL(model_path=path, gender=gender)
    skel_model = reference.model
    body, head = (tensor(x) for x in body_models_pose(poses))
    shape = tensor(betas)
    # K_i = [[Rk_i, J_i], [0, 1]] · diag(s_i, 1) (SKEL_MATH.md §4.9).
    align = np.zeros((len(betas), skel_model.skel_weights.shape[1], 4, 4))
    align[..., :3, :3] = (
        reference.bone_orientations(betas) * reference.bone_scales(betas)[:, :, None]
    )
    align[..., :3, 3] = reference.rest_joints(betas)
    align[..., 3, 3] = 1.0
    align = tensor(align)
    template = tensor(skel_model.skel_template_v).expand(len(betas), -1, -1)
    rigid, weights = tensor(skel_model.skel_weights_rigid), tensor(skel_model.skel_weights)

    def full() -> tuple[torch.Tensor, torch.Tensor]:
        identity = model.prepare_identity(shape)
        pose = model.prepare_pose(body, head, identity=identity)
        moves = pose["skinning_transforms"]
        rest = model.apply_pose_correctives(identity=identity, pose=pose)
        skin = model._runtime._skin_vertices(rest, moves, skinning=model._assets.compact_skinning)
        aligned = linear_blend_skinning(template, align, rigid, xp=torch)
        return skin, linear_blend_skinning(aligned, moves, weights, xp=torch)

    def no_grad(call: Callable[[], object]) -> Callable[[], object]:
        def run() -> object:
            with torch.no_grad():
                return call()

        return run

    return {
        "torch joints": no_grad(lambda: model.forward_skeleton(body, head, shape=shape)),
        "torch skin": no_grad(lambda: model.forward_vertices(body, head, shape=shape)),
        "torch full": no_grad(full),
    }


def check_torch_full(runs: dict, out: SkelOutput) -> float:
    """Largest difference (m) of the torch full pass from ours; raises past
    :data:`AGREEMENT_M`, and when its skin differs from body-models' own ``forward_vertices``."""
    skin, bones = (x.numpy() for x in runs["torch full"]())
    own = runs["torch skin"]().numpy()
    if np.abs(skin - own).max() > 1e-6:
        raise RuntimeError("the torch full pass does not reproduce body-models' skin")
    diff = max(np.abs(skin - out.skin_verts).max(), np.abs(bones - out.skel_verts).max())
    if diff > AGREEMENT_M:
        raise RuntimeError(f"the torch full pass differs from ours by {diff:.2e} m")
    return float(diff)


def print_row(args: argparse.Namespace, batch: int, cells: list[str]) -> None:
    row = " | ".join(cells)
    print(f"| {batch} | {row} |" if args.markdown else f"{batch:>5} | {row}", flush=True)


def print_header(args: argparse.Namespace, columns: list[str]) -> None:
    row = " | ".join(columns)
    print(f"| B | {row} |" if args.markdown else f"{'B':>5} | {row}")
    if args.markdown:
        print("|---" * (len(columns) + 1) + "|")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model-dir", default=None)
    parser.add_argument("--gender", default="male")
    parser.add_argument("--repeats", type=int, default=5, help="least rounds per batch size")
    parser.add_argument(
        "--seconds", type=float, default=20.0, help="time for more rounds per batch size"
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batches", default="1,64,1024")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    try:
        import torch

        torch.set_num_threads(args.threads)
    except ImportError:
        torch = None
    with tempfile.TemporaryDirectory() as scratch, threadpool_limits(args.threads):
        path = model_file(args, Path(scratch))
        model = load_model(path, args.gender)
        reference = SkelReference(model)
        print(f"model: {model.source}  (Nk = {model.num_skel_verts} skeleton vertices)")
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"{args.threads} threads, numpy {np.__version__}"
              + (f", torch {torch.__version__}" if torch else ""))  # fmt: skip
        columns = ["load before/after", *OURS, FLOOR, "full peak MB", "full f32 peak MB",
                   *TORCH, "torch full - ours (m)", *NUMPY, "bm-np skin peak MB"]  # fmt: skip
        print("Times in ms:")
        print_header(args, columns)
        ratios = {}
        rng = np.random.default_rng(0)
        basis = np.random.default_rng(1).normal(size=(USED_FEATURES, 3 * NUM_SKIN_VERTS))
        for batch in batches:
            poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(batch, 46))
            betas = rng.normal(size=(batch, 10))
            forward = partial(reference.forward, poses, betas)
            ours = {
                "joints": partial(forward, skin=False, skeleton_mesh=False),
                "skin": partial(forward, skeleton_mesh=False),
                "full": forward,
                "skin f32": partial(forward, skeleton_mesh=False, dtype=np.float32),
                "full f32": partial(forward, dtype=np.float32),
                FLOOR: partial(np.matmul, np.ones((batch, USED_FEATURES)), basis),
            }
            theirs = torch_runs(path, args.gender, reference, poses, betas)
            agreement = f"{check_torch_full(theirs, forward()):.1e}" if theirs else "n/a"
            slow = numpy_runs(path, args.gender, poses, betas)
            load_before = os.getloadavg()[0]
            times = interleaved_seconds({**ours, **theirs, **slow}, args.repeats, args.seconds)
            load_after = os.getloadavg()[0]
            cells = [f"{load_before:.2f}/{load_after:.2f}"]
            cells += [f"{times[k] * 1e3:.2f}" for k in (*OURS, FLOOR)]
            cells += [f"{peak_megabytes(ours[k]):.0f}" for k in ("full", "full f32")]
            cells += [f"{times[k] * 1e3:.2f}" if k in times else "n/a" for k in TORCH]
            cells.append(agreement)
            cells += [f"{times[k] * 1e3:.2f}" if k in times else "n/a" for k in NUMPY]
            cells.append(f"{peak_megabytes(slow['bm-np skin']):.0f}" if slow else "n/a")
            print_row(args, batch, cells)
            ratios[batch] = [
                f"{times[t] / times[o]:.1f}x" if t in times else "n/a" for _, t, o in RATIOS
            ]
        print("Speed-up over body-models' torch backend (its time / ours, same run):")
        print_header(args, [name for name, *_ in RATIOS])
        for batch, cells in ratios.items():
            print_row(args, batch, cells)


if __name__ == "__main__":
    main()
