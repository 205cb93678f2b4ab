"""The tracking reference's stages one by one, on small models and clips built here: geom
heights against their corners, clearances by hand, the spline, the envelope against a
direct running maximum and Gaussian, the floor lift of standing and seated bodies, the
toes put on the floor, and the followed path's smoothing, balance shift and root offset.

The walk's body is built once, at import: building it runs nothing of the reference
module, so a mutation run, which imports this module once, does not rebuild it for every
mutant."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import brentq
from tracking_fixtures import standing_clip, walk, walk_body

from skel2mjcf.mjcf.scene import geom_lowest_z
from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, NUM_BETAS, NUM_DOFS
from skel2mjcf.tracking.balance import (
    IK_DAMPING,
    OFFSET_IK_DAMPING,
    centre_of_mass,
    keep_feet,
    support_centres,
    zero_moment_point,
)
from skel2mjcf.tracking.reference import (
    LEG_POSE_DOFS,
    LIFT_SMOOTHING,
    TOE_GRID,
    body_frames,
    body_positions,
    floor_lift,
    followed_path,
    geoms_lowest_z,
    offset_reference,
    reference_motion,
    smooth_envelope,
    spline_clip,
    toes_on_floor,
    with_leg_poses,
)
from skel2mjcf.tracking.stance import PLANTED_HEIGHT
from skel2mjcf.tracking.tracker import scene_model

BODY = walk_body()
MODEL, _ = scene_model(BODY)  # the tracking scene: the body over a floor
MTP = [DOF_NAMES.index(f"mtp_angle_{side}") for side in "rl"]
FEET = [MODEL.body(f"{b}_{side}").id for side in "rl" for b in ("calcn", "toes")]
DT = 0.002


def _compile(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


def _kinematics(model: mujoco.MjModel, qpos: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return data


# --- geom heights -------------------------------------------------------------------------

#: One free body per geom type, each shape's sizes all different.
SHAPES = """
<mujoco>
  <asset>
    <mesh name="wedge" vertex="0 0 0  0.08 0 0  0 0.05 0  0.01 0.02 0.11  -0.03 0.04 0.02"/>
  </asset>
  <worldbody>
    <body><freejoint/><geom type="sphere" size="0.05"/></body>
    <body><freejoint/><geom type="capsule" size="0.03 0.08"/></body>
    <body><freejoint/><geom type="box" size="0.02 0.05 0.09"/></body>
    <body><freejoint/><geom type="cylinder" size="0.04 0.07"/></body>
    <body><freejoint/><geom type="ellipsoid" size="0.03 0.06 0.1"/></body>
    <body><freejoint/><geom type="mesh" mesh="wedge"/></body>
  </worldbody>
