"""Forward-pass timings of the numpy SKEL reference, next to body-models' numpy SKEL.

Run:  python benchmarks/reference_speed.py [--model-dir DIR] [--gender male] [--repeats 5]

Times joints only, skin (with pose correctives), and skin + skeleton mesh for B = 1, 64 and
1024 random poses, on the model file in --model-dir (or $SKEL2MJCF_MODEL_DIR), else on the
synthetic stand-in written to a temporary SKEL-format file. Each cell is the median of
--repeats runs after one warm-up run. body-models columns appear when it is installed.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from skel2mjcf.model import model_file_candidates, write_model_file
from skel2mjcf.model_source import load_model
from skel2mjcf.reference import SkelReference
from skel2mjcf.skeleton import DOF_RANGES

BATCHES = (1, 64, 1024)


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def model_file(args: argparse.Namespace, scratch: Path) -> Path:
    candidates = model_file_candidates(args.model_dir, args.gender)
    if candidates and candidates[0].is_file():
        return candidates[0]
    from skel2mjcf.synthetic import synthetic_model_dict

    return write_model_file(synthetic_model_dict(args.gender), scratch / f"skel_{args.gender}.pkl")


def body_models_runs(path: Path, gender: str, poses: np.ndarray, betas: np.ndarray) -> dict:
    try:
        from body_models.skel.numpy import SKEL
    except ImportError:
        return {}
    model = SKEL(model_path=path, gender=gender)
    body, head = np.concatenate([poses[:, :23], poses[:, 26:]], 1), poses[:, 23:26]
    return {
        "joints": lambda: model.forward_skeleton(body, head, shape=betas),
        "skin": lambda: model.forward_vertices(body, head, shape=betas),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model-dir", default=None)
    parser.add_argument("--gender", default="male")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        path = model_file(args, Path(scratch))
        model = load_model(path, args.gender)
        reference = SkelReference(model)
        print(f"model: {model.source}  (Nk = {model.num_skel_verts} skeleton vertices)")
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"numpy {np.__version__}")  # fmt: skip
        header = f"{'B':>5} | {'joints':>10} | {'skin':>10} | {'skin+bones':>10}"
        header += f" | {'body-models joints':>18} | {'body-models skin':>16}"
        print(header)
        print("-" * len(header))
        rng = np.random.default_rng(0)
        for batch in BATCHES:
            poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(batch, 46))
            betas = np.broadcast_to(rng.normal(size=10), (batch, 10)).copy()
            ours = {
                "joints": partial(reference.forward, poses, betas, skin=False, skeleton_mesh=False),
                "skin": partial(reference.forward, poses, betas, skeleton_mesh=False),
                "skin+bones": partial(reference.forward, poses, betas),
            }
            theirs = body_models_runs(path, args.gender, poses, betas)
            cells = [median_seconds(run, args.repeats) * 1e3 for run in ours.values()]
            cells += [median_seconds(run, args.repeats) * 1e3 for run in theirs.values()]
            row = f"{batch:>5} | " + " | ".join(f"{c:>8.2f}ms" for c in cells[:3])
            if theirs:
                row += f" | {cells[3]:>16.2f}ms | {cells[4]:>14.2f}ms"
            print(row)


if __name__ == "__main__":
    main()
