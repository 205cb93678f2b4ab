"""Loading, validating and writing SKEL model files (``skel_<gender>.pkl``, format 1.1.1).

A model file is a Python pickle of a dict (skel2mjcf/SKEL_MATH.md §1). Pickles can run code
when loaded, so every pickle this project reads goes through :func:`safe_load_pickle`, a
restricted unpickler that admits only numpy arrays and dtypes, scipy sparse matrices and
plain builtins: a hostile file raises :class:`ModelFileError` instead of running anything.
"""

from __future__ import annotations

import io
import os
import pickle
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES, NUM_BETAS, NUM_JOINTS, first_children
from skel2mjcf.validation import InputError

SUPPORTED_VERSION = "1.1.1"
GENDERS = ("male", "female")
MODEL_DIR_ENV = "SKEL2MJCF_MODEL_DIR"
NUM_SKIN_VERTS = 6890
NUM_POSE_FEATURES = 207
SYNTHETIC_SOURCE = "synthetic stand-in (skel2mjcf's own openly licensed body model, not SKEL)"


class ModelFileError(InputError):
    """A model file is missing, unreadable, of the wrong version or malformed."""


# (module, name) pairs a model or motion pickle may reference. Anything else is refused.
_ALLOWED_GLOBALS = {
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy", "str_"),
    ("numpy", "bytes_"),
    ("builtins", "set"),
    ("builtins", "frozenset"),
    ("builtins", "slice"),
    ("builtins", "complex"),
    ("builtins", "bytearray"),
    ("collections", "OrderedDict"),
    ("_codecs", "encode"),
}
_ALLOWED_SPARSE = {
    "coo_matrix", "csr_matrix", "csc_matrix", "coo_array", "csr_array", "csc_array",
}  # fmt: skip
_ALLOWED_SPARSE_MODULES = {
    "scipy.sparse", "scipy.sparse.coo", "scipy.sparse._coo", "scipy.sparse.csr",
    "scipy.sparse._csr", "scipy.sparse.csc", "scipy.sparse._csc", "scipy.sparse._arrays",
}  # fmt: skip


class _RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that resolves only numpy, scipy.sparse and harmless builtin globals."""

    def find_class(self, module: str, name: str) -> Any:
        allowed_numpy_scalar = module == "numpy" and name.endswith(("64", "32", "16", "8"))
        if (
            (module, name) in _ALLOWED_GLOBALS
            or (module in _ALLOWED_SPARSE_MODULES and name in _ALLOWED_SPARSE)
            or allowed_numpy_scalar
            or module.startswith("numpy.dtypes")
        ):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load global '{module}.{name}'")


def safe_load_pickle(path: str | os.PathLike) -> Any:
    """Unpickle ``path`` admitting only numpy arrays/dtypes, scipy sparse and builtins.

    Raises :class:`ModelFileError` (naming the file) when the file is missing, is not a
    pickle, or references anything else (which a hostile file would need to run code).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read file ({exc.strerror or exc})") from exc
    try:
        return _RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
    except pickle.UnpicklingError as exc:
        raise ModelFileError(f"{path}: not a safe pickle: {exc}") from exc
    except (EOFError, ValueError, TypeError, AttributeError, ImportError, IndexError) as exc:
        raise ModelFileError(
            f"{path}: not a readable pickle ({type(exc).__name__}: {exc})"
        ) from exc


@dataclass(frozen=True, eq=False)
class SkelModel:
    """One SKEL model file, validated, as read-only float64/int64 numpy arrays.

    Field names follow the official keys. All geometry is in the SKEL world frame
    (Y up, facing +Z, left +X), in metres. ``shapedirs`` keeps only the 10 used directions.
    Sparse matrices of the file are stored dense.
    """

    version: str
    gender: str
    source: str
    joints_name: tuple[str, ...]
    pose_params_name: tuple[str, ...]
    bone_names: tuple[str, ...]
    skin_template_v: np.ndarray  # (6890, 3)
    skin_template_f: np.ndarray  # (13776, 3) int
    shapedirs: np.ndarray  # (6890, 3, 10)
    posedirs: np.ndarray  # (6890, 3, 207)
    J_regressor: np.ndarray  # (24, 6890)
    J_regressor_osim: np.ndarray  # (24, 6890)
    skin_weights: np.ndarray  # (6890, 24)
    skel_template_v: np.ndarray  # (Nk, 3)
    skel_template_f: np.ndarray  # (Fk, 3) int
    skel_weights: np.ndarray  # (Nk, 24)
    skel_weights_rigid: np.ndarray  # (Nk, 24)
    per_joint_rot: np.ndarray  # (24, 3, 3)
    apose_rel_transfo: np.ndarray  # (24, 4, 4)
    apose_transfo: np.ndarray  # (24, 4, 4)
    tpose_transfo: np.ndarray  # (24, 4, 4)
    osim_kintree_table: np.ndarray  # (2, 24) int
    parameter_mapping: np.ndarray
    parents: np.ndarray  # (24,) int, -1 at the root
    children: np.ndarray  # (24,) int, first child or 0

    @property
    def is_synthetic(self) -> bool:
        """True for the project's synthetic stand-in (never the licensed SKEL model)."""
        return self.source.startswith("synthetic")

    @property
    def num_skel_verts(self) -> int:
        """Number of skeleton-mesh vertices ``Nk``."""
        return int(self.skel_template_v.shape[0])


