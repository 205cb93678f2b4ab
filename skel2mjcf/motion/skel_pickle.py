"""SKEL motion files: the pickles written by the official SMPL-to-SKEL aligner, and npz.

A SKEL motion file holds a mapping with ``poses`` (N, 46) radians, ``trans`` (N, 3)
metres, ``betas`` (10,) or (N, 10), often ``gender`` and sometimes a frame rate (``fps``,
or AMASS's ``mocap_framerate`` / ``mocap_frame_rate``). Other keys (meshes, joints, fit
losses) are ignored. Pickles are read with the project's restricted unpickler
(:func:`skel2mjcf.skel.model.safe_load_pickle`), which refuses anything but numpy arrays and
builtins, so a hostile file cannot run code; ``.npz`` files are read without pickle.

When a file gives no frame rate the clip is taken to be at 120 fps, the rate of most
AMASS-derived clips, and a :class:`MotionFileWarning` says so.

Clips written by ``skel2mjcf convert`` may add the **props** the motion was performed on
(:class:`~skel2mjcf.motion.clip.Prop`, static boxes besides the floor):

* ``props`` (K, 10) float, one row per box, SKEL world (Y up), metres: its centre (3), its
  half-sizes along its own axes (3: lateral, up, forward) and the quaternion (w, x, y, z)
  that turns its axes into the world's (4);
* ``prop_kinds`` (K,) str, what each box carries: ``box`` (the feet, a drop-jump box or a
  step) or ``seat`` (the seated thighs, a chair or a bench).

A file without ``props`` reads as a clip whose props nobody looked for (``props`` None); an
empty ``props`` (0, 10) as one with none.
"""

from __future__ import annotations

import os
import pickle
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from skel2mjcf.motion.clip import (
    PROP_WIDTH,
    MotionClip,
    MotionFileError,
    MotionFileWarning,
    Prop,
    clip_from_file,
)
from skel2mjcf.motion.world import z_up_to_y_up
from skel2mjcf.skel.model import GENDERS, ModelFileError, SkelModel, safe_load_pickle
from skel2mjcf.skel.skeleton import NUM_BETAS, NUM_DOFS

#: Frame rate assumed when a file names none (AMASS's usual mocap rate), Hz.
DEFAULT_FPS = 120.0
FPS_KEYS = ("fps", "mocap_framerate", "mocap_frame_rate", "frame_rate")
SUFFIXES = (".pkl", ".pickle", ".npz")


