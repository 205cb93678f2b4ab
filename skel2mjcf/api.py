"""The one-call convenience: build the MuJoCo model of a body shape from its β.

It chooses the body model (the user's SKEL files, else the synthetic stand-in, see
:func:`skel2mjcf.model_source.load_model`) and hands it to the builder, which reads no files.
"""

from __future__ import annotations

import os

import numpy as np

from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.mjcf.assemble import build as build_from_model
from skel2mjcf.model import SkelModel
from skel2mjcf.model_source import load_model


def build(
    betas: np.ndarray,
    gender: str | None = None,
    model: SkelModel | None = None,
    model_dir: str | os.PathLike | None = None,
    **options: object,
) -> BuiltModel:
    """The MuJoCo model of the SKEL body with shape ``betas`` (10,).

    ``model`` is a loaded :class:`SkelModel`; without it, ``load_model(model_dir, gender)``
    (``gender`` defaults to 'male'; with ``model`` given it must match ``model.gender``).
    ``options`` are :func:`skel2mjcf.mjcf.assemble.build`'s (root, skin, bones, collision, ...).
    """
    if model is None:
        model = load_model(model_dir, gender or "male")
    elif gender is not None and gender != model.gender:
        raise ValueError(f"gender={gender!r} but the given model is {model.gender!r}")
    return build_from_model(betas, model, **options)