_FLOAT_KEYS: dict[str, tuple[int | None, ...]] = {
    "skin_template_v": (NUM_SKIN_VERTS, 3),
    "shapedirs": (NUM_SKIN_VERTS, 3, None),
    "posedirs": (NUM_SKIN_VERTS, 3, NUM_POSE_FEATURES),
    "J_regressor": (NUM_JOINTS, NUM_SKIN_VERTS),
    "J_regressor_osim": (NUM_JOINTS, NUM_SKIN_VERTS),
    "skin_weights": (NUM_SKIN_VERTS, NUM_JOINTS),
    "skel_template_v": (None, 3),
    "skel_weights": (None, NUM_JOINTS),
    "skel_weights_rigid": (None, NUM_JOINTS),
    "per_joint_rot": (NUM_JOINTS, 3, 3),
    "apose_rel_transfo": (NUM_JOINTS, 4, 4),
    "apose_transfo": (NUM_JOINTS, 4, 4),
    "tpose_transfo": (NUM_JOINTS, 4, 4),
}
_INT_KEYS: dict[str, tuple[int | None, ...]] = {
    "skin_template_f": (None, 3),
    "skel_template_f": (None, 3),
    "osim_kintree_table": (2, NUM_JOINTS),
}
_OTHER_KEYS = ("version", "joints_name", "pose_params_name", "bone_names", "parameter_mapping")
REQUIRED_KEYS = tuple(_FLOAT_KEYS) + tuple(_INT_KEYS) + _OTHER_KEYS


def _dense(value: Any) -> np.ndarray:
    """A dense ndarray from an ndarray, a scipy sparse matrix or a nested list."""
    if scipy.sparse.issparse(value):
        return value.toarray()
    return np.asarray(value)


def _check_shape(name: str, array: np.ndarray, shape: tuple[int | None, ...], where: str) -> None:
    ok = array.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, array.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ModelFileError(f"{where}: '{name}' has shape {array.shape}, expected {want}")


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


class ModelNamesWarning(UserWarning):
    """A model file names its joints or DOFs differently from SKEL (they are used by index)."""


def _names(raw: Mapping[str, Any], key: str, expected: tuple[str, ...], source: str) -> tuple:
    """The file's ``key`` list of names; a different count is refused, different names only
    warned about: the official SKEL code also ignores them and goes by index."""
    try:
        names = tuple(str(n) for n in raw[key])
    except TypeError:
        raise ModelFileError(f"{source}: '{key}' is not a list of names") from None
    if len(names) != len(expected):
        raise ModelFileError(f"{source}: '{key}' has {len(names)} names, expected {len(expected)}")
    differing = [f"{a!r} (SKEL: {b!r})" for a, b in zip(names, expected, strict=True) if a != b]
    if differing:
        warnings.warn(
            f"{source}: '{key}' differs from SKEL's at {len(differing)} place(s), e.g. "
            f"{differing[0]}; the model is used by index, as the official code does",
            ModelNamesWarning,
            stacklevel=3,
        )
    return names


