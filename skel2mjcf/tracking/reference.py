"""The reference a tracker follows: a clip resampled at the simulation or control timestep.

The clip's poses and translations (pelvis angles unwrapped along time) are interpolated
with a cubic spline (C², so the reference accelerations the inverse dynamics needs are
continuous; linear interpolation would put impulses at every clip frame) at every
timestep ``dt``, mapped exactly to MuJoCo ``qpos`` (coupled slides included) and replayed
kinematically (:func:`skel2mjcf.motion.replay.replay`: ``qvel`` and ``qacc`` by central
differences on the configuration manifold). ``body_pos`` are the kinematic positions of the 24 SKEL
bodies (MuJoCo world, Z up, metres): the targets the tracking error is measured against.

A clip's feet are put on the floor by its skin, while the simulation stands on the
collision geoms, which can reach lower (a rigid toe box when the heel rises, a heel box
corner). A reference that pushes a geom into the floor makes the controller fight the
contact, so the state the controller follows (``qpos``, ``qvel``, ``qacc``) is made
contact-consistent: a toe box that would sink into the floor gets the toe (mtp) angle that
puts it on the floor instead (:func:`toes_on_floor`; the toe joint centre, which the
tracking error measures, does not move), and then the whole body is lifted, frame by
frame, by how deep its lowest colliding geom would still be below ``z = 0`` (smoothed over
``LIFT_SMOOTHING`` s so that it adds no jerk). ``body_pos`` stays the clip's own.

A body that stands or sits still gets its supports too: the feet of a body standing on
both are turned flat onto the floor first (:func:`~.stance.level_feet`), a standing body
that then hovers is lowered onto its feet, a seated one onto its seat, whose feet are then
put on the floor by the legs rather than the body lifted off the seat by them
(:func:`floor_lift`). Heights are measured from the surface under each geom, the floor or
a prop's top (:mod:`.supports`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from skel2mjcf.mjcf.scene import colliding_geoms, geom_lowest_z
from skel2mjcf.motion import replay
from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.resample import unwrap_pelvis
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES
from skel2mjcf.tracking.balance import (
    FOOT,
    IK_DAMPING,
    IK_LEG_DOFS,
    LATERAL_AXIS,
    OFFSET_IK_DAMPING,
    SIDES,
    centre_of_mass,
    keep_feet,
    lateral_shift,
    support_centres,
    zero_moment_point,
)
from skel2mjcf.tracking.stance import (
    PLANTED_HEIGHT,
    STANCE_HEIGHT,
    level_feet,
    planted_stance,
    standing_still,
)
from skel2mjcf.tracking.supports import support_heights

MIN_FRAMES = 4
#: SKEL DOF ids of the legs' hinges the balance shift re-solves.
LEG_POSE_DOFS = [DOF_NAMES.index(f"{n}_{s}") for n in IK_LEG_DOFS for s in ("r", "l")]
#: Depth (m) below which a toe box counts as in the floor; the grid of toe angles and the
#: bisection steps that find the toe angle putting it on the floor.
TOE_TOLERANCE = 1e-4
TOE_GRID = 37
TOE_BISECTIONS = 12
#: Time scale (s) of the lift that keeps the followed reference's geoms out of the floor.
LIFT_SMOOTHING = 0.03
#: The bodies a seated body rests on.
SEATED_BODIES = ("pelvis", "femur_r", "femur_l")


@dataclass(frozen=True)
class ReferenceMotion:
    """Reference states every ``dt`` seconds.

    ``qpos`` (T, nq), ``qvel``/``qacc`` (T, nv): the followed state, lifted by ``lift``
    (T,) m and shifted sideways by ``shift`` (T,) m; ``poses`` (T, 46) rad, ``trans``
    (T, 3) m: the clip's, interpolated;
    ``body_pos`` (T, 24, 3) m: the clip's SKEL joints (not lifted); ``frame_pos``
    (T, nbody, 3), ``frame_mat`` (T, nbody, 3, 3) and ``clearance`` (T, nbody) m: every
    body frame of the followed state and how high its lowest colliding point is above the
    floor.
    """

    dt: float
    lift: np.ndarray
    shift: np.ndarray
    poses: np.ndarray
    trans: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    body_pos: np.ndarray
    frame_pos: np.ndarray
    frame_mat: np.ndarray
    clearance: np.ndarray
    root_offset: np.ndarray | None = None

    @property
    def n_steps(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Time of each reference state, seconds from the clip's first frame (T,)."""
        return np.arange(self.n_steps) * self.dt


