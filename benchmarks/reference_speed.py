"""Forward-pass time and peak memory of the numpy SKEL reference, next to body-models' SKEL.

Run:  python benchmarks/reference_speed.py [--model-dir DIR] [--gender male] [--repeats 5]
      [--threads 2] [--batches 1,64,1024,4096] [--markdown]

Times joints only, skin (with pose correctives) and skin + skeleton mesh for each batch
size B, with a distinct random β per sample, on the model file in --model-dir (or
$SKEL2MJCF_MODEL_DIR), else on the synthetic stand-in written to a temporary SKEL-format
file. Beside it: body-models' numpy SKEL (float64) and, when torch is installed, its torch
backend (float32, CPU), on the same file. BLAS and torch are pinned to --threads threads.
Each time is the median of --repeats runs after one warm-up run (a single run for cells
slower than 2 s). Peak memory is the largest extra memory numpy allocates during one call
(tracemalloc), for the numpy implementations. Compare ratios within one run: timings on a
shared machine are noisy.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import model_file_candidates, write_model_file
from skel2mjcf.skel.skeleton import DOF_RANGES
from skel2mjcf.skel.source import load_model

SLOW_CELL_S = 2.0


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    start = time.perf_counter()
    run()
    first = time.perf_counter() - start
    if first > SLOW_CELL_S:
        return first
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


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


def body_models_runs(path: Path, gender: str, backend: str, poses, betas) -> dict:
    """body-models' joints-only and skin calls for ``backend`` 'numpy' or 'torch' ({} if
    that backend is not installed)."""
    try:
        if backend == "torch":
            import torch
            from body_models.skel.torch import SKEL

            def convert(x: np.ndarray):
                return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
        else:
            from body_models.skel.numpy import SKEL

            def convert(x: np.ndarray) -> np.ndarray:
                return x
    except ImportError:
        return {}
    model = SKEL(model_path=path, gender=gender)
    body = convert(np.concatenate([poses[:, :23], poses[:, 26:]], 1))
    head, shape = convert(poses[:, 23:26]), convert(betas)
    if backend == "torch":

        def no_grad(call):
            def run():
                with torch.no_grad():
                    return call()

            return run
    else:

        def no_grad(call):
            return call

    return {
        "joints": no_grad(lambda: model.forward_skeleton(body, head, shape=shape)),
        "skin": no_grad(lambda: model.forward_vertices(body, head, shape=shape)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model-dir", default=None)
    parser.add_argument("--gender", default="male")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batches", default="1,64,1024,4096")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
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
        columns = ["joints", "skin", "skin+bones", "skin peak MB", "bm-np joints",
                   "bm-np skin", "bm-np skin peak MB", "bm-torch joints", "bm-torch skin",
                   "torch/ours joints", "torch/ours skin"]  # fmt: skip
        sep = " | "
        print(("| B | " if args.markdown else f"{'B':>5}{sep}") + sep.join(columns))
        if args.markdown:
            print("|---" * (len(columns) + 1) + "|")
        rng = np.random.default_rng(0)
        for batch in batches:
            poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(batch, 46))
            betas = rng.normal(size=(batch, 10))
            ours = {
                "joints": partial(reference.forward, poses, betas, skin=False, skeleton_mesh=False),
                "skin": partial(reference.forward, poses, betas, skeleton_mesh=False),
                "skin+bones": partial(reference.forward, poses, betas),
            }
            times = {k: median_seconds(run, args.repeats) for k, run in ours.items()}
            cells = [f"{times[k] * 1e3:.2f} ms" for k in ours]
            cells.append(f"{peak_megabytes(ours['skin']):.0f}")
            numpy_runs = body_models_runs(path, args.gender, "numpy", poses, betas)
            torch_runs = body_models_runs(path, args.gender, "torch", poses, betas)
            for runs, with_memory in ((numpy_runs, True), (torch_runs, False)):
                if not runs:
                    cells += ["n/a"] * (3 if with_memory else 2)
                    continue
                theirs = {k: median_seconds(run, args.repeats) for k, run in runs.items()}
                cells += [f"{theirs[k] * 1e3:.2f} ms" for k in ("joints", "skin")]
                if with_memory:
                    cells.append(f"{peak_megabytes(runs['skin']):.0f}")
                else:
                    cells += [f"{theirs[k] / times[k]:.1f}x" for k in ("joints", "skin")]
            if not torch_runs:
                cells += ["n/a", "n/a"]
            row = sep.join(cells)
            print(f"| {batch} | {row} |" if args.markdown else f"{batch:>5}{sep}{row}")


if __name__ == "__main__":
    main()
