"""The one-call conveniences: build the MuJoCo model of a body shape from its β, write it.

:func:`build` chooses the body model (the user's SKEL files, else the synthetic stand-in,
see :func:`skel2mjcf.skel.source.load_model`) and hands it to the builder, which reads no
files; :func:`write` puts the built model in a model folder with its last match report.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from skel2mjcf.checks.match_report import MatchReport
from skel2mjcf.io.model_folder import write_model_folder
from skel2mjcf.mjcf.assemble import BuiltModel, build_from_model
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.source import load_model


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
    ``options`` are :func:`skel2mjcf.mjcf.build_from_model`'s (root, skin, bones, collision, ...).
    """
    if model is None:
        model = load_model(model_dir, gender or "male")
    elif gender is not None and gender != model.gender:
        raise ValueError(f"gender={gender!r} but the given model is {model.gender!r}")
    return build_from_model(betas, model, **options)


def write(
    built: BuiltModel,
    directory: str | os.PathLike,
    name: str | None = None,
    *,
    force: bool = False,
    report: MatchReport | None = None,
) -> Path:
    """Write the model folder ``<directory>/<name>/`` (MJCF, mesh assets, scene.xml, README,
    NOTICE, model.json with ``report``: by default the match report last computed for
    ``built``, if any); ``name`` defaults to the model name. Returns the folder."""
    report = report if report is not None else built.report
    return write_model_folder(
        built,
        directory,
        name or built.name,
        force=force,
        report=None if report is None else report.to_dict(),
        report_text=None if report is None else report.format_table(),
    )