</mujoco>
"""


def _corner_lowest_z(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """The lowest z of geom ``g`` from its points: a sphere's centre less its radius, a
    capsule's lower segment end less its radius, a mesh's vertices, and the 8 corners of
    the bounding box of any other shape (a cylinder's: radius, radius, half-height)."""
    pos, mat = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
    size, kind = model.geom_size[g], model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return pos[2] - size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        ends = pos + np.outer([-size[1], size[1]], mat[:, 2])
        return ends[:, 2].min() - size[0]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[g]
        verts = model.mesh_vert[model.mesh_vertadr[mesh] :][: model.mesh_vertnum[mesh]]
        return (pos + verts @ mat.T)[:, 2].min()
    half = size if kind != mujoco.mjtGeom.mjGEOM_CYLINDER else size[[0, 0, 1]]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return (pos + (signs * half) @ mat.T)[:, 2].min()


def test_geom_heights_are_those_of_their_corners_at_every_pose() -> None:
    """Each shape's lowest point at 5 random poses, computed for all poses at once and for a
    shuffled choice of geoms, is the one its corners (or vertices) give one pose at a time,
    and the one-pose function of the scene module agrees."""
    model = _compile(SHAPES)
    rng = np.random.default_rng(3)
    geoms = np.array([5, 2, 0, 4, 1, 3])
    xpos, xmat, expected = [], [], []
    for _ in range(5):
        qpos = np.zeros(model.nq)
        for b in range(model.nbody - 1):
            quat = rng.normal(size=4)
            qpos[7 * b : 7 * b + 7] = [*rng.uniform(-1, 1, 3), *(quat / np.linalg.norm(quat))]
        data = _kinematics(model, qpos)
        xpos.append(data.geom_xpos[geoms])
        xmat.append(data.geom_xmat[geoms].reshape(-1, 3, 3))
        expected.append([_corner_lowest_z(model, data, g) for g in geoms])
        np.testing.assert_allclose([geom_lowest_z(model, data, g) for g in geoms],
                                   expected[-1], atol=1e-12)  # fmt: skip
    lowest = geoms_lowest_z(model, geoms, np.array(xpos), np.array(xmat))
    assert lowest.shape == (5, 6)
    np.testing.assert_allclose(lowest, expected, atol=1e-12)
    # the poses differ enough that no shape's height is the same at two of them
    assert np.diff(np.sort(lowest, axis=0), axis=0).min() > 1e-3


# --- clearances ---------------------------------------------------------------------------

#: A floor, a box prop (top at z = 0.4 over |x - 1|, |y| ≤ 0.3) and four free bodies: one
#: colliding sphere with a lower non-colliding one, one geom colliding by conaffinity alone
#: and one by contype alone, one body without geoms and one with only a non-colliding geom.
CLEARANCE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <geom name="prop_0_box" type="box" pos="1 0 0.2" size="0.3 0.3 0.2"/>
    <body name="ball">
      <freejoint/>
      <geom type="sphere" size="0.05"/>
      <geom type="sphere" size="0.05" pos="0 0 -0.2" contype="0" conaffinity="0"/>
    </body>
    <body name="pair">
      <freejoint/>
      <geom type="sphere" size="0.04" contype="0" conaffinity="1"/>
      <geom type="box" size="0.1 0.1 0.02" pos="0.3 0 0.1" contype="1" conaffinity="0"/>
    </body>
    <body name="empty"><freejoint/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
    <body name="ghost">
      <freejoint/>
      <geom type="sphere" size="0.1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def _free_rows(positions: list[list[tuple[float, float, float]]]) -> np.ndarray:
    """qpos rows of free bodies at the given positions, unrotated."""
    return np.array([np.concatenate([[*p, 1.0, 0.0, 0.0, 0.0] for p in row])
                     for row in positions])  # fmt: skip


def test_clearance_of_each_body_by_hand() -> None:
    """A body's clearance is its lowest colliding geom's height over the floor, or over a
    prop's top where it is above one; non-colliding geoms and the world's own are left out,
    a body without colliding geoms has none (inf); the frames are MuJoCo's."""
    model = _compile(CLEARANCE)
    qpos = _free_rows([
        [(0, 0, 0.30), (0, 0, 0.50), (0, 2, 1), (0, -2, 1)],
        [(1, 0, 0.47), (1.1, 0.1, 0.45), (0, 2, 0.5), (0, -2, 0.05)],
        [(3, 0, 0.02), (-1, 0, 0.03), (0, 2, 0.1), (0, -2, -0.5)],
    ])  # fmt: skip
    pos, mat, clearance = body_frames(model, qpos)
    ball, pair = model.body("ball").id, model.body("pair").id
    expected = np.full((3, model.nbody), np.inf)
    # ball: its sphere (radius 0.05); over the prop's top (0.4) in the second row
    expected[:, ball] = [0.30 - 0.05, 0.47 - 0.05 - 0.4, 0.02 - 0.05]
    # pair: the lower of its sphere (0.04) and its box (centre 0.1 up, half-height 0.02);
    # the box is at x = 1.4, beyond the prop's edge, in the second row
    expected[:, pair] = [0.50 - 0.04, min(0.45 - 0.04 - 0.4, 0.45 + 0.08), 0.03 - 0.04]
    np.testing.assert_allclose(clearance, expected, atol=1e-12)
    for row, q in enumerate(qpos):
        data = _kinematics(model, q)
        np.testing.assert_allclose(pos[row], data.xpos, atol=1e-15)
        np.testing.assert_allclose(mat[row], data.xmat.reshape(-1, 3, 3), atol=1e-15)


def test_a_model_without_colliding_body_geoms_has_no_clearance() -> None:
    model = _compile(
        '<mujoco><worldbody><geom type="plane" size="1 1 0.1"/><body><freejoint/>'
        '<geom size="0.1" contype="0" conaffinity="0"/></body></worldbody></mujoco>'
    )
    _, _, clearance = body_frames(model, _free_rows([[(0, 0, 1)], [(0, 0, -1)]]))
    assert clearance.shape == (2, 2) and np.all(np.isinf(clearance))


# --- the spline ---------------------------------------------------------------------------

#: Coefficients (4, 46), (4, 3), (4, 10) of the cubics of time of the spline's test clip.
CUBIC = [0.1 * np.random.default_rng(7).normal(size=(4, n)) for n in (NUM_DOFS, 3, NUM_BETAS)]


def _cubic(coefficients: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.polynomial.polynomial.polyval(t, coefficients).T


def _cubic_clip(n_frames: int, fps: float, betas_per_frame: bool = False) -> MotionClip:
    """A clip whose every pose, translation (and shape) is a cubic of time (:data:`CUBIC`),
    but the pelvis rotation about its first axis, which runs from 3.0 to 3.6 rad and is
    stored wrapped to (-π, π]."""
    t = np.arange(n_frames) / fps
    poses = _cubic(CUBIC[0], t)
    poses[:, 0] = np.angle(np.exp(1j * (3.0 + 1.2 * t)))
    betas = _cubic(CUBIC[2], t) if betas_per_frame else CUBIC[2][0]
    return MotionClip(poses, _cubic(CUBIC[1], t), betas, fps, source="cubic test clip")


def test_spline_is_exact_for_cubics_at_every_step() -> None:
    """Poses, translations and per-frame shapes that are cubics of time come back exact at
    every ``dt`` over the clip's span (the pelvis angle unwrapped), at ``1/dt`` Hz."""
    clip = _cubic_clip(9, 20.0, betas_per_frame=True)  # 0.4 s
    fine = spline_clip(clip, 0.03)
    t = np.arange(14) * 0.03  # 0.39 s is the last step within 0.4 s
    assert fine.n_frames == 14 and fine.fps == pytest.approx(1 / 0.03, rel=1e-12)
    expected = _cubic(CUBIC[0], t)
    expected[:, 0] = 3.0 + 1.2 * t
    np.testing.assert_allclose(fine.poses, expected, atol=1e-9)
    np.testing.assert_allclose(fine.trans, _cubic(CUBIC[1], t), atol=1e-9)
    np.testing.assert_allclose(fine.betas, _cubic(CUBIC[2], t), atol=1e-9)
    assert spline_clip(clip, 0.05).n_frames == 9  # a step that divides the span ends on it
    np.testing.assert_array_equal(spline_clip(_cubic_clip(9, 20.0), 0.03).betas, CUBIC[2][0])


def test_spline_needs_four_frames() -> None:
    assert spline_clip(_cubic_clip(4, 20.0), 0.01).n_frames == 16
    with pytest.raises(ValueError, match=r"'cubic test clip' has 3 frames; .* at least 4"):
        spline_clip(_cubic_clip(3, 20.0), 0.01)


# --- the envelope -------------------------------------------------------------------------


def _direct_envelope(values: np.ndarray, width: float) -> np.ndarray:
    """The running maximum over ±3·round(width) samples, then the Gaussian of ``width``
    samples (at least 1; truncated at 4 widths, the ends held), written out sample by
    sample."""
    width = max(1.0, width)
    reach = 3 * round(width)
    widened = np.array([values[max(0, i - reach) : i + reach + 1].max()
                        for i in range(len(values))])  # fmt: skip
    radius = int(4 * width + 0.5)
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / width) ** 2)
    padded = np.concatenate([np.full(radius, widened[0]), widened, np.full(radius, widened[-1])])
    return np.array([padded[i : i + 2 * radius + 1] @ kernel for i in range(len(values))]) / (
        kernel.sum()
    )


