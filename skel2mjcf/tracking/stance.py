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

A clip's stance foot need not stand still either. A treadmill trial converted with a belt
speed a little off the subject's leaves each stance foot sliding: gait2392 walk1 with the
1.05 m/s belt of its trial moves back 46 mm/s in stance (the converter's estimate of the
belt is 1.10 m/s), and the corner it stands on slides up to 55 mm over a stance. The
simulated foot cannot follow: the floor holds it. It ends each stance up to 45 mm ahead of
the clip's, on its heel with its toes 30-50 mm up where the clip stands on its forefoot,
and leaves the floor early: the body is airborne for 17-50 ms at every change of support
and lands hard on the other heel (3 body weights over a clip frame where the force plates
read 1.1). :func:`planted_stance` therefore also holds a standing foot where it stood: the
slide of the corner it stands on (:func:`slide`, :func:`sole_velocity`) is taken off the
foot's position for the inverse kinematics, and given back over :data:`RELEASE_TIME`
after the stance.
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
#: A standing foot's sole moving slower than this horizontally (m/s) slides on the floor;
#: faster, the foot lands or pushes off, and it is not held back.
SLIDE_SPEED = 0.3
#: Time (s) over which a held foot is let go after its stance (linearly).
RELEASE_TIME = 0.15


def body_corners(model: mujoco.MjModel, body: int) -> np.ndarray:
    """Points (n, 3) in ``body``'s frame that bound its colliding geoms: a mesh's vertices,
    the corners of any other geom's bounding box (exact for the foot boxes)."""
    points = []
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, model.geom_quat[g])
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[g]
            adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            local = model.mesh_vert[adr : adr + num]
        else:
            local = signs * model.geom_aabb[g, 3:] + model.geom_aabb[g, :3]
        points.append(model.geom_pos[g] + local @ mat.reshape(3, 3).T)
    return np.concatenate(points) if points else np.zeros((0, 3))


def sole_velocity(
    model: mujoco.MjModel, frame_pos: np.ndarray, frame_mat: np.ndarray, bodies: list[int],
    dt: float,
) -> np.ndarray:  # fmt: skip
    """Horizontal velocity (T, 2) m/s of the material point of ``bodies`` that is lowest at
    each step (the corner a foot stands on; ``frame_pos`` (T, nbody, 3) m and ``frame_mat``
    (T, nbody, 3, 3), world, every ``dt`` s): zero for a foot that rolls over its heel or
    toes without sliding, whatever its bodies' origins do."""
    world = np.concatenate(
        [frame_pos[:, b, None] + body_corners(model, b) @ frame_mat[:, b].transpose(0, 2, 1)
         for b in bodies], axis=1)  # fmt: skip
    lowest = world[..., 2].argmin(axis=1)
    rows = np.arange(len(world))
    ahead, behind = np.minimum(rows + 1, len(world) - 1), np.maximum(rows - 1, 0)
    span = np.maximum(ahead - behind, 1) * dt
    return (world[ahead, lowest, :2] - world[behind, lowest, :2]) / span[:, None]


def slide(velocity: np.ndarray, stands: np.ndarray, dt: float) -> np.ndarray:
    """How far (T, 2) m a foot has slid on the floor at each step: the integral of the
    horizontal ``velocity`` (T, 2) m/s of the point it stands on over the steps it
    ``stands`` (T,) and that point moves slower than :data:`SLIDE_SPEED`; after a stance
    it goes linearly back to zero over :data:`RELEASE_TIME` (a stance starting before that
    goes on from there)."""
    out = np.zeros((len(velocity), 2))
    current, released, since = np.zeros(2), np.zeros(2), 0
    steps = max(1, round(RELEASE_TIME / dt))
    for i, (v, standing) in enumerate(zip(velocity, stands, strict=True)):
        if standing:
            if np.linalg.norm(v) < SLIDE_SPEED:
                current = current + v * dt
            released, since = current, 0
        else:
            since += 1
            current = released * max(0.0, 1.0 - since / steps)
        out[i] = current
    return out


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
    """``qpos`` (T, nq) with each stance foot lowered onto the floor and held where it stood
    (see the module doc); ``frames``: the world position (T, nbody, 3), orientation
    (T, nbody, 3, 3) and clearance (T, nbody) of every body at ``qpos``
    (:func:`~skel2mjcf.tracking.reference.body_frames`); ``model`` is the scene's compiled
    model, ``mapping`` its PoseMapping, ``dt`` s between rows."""
    frame_pos, frame_mat, clearance = frames
    change = np.zeros((len(qpos), model.nv))
    legs = [LegSolver(model, mapping, side) for side in SIDES]
    feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
    standing = stance_mask(clearance, frame_pos, feet, dt)
    for bodies, stands, leg in zip(feet, standing, legs, strict=True):
        held = slide(sole_velocity(model, frame_pos, frame_mat, bodies, dt), stands, dt)
        lowest = clearance[:, bodies].min(axis=1)
        sink = np.where(stands, [sink_depth(float(c)) for c in lowest], 0.0)
        rows = np.flatnonzero((sink != 0.0) | held.any(axis=1))
        if rows.size == 0:
            continue
        quats = np.empty((rows.size, 4))
        for k, i in enumerate(rows):
            mujoco.mju_mat2Quat(quats[k], frame_mat[i, leg.body].ravel())
        positions = frame_pos[rows, leg.body] - np.column_stack([held[rows], sink[rows]])
        solved = leg.solve(qpos[rows], positions, quats, IK_ITERATIONS)
        change[rows[:, None], leg.vel] = solved[:, leg.adr] - qpos[rows][:, leg.adr]
    change = gaussian_filter1d(change, SMOOTHING / dt, axis=0, mode="nearest")
    out = np.array(qpos)
    for leg in legs:
        out[:, leg.adr] += change[:, leg.vel]
    return out
