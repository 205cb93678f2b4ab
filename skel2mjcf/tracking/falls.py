"""When a tracking run has failed: the body fell, or the simulation ran away.

One home for the thresholds, shared by the tracker's closed loop and the planners' trial
runs.
"""

from __future__ import annotations

import mujoco
import numpy as np

from skel2mjcf.skel.skeleton import JOINT_NAMES

#: A fall: pelvis or head height (MuJoCo z) below this fraction of its reference height.
FALL_FRACTION = 0.5
#: A simulation whose generalized speed (m/s or rad/s) exceeds this has run away.
RUNAWAY_SPEED = 200.0
PELVIS = JOINT_NAMES.index("pelvis")
HEAD = JOINT_NAMES.index("head")


def fallen(body_pos: np.ndarray, reference_pos: np.ndarray) -> bool:
    """Pelvis or head of ``body_pos`` (24, 3) below :data:`FALL_FRACTION` of their height in
    ``reference_pos`` (24, 3), m, MuJoCo world (z up)."""
    heights = body_pos[[PELVIS, HEAD], 2]
    return bool(np.any(heights < FALL_FRACTION * reference_pos[[PELVIS, HEAD], 2]))


def diverged(data: mujoco.MjData) -> bool:
    """A non-finite or runaway state (a speed above :data:`RUNAWAY_SPEED`), or MuJoCo
    having reset a bad acceleration."""
    state = np.concatenate([data.qpos, data.qvel])
    return bool(
        not np.all(np.isfinite(state))
        or np.max(np.abs(data.qvel)) > RUNAWAY_SPEED
        or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
    )