@pytest.mark.parametrize("width", [0.4, 1.0, 2.6, 4.0])
def test_envelope_is_the_widened_maximum_smoothed(width: float) -> None:
    """Spikes (one at each end) come out as the documented running maximum and Gaussian, and
    the curve covers them (to 0.3 %)."""
    values = np.zeros(80)
    values[[0, 17, 18, 40, 79]] = [0.5, 1.0, 0.3, 2.0, 0.7]
    envelope = smooth_envelope(values, width)
    np.testing.assert_allclose(envelope, _direct_envelope(values, width), atol=1e-12)
    assert np.all(envelope >= 0.997 * values)


# --- the floor lift -----------------------------------------------------------------------


def _stick_body(pelvis: float, femur: float, foot: float) -> mujoco.MjModel:
    """A rigid body with the SKEL bodies the floor lift looks at: a pelvis ball (radius
    0.1) whose lowest point is ``pelvis`` m up, thighs whose lowest point is ``femur`` m up
    and feet (calcaneus and toes balls) whose lowest points are ``foot`` m up, at a root
    height of 0."""
    bodies = ""
    for side, y in (("r", -0.1), ("l", 0.1)):
        bodies += f"""
      <body name="femur_{side}" pos="0.1 {y} {femur + 0.05}">
        <geom type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.05"/></body>
      <body name="calcn_{side}" pos="0.3 {y} {foot + 0.03}"><geom size="0.03"/></body>
      <body name="toes_{side}" pos="0.45 {y} {foot + 0.02}"><geom size="0.02"/></body>"""
    return _compile(f"""
<mujoco><worldbody><geom type="plane" size="5 5 0.1"/>
  <body name="pelvis"><freejoint/><geom size="0.1" pos="0 0 {pelvis + 0.1}"/>{bodies}
  </body></worldbody></mujoco>""")


