"""Rebuild the committed skin meshes of the synthetic stand-in (``skel2mjcf/data/synthetic``).

``python -m skel2mjcf.synthetic.rebuild [--out DIR]`` meshes the recipe's implicit skin for
both genders (needs the ``build-synthetic`` extra: scikit-image, fast-simplification) and
writes ``skin_<gender>.npz`` (float64 vertices, int16 faces). Deterministic. The default
folder is the package's own data folder, which is what a checkout commits.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skel2mjcf.bundled import synthetic_data_dir
from skel2mjcf.model import GENDERS
from skel2mjcf.synthetic import meshing, recipe


def rebuild_skin_mesh(gender: str) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the recipe's skin for ``gender``: (6890, 3) vertices, (13776, 3) faces."""
    return meshing.build_skin_mesh(recipe.body(gender))


def write_skin_meshes(out_dir: str | Path | None = None) -> list[Path]:
    """Rebuild both genders' skin meshes into ``out_dir`` (default: the package data folder)."""
    out_dir = Path(out_dir) if out_dir is not None else synthetic_data_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for gender in GENDERS:
        verts, faces = rebuild_skin_mesh(gender)
        path = out_dir / f"skin_{gender}.npz"
        np.savez_compressed(path, vertices=verts, faces=faces.astype(np.int16))
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> None:
    """Command line: rebuild both skin meshes and print the written paths."""
    parser = argparse.ArgumentParser(
        prog="python -m skel2mjcf.synthetic.rebuild",
        description="Re-mesh the synthetic stand-in's skin (needs the build-synthetic extra).",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="output folder (default: skel2mjcf/data/synthetic)"
    )
    args = parser.parse_args(argv)
    for written in write_skin_meshes(args.out):
        print(written)


if __name__ == "__main__":
    main()
