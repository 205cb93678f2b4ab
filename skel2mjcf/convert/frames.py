"""OpenSim ground → SKEL world.

OpenSim ground (gait2392, Hamner 2010, Rajagopal 2016, ...): Y up, the subject faces +X,
its right is +Z. SKEL's world: Y up, the body faces +Z, its left is +X. The map is a
rotation by -90° about Y:

    x_skel = -z_osim,   y_skel = y_osim,   z_skel = x_osim

It is applied to every position and to every orientation (``R_skel = W·R_osim``), so an
overground trial walking along OpenSim's +X walks along SKEL's +Z, facing forward.
"""

from __future__ import annotations

import numpy as np

#: OpenSim ground vectors → SKEL world vectors.
OPENSIM_TO_SKEL = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def to_skel(vectors: np.ndarray) -> np.ndarray:
    """Positions or directions (..., 3) from OpenSim ground into SKEL's world."""
    return np.asarray(vectors) @ OPENSIM_TO_SKEL.T


def rotations_to_skel(rotations: np.ndarray) -> np.ndarray:
    """Body-to-ground rotations (..., 3, 3) as body-to-SKEL-world rotations."""
    return OPENSIM_TO_SKEL @ np.asarray(rotations)
