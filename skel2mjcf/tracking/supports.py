"""What the body rests on in the tracking scene: the floor and the props' boxes.

A clip converted with props (:class:`~skel2mjcf.motion.clip.Prop`: a drop jump's box, a
sit-to-stand's seat) stands or sits on them, and the tracker must treat a foot on a box
top as a standing foot and a pelvis on a seat as supported, as it treats a foot on the
floor. :func:`support_geoms` are the geoms whose contacts can carry the body;
:func:`support_heights` is the height of the surface under a point, from which a body's
clearance is measured (the floor's ``z = 0`` where no prop is under it).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: Name prefix of the props' geoms in the tracking scene.
PROP_PREFIX = "prop_"
#: A prop's top counts as the surface under a point that is at most this far (m) below it
#: (a body just sinking into the box top) and within the top's outline widened by this
#: much (a heel or a thigh at its edge).
PROP_REACH = 0.05


def prop_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the props' box geoms in ``model`` (named ``prop_<k>_<kind>``)."""
    return np.array([g for g in range(model.ngeom)
                     if model.geom(g).name.startswith(PROP_PREFIX)], dtype=int)  # fmt: skip


def support_geoms(model: mujoco.MjModel, floor: int) -> np.ndarray:
    """Ids of the geoms that can carry the body: the ``floor`` and every prop."""
    return np.concatenate([[floor], prop_geoms(model)]).astype(int)


def is_support(geoms: np.ndarray, supports: int | np.ndarray) -> np.ndarray:
    """Whether each geom id of ``geoms`` (any shape) is the support geom ``supports`` or one
    of several (:func:`support_geoms`): a bool array of ``geoms``' shape. A broadcast
    comparison, as ``np.isin`` gives, at a small fraction of its cost for the few supports
    of a scene (it runs on every contact of every step)."""
    supports = np.atleast_1d(supports)
    if supports.size == 1:  # the floor alone, the common case
        return np.asarray(geoms) == supports[0]
    return (np.asarray(geoms)[..., None] == supports).any(axis=-1)


def support_heights(model: mujoco.MjModel, points: np.ndarray) -> np.ndarray:
    """Height (...,) m, world z, of the surface under each of ``points`` (..., 3) m,
    MuJoCo world: the top of the highest prop whose top face (widened by
    :data:`PROP_REACH`) lies under the point's horizontal position and at most
    :data:`PROP_REACH` below the point, else the floor's 0. The props are static boxes
    (their pose is the model's)."""
    heights = np.zeros(points.shape[:-1])
    for g in prop_geoms(model):
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[g])  # a world body's geom: world
        rotation = rotation.reshape(3, 3)
        centre, half = model.geom_pos[g], model.geom_size[g]
        top = centre[2] + np.abs(rotation[2]) @ half
        local = (points - centre) @ rotation  # in the box's axes
        horizontal = np.abs(rotation[2]) < 0.5  # the box axes that lie (mostly) flat
        inside = np.all(np.abs(local[..., horizontal]) <= half[horizontal] + PROP_REACH, axis=-1)
        heights = np.where(inside & (points[..., 2] >= top - PROP_REACH),
                           np.maximum(heights, top), heights)  # fmt: skip
    return heights