def body_ids(model: mujoco.MjModel) -> np.ndarray:
    """MuJoCo body ids of the 24 SKEL joints, in SKEL joint order."""
    return np.array([model.body(name).id for name in JOINT_NAMES])


def body_positions(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """World positions (T, 24, 3) of the SKEL bodies for each row of ``qpos`` (kinematics)."""
    return replay.body_positions(model, qpos)[:, body_ids(model)]


def geoms_lowest_z(
    model: mujoco.MjModel, geoms: np.ndarray, xpos: np.ndarray, xmat: np.ndarray
) -> np.ndarray:
    """Lowest world z (T, n) m of each geom of ``geoms`` (n,) at T poses, from their world
    positions ``xpos`` (T, n, 3) and orientations ``xmat`` (T, n, 3, 3): what
    :func:`~skel2mjcf.mjcf.scene.geom_lowest_z` gives for one pose, for all poses at once
    (a box's, cylinder's or ellipsoid's from its bounding box's corners)."""
    out = np.empty(xpos.shape[:2])
    for k, g in enumerate(geoms):
        height, up = xpos[:, k, 2], xmat[:, k, 2]  # z of the centre, the world z row
        size, kind = model.geom_size[g], model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            out[:, k] = height - size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            out[:, k] = height - np.abs(up[:, 2]) * size[1] - size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[g]
            adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            out[:, k] = height + (up @ model.mesh_vert[adr : adr + num].T).min(axis=1)
        else:
            half = size if kind != mujoco.mjtGeom.mjGEOM_CYLINDER else size[[0, 0, 1]]
            out[:, k] = height - np.abs(up) @ half
    return out


def body_frames(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, ...]:
    """For each ``qpos`` row: world position (T, nbody, 3) and orientation (T, nbody, 3, 3)
    of every body frame, and each body's clearance (T, nbody): the height of its lowest
    colliding geom point above the surface under it, the floor's ``z = 0`` or a prop's top
    (:func:`~.supports.support_heights`, from the geom's centre; inf for a body without
    colliding geoms)."""
    data = mujoco.MjData(model)
    n = len(qpos)
    pos = np.empty((n, model.nbody, 3))
    mat = np.empty((n, model.nbody, 3, 3))
    colliding = colliding_geoms(model)
    geom_pos = np.empty((n, colliding.size, 3))
    geom_mat = np.empty((n, colliding.size, 3, 3))
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        pos[i] = data.xpos
        mat[i] = data.xmat.reshape(-1, 3, 3)
        geom_pos[i] = data.geom_xpos[colliding]
        geom_mat[i] = data.geom_xmat[colliding].reshape(-1, 3, 3)
    clearance = np.full((n, model.nbody), np.inf)
    lowest = geoms_lowest_z(model, colliding, geom_pos, geom_mat)
    lowest -= support_heights(model, np.concatenate([geom_pos[..., :2], lowest[..., None]], -1))
    for k, g in enumerate(colliding):
        body = model.geom_bodyid[g]
        clearance[:, body] = np.minimum(clearance[:, body], lowest[:, k])
    return pos, mat, clearance


def spline_clip(clip: MotionClip, dt: float) -> MotionClip:
    """``clip`` interpolated by cubic splines at ``1/dt`` Hz over ``[0, duration]``."""
    if clip.n_frames < MIN_FRAMES:
        raise ValueError(f"clip {clip.source!r} has {clip.n_frames} frames; tracking needs "
                         f"at least {MIN_FRAMES}")  # fmt: skip
    times = np.arange(int(np.floor(clip.duration / dt + 1e-9)) + 1) * dt
    poses = CubicSpline(clip.times, unwrap_pelvis(clip.poses), axis=0)(times)
    trans = CubicSpline(clip.times, clip.trans, axis=0)(times)
    betas = clip.betas
    if betas.ndim == 2:
        betas = CubicSpline(clip.times, betas, axis=0)(times)
    return clip.replace(poses=poses, trans=trans, betas=betas, fps=1.0 / dt)


def smooth_envelope(values: np.ndarray, width: float) -> np.ndarray:
    """A smooth curve (T,) at least as large as the non-negative ``values`` (T,) almost
    everywhere (to 0.2 %): a running maximum over ±3·``width`` samples, then a Gaussian of
    ``width``."""
    width = max(1.0, float(width))
    widened = maximum_filter1d(values, 6 * round(width) + 1)
    return gaussian_filter1d(widened, width, mode="nearest")


def floor_lift(
    model: mujoco.MjModel, qpos: np.ndarray, dt: float, lower_standing: bool = False
) -> np.ndarray:
    """Upward shift (T,) m that keeps the colliding geoms of each ``qpos`` row above the
    surface under them (the floor, a prop): the smooth envelope (:func:`smooth_envelope`,
    :data:`LIFT_SMOOTHING` s) of the penetration depth. With ``lower_standing``, a body
    that stands or sits is put on its support instead of hovering over it (a negative
    shift, smoothed by a Gaussian of the same width; up to :data:`~.stance.STANCE_HEIGHT`):
    a body standing on both feet (:func:`~.stance.standing_still`) by its lowest point (its
    feet would otherwise carry no load, and a straight stance knee cannot lower them), a
    seated one (one of :data:`SEATED_BODIES` within that height of its support) by those
    bodies, and a seated body is lifted only by what its other bodies than the feet need:
    the feet it leaves in the floor are put on it by :func:`~.stance.planted_stance`, the
    knees bent."""
    frame_pos, _, clearance = body_frames(model, qpos)
    lowest = clearance.min(axis=1)
    hover = np.zeros(len(qpos))
    if lower_standing:
        feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
        seat = clearance[:, [model.body(b).id for b in SEATED_BODIES]].min(axis=1)
        seated = seat < STANCE_HEIGHT
        rest = np.delete(clearance, np.ravel(feet), axis=1).min(axis=1)
        standing = standing_still(clearance, frame_pos, feet, dt) & ~seated
        hover = np.where(standing, lowest, np.where(seated, seat, 0.0))
        lowest = np.where(seated, rest, lowest)
    width = LIFT_SMOOTHING / dt
    lift = smooth_envelope(np.maximum(0.0, -lowest), width)
    return lift - gaussian_filter1d(np.clip(hover, 0.0, STANCE_HEIGHT), width, mode="nearest")


def toes_on_floor(clip: MotionClip, built, model: mujoco.MjModel) -> MotionClip:
    """``clip`` with the toe angle changed, in the frames where a toe collision box would be
    below the floor, to the nearest angle within the DOF range that keeps the box on or
    above it (found on a grid of :data:`TOE_GRID` angles, refined by bisection), or to the
    angle that brings it highest when none does. The changes are then smoothed in time
    (:func:`smooth_envelope` of each sign, :data:`LIFT_SMOOTHING` s), so that a toe lets go
    of the floor gradually instead of snapping back at toe-off."""
    poses = np.array(clip.poses)
    qpos = built.mapping.qpos_from_skel(poses, clip.trans)
    data = mujoco.MjData(model)
    for side in ("r", "l"):
        dof = DOF_NAMES.index(f"mtp_angle_{side}")
        adr, scale = built.mapping.hinge_adr[dof], built.mapping.hinge_scale[dof]
        geoms = colliding_geoms(model, model.body(f"toes_{side}").id)
        if not geoms.size:
            continue
        grid = np.linspace(*DOF_RANGES[dof], TOE_GRID)

        def lowest(frame: int, angle: float, adr=adr, scale=scale, geoms=geoms) -> float:
            data.qpos[:] = qpos[frame]
            data.qpos[adr] = angle * scale
            mujoco.mj_kinematics(model, data)
            return min(geom_lowest_z(model, data, g) for g in geoms)

        for frame in range(clip.n_frames):
            start = poses[frame, dof]
            if lowest(frame, start) > -TOE_TOLERANCE:
                continue
            heights = np.array([lowest(frame, a) for a in grid])
            feasible = np.flatnonzero(heights >= 0)
            if feasible.size == 0:
                poses[frame, dof] = grid[np.argmax(heights)]
                continue
            inside = grid[feasible[np.argmin(np.abs(grid[feasible] - start))]]
            outside = start
            for _ in range(TOE_BISECTIONS):
                middle = 0.5 * (inside + outside)
                if lowest(frame, middle) < 0:
                    outside = middle
                else:
                    inside = middle
            poses[frame, dof] = inside
        change = poses[:, dof] - clip.poses[:, dof]
        width = LIFT_SMOOTHING * clip.fps
        poses[:, dof] = (
            clip.poses[:, dof]
            + smooth_envelope(np.maximum(change, 0), width)
            - (smooth_envelope(np.maximum(-change, 0), width))
        )
    return clip.replace(poses=poses)


def with_leg_poses(clip: MotionClip, mapping, qpos: np.ndarray) -> MotionClip:
    """``clip`` with the leg hinges (:data:`LEG_POSE_DOFS`) of ``qpos`` (T, nq), one row per
    frame."""
    poses, _ = mapping.skel_from_qpos(qpos)
    legs = np.isin(np.arange(poses.shape[1]), LEG_POSE_DOFS)
    return clip.replace(poses=np.where(legs, poses, clip.poses))


@dataclass(frozen=True)
class FollowedPath:
    """The stages of a reference that no root offset changes (:func:`followed_path`), so
    that the residual reduction's passes, which each move the root anew, compute them
    once: ``clip`` the clip splined at every ``dt`` s; ``followed`` the followed clip (toes
    on the floor, stance legs planted) and ``trans`` (T, 3) m, SKEL world, its root path
    (smoothed, lifted by ``lift`` (T,) m, shifted sideways by ``shift`` (T,) m when
    ``balance``); ``planted`` (T, nq) the followed state before the sideways shift, whose
    feet the shifted body keeps; ``body_pos`` (T, 24, 3) m the clip's SKEL joints."""

    dt: float
    clip: MotionClip
    followed: MotionClip
    trans: np.ndarray
    lift: np.ndarray
    shift: np.ndarray
    planted: np.ndarray
    body_pos: np.ndarray
    balance: bool


def followed_path(
    clip: MotionClip,
    built,
    model: mujoco.MjModel,
    dt: float,
    root_smoothing: float = 0.0,
    balance: bool = False,
    out_of_floor: bool = True,
) -> FollowedPath:
    """The offset-free stages of :func:`reference_motion` (same arguments)."""
    fine = spline_clip(clip, dt)
    qpos = built.mapping.qpos_from_skel(fine.poses, fine.trans)
    toes = spline_clip(toes_on_floor(clip, built, model), dt) if out_of_floor else fine
    trans = np.array(fine.trans)
    if root_smoothing > 0:
        trans = gaussian_filter1d(trans, root_smoothing / dt, axis=0, mode="nearest")
    lift = np.zeros(len(trans))
    if out_of_floor:
        standing = built.mapping.qpos_from_skel(toes.poses, trans)
        standing = level_feet(model, built.mapping, standing, body_frames(model, standing), dt)
        toes = with_leg_poses(toes, built.mapping, standing)
        lift = floor_lift(model, built.mapping.qpos_from_skel(toes.poses, trans), dt, True)
    trans[:, 1] += lift  # SKEL y is up
    shift = np.zeros(len(trans))
    planted = built.mapping.qpos_from_skel(toes.poses, trans)
    if out_of_floor:
        planted = planted_stance(model, built.mapping, planted, body_frames(model, planted), dt)
        toes = with_leg_poses(toes, built.mapping, planted)
    if balance:
        clearance = body_frames(model, planted)[2]
        zmp, factor = zero_moment_point(
            centre_of_mass(model, planted), dt, float(np.linalg.norm(model.opt.gravity))
        )
        centres, supported = support_centres(model, planted, clearance, PLANTED_HEIGHT)
        shift = lateral_shift(zmp, factor, centres, supported, dt)
        trans[:, LATERAL_AXIS] += shift  # the MuJoCo and SKEL x axes coincide
    return FollowedPath(dt, fine, toes, trans, lift, shift, planted,
                        body_positions(model, qpos), balance)  # fmt: skip


def offset_reference(
    path: FollowedPath, built, model: mujoco.MjModel, root_offset: np.ndarray | None = None
) -> ReferenceMotion:
    """The reference of ``path`` with the root moved further by ``root_offset`` (T, 3) m,
    MuJoCo world (see :func:`reference_motion`)."""
    trans, followed = np.array(path.trans), path.followed
    if root_offset is not None:
        trans += root_offset[:, [0, 2, 1]] * [1.0, 1.0, -1.0]  # MuJoCo (x, y, z) = SKEL (x, -z, y)
    if path.balance or root_offset is not None:
        shifted = built.mapping.qpos_from_skel(followed.poses, trans)
        damping = IK_DAMPING if root_offset is None else OFFSET_IK_DAMPING
        kept = keep_feet(model, built.mapping, shifted, path.planted, damping)
        followed = with_leg_poses(followed, built.mapping, kept)
    trajectory = replay.replay(followed.replace(trans=trans), built, model)
    return ReferenceMotion(
        path.dt, path.lift, path.shift, np.asarray(path.clip.poses), np.asarray(path.clip.trans),
        trajectory.qpos, trajectory.qvel, trajectory.qacc, path.body_pos,
        *body_frames(model, trajectory.qpos), root_offset,
    )  # fmt: skip


def reference_motion(
    clip: MotionClip,
    built,
    model: mujoco.MjModel,
    dt: float,
    root_smoothing: float = 0.0,
    balance: bool = False,
    root_offset: np.ndarray | None = None,
    out_of_floor: bool = True,
) -> ReferenceMotion:
    """The reference of ``clip`` for the built model ``built`` (compiled as ``model``).

    ``root_smoothing`` (s, 0: off) low-passes the followed root translation with a Gaussian
    of that width: a clip whose root height is solved frame by frame from the lowest foot
    point can dip and rebound within a few frames when the support passes from one foot to
    the other, a vertical acceleration of several g that no ground force can produce.
    ``balance`` shifts the followed root sideways so that its zero-moment point lies over
    the planted feet (:mod:`skel2mjcf.tracking.balance`). ``root_offset`` (T, 3) m, MuJoCo
    world, one row per step, moves the followed root further (the residual reduction of
    :mod:`skel2mjcf.tracking.consistency`); with either the leg joints are re-solved so that
    the feet keep the clip's poses (with ``root_offset``, by the more damped inverse
    kinematics of :data:`~skel2mjcf.tracking.balance.OFFSET_IK_DAMPING`). ``out_of_floor``
    (default) makes the followed state contact-consistent (:func:`toes_on_floor`,
    :func:`floor_lift`); without it the followed state is the clip's own (before any
    smoothing, balance or offset). It is :func:`offset_reference` of
    :func:`followed_path`: a caller trying several offsets computes the path once.

    This is the one reference pipeline of the package: the tracker and dm_control's
    ``Track`` task (:mod:`skel2mjcf.dm_control.tasks.trajectory`) both follow it."""
    path = followed_path(clip, built, model, dt, root_smoothing, balance, out_of_floor)
    return offset_reference(path, built, model, root_offset)
