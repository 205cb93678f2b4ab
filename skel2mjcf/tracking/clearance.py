"""Swing-foot clearance: a followed reference whose swing foot does not skim the floor.

A clip can pass its swing foot a few millimetres above the floor (the bundled walk's toes
pass 4–6 mm above it in mid-swing). A simulated leg that sags by as much catches the floor
there, and the body trips. :func:`lifted_swing` raises the calcaneus of each swing foot
(:func:`~.placement.swing_phases`) by :func:`~.placement.swing_rise`, ``max(clearance -
lowest, 0)·sin(π·s)``, with ``lowest`` the reference foot's lowest colliding point above the
floor and ``s`` the swing's fraction elapsed, keeping its orientation: the leg's hinges come
from damped least-squares inverse kinematics (:class:`~.balance.LegSolver`), and the leg
changes are smoothed in time (:data:`SMOOTHING`). Velocities and accelerations of the change
are finite differences. Only the followed state changes; the clip's body positions, against
which the tracking error is measured, stay as they are.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d

from skel2mjcf.tracking.balance import FOOT, IK_ITERATIONS, SIDES, LegSolver
from skel2mjcf.tracking.placement import swing_phases, swing_rise
from skel2mjcf.tracking.reference import ReferenceMotion, body_frames

#: Time scale (s) of the Gaussian that smooths the leg changes (the inverse kinematics of a
#: nearly straight leg can jump from one step to the next).
SMOOTHING = 0.02


def lifted_swing(
    reference: ReferenceMotion, model: mujoco.MjModel, mapping, clearance: float
) -> ReferenceMotion:
    """``reference`` with each swing foot at least ``clearance`` m above the floor at
    mid-swing (see the module docstring); ``model`` is the scene's compiled model and
    ``mapping`` its PoseMapping."""
    if clearance <= 0:
        return reference
    phases = swing_phases(reference, model)
    change = np.zeros((reference.n_steps, model.nv))
    legs = [LegSolver(model, mapping, name) for name in SIDES]
    for side, leg in enumerate(legs):
        feet = [model.body(f"{b}_{SIDES[side]}").id for b in FOOT]
        swinging = ~np.isnan(phases[side])
        swinging[[0, -1]] = False  # a swing under way at the clip's ends has no known phase
        for i in np.flatnonzero(swinging):
            lowest = reference.clearance[i, feet].min()
            rise = swing_rise(lowest, clearance, phases[side, i])
            if rise <= 0:
                continue
            position = reference.frame_pos[i, leg.body] + [0.0, 0.0, rise]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, reference.frame_mat[i, leg.body].ravel())
            solved = leg.solve(reference.qpos[i], position, quat, IK_ITERATIONS)
            change[i, leg.vel] = solved[leg.adr] - reference.qpos[i, leg.adr]
    change = gaussian_filter1d(change, SMOOTHING / reference.dt, axis=0, mode="nearest")
    qpos = np.array(reference.qpos)
    for leg in legs:
        qpos[:, leg.adr] += change[:, leg.vel]
    velocity = np.gradient(change, reference.dt, axis=0)
    acceleration = np.gradient(velocity, reference.dt, axis=0)
    return replace(reference, qpos=qpos, qvel=reference.qvel + velocity,
                   qacc=reference.qacc + acceleration,
                   **dict(zip(("frame_pos", "frame_mat", "clearance"),
                              body_frames(model, qpos), strict=True)))  # fmt: skip
