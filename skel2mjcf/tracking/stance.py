"""Stance feet on the floor: a followed reference whose supporting foot does not hover.

A clip's stance foot need not reach the floor for all of its stance. Motion capture of a
shod runner puts the foot bones above the shoe's sole, which is thicker under the heel,
and the floor found from each step's lowest point (at push-off) leaves the foot of the
first half of each stance hovering: Hamner's running trial (OpenSim example data,
3.4 m/s) lands 15-25 mm above the floor and stays 10-20 mm above it for the first 60 %
of a stance whose force plates read up to 2.3 body weights. A simulated foot that follows
such a reference never touches the floor, and the body must then be held up by a
residual force.

:func:`planted_stance` finds each foot's stances (:func:`stance_mask`: its lowest
colliding point within :data:`STANCE_HEIGHT` of the floor while its slower body, calcaneus
or toes, moves less than :data:`STANCE_SPEED` horizontally; a swing foot passing low moves
at walking or running speed) and lowers the foot by its clearance there, keeping its
orientation (:func:`sink_depth`: a foot within :data:`PLANTED_HEIGHT` of the floor, which
the controller counts as planted, is left alone): the leg's hinges come from damped
least-squares inverse kinematics (:class:`~.balance.LegSolver`, the root held), and the leg
changes are smoothed in time (:data:`SMOOTHING`). A clip whose stance feet are on the
floor already is left as it is.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d

from skel2mjcf.tracking.balance import FOOT, IK_ITERATIONS, SIDES, LegSolver

#: A body counts as planted on the floor when the reference has it this close to it (m).
PLANTED_HEIGHT = 0.005
#: A foot can stand when its lowest colliding point is this close to the floor (m) ...
STANCE_HEIGHT = 0.03
#: ... and the slower of its bodies (calcaneus, toes) moves less than this horizontally
#: (m/s).
STANCE_SPEED = 1.0
#: Time scale (s) of the Gaussian that smooths the leg changes.
SMOOTHING = 0.02


def stance_mask(
    clearance: np.ndarray, frame_pos: np.ndarray, feet: list[list[int]], dt: float
) -> np.ndarray:
    """Whether each foot stands at each step (2, T); ``feet``: the bodies of the right and
    left foot. A foot stands while it is the lower foot (its lowest point, from
    ``clearance`` (T, nbody) m, no higher than the other's), within :data:`STANCE_HEIGHT`
    of the floor, and its slower body (``frame_pos`` (T, nbody, 3) m, world, every ``dt``
    s) moves slower than :data:`STANCE_SPEED` horizontally. A foot in double support is
    left alone: the other one carries the body there."""
    lowest = np.stack([clearance[:, bodies].min(axis=1) for bodies in feet])
    speed = np.stack([np.linalg.norm(np.gradient(frame_pos[:, bodies, :2], dt, axis=0),
                                     axis=2).min(axis=1) for bodies in feet])  # fmt: skip
    return (lowest <= lowest[::-1]) & (lowest < STANCE_HEIGHT) & (speed < STANCE_SPEED)


def sink_depth(clearance: float) -> float:
    """How far (m) to lower a standing foot whose lowest point is ``clearance`` m above the
    floor: not at all within :data:`PLANTED_HEIGHT`, all the way from twice that up, and
    a linear blend of the two in between (so that the change is continuous)."""
    return clearance * min(max(clearance / PLANTED_HEIGHT - 1.0, 0.0), 1.0)


def planted_stance(
    model: mujoco.MjModel,
    mapping,
    qpos: np.ndarray,
    frames: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
) -> np.ndarray:
    """``qpos`` (T, nq) with each stance foot lowered onto the floor (see the module doc);
    ``frames``: the world position (T, nbody, 3), orientation (T, nbody, 3, 3) and
    clearance (T, nbody) of every body at ``qpos``
    (:func:`~skel2mjcf.tracking.reference.body_frames`); ``model`` is the scene's compiled
    model, ``mapping`` its PoseMapping, ``dt`` s between rows."""
    frame_pos, frame_mat, clearance = frames
    change = np.zeros((len(qpos), model.nv))
    legs = [LegSolver(model, mapping, side) for side in SIDES]
    quat = np.zeros(4)
    feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
    standing = stance_mask(clearance, frame_pos, feet, dt)
    for bodies, stands, leg in zip(feet, standing, legs, strict=True):
        for i in np.flatnonzero(stands):
            sink = sink_depth(float(clearance[i, bodies].min()))
            if sink == 0.0:
                continue
            mujoco.mju_mat2Quat(quat, frame_mat[i, leg.body].ravel())
            position = frame_pos[i, leg.body] - [0.0, 0.0, sink]
            solved = leg.solve(qpos[i], position, quat, IK_ITERATIONS)
            change[i, leg.vel] = solved[leg.adr] - qpos[i, leg.adr]
    change = gaussian_filter1d(change, SMOOTHING / dt, axis=0, mode="nearest")
    out = np.array(qpos)
    for leg in legs:
        out[:, leg.adr] += change[:, leg.vel]
    return out