STANDING = (0.8, 0.3, 0.0)  # a standing body's pelvis, thighs and feet heights
SEATED = (0.0, 0.05, -0.01)  # a seated one's: feet a little lower than the seat


def _still_rows(heights: np.ndarray, speed: float = 0.0, dt: float = 0.01) -> np.ndarray:
    """Root poses of the stick body at ``heights`` (T,) m, moving forward at ``speed``."""
    x = speed * dt * np.arange(len(heights))
    return _free_rows([[(xi, 0.0, z)] for xi, z in zip(x, heights, strict=True)])


def test_lift_is_the_envelope_of_the_depth() -> None:
    """A walking body (2 m/s) dipping 4 mm into the floor for 0.1 s is lifted by the
    envelope of the depth over LIFT_SMOOTHING, whether or not standing bodies are
    lowered."""
    model = _stick_body(*STANDING)
    heights = np.full(90, 0.01)
    heights[40:50] = -0.004
    depth = np.where(heights < 0, 0.004, 0.0)
    for lower in (False, True):
        lift = floor_lift(model, _still_rows(heights, speed=2.0), 0.01, lower)
        np.testing.assert_allclose(lift, smooth_envelope(depth, LIFT_SMOOTHING / 0.01),
                                   atol=1e-12)  # fmt: skip
        assert np.all(lift[40:50] >= 0.004 * 0.997) and np.all(lift[:15] == 0.0)


@pytest.mark.parametrize(
    ("shape", "height", "lowered", "not_lowered"),
    [
        (STANDING, 0.01, -0.01, 0.0),  # hovering over its feet: put on them
        (STANDING, -0.004, 0.004, 0.004),  # feet in the floor: lifted out, not further
        (SEATED, 0.005, -0.005, 0.005),  # hovering over its seat: put on it, feet left in
        (SEATED, -0.003, 0.003, 0.013),  # seat in the floor: lifted by the seat's depth only
    ],
)
def test_still_bodies_are_put_on_their_support(
    shape: tuple[float, float, float], height: float, lowered: float, not_lowered: float
) -> None:
    """A body standing or sitting still for 0.6 s at ``height`` over its lowest point (its
    feet or its seat) is shifted by ``lowered`` with ``lower_standing``, by ``not_lowered``
    (out of the floor only) without."""
    model = _stick_body(*shape)
    qpos = _still_rows(np.full(61, height))
    np.testing.assert_allclose(floor_lift(model, qpos, 0.01, True), lowered, atol=1e-12)
    np.testing.assert_allclose(floor_lift(model, qpos, 0.01), not_lowered, atol=1e-12)


def test_a_body_rising_in_its_seat_is_followed_on_it() -> None:
    """A seated body rising slowly from 3 mm in its seat to 20 mm over it (feet 10 mm
    lower) is followed with the seat on its support at each step once it is over it (to
    0.1 mm, away from the start's lift out of the seat), not by one shift for the whole
    clip."""
    model = _stick_body(*SEATED)
    heights = np.linspace(-0.003, 0.02, 61)
    lift = floor_lift(model, _still_rows(heights), 0.01, True)
    np.testing.assert_allclose((heights + lift)[35:50], 0.0, atol=1e-4)
    assert np.all(heights[:5] + lift[:5] >= -1e-4)


def test_a_moving_body_is_not_lowered() -> None:
    """Low feet moving at 2 m/s are a gait, not a stance: the body is left hovering."""
    model = _stick_body(*STANDING)
    assert np.all(floor_lift(model, _still_rows(np.full(61, 0.01), speed=2.0), 0.01, True) == 0)


# --- toes on the floor --------------------------------------------------------------------


def _toes_z(clip: MotionClip, frame: int, side: int, angle: float) -> float:
    """Lowest z (m) of a toe box of ``clip``'s ``frame`` with its toe angle set to ``angle``."""
    poses = np.array(clip.poses[frame : frame + 1])
    poses[0, MTP[side]] = angle
    data = _kinematics(MODEL, BODY.mapping.qpos_from_skel(poses, clip.trans[frame : frame + 1])[0])
    return geom_lowest_z(MODEL, data, MODEL.geom(f"toes_{'rl'[side]}_collision").id)


