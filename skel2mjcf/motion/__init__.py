"""Motions in: SKEL motion clips, their file formats, resampling and kinematic replay.

- :class:`MotionClip` (:mod:`.clip`): SKEL poses (N, 46) rad, trans (N, 3) m (Y-up SKEL
  world), betas, gender, fps.
- Readers/writers: :func:`read_skel_motion` / :func:`write_skel_motion` (SKEL aligner
  ``.pkl`` and ``.npz``), :func:`read_mot` / :func:`write_mot` (OpenSim ``.mot`` of BSM
  coordinates); :func:`read_motion` picks one by suffix.
- :func:`skel2mjcf.motion.resample.resample` and
  :func:`skel2mjcf.motion.world.rotate_world` (Z-up clips).
- :mod:`.gait`: the bundled synthetic walking clip; :mod:`.replay`: clip → MuJoCo qpos/qvel.
"""

from __future__ import annotations

import os
from pathlib import Path

from skel2mjcf.motion.clip import MotionClip, MotionFileError, MotionFileWarning
from skel2mjcf.motion.opensim_mot import read_mot, write_mot
from skel2mjcf.motion.skel_pickle import read_skel_motion, write_skel_motion


def read_motion(path: str | os.PathLike, **options: object) -> MotionClip:
    """Read a ``.mot`` (OpenSim) or ``.pkl``/``.npz`` (SKEL) motion, chosen by suffix.

    ``options`` go to :func:`read_mot` or :func:`read_skel_motion` (e.g. ``z_up=True``).
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".mot", ".sto"):
        return read_mot(path, **options)
    if suffix in (".pkl", ".pickle", ".npz"):
        return read_skel_motion(path, **options)
    raise MotionFileError(path, "unknown motion file type; expected .mot, .sto, .pkl or .npz")


def write_motion(clip: MotionClip, path: str | os.PathLike) -> Path:
    """Write ``clip`` as ``.mot`` (degrees) or ``.pkl``/``.npz``, chosen by suffix."""
    if Path(path).suffix.lower() in (".mot", ".sto"):
        return write_mot(clip, path)
    return write_skel_motion(clip, path)


__all__ = [
    "MotionClip",
    "MotionFileError",
    "MotionFileWarning",
    "read_mot",
    "read_motion",
    "read_skel_motion",
    "write_mot",
    "write_motion",
    "write_skel_motion",
]
