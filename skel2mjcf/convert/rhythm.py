"""Scapula angles from the arm's elevation: a scapulohumeral rhythm.

Most OpenSim models have no scapula coordinates, but SKEL's scapula at 0 is outside its
own range (elevation ∈ [-0.4, -0.1] rad). The scapula therefore follows the humerus with
the classic rhythm of Inman, Saunders & Abbott (1944, "Observations on the function of
the shoulder joint", J Bone Joint Surg 26(1):1-30): after a setting phase of about 30°
of humeral elevation, the scapula rotates upward 1° for every 2° at the glenohumeral
joint, i.e. by ``(θ - 30°)/3`` of the total elevation θ (60° of 180°). Abduction stays
at 0 and elevation at the range bound nearest 0; every value is clipped into SKEL's
range, so the rhythm saturates at SKEL's upward-rotation limit.
"""

from __future__ import annotations

import numpy as np

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES

#: Humeral elevation before the scapula starts to rotate (Inman 1944), rad.
SETTING_PHASE = np.deg2rad(30.0)
#: Scapular share of the elevation beyond the setting phase (1 of every 3 degrees).
SCAPULAR_SHARE = 1.0 / 3.0


def _upward_sign(reference: SkelReference, side: str) -> float:
    """+1 when a positive upward-rotation angle raises that side's shoulder joint."""
    dof = DOF_NAMES.index(f"scapula_upward_rot_{side}")
    humerus = JOINT_NAMES.index(f"humerus_{side}")
    poses = np.zeros((2, len(DOF_NAMES)))
    poses[:, DOF_NAMES.index(f"scapula_elevation_{side}")] = -0.1
    poses[1, dof] = 0.1
    height = reference.forward(poses, np.zeros(10), skin=False, skeleton_mesh=False).joints
    return 1.0 if height[1, humerus, 1] >= height[0, humerus, 1] else -1.0


def scapula_angles(reference: SkelReference, elevation: dict[str, np.ndarray]) -> np.ndarray:
    """Scapula DOFs (N, 46 columns filled for the scapulae, others 0) from the humeral
    elevation θ (name ``'r'``/``'l'`` → (N,) rad, 0 = arm hanging down)."""
    n = len(next(iter(elevation.values())))
    out = np.zeros((n, len(DOF_NAMES)))
    for side, theta in elevation.items():
        upward = SCAPULAR_SHARE * np.clip(theta - SETTING_PHASE, 0.0, None)
        values = {
            f"scapula_abduction_{side}": np.zeros(n),
            f"scapula_elevation_{side}": np.zeros(n),
            f"scapula_upward_rot_{side}": _upward_sign(reference, side) * upward,
        }
        for name, value in values.items():
            k = DOF_NAMES.index(name)
            out[:, k] = np.clip(value, *DOF_RANGES[k])
    return out
