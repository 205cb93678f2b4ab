"""Rebuild the committed data of the synthetic stand-in (``skel2mjcf/data/synthetic``).

``python -m skel2mjcf.synthetic.rebuild [--out DIR]`` meshes the recipe's implicit skin for
both genders (needs the ``build-synthetic`` extra: scikit-image, fast-simplification) and
writes ``skin_<gender>.npz`` (float64 vertices, int16 faces), then fits the pose
correctives on that mesh (:mod:`.correctives`, about a minute per gender) and writes
``correctives_<gender>.npz``. ``--correctives-only`` refits the correctives on the committed
meshes (no extra needed). Deterministic. The default folder is the package's own data
folder, which is what a checkout commits.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skel2mjcf.io.bundled import synthetic_data_dir
from skel2mjcf.skel.model import GENDERS, SYNTHETIC_SOURCE, model_from_dict
from skel2mjcf.synthetic import correctives, meshing, recipe
from skel2mjcf.synthetic.model_dict import build_model_dict, load_skin_mesh


def rebuild_skin_mesh(gender: str) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the recipe's skin for ``gender``: (6890, 3) vertices, (13776, 3) faces."""
    return meshing.build_skin_mesh(recipe.body(gender))


def fit_correctives(
    gender: str, verts: np.ndarray, faces: np.ndarray, joints: tuple[int, ...] | None = None
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Fit the pose correctives of the stand-in with skin mesh ``verts`` / ``faces``."""
    raw = build_model_dict(gender, verts, faces)  # zero posedirs: plain LBS to correct
    model = model_from_dict(raw, SYNTHETIC_SOURCE, gender)
    return correctives.fit_posedirs(model, recipe.body(gender), joints)


def write_synthetic_data(
    out_dir: str | Path | None = None, correctives_only: bool = False
) -> list[Path]:
    """Rebuild both genders' skin meshes (unless ``correctives_only``) and pose correctives
    into ``out_dir`` (default: the package data folder)."""
    out_dir = Path(out_dir) if out_dir is not None else synthetic_data_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for gender in GENDERS:
        if correctives_only:
            verts, faces = load_skin_mesh(gender)
        else:
            verts, faces = rebuild_skin_mesh(gender)
            path = out_dir / f"skin_{gender}.npz"
            np.savez_compressed(path, vertices=verts, faces=faces.astype(np.int16))
            paths.append(path)
        blocks = fit_correctives(gender, verts, faces)
        paths.append(correctives.save_blocks(blocks, out_dir / f"correctives_{gender}.npz"))
    return paths


def main(argv: list[str] | None = None) -> None:
    """Command line: rebuild both skin meshes and print the written paths."""
    parser = argparse.ArgumentParser(
        prog="python -m skel2mjcf.synthetic.rebuild",
        description="Re-mesh the synthetic stand-in's skin (needs the build-synthetic extra) "
        "and refit its pose correctives.",
    )
    parser.add_argument(
        "--correctives-only",
        action="store_true",
        help="only refit the pose correctives, on the committed skin meshes",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="output folder (default: skel2mjcf/data/synthetic)"
    )
    args = parser.parse_args(argv)
    for written in write_synthetic_data(args.out, args.correctives_only):
        print(written)


if __name__ == "__main__":
    main()
