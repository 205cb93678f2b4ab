"""Distance from a floor plane to a body, by MuJoCo's own narrow phase (for tests that check
standing independently of the project's placement geometry)."""

from __future__ import annotations

import mujoco


def floor_gap(model: mujoco.MjModel, data: mujoco.MjData, plane: int) -> float:
    """Smallest signed distance (m) from geom ``plane`` to any colliding body geom at the
    kinematics already in ``data`` (``mj_geomDistance``; negative: below the floor)."""
    colliding = [
        g for g in range(model.ngeom)
        if model.geom_bodyid[g] != 0 and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]  # fmt: skip
    return min(mujoco.mj_geomDistance(model, data, plane, g, 10.0, None) for g in colliding)
