"""OpenSim ``.mot`` motion files of BSM coordinates (BioAMASS, AddBiomechanics).

Layout: a free-form text header ending with a line ``endheader`` (``inDegrees=yes|no``
says whether rotational columns are in degrees; ``nRows``/``nColumns`` when present are
checked), then a line of column names, ``time`` first, then one whitespace-separated row
per frame. The BSM coordinates are the 46 SKEL DOF names plus ``pelvis_tx``,
``pelvis_ty``, ``pelvis_tz`` (metres).

``pelvis_t*`` is what it is in every OpenSim model: the position of the pelvis origin
(SKEL's pelvis joint) in the BSM model's ground, and BSM's angles are SKEL's. SKEL poses
the pelvis bone at ``M_0·Rp(q)·Ra_0`` with ``M_0 = Rk_0·Ra_0ᵀ`` (SKEL_MATH.md 4.4), while
the BSM model in its ground has it at ``Rp(q)·Ra_0``: BSM ground maps into SKEL's world
by ``M_0`` (for the stand-in exactly OpenSim's Y-up, X-forward ground turned to face +Z).
The posed pelvis joint is ``J_0 + trans``, so ``trans = M_0·pelvis_t - J_0(β)``;
:func:`write_mot` writes the inverse. The round trip through OpenSim's own kinematics is
tested with a BSM-convention ``.osim`` (``tests/test_convert_opensim.py``).

Columns that are not BSM coordinates are listed in a :class:`MotionFileWarning` (or a
:class:`MotionFileError` with ``strict=True``); missing DOFs become zero with a warning
listing them. The frame rate comes from the time column; rows that are not uniformly
spaced are resampled to their mean rate (with a warning). ``.mot`` files carry no body
shape: :func:`write_mot` stores ``betas`` and ``gender`` in two extra header lines
(``skel_betas=``, ``skel_gender=``; OpenSim ignores unknown header lines) that
:func:`read_mot` reads back, so the pair round-trips.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from skel2mjcf.motion.clip import MotionClip, MotionFileError, MotionFileWarning, clip_from_file
from skel2mjcf.motion.opensim_table import is_uneven, read_table, rotations_in_degrees
from skel2mjcf.motion.resample import resample_at
from skel2mjcf.motion.world import z_up_to_y_up
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_NAMES, NUM_BETAS
from skel2mjcf.skel.source import load_model

TRANS_COLUMNS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
COORDINATES = DOF_NAMES + TRANS_COLUMNS


def bsm_ground(model: SkelModel, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(M_0, J_0)``: BSM ground → SKEL world rotation (3, 3) and the rest pelvis joint (3,)
    of the body ``betas`` (10,), metres (see the module doc)."""
    state = SkelReference(model).shape_state(np.asarray(betas)[None])
    return state.joint_frames[0, 0], state.rest_joints[0, 0]


def _header_betas(path: Path, header: dict[str, str]) -> np.ndarray | None:
    """``skel_betas`` from the header (written by :func:`write_mot`), or None."""
    if "skel_betas" not in header:
        return None
    try:
        betas = np.array([float(v) for v in header["skel_betas"].split()])
    except ValueError as exc:
        raise MotionFileError(path, f"skel_betas is not a list of numbers ({exc})") from exc
    if betas.shape != (NUM_BETAS,):
        raise MotionFileError(path, f"skel_betas needs {NUM_BETAS} values, got {betas.size}")
    return betas


