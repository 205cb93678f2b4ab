"""Data files shipped inside the package, found with :mod:`importlib.resources`.

Editable installs and wheels behave the same from any working folder: the stand-in's skin
meshes and the bundled walk live under ``skel2mjcf/data/`` and are package data.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_DATA = resources.files("skel2mjcf") / "data"


def _path(*parts: str) -> Path:
    # The package is installed as plain files (wheel or editable), never zipped.
    return Path(str(_DATA.joinpath(*parts)))


def synthetic_data_dir() -> Path:
    """Folder of the stand-in's committed skin meshes, ``skel2mjcf/data/synthetic``."""
    return _path("synthetic")


def synthetic_skin_path(gender: str) -> Path:
    """The stand-in's skin mesh for ``gender``: ``skel2mjcf/data/synthetic/skin_<gender>.npz``."""
    return synthetic_data_dir() / f"skin_{gender}.npz"


def synthetic_correctives_path(gender: str) -> Path:
    """The stand-in's pose correctives: ``skel2mjcf/data/synthetic/correctives_<gender>.npz``."""
    return synthetic_data_dir() / f"correctives_{gender}.npz"


def demo_walk_path() -> Path:
    """The bundled synthetic walk, ``skel2mjcf/data/motions/synthetic_walk.npz`` (SKEL clip)."""
    return _path("motions", "synthetic_walk.npz")