def _standing(
    lift: float,
    toes: float | tuple[float, float] | None = None,
    frames: slice = slice(None),
    seconds: float = 1.0,
) -> MotionClip:
    """The walk body standing still (feet flat on the floor, ``seconds`` at 60 fps), raised
    by ``lift`` m, the toes of both feet (or the right's and the left's) bent to ``toes``
    rad (the tips down into the floor when negative, the boxes' backs when far up) in
    ``frames``."""
    clip = standing_clip(seconds)
    poses, trans = np.array(clip.poses), np.array(clip.trans)
    trans[:, 1] += lift  # SKEL y is up
    if toes is not None:
        poses[frames, MTP] = toes
    return clip.replace(poses=poses, trans=trans)


def test_toes_in_the_floor_are_turned_onto_it_and_let_go_gradually() -> None:
    """Toes bent into the floor for a third of a second, the right ones 0.6 rad up (the box's
    back in the floor), the left ones 0.5 rad down, get there the nearest toe angle that
    puts the box on the floor (a root of its height found here by Brent's method); the
    changes are spread over the neighbouring frames by the envelope of LIFT_SMOOTHING s
    (of each sign); nothing else changes."""
    bent = (0.6, -0.5)
    clip = _standing(0.004, toes=bent, frames=slice(20, 40))
    out = toes_on_floor(clip, BODY, MODEL)
    width = LIFT_SMOOTHING * clip.fps
    for side, dof in enumerate(MTP):
        assert _toes_z(clip, 30, side, bent[side]) < -0.002
        root = brentq(lambda a, side=side: _toes_z(clip, 30, side, a), bent[side], 0.0,
                      xtol=1e-10)  # fmt: skip
        change = np.where(np.arange(clip.n_frames) // 20 == 1, root - bent[side], 0.0)
        envelope = np.sign(change.sum()) * smooth_envelope(np.abs(change), width)
        np.testing.assert_allclose(out.poses[:, dof], clip.poses[:, dof] + envelope, atol=1e-4)
        assert 0.0 <= _toes_z(out, 30, side, out.poses[30, dof]) < 1e-4
    others = np.setdiff1d(np.arange(NUM_DOFS), MTP)
    np.testing.assert_array_equal(out.poses[:, others], clip.poses[:, others])
    np.testing.assert_array_equal(out.trans, clip.trans)


def test_toes_that_cannot_leave_the_floor_are_raised_highest() -> None:
    """With the body 3 mm down, no right toe angle gets its box out of the floor: it gets
    the angle of the grid that brings it highest (flat, 0 rad); the left toes, whose box
    clears the floor bent far up, get the nearest angle that does, bent up."""
    clip = _standing(-0.003, toes=-0.5, seconds=0.5)
    out = toes_on_floor(clip, BODY, MODEL)
    scan = np.linspace(*DOF_RANGES[MTP[0]], 2 * (TOE_GRID - 1) + 1)
    right = np.array([_toes_z(clip, 0, 0, a) for a in scan])
    assert right.max() < 0 and scan[np.argmax(right)] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(out.poses[:, MTP[0]], 0.0, atol=1e-12)
    left = out.poses[0, MTP[1]]
    np.testing.assert_allclose(out.poses[:, MTP[1]], left, atol=1e-12)
    assert left > 0.3 and 0.0 <= _toes_z(clip, 0, 1, left) < 1e-4
    between = np.linspace(-0.5, left, 50)[:-1]
    assert max(_toes_z(clip, 0, 1, a) for a in between) < 0


def test_toes_between_two_angles_that_clear_the_floor_get_the_nearer() -> None:
    """The left toes of the body 0.2 mm up, bent 0.26 rad up, have their box's front 0.2 mm
    in the floor; they clear it both flat and bent 0.35 rad or more, and get the nearer:
    the bound of the latter (to 0.1 mrad)."""
    clip = _standing(0.0002, toes=(0.0, 0.26), seconds=0.1)
    assert _toes_z(clip, 0, 1, 0.26) < -1e-4 and _toes_z(clip, 0, 1, 0.0) > 0
    assert _toes_z(clip, 0, 1, 0.35) > 0 and _toes_z(clip, 0, 1, 0.1) < 0
    root = brentq(lambda a: _toes_z(clip, 0, 1, a), 0.26, 0.35, xtol=1e-10)
    out = toes_on_floor(clip, BODY, MODEL)
    np.testing.assert_allclose(out.poses[:, MTP[1]], root, atol=1e-4)
    np.testing.assert_array_equal(out.poses[:, MTP[0]], 0.0)


def test_toes_barely_in_the_floor_or_not_colliding_are_left_alone() -> None:
    """Toes within TOE_TOLERANCE of the floor (50 µm in) are not moved, nor are toes bent
    into the floor whose boxes do not collide (the scene without toe contact, or the right
    toe box made non-colliding: the left toes are still turned); a toe box colliding by
    its contype alone does collide."""
    clip = _standing(-5e-5, seconds=0.1)
    assert -1e-4 < _toes_z(clip, 0, 1, 0.0) < 0
    np.testing.assert_array_equal(toes_on_floor(clip, BODY, MODEL).poses, clip.poses)
    bent = _standing(0.004, toes=-0.5, seconds=0.1)
    no_toes, _ = scene_model(BODY, toe_contact=False)
    np.testing.assert_array_equal(toes_on_floor(bent, BODY, no_toes).poses, bent.poses)
    no_right, _ = scene_model(BODY)
    right = no_right.geom("toes_r_collision").id
    no_right.geom_contype[right] = no_right.geom_conaffinity[right] = 0
    one_foot = toes_on_floor(bent, BODY, no_right).poses
    np.testing.assert_array_equal(one_foot[:, MTP[0]], bent.poses[:, MTP[0]])
    assert np.all(one_foot[:, MTP[1]] > -0.2)
    one_sided, _ = scene_model(BODY)
    toe_geoms = [one_sided.geom(f"toes_{side}_collision").id for side in "rl"]
    one_sided.geom_conaffinity[toe_geoms] = 0
    turned = toes_on_floor(bent, BODY, MODEL).poses[:, MTP]
    assert np.all(turned > -0.2)
    np.testing.assert_allclose(toes_on_floor(bent, BODY, one_sided).poses[:, MTP], turned,
                               atol=1e-12)  # fmt: skip


# --- the followed path --------------------------------------------------------------------


def test_leg_poses_come_from_the_state_and_the_rest_from_the_clip() -> None:
    clip = standing_clip()
    other = clip.poses + 0.05
    qpos = BODY.mapping.qpos_from_skel(other, clip.trans)
    out = with_leg_poses(clip, BODY.mapping, qpos)
    legs = np.zeros(NUM_DOFS, dtype=bool)
    legs[LEG_POSE_DOFS] = True
    assert legs.sum() == 12
    np.testing.assert_allclose(out.poses[:, legs], other[:, legs], atol=1e-9)
    np.testing.assert_array_equal(out.poses[:, ~legs], clip.poses[:, ~legs])


def _differences(values: np.ndarray, dt: float) -> np.ndarray:
    """Central differences (T-2, ...) of ``values`` sampled every ``dt`` s."""
    return (values[2:] - values[:-2]) / (2 * dt)


def test_without_out_of_floor_the_clip_is_followed_as_it_is() -> None:
    """Without ``out_of_floor`` the followed state is the splined clip with its root path
    low-passed by a Gaussian of ``root_smoothing``; velocities and accelerations are
    central differences of it; the targets stay the clip's own joints."""
    clip, dt = walk().slice(0, 61), DT
    path = followed_path(clip, BODY, MODEL, dt, root_smoothing=0.02, out_of_floor=False)
    fine = spline_clip(clip, dt)
    trans = gaussian_filter1d(fine.trans, 0.02 / dt, axis=0, mode="nearest")
    assert path.dt == dt and not path.balance and np.abs(trans - fine.trans).max() > 1e-4
    np.testing.assert_allclose(path.trans, trans, atol=1e-12)
    assert np.all(path.lift == 0) and np.all(path.shift == 0)
    np.testing.assert_array_equal(path.followed.poses, fine.poses)
    np.testing.assert_array_equal(path.clip.poses, fine.poses)
    qpos = BODY.mapping.qpos_from_skel(fine.poses, trans)
    np.testing.assert_allclose(path.planted, qpos, atol=1e-12)
    own = body_positions(MODEL, BODY.mapping.qpos_from_skel(fine.poses, fine.trans))
    np.testing.assert_allclose(path.body_pos, own, atol=1e-12)

    ref = offset_reference(path, BODY, MODEL)
    assert ref.dt == dt and ref.root_offset is None and ref.n_steps == 251
    np.testing.assert_allclose(ref.times[[0, -1]], [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(ref.qpos, qpos, atol=1e-12)
    free, hinges = slice(0, 3), slice(7, None)  # the root's position, the hinges (nq = nv + 1)
    np.testing.assert_allclose(ref.qvel[1:-1, free], _differences(qpos[:, free], dt), atol=1e-9)
    np.testing.assert_allclose(ref.qvel[1:-1, 6:], _differences(qpos[:, hinges], dt), atol=1e-9)
    np.testing.assert_allclose(ref.qacc[1:-1], _differences(ref.qvel, dt), atol=1e-6)
    np.testing.assert_array_equal(ref.poses, fine.poses)
    np.testing.assert_array_equal(ref.trans, fine.trans)
    np.testing.assert_array_equal(ref.body_pos, path.body_pos)
    np.testing.assert_array_equal(ref.lift, path.lift)
    np.testing.assert_array_equal(ref.shift, path.shift)
    for got, expected in zip((ref.frame_pos, ref.frame_mat, ref.clearance),
                             body_frames(MODEL, qpos), strict=True):  # fmt: skip
        np.testing.assert_allclose(got, expected, atol=1e-12)
    same = reference_motion(clip, BODY, MODEL, dt, 0.02, False, None, False)
    np.testing.assert_array_equal(same.qpos, ref.qpos)
    bent = _standing(0.004, toes=-0.5, seconds=0.1)  # toes in the floor are left there too
    followed = followed_path(bent, BODY, MODEL, 0.01, out_of_floor=False).followed
    np.testing.assert_array_equal(followed.poses, spline_clip(bent, 0.01).poses)


def test_defaults_lift_the_clip_out_of_the_floor_without_smoothing_or_balance() -> None:
    clip = walk().slice(0, 61)
    path = followed_path(clip, BODY, MODEL, DT)
    explicit = followed_path(clip, BODY, MODEL, DT, 0.0, False, True)
    assert not path.balance and np.all(path.shift == 0) and path.lift.max() > 0
    np.testing.assert_array_equal(path.trans, explicit.trans)
    np.testing.assert_array_equal(path.lift, explicit.lift)
    ref = reference_motion(clip, BODY, MODEL, DT)
    np.testing.assert_array_equal(ref.qpos, offset_reference(explicit, BODY, MODEL).qpos)


def _pelvis_and_feet(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos = body_frames(MODEL, qpos)[0]
    return pos[:, MODEL.body("pelvis").id], pos[:, FEET]


def _offset_state(path, offset: np.ndarray) -> np.ndarray:
    """The followed poses with the root of ``path`` moved by ``offset`` (T, 3) m, MuJoCo
    world, as qpos, the legs not re-solved."""
    trans = np.array(path.trans)
    trans[:, 0] += offset[:, 0]  # SKEL x is MuJoCo x, SKEL y is up, SKEL z is MuJoCo -y
    trans[:, 1] += offset[:, 2]
    trans[:, 2] -= offset[:, 1]
    return BODY.mapping.qpos_from_skel(path.followed.poses, trans)


def test_root_offset_moves_the_root_and_the_legs_keep_the_feet() -> None:
    """A root offset (MuJoCo world: sideways, back and down) moves the followed root by
    exactly that, and the legs, re-solved, keep the feet where the path planted them; the
    other joints keep the clip's angles. The legs come from the more damped inverse
    kinematics, which matters where they cannot follow: a root raised 2 mm over the walk's
    straight stance knees."""
    dt = 0.01
    path = followed_path(walk(), BODY, MODEL, dt)
    n = len(path.trans)
    offset = np.zeros((n, 3))
    offset[:, 0] = 0.004 * np.sin(3 * dt * np.arange(n))
    offset[:, 1:] = [0.003, -0.006]
    ref = offset_reference(path, BODY, MODEL, offset)
    assert ref.root_offset is offset
    pelvis, feet = _pelvis_and_feet(path.planted)
    np.testing.assert_allclose(ref.frame_pos[:, MODEL.body("pelvis").id], pelvis + offset,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(ref.frame_pos[:, FEET], feet, atol=1e-6)
    hinges = np.setdiff1d(np.flatnonzero(BODY.mapping.hinge_adr >= 0), LEG_POSE_DOFS)
    adr = BODY.mapping.hinge_adr[hinges]
    np.testing.assert_allclose(ref.qpos[:, adr], path.planted[:, adr], atol=1e-12)
    same = reference_motion(walk(), BODY, MODEL, dt, root_offset=offset)
    np.testing.assert_array_equal(same.qpos, ref.qpos)
    raised = np.tile([0.0, 0.0, 0.002], (n, 1))
    kept = keep_feet(MODEL, BODY.mapping, _offset_state(path, raised), path.planted,
                     OFFSET_IK_DAMPING)  # fmt: skip
    np.testing.assert_allclose(offset_reference(path, BODY, MODEL, raised).qpos, kept,
                               atol=1e-12)  # fmt: skip


def test_balance_shifts_the_root_sideways_over_the_feet() -> None:
    """``balance`` moves the followed root sideways only (SKEL and MuJoCo x), by a shift of
    a few cm that brings the zero-moment point closer to the planted feet (the RMS gap
    less than half of the clip's); the legs keep the feet where they were planted (by the
    undamped inverse kinematics)."""
    dt = 0.01
    path = followed_path(walk(), BODY, MODEL, dt, balance=True)
    plain = followed_path(walk(), BODY, MODEL, dt)
    assert path.balance and 0.01 < np.abs(path.shift).max() < 0.05
    np.testing.assert_allclose(path.trans[:, 0], plain.trans[:, 0] + path.shift, atol=1e-12)
    np.testing.assert_allclose(path.trans[:, 1:], plain.trans[:, 1:], atol=1e-12)
    np.testing.assert_allclose(path.planted, plain.planted, atol=1e-12)
    ref = offset_reference(path, BODY, MODEL)
    np.testing.assert_array_equal(ref.shift, path.shift)
    pelvis, feet = _pelvis_and_feet(path.planted)
    np.testing.assert_allclose(ref.frame_pos[:, MODEL.body("pelvis").id, 0],
                               pelvis[:, 0] + path.shift, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(ref.frame_pos[:, FEET], feet, atol=1e-6)
    shifted = _offset_state(path, np.zeros((len(path.trans), 3)))
    np.testing.assert_allclose(ref.qpos, keep_feet(MODEL, BODY.mapping, shifted, path.planted,
                                                   IK_DAMPING), atol=1e-12)  # fmt: skip
    gravity = float(np.linalg.norm(MODEL.opt.gravity))
    clearance = body_frames(MODEL, path.planted)[2]
    centres, supported = support_centres(MODEL, path.planted, clearance, PLANTED_HEIGHT)
    gaps = [zero_moment_point(centre_of_mass(MODEL, q), dt, gravity)[0][supported, 0]
            - centres[supported, 0] for q in (path.planted, ref.qpos)]  # fmt: skip
    assert np.sqrt(np.mean(gaps[1] ** 2)) < 0.5 * np.sqrt(np.mean(gaps[0] ** 2))
    same = reference_motion(walk(), BODY, MODEL, dt, balance=True)
    np.testing.assert_array_equal(same.qpos, ref.qpos)


def test_a_standing_body_is_followed_on_its_feet() -> None:
    """A body standing still 10 mm over the floor is followed 10 mm lower, both feet on the
    floor; one whose toes are bent into the floor has them turned onto it, and is neither
    lifted by their depth nor lowered (the toes carry it)."""
    dt = 0.005
    path = followed_path(_standing(0.01), BODY, MODEL, dt)
    np.testing.assert_allclose(path.lift, -0.01, atol=1e-9)
    ref = offset_reference(path, BODY, MODEL)
    np.testing.assert_allclose(ref.clearance[:, FEET], 0.0, atol=1e-6)
    bent = followed_path(_standing(0.002, toes=-0.5), BODY, MODEL, dt)
    assert np.abs(bent.lift).max() < 1e-3
    np.testing.assert_array_less(bent.followed.poses[:, MTP], -0.02)
    ref = offset_reference(bent, BODY, MODEL)
    assert ref.clearance.min() > -1e-4 and ref.clearance[:, FEET].min(axis=0).max() < 3e-3


def _calcaneus_tilt(qpos: np.ndarray) -> np.ndarray:
    """1 - cos of the angle (T, 2) between each calcaneus box's most upright axis and the
    vertical: 0 for a box standing flat."""
    boxes = [MODEL.geom(f"calcn_{side}_collision").id for side in "rl"]
    return 1 - np.array([np.abs(_kinematics(MODEL, q).geom_xmat[boxes].reshape(-1, 3, 3)[:, 2])
                         .max(axis=1) for q in qpos])  # fmt: skip


@pytest.mark.parametrize("height", [0.0, 0.05])
def test_the_feet_of_a_standing_body_are_levelled(height: float) -> None:
    """Feet pitched 0.08 rad at the ankles, standing still on the floor, are followed turned
    flat; held still 5 cm over it (not standing), they are followed as they are."""
    clip = standing_clip(0.5)
    ankles = [DOF_NAMES.index(f"ankle_angle_{side}") for side in "rl"]
    poses, trans = np.array(clip.poses), np.array(clip.trans)
    poses[:, ankles] += 0.08
    trans[:, 1] += height
    path = followed_path(clip.replace(poses=poses, trans=trans), BODY, MODEL, 0.005)
    tilt = _calcaneus_tilt(path.planted[::10])
    turn = path.followed.poses[:, ankles] - poses[0, ankles]
    if height == 0.0:
        assert tilt.max() < 1e-9 and np.abs(turn + 0.08).max() < 0.01
    else:
        np.testing.assert_allclose(tilt, 1 - np.cos(0.08), rtol=0.05)
        assert np.abs(turn).max() < 1e-12 and np.all(path.lift == 0.0)
