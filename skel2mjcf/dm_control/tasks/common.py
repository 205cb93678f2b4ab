"""Pieces the SKEL walker tasks share: which observables they enable, kinematic poses,
the floor of the tracking tasks."""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control.locomotion.arenas import floors

from skel2mjcf.dm_control.walker import SkelWalker

#: Floor contacts of the physics tracker's scene (:func:`skel2mjcf.tracking.track`):
#: stiffer than MuJoCo's default (time constant s, damping ratio), reported from 1 cm away
#: (``gap``: no force until the geoms touch), the floor's parameters winning over the body
#: geoms' (``priority``), pyramidal friction cones and no noslip pass (dm_control's arenas
#: default to elliptic cones and 5 noslip iterations).
TRACKING_FLOOR_SOLREF = (0.005, 1.0)
TRACKING_FLOOR_GAP = 0.01
TRACKING_FLOOR_PRIORITY = 1


def tracking_floor() -> floors.Floor:
    """A dm_control ``Floor`` whose contacts are those of the physics tracker's scene, so
    that a run the tracker planned replays the same in the environment (a test checks it)."""
    arena = floors.Floor()
    arena.mjcf_model.option.cone = "pyramidal"
    arena.mjcf_model.option.noslip_iterations = 0
    ground = arena.ground_geoms[0]
    ground.solref = TRACKING_FLOOR_SOLREF
    ground.gap = TRACKING_FLOOR_GAP
    ground.priority = TRACKING_FLOOR_PRIORITY
    return arena


def enable_walker_observables(walker: SkelWalker) -> None:
    """Enable proprioception, the kinematic sensors and the foot touch sensors (not the
    egocentric camera: it needs an OpenGL context)."""
    observables = walker.observables
    for obs in observables.proprioception + observables.kinematic_sensors:
        obs.enabled = True
    observables.sensors_touch.enabled = True
    observables.prev_action.enabled = True


def kinematic_data(walker: SkelWalker, qpos: np.ndarray) -> mujoco.MjData:
    """A fresh ``MjData`` of the walker's kinematic model at ``qpos`` (nq,), with body
    poses (``mj_kinematics``) and subtree centres of mass (``mj_comPos``) computed."""
    model = walker.kinematic_model
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return data


def head_height_at(walker: SkelWalker, qpos: np.ndarray) -> float:
    """World z (m) of the head body at kinematic ``qpos``."""
    data = kinematic_data(walker, qpos)
    return float(data.xpos[walker.kinematic_model.body(walker.head.name).id, 2])