def read_mot(
    path: str | os.PathLike,
    *,
    betas: np.ndarray | None = None,
    gender: str | None = None,
    strict: bool = False,
    in_degrees: bool | None = None,
    z_up: bool = False,
    model: SkelModel | None = None,
) -> MotionClip:
    """Read an OpenSim ``.mot`` of BSM coordinates into a :class:`MotionClip`.

    ``betas``/``gender`` give the body (the file's ``skel_betas``/``skel_gender`` header
    lines when omitted, else the mean shape and no gender). ``strict=True`` turns unknown
    columns into an error. ``in_degrees`` overrides the header's ``inDegrees`` (without
    one, the units are inferred: :func:`~skel2mjcf.motion.opensim_table.rotations_in_degrees`).
    ``z_up=True`` rotates a Z-up clip into SKEL's Y-up world (see
    :mod:`skel2mjcf.motion.world`; ``model`` gives the pelvis axes).
    """
    path = Path(path)
    parsed = read_table(path, COORDINATES)
    degrees = rotations_in_degrees(parsed, list(DOF_NAMES), in_degrees)
    for note in parsed.notes:
        warnings.warn(f"{path}: {note}", MotionFileWarning, 2)
    header = parsed.header
    names = ["time", *parsed.columns]
    table = np.column_stack([parsed.times, parsed.values])

    unknown = [name for name in names[1:] if name not in COORDINATES]
    if unknown:
        message = f"columns that are not BSM coordinates: {', '.join(unknown)}"
        if strict:
            raise MotionFileError(path, message)
        warnings.warn(f"{path}: ignoring {message}", MotionFileWarning, 2)
    missing = [name for name in COORDINATES if name not in names]
    if missing:
        warnings.warn(
            f"{path}: missing coordinates set to zero: {', '.join(missing)}", MotionFileWarning, 2
        )

    column = {name: index for index, name in enumerate(names)}
    values = np.zeros((table.shape[0], len(COORDINATES)))
    for k, name in enumerate(COORDINATES):
        if name in column:
            values[:, k] = table[:, column[name]]
    poses, trans = values[:, : len(DOF_NAMES)], values[:, len(DOF_NAMES) :]
    if degrees:
        poses = np.deg2rad(poses)

    times = table[:, 0]  # increasing, at least two (checked by read_table)
    fps = round((len(times) - 1) / (times[-1] - times[0]), 6)
    file_betas = _header_betas(path, header)
    if betas is None:
        betas = file_betas if file_betas is not None else np.zeros(NUM_BETAS)
    body = np.asarray(betas)
    gender = gender if gender is not None else header.get("skel_gender")
    if model is None:
        model = load_model(None, gender if gender in ("male", "female") else "male")
    ground, pelvis = bsm_ground(model, body.mean(axis=0) if body.ndim == 2 else body)
    clip = clip_from_file(
        path,
        poses=poses,
        trans=trans @ ground.T - pelvis,
        fps=fps,
        betas=body,
        gender=gender,
        source=str(path),
    )
    if is_uneven(times):
        warnings.warn(
            f"{path}: time steps are not uniform; resampled to {fps:g} fps", MotionFileWarning, 2
        )
        n_new = int(np.floor((times[-1] - times[0]) * fps + 1e-9)) + 1
        clip = resample_at(clip, times - times[0], np.arange(n_new) / fps, fps)
    if z_up:
        clip = z_up_to_y_up(clip, model)
    return clip


def write_mot(
    clip: MotionClip,
    path: str | os.PathLike,
    in_degrees: bool = True,
    model: SkelModel | None = None,
) -> Path:
    """Write ``clip`` as an OpenSim ``.mot`` of BSM coordinates (time from 0 at 1/fps).

    Rotational columns in degrees (``in_degrees=True``) or radians; ``pelvis_t*`` in
    metres, the pelvis origin in BSM ground (see the module doc; ``model`` gives the body,
    default as :func:`read_mot`). Per-frame betas cannot be stored: their mean is written,
    with a warning.
    """
    path = Path(path)
    if model is None:
        model = load_model(None, clip.gender or "male")
    ground, pelvis = bsm_ground(model, clip.subject_betas)
    if clip.betas.ndim == 2:
        warnings.warn(f"{path}: per-frame betas are written as their mean", MotionFileWarning, 2)
    poses = np.rad2deg(clip.poses) if in_degrees else clip.poses
    table = np.column_stack([clip.times, poses, (clip.trans + pelvis) @ ground])
    header = [
        path.stem,
        "version=1",
        f"nRows={clip.n_frames}",
        f"nColumns={table.shape[1]}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        "skel_betas=" + " ".join(f"{b:.17g}" for b in clip.subject_betas),
    ]
    if clip.gender is not None:
        header.append(f"skel_gender={clip.gender}")
    lines = header + ["endheader", "\t".join(("time",) + COORDINATES)]
    lines += ["\t".join(f"{v:.10f}" for v in row) for row in table]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