def model_from_dict(raw: Mapping[str, Any], source: str, gender: str) -> SkelModel:
    """Validate an unpickled model dict and convert it to a :class:`SkelModel`.

    ``source`` names where the dict came from (used in every error message).
    """
    if not isinstance(raw, Mapping):
        raise ModelFileError(f"{source}: expected a dict of model arrays, got {type(raw).__name__}")
    if gender not in GENDERS:
        raise ModelFileError(f"unknown gender {gender!r}; expected one of {', '.join(GENDERS)}")
    version = raw.get("version")
    if version != SUPPORTED_VERSION:
        raise ModelFileError(
            f"{source}: model file version {version!r} is not supported; "
            f"skel2mjcf reads SKEL model files of version '{SUPPORTED_VERSION}'"
        )
    missing = [k for k in REQUIRED_KEYS if k not in raw]
    if missing:
        raise ModelFileError(f"{source}: missing keys {', '.join(missing)}")

    arrays: dict[str, np.ndarray] = {}
    for name, shape in _FLOAT_KEYS.items():
        try:
            array = _dense(raw[name]).astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"{source}: '{name}' is not a numeric array ({exc})") from exc
        _check_shape(name, array, shape, source)
        if not np.all(np.isfinite(array)):
            raise ModelFileError(f"{source}: '{name}' contains NaN or Inf values")
        arrays[name] = array
    for name, shape in _INT_KEYS.items():
        array = _dense(raw[name])
        if not np.issubdtype(array.dtype, np.integer):
            raise ModelFileError(f"{source}: '{name}' must hold integers, got {array.dtype}")
        _check_shape(name, array, shape, source)
        arrays[name] = array.astype(np.int64)

    if arrays["shapedirs"].shape[2] < NUM_BETAS:
        raise ModelFileError(
            f"{source}: 'shapedirs' has {arrays['shapedirs'].shape[2]} shape directions, "
            f"at least {NUM_BETAS} are needed"
        )
    arrays["shapedirs"] = arrays["shapedirs"][:, :, :NUM_BETAS]
    num_skel = arrays["skel_template_v"].shape[0]
    for name in ("skel_weights", "skel_weights_rigid"):
        if arrays[name].shape[0] != num_skel:
            raise ModelFileError(
                f"{source}: '{name}' has {arrays[name].shape[0]} rows but 'skel_template_v' "
                f"has {num_skel} vertices"
            )
    for name, count in (("skin_template_f", NUM_SKIN_VERTS), ("skel_template_f", num_skel)):
        faces = arrays[name]
        if faces.size and (faces.min() < 0 or faces.max() >= count):
            raise ModelFileError(f"{source}: '{name}' indexes vertices outside 0..{count - 1}")

    joints_name = _names(raw, "joints_name", JOINT_NAMES, source)
    pose_params_name = _names(raw, "pose_params_name", DOF_NAMES, source)

    kintree = arrays["osim_kintree_table"]
    if not np.array_equal(kintree[1], np.arange(NUM_JOINTS)):
        raise ModelFileError(f"{source}: 'osim_kintree_table' row 1 must be the joint ids 0..23")
    parents = np.array([-1] + [int(np.flatnonzero(kintree[1] == p)[0]) for p in kintree[0, 1:]])
    if np.any(parents[1:] >= np.arange(1, NUM_JOINTS)):
        raise ModelFileError(f"{source}: 'osim_kintree_table' is not a tree ordered parent-first")

    values = dict(arrays)
    values.update(
        version=version,
        gender=gender,
        source=source,
        joints_name=joints_name,
        pose_params_name=pose_params_name,
        bone_names=tuple(str(n) for n in raw["bone_names"]),
        parameter_mapping=np.asarray(raw["parameter_mapping"]),
        parents=parents,
        children=first_children(parents),
    )
    for key, value in values.items():
        if isinstance(value, np.ndarray):
            values[key] = _readonly(value)
    return SkelModel(**{f.name: values[f.name] for f in fields(SkelModel)})


def model_file_candidates(source: str | os.PathLike | None, gender: str) -> list[Path]:
    """The paths :func:`load_model_file` tries, in order (empty: no file was named).

    ``source`` is a ``.pkl`` file or a folder holding ``skel_<gender>.pkl``; ``None`` means
    the folder named by ``SKEL2MJCF_MODEL_DIR``, when that is set.
    """
    filename = f"skel_{gender}.pkl"
    if source is not None:
        path = Path(source).expanduser()
        return [path / filename] if path.is_dir() or not path.suffix else [path]
    env = os.environ.get(MODEL_DIR_ENV)
    if env:
        return [Path(env).expanduser() / filename]
    return []


def check_gender(gender: str) -> str:
    """``gender`` if it is one SKEL has, else :class:`ModelFileError`."""
    if gender not in GENDERS:
        raise ModelFileError(f"unknown gender {gender!r}; expected one of {', '.join(GENDERS)}")
    return gender


def load_model_file(candidates: list[Path], gender: str, hint: str = "") -> SkelModel:
    """Load and validate the first existing file of ``candidates`` (from
    :func:`model_file_candidates`); :class:`ModelFileError` naming them all (and ``hint``)
    if none exists.
    """
    check_gender(gender)
    for path in candidates:
        if path.is_file():
            return model_from_dict(safe_load_pickle(path), str(path), gender)
    searched = ", ".join(str(p) for p in candidates)
    raise ModelFileError(f"SKEL model file not found; searched: {searched}{hint}")


SPARSE_KEYS = (
    "J_regressor", "J_regressor_osim", "skin_weights", "skel_weights", "skel_weights_rigid",
)  # fmt: skip


def write_model_file(raw: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Write a model dict as a pickle in the official format (sparse keys as coo matrices).

    The file is written to a temporary name and renamed, so a failed write leaves nothing.
    """
    path = Path(path)
    data = dict(raw)
    for key in SPARSE_KEYS:
        data[key] = scipy.sparse.coo_matrix(data[key])
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        pickle.dump(data, handle, protocol=4)
    os.replace(tmp, path)
    return path