def _load_mapping(path: Path) -> Mapping[str, Any]:
    """The raw key → value mapping stored in a ``.pkl``/``.npz`` file."""
    if not path.is_file():
        raise MotionFileError(path, "file not found")
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                return {key: data[key] for key in data.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise MotionFileError(path, f"not a readable npz file ({exc})") from exc
    try:
        raw = safe_load_pickle(path)
    except ModelFileError as exc:
        raise MotionFileError(path, str(exc).removeprefix(f"{path}: ")) from exc
    if not isinstance(raw, Mapping):
        raise MotionFileError(path, f"expected a dict of arrays, found {type(raw).__name__}")
    return raw


def _text(value: Any) -> str:
    """A gender stored as str, bytes or a 0-d numpy string array, as str."""
    value = value.item() if isinstance(value, np.ndarray) else value
    return value.decode() if isinstance(value, bytes) else str(value)


def _frames(path: Path, name: str, value: Any, width: int) -> np.ndarray:
    """``value`` as (N, width) float64; a single frame (width,) becomes (1, width)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotionFileError(path, f"'{name}' is not numeric ({exc})") from exc
    array = array[None] if array.ndim == 1 else array
    if array.ndim != 2 or array.shape[1] != width:
        raise MotionFileError(path, f"'{name}' must have shape (N, {width}), got {array.shape}")
    return array


def _betas(path: Path, raw: Mapping[str, Any], n_frames: int) -> np.ndarray:
    """``betas`` as (10,) or (N, 10); zeros (with a warning) when the file has none."""
    if "betas" not in raw:
        warnings.warn(f"{path}: no 'betas'; using the mean shape (zeros)", MotionFileWarning, 3)
        return np.zeros(NUM_BETAS)
    betas = np.asarray(raw["betas"], dtype=np.float64)
    if betas.ndim == 2 and betas.shape[0] == 1:
        betas = betas[0]
    if betas.ndim not in (1, 2) or betas.shape[-1] < NUM_BETAS:
        raise MotionFileError(path, f"'betas' must have shape (10,) or (N, 10), got {betas.shape}")
    if betas.shape[-1] > NUM_BETAS:
        warnings.warn(
            f"{path}: 'betas' has {betas.shape[-1]} components; SKEL uses the first {NUM_BETAS}",
            MotionFileWarning,
            3,
        )
        betas = betas[..., :NUM_BETAS]
    if betas.ndim == 2 and betas.shape[0] != n_frames:
        raise MotionFileError(path, f"'betas' has {betas.shape[0]} rows but 'poses' has {n_frames}")
    return betas


def _fps(path: Path, raw: Mapping[str, Any]) -> float:
    """The frame rate the file states, else :data:`DEFAULT_FPS` with a warning."""
    for key in FPS_KEYS:
        if key in raw:
            try:
                return float(np.asarray(raw[key]).reshape(()))
            except (TypeError, ValueError) as exc:
                raise MotionFileError(path, f"'{key}' is not a single number ({exc})") from exc
    warnings.warn(
        f"{path}: no frame rate in the file; assuming {DEFAULT_FPS:g} fps (AMASS default)",
        MotionFileWarning,
        3,
    )
    return DEFAULT_FPS


def _props(path: Path, raw: Mapping[str, Any]) -> tuple[Prop, ...] | None:
    """The file's ``props`` and ``prop_kinds`` (see the module doc), None without them."""
    if "props" not in raw:
        return None
    rows = _frames(path, "props", raw["props"], PROP_WIDTH) if np.size(raw["props"]) else ()
    kinds = [_text(k) for k in np.atleast_1d(raw.get("prop_kinds", []))]
    if len(kinds) != len(rows):
        raise MotionFileError(path, f"'prop_kinds' has {len(kinds)} entries for {len(rows)} props")
    try:
        return tuple(Prop.from_row(kind, row) for kind, row in zip(kinds, rows, strict=True))
    except ValueError as exc:
        raise MotionFileError(path, str(exc)) from exc


def read_skel_motion(
    path: str | os.PathLike,
    *,
    z_up: bool = False,
    fps: float | None = None,
    model: SkelModel | None = None,
) -> MotionClip:
    """Read a SKEL motion ``.pkl``/``.npz`` into a :class:`MotionClip`.

    ``fps`` overrides the file's frame rate. ``z_up=True`` marks a clip recorded in a Z-up
    world (AMASS): it is rotated into SKEL's Y-up world exactly, using ``model``'s pelvis
    axes (see :mod:`skel2mjcf.motion.world`). Problems raise :class:`MotionFileError`.
    """
    path = Path(path)
    raw = _load_mapping(path)
    if "poses" not in raw:
        raise MotionFileError(path, f"no 'poses' array (keys: {', '.join(sorted(map(str, raw)))})")
    poses = _frames(path, "poses", raw["poses"], NUM_DOFS)
    if "trans" in raw:
        trans = _frames(path, "trans", raw["trans"], 3)
        if trans.shape[0] != poses.shape[0]:
            raise MotionFileError(
                path, f"'trans' has {trans.shape[0]} frames but 'poses' has {poses.shape[0]}"
            )
    else:
        warnings.warn(f"{path}: no 'trans'; the root stays at the origin", MotionFileWarning, 2)
        trans = np.zeros((poses.shape[0], 3))
    gender = _text(raw["gender"]) if "gender" in raw else None
    if gender is not None and gender not in GENDERS:
        warnings.warn(
            f"{path}: gender {gender!r} is not male/female; ignored", MotionFileWarning, 2
        )
        gender = None
    clip = clip_from_file(
        path,
        poses=poses,
        trans=trans,
        betas=_betas(path, raw, poses.shape[0]),
        fps=_fps(path, raw) if fps is None else fps,
        gender=gender,
        source=str(path),
        props=_props(path, raw),
    )
    if z_up:
        clip = z_up_to_y_up(clip, model)
    return clip


def write_skel_motion(
    clip: MotionClip, path: str | os.PathLike, extra: Mapping[str, Any] | None = None
) -> Path:
    """Write ``clip`` as a SKEL motion file: ``.npz`` (compressed) or ``.pkl``.

    Keys: ``poses``, ``trans``, ``betas``, ``fps`` and, when known, ``gender`` and the props
    (``props``, ``prop_kinds``: see the module doc); the same layout the aligner writes,
    readable by :func:`read_skel_motion` and by plain numpy.
    ``extra`` adds keys (e.g. the subject's ``mass`` in kg), which readers ignore.
    """
    path = Path(path)
    if path.suffix not in SUFFIXES:
        raise MotionFileError(path, f"unknown motion file type; use one of {', '.join(SUFFIXES)}")
    data: dict[str, Any] = {
        "poses": np.array(clip.poses),
        "trans": np.array(clip.trans),
        "betas": np.array(clip.betas),
        "fps": float(clip.fps),
    }
    if clip.gender is not None:
        data["gender"] = clip.gender
    if clip.props is not None:
        data["props"] = np.array([p.row() for p in clip.props]).reshape(-1, PROP_WIDTH)
        data["prop_kinds"] = np.array([p.kind for p in clip.props], dtype=str)
    data.update(extra or {})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        if path.suffix == ".npz":
            np.savez_compressed(handle, **{k: np.asarray(v) for k, v in data.items()})
        else:
            pickle.dump(data, handle, protocol=4)
    os.replace(tmp, path)
    return path
