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
floor already is left as it is. In a gait's double support only the lower foot is
lowered (the other carries little); a body standing on both feet (:func:`standing_still`:
a squat, quiet standing, a landing) has both lowered, where the leg reaches: OpenCap
subject 4's asymmetric squat, converted, stands on its right foot with the left one
14-35 mm up, and a reference with one foot in the air needs a residual to squat on both.
A higher foot the leg cannot put down (the foot further from the hip than the straight
leg reaches, the inverse kinematics more than :data:`PLANTED_HEIGHT` off) is left where
it was rather than thrown.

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

A foot standing flat need not have its collision box flat. The box is fitted to the rest
pose's sole, and a clip can stand on a foot turned off that pose: OpenCap subject 4's
quiet standing, converted, has each calcaneus rolled 16° sideways (subtalar angle -21°)
and pitched 6° toes up, so the box rests on one corner of its heel, the toes box 25 mm up
and the centre of mass 10 cm ahead of the only contact, which no ankle torque can hold.
:func:`level_feet` therefore levels the feet of a body standing on both
(:func:`standing_still`: both low and still for :data:`STANDING_TIME` or longer, which a
walk's double support is not), before the reference is lifted out of the floor: it turns
the ankle and subtalar joints until the box's face nearest the floor lies flat
(:func:`level_normals`; a pitch beyond :data:`LEVEL_PITCH`, a heel strike's or a
push-off's, is blended out, and so is a roll beyond :data:`LEVEL_ROLL`). A foot standing on
its toes (its toes lower than its calcaneus) is not turned where the turn would lift it
:data:`STANCE_HEIGHT` or more above its support: turned about the ankle, it rises where it
stands. OpenCap drop jumps rise onto the balls of the feet before leaving the box, 1-2 cm
above it in the IK, where levelling lifted them 3-7 cm, out of every stance test, and left
the push-off to the residual (the reference's residual force over the three drop jumps of
subject 4 fell from 12.4-15.8 to 7.2-10.8 % BW without those turns). A foot on its heel
(subject 4's seated feet, toes 5 cm up) is levelled whatever it lifts: the standing body
is lowered onto it afterwards.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d

from skel2mjcf.mjcf.scene import colliding_geoms, geom_lowest_z
from skel2mjcf.motion.contact import true_runs
from skel2mjcf.tracking.balance import FOOT, IK_ITERATIONS, IK_LEG_DOFS, SIDES, LegSolver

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
#: A still foot's calcaneus box pitched (heel to toe) up to this (rad) is turned flat onto
#: the floor, the turn blended out linearly up to twice this: a heel strike or a push-off,
#: pitched further, keeps its roll over the heel or the toes ...
LEVEL_PITCH = np.radians(10.0)
#: ... and a box rolled (sideways) up to this (rad) likewise.
LEVEL_ROLL = np.radians(30.0)
#: Shortest time (s) on both still feet that counts as standing (a walk's double support
#: is shorter).
STANDING_TIME = 0.3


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


def still_feet(
    clearance: np.ndarray, frame_pos: np.ndarray, feet: list[list[int]], dt: float
) -> np.ndarray:
    """Whether each foot is low and still at each step (2, T): its lowest point (from
    ``clearance`` (T, nbody) m) within :data:`STANCE_HEIGHT` of the floor and its slower
    body (``frame_pos`` (T, nbody, 3) m, world, every ``dt`` s) slower than
    :data:`STANCE_SPEED` horizontally, whichever foot is the lower."""
    lowest = np.stack([clearance[:, bodies].min(axis=1) for bodies in feet])
    speed = np.stack([np.linalg.norm(np.gradient(frame_pos[:, bodies, :2], dt, axis=0),
                                     axis=2).min(axis=1) for bodies in feet])  # fmt: skip
    return (lowest < STANCE_HEIGHT) & (speed < STANCE_SPEED)


def standing_still(
    clearance: np.ndarray, frame_pos: np.ndarray, feet: list[list[int]], dt: float
) -> np.ndarray:
    """Whether the body stands on both feet at each step (T,): both low and still
    (:func:`still_feet`; same arguments) for at least :data:`STANDING_TIME` s on end, as
    in quiet standing, a squat or a landing, and not in a gait's brief double support."""
    both = still_feet(clearance, frame_pos, feet, dt).all(axis=0)
    out = np.zeros_like(both)
    for start, stop in true_runs(both):
        if (stop - start) * dt >= STANDING_TIME:
            out[start:stop] = True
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
    return (lowest <= lowest[::-1]) & still_feet(clearance, frame_pos, feet, dt)


def _share(angle: np.ndarray, limit: float) -> np.ndarray:
    """How much (T,) of a tilt ``angle`` (T,) rad to take away: all of it up to ``limit``
    rad, none from twice that, linearly in between."""
    return np.clip(2.0 - np.abs(angle) / limit, 0.0, 1.0)


def _foot_box(model: mujoco.MjModel, body: int) -> int | None:
    """The colliding box geom of ``body`` (a calcaneus), None without one."""
    boxes = [g for g in colliding_geoms(model, body)
             if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]  # fmt: skip
    return int(boxes[0]) if boxes else None


def _box_normal(axes: np.ndarray) -> np.ndarray:
    """The upward normal (..., 3) of the face nearest the floor of boxes with world axes
    ``axes`` (..., 3, 3) (columns)."""
    up = np.abs(axes[..., 2, :]).argmax(axis=-1)
    normal = np.take_along_axis(axes, up[..., None, None], axis=-1)[..., 0]
    return normal * np.sign(normal[..., 2:3])


def level_normals(
    model: mujoco.MjModel, body: int, frame_mat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For ``body`` (a calcaneus) at world orientations ``frame_mat`` (T, 3, 3): the
    upward normal (T, 3), world, of the face of its box nearest the floor, and the normal
    (T, 3) that face should have: its own with its pitch (heel to toe) taken away up to
    :data:`LEVEL_PITCH` and its roll (sideways) up to :data:`LEVEL_ROLL`, each blended out
    up to twice that. Without a box, both straight up."""
    geom = _foot_box(model, body)
    if geom is None:
        up = np.tile([0.0, 0.0, 1.0], (len(frame_mat), 1))
        return up, up
    local = np.zeros(9)
    mujoco.mju_quat2Mat(local, model.geom_quat[geom])
    axes = frame_mat @ local.reshape(3, 3)
    normal = _box_normal(axes)
    heading = axes[np.arange(len(axes)), :, np.abs(axes[:, 2]).argmin(axis=1)]
    heading[:, 2] = 0.0
    heading /= np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-12)
    across = np.cross([0.0, 0.0, 1.0], heading)
    along, side = (normal * heading).sum(axis=1), (normal * across).sum(axis=1)
    pitch, roll = np.arctan2(along, normal[:, 2]), np.arctan2(side, normal[:, 2])
    target = normal - (_share(pitch, LEVEL_PITCH) * along)[:, None] * heading
    target -= (_share(roll, LEVEL_ROLL) * side)[:, None] * across
    return normal, target / np.linalg.norm(target, axis=1, keepdims=True)


def sink_depth(clearance: float) -> float:
    """How far (m) to lower a standing foot whose lowest point is ``clearance`` m above the
    floor (negative: to raise one that far in it): not at all within
    :data:`PLANTED_HEIGHT`, all the way from twice that, and a linear blend of the two in
    between (so that the change is continuous)."""
    return clearance * min(max(abs(clearance) / PLANTED_HEIGHT - 1.0, 0.0), 1.0)


def planted_stance(
    model: mujoco.MjModel,
    mapping,
    qpos: np.ndarray,
    frames: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
) -> np.ndarray:
    """``qpos`` (T, nq) with each stance foot lowered onto the floor (or raised onto it, a
    still foot in it: a seated body's, :func:`~.reference.floor_lift`) and held where it
    stood (see the module doc); ``frames``: the world position (T, nbody, 3), orientation
    (T, nbody, 3, 3) and clearance (T, nbody) of every body at ``qpos``
    (:func:`~skel2mjcf.tracking.reference.body_frames`); ``model`` is the scene's compiled
    model, ``mapping`` its PoseMapping, ``dt`` s between rows."""
    frame_pos, frame_mat, clearance = frames
    change = np.zeros((len(qpos), model.nv))
    legs = [LegSolver(model, mapping, side) for side in SIDES]
    feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
    # a foot in the floor is the reference of a seated body, whose feet the lift out of the
    # floor left in it (:func:`~.reference.floor_lift`): both feet go onto the floor; so do
    # both feet of a body standing on them (:func:`standing_still`: a squat, quiet standing,
    # a landing), where the higher one would otherwise hover and carry nothing
    still = still_feet(clearance, frame_pos, feet, dt)
    sunk = np.stack([clearance[:, bodies].min(axis=1) < 0.0 for bodies in feet])
    stance = stance_mask(clearance, frame_pos, feet, dt) | (sunk & still)
    # ... where the leg can put it: a foot it cannot reach (the knee straight) stays
    only_standing = standing_still(clearance, frame_pos, feet, dt) & ~stance
    standing = stance | only_standing
    for bodies, stands, leg, extra in zip(feet, standing, legs, only_standing, strict=True):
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
        missed = np.linalg.norm(leg.chain.frames(solved)[0] - positions, axis=1)
        unreached = extra[rows] & (missed > PLANTED_HEIGHT)
        solved[unreached] = qpos[rows][unreached]
        change[rows[:, None], leg.vel] = solved[:, leg.adr] - qpos[rows][:, leg.adr]
    return _smoothly_changed(qpos, change, legs, dt)


def _smoothly_changed(
    qpos: np.ndarray, change: np.ndarray, legs: list[LegSolver], dt: float
) -> np.ndarray:
    """``qpos`` (T, nq) with the legs' hinges changed by ``change`` (T, nv), smoothed in
    time by a Gaussian of :data:`SMOOTHING` s (rows ``dt`` s apart)."""
    change = gaussian_filter1d(change, SMOOTHING / dt, axis=0, mode="nearest")
    out = np.array(qpos)
    for leg in legs:
        out[:, leg.adr] += change[:, leg.vel]
    return out


def _lowest(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> float:
    """Lowest world z (m) of ``geoms`` at the configuration in ``data`` (kinematics run
    here)."""
    mujoco.mj_kinematics(model, data)
    return min(geom_lowest_z(model, data, g) for g in geoms)


def level_feet(
    model: mujoco.MjModel,
    mapping,
    qpos: np.ndarray,
    frames: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
) -> np.ndarray:
    """``qpos`` (T, nq) with the feet of a standing body (:func:`standing_still`) turned at
    their ankle and subtalar joints so that each calcaneus box stands flat (:func:`level_normals`;
    see the module doc), by :data:`IK_ITERATIONS` Gauss-Newton steps on the box's normal
    (within the joints' ranges; none that lifts a foot on its toes out of its stance), the
    changes smoothed in time (:data:`SMOOTHING`); the rest of the leg is left alone (a
    straight knee in quiet standing is at its limit, where the whole leg's inverse
    kinematics is singular). Arguments as for :func:`planted_stance`."""
    frame_pos, frame_mat, clearance = frames
    change = np.zeros((len(qpos), model.nv))
    legs = [LegSolver(model, mapping, side) for side in SIDES]
    feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    standing = standing_still(clearance, frame_pos, feet, dt)
    for leg, bodies in zip(legs, feet, strict=True):
        geom = _foot_box(model, leg.body)
        normals, targets = level_normals(model, leg.body, frame_mat[:, leg.body])
        colliding = colliding_geoms(model, bodies)
        rows = np.flatnonzero(
            standing & (np.linalg.norm(np.cross(normals, targets), axis=1) > 1e-6)
        )
        if geom is None or rows.size == 0:
            continue
        joints = [IK_LEG_DOFS.index(name) for name in ("ankle_angle", "subtalar_angle")]
        adr, vel = leg.adr[joints], leg.vel[joints]
        low, high = leg.low[joints], leg.high[joints]
        for i in rows:
            data.qpos[:] = qpos[i]
            before = _lowest(model, data, colliding)
            for _ in range(IK_ITERATIONS):
                mujoco.mj_kinematics(model, data)
                mujoco.mj_comPos(model, data)
                normal = _box_normal(data.geom_xmat[geom].reshape(3, 3))
                turn = np.cross(normal, targets[i])  # the small rotation still needed
                mujoco.mj_jacBody(model, data, None, jac, leg.body)
                # a turn about the normal leaves it where it is: solve across it only
                across = np.eye(3) - np.outer(normal, normal)
                step = np.linalg.lstsq(across @ jac[:, vel], across @ turn, rcond=None)[0]
                data.qpos[adr] = np.clip(data.qpos[adr] + step, low, high)
            # a foot on its toes is not turned out of its stance (see the module doc)
            calcaneus, toes = clearance[i, bodies]
            lifted = _lowest(model, data, colliding) - before
            if toes >= calcaneus or toes + lifted < STANCE_HEIGHT:
                change[i, vel] = data.qpos[adr] - qpos[i, adr]
    return _smoothly_changed(qpos, change, legs, dt)
