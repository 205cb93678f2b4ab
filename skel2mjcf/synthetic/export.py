"""Write the synthetic stand-in as model files (official format) plus OBJ meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import GENDERS, SYNTHETIC_SOURCE, model_from_dict, write_model_file
from skel2mjcf.skel.skeleton import NUM_BETAS
from skel2mjcf.synthetic.model_dict import synthetic_model_dict


def _aligned_bones(raw: dict, gender: str) -> np.ndarray:
    """The bone mesh in the T pose at β = 0, posed by the reference (SKEL_MATH.md 4.9)."""
    model = model_from_dict(raw, SYNTHETIC_SOURCE, gender)
    return SkelReference(model).aligned_skeleton(np.zeros(NUM_BETAS))[0]


def write_synthetic_files(out_dir: str | Path) -> list[Path]:
    """Write ``skel_<gender>.pkl`` for both genders and ``<gender>_skin.obj`` /
    ``<gender>_bones.obj`` (β = 0, T pose) into ``out_dir``; returns the written paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for gender in GENDERS:
        raw = synthetic_model_dict(gender)
        written.append(write_model_file(raw, out_dir / f"skel_{gender}.pkl"))
        skin = trimesh.Trimesh(raw["skin_template_v"], raw["skin_template_f"], process=False)
        bones = trimesh.Trimesh(_aligned_bones(raw, gender), raw["skel_template_f"], process=False)
        for name, mesh in (("skin", skin), ("bones", bones)):
            path = out_dir / f"{gender}_{name}.obj"
            mesh.export(path)
            written.append(path)
    return written
