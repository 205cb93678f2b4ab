"""Collision geometry per SKEL joint, fitted to the shaped rest skin (or to the bones).

Kinds:

- ``capsules`` (default): one capsule per joint fitted to the skin vertices that joint
  dominates (PCA axis; radius a robust percentile of the vertices' distances to the axis;
  the capsule spans a robust percentile range of the vertices along the axis), except the
  feet: each ``calcn``/``toes`` gets a box turned to the foot's heading whose bottom face
  lies on the sole plane (the lowest foot vertex), so the model stands flat on all four.
- ``hulls``: the convex hull of each joint's skin vertices.
- ``bones``: the convex hull of each joint's bone-mesh vertices (MuJoCo collides with a
  mesh's convex hull anyway).

All positions and orientations are in the SKEL world REST frame (q = 0, metres, Y up);
:func:`add_collision_geoms` moves them into the body frames of an ``MjSpec`` built with
every body frame aligned with SKEL world axes and its origin at the rest joint centre.

Contacts: by default body geoms collide only with world geoms (the floor), via
``contype=2, conaffinity=1`` (two body geoms never match, a default ``1/1`` floor does).
With self-collision they use ``1/1`` and :func:`add_self_collision_excludes` excludes every
SKEL parent-child pair and every pair already touching at the rest pose.

Friction: the feet and hands (:data:`FRICTION_JOINTS`), which push the body around, have
``condim=3`` (sliding friction); every other geom has ``condim=1``. MuJoCo gives a contact
the larger condim of its two geoms when their priorities are equal, so with the default
priority 0 a floor of condim 3 (MuJoCo's default, dm_control's arenas) still has friction
with every segment, and only contacts between two body segments (self-collision) are
frictionless: one constraint row instead of three, where friction would only make limbs
stick to each other. With ``frictionless_floor`` (the ``fast`` preset) the ``condim=1``
geoms also get :data:`FRICTIONLESS_PRIORITY`, above any floor's, so that their own condim
wins and the trunk and limbs slide frictionlessly on any floor, as only the feet and hands
need to grip in locomotion.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy.spatial import QhullError

from skel2mjcf.skel.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

COLLISION_KINDS = ("capsules", "hulls", "bones")
FOOT_BOX_JOINTS = (4, 5, 9, 10)  # calcn_r, toes_r, calcn_l, toes_l
#: Height (m) above the sole within which a foot's skin counts as its footprint.
FOOTPRINT_HEIGHT = 0.012
COLLISION_GROUP = 3  # Menagerie convention: visual geoms in group 2, collision in group 3
#: SKEL joints whose geoms have sliding friction with anything: the feet and the hands.
FRICTION_JOINTS = FOOT_BOX_JOINTS + tuple(JOINT_NAMES.index(f"hand_{side}") for side in "rl")
FRICTION_CONDIM = 3
FRICTIONLESS_CONDIM = 1
#: Priority of the frictionless geoms with ``frictionless_floor``: above dm_control's floors
#: (0) and the tracking scene's floor (1), so that their ``condim`` decides the contact.
FRICTIONLESS_PRIORITY = 2
COLLISION_RGBA = (0.5, 0.6, 0.7, 0.3)
#: contype/conaffinity of body geoms: floor-only, or colliding with each other too.
FLOOR_ONLY = (2, 1)
SELF_COLLIDING = (1, 1)
_RADIUS_PERCENTILE = 70.0
_LENGTH_PERCENTILES = (1.0, 99.0)
_MIN_VERTICES = 8


@dataclass(frozen=True)
class CollisionGeom:
    """One collision geom of SKEL joint ``joint``, in the SKEL world rest frame.

    ``size`` follows MuJoCo (capsule: radius, half-length of the segment; box: half
    extents); ``pos``/``quat`` (w, x, y, z) place the geom frame (a capsule's axis is the
    geom's z axis); ``fromto`` (6,) is the capsule's segment, None for other types. A
    ``mesh`` geom carries ``vertices`` (V, 3) and ``faces`` (F, 3) instead, with ``pos`` at
    the origin and an identity ``quat``.
    """

    joint: int
    name: str
    type: str
    size: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    fromto: np.ndarray | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


def _quat_z_to(axis: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating +Z onto ``axis``."""
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, np.asarray(axis, dtype=np.float64))
    return quat


def _mat_to_quat(mat: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(mat, dtype=np.float64).ravel())
    return quat


def fit_capsule(points: np.ndarray, joint: int) -> CollisionGeom:
    """Capsule along the principal axis of ``points`` (SKEL world rest frame)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    axis = vt[0]
    t = (points - centre) @ axis
    radial = np.linalg.norm((points - centre) - np.outer(t, axis), axis=1)
    radius = float(np.percentile(radial, _RADIUS_PERCENTILE))
    t_lo, t_hi = np.percentile(t, _LENGTH_PERCENTILES)
    mid = 0.5 * (t_lo + t_hi)
    half = max(0.5 * (t_hi - t_lo) - radius, 1e-3)
    a, b = centre + (mid - half) * axis, centre + (mid + half) * axis
    return CollisionGeom(
        joint=joint,
        name=f"{JOINT_NAMES[joint]}_collision",
        type="capsule",
        size=np.array([radius, half, 0.0]),
        pos=0.5 * (a + b),
        quat=_quat_z_to(axis),
        fromto=np.concatenate([a, b]),
    )


def fit_foot_box(points: np.ndarray, joint: int, sole: float | None = None) -> CollisionGeom:
    """Box turned to the heading of ``points`` in the ground (x-z) plane, bottom at the sole.

    The box bottom is at height ``sole`` (default: the lowest of ``points``), so a flat floor
    touches the foot there; its horizontal extent is that of the foot's footprint: the
    points within :data:`FOOTPRINT_HEIGHT` of the sole (all points when none is). A box
    spanning the full extent would put sharp bottom edges under the rounded heel and toe
    tips, which reach the floor ~1-2 cm before the skin does when the foot pitches (heel
    strike, push-off, a toes-down swing foot).
    """
    xz = points[:, [0, 2]]
    centre = xz.mean(axis=0)
    _, _, vt = np.linalg.svd(xz - centre, full_matrices=False)
    fwd = np.array([vt[0, 0], 0.0, vt[0, 1]])
    if fwd[2] < 0:  # the principal axis has no sign: make it point forward (+Z)
        fwd = -fwd
    side = np.cross(np.array([0.0, 1.0, 0.0]), fwd)  # unit: fwd is horizontal and unit
    rot = np.column_stack([side, [0.0, 1.0, 0.0], fwd])  # box x=side, y=up, z=forward
    local = points @ rot
    bottom = points[:, 1].min() if sole is None else sole
    footprint = local[points[:, 1] < bottom + FOOTPRINT_HEIGHT]
    if len(footprint) == 0:
        footprint = local
    lo = np.array([footprint[:, 0].min(), bottom, footprint[:, 2].min()])
    hi = np.array([footprint[:, 0].max(), np.percentile(points[:, 1], 95.0),
                   footprint[:, 2].max()])  # fmt: skip
    half = np.maximum(0.5 * (hi - lo), 2e-3)
    centre_local = 0.5 * (lo + hi)
    pos = rot @ np.array([centre_local[0], 0.0, centre_local[2]])
    pos[1] = centre_local[1]
    return CollisionGeom(
        joint=joint,
        name=f"{JOINT_NAMES[joint]}_collision",
        type="box",
        size=half,
        pos=pos,
        quat=_mat_to_quat(rot),
    )


class CollisionFitWarning(UserWarning):
    """A body got no collision geom: its points span no volume."""


def hull_geom(points: np.ndarray, joint: int) -> CollisionGeom | None:
    """Convex hull of ``points`` as a mesh geom; None, with a :class:`CollisionFitWarning`
    naming the body, when the points span no volume (qhull refuses them or the hull is flat).
    """
    body = JOINT_NAMES[joint]
    # A flat hull's mass properties divide by its zero volume: that case is caught below.
    with np.errstate(invalid="ignore", divide="ignore"):
        try:
            hull = trimesh.convex.convex_hull(points)
        except QhullError as exc:
            warnings.warn(f"{body}: no collision hull, {exc}", CollisionFitWarning, stacklevel=2)
            return None
        volume = hull.volume
    if volume <= 1e-9:
        warnings.warn(
            f"{body}: no collision hull, its points span no volume", CollisionFitWarning,
            stacklevel=2,
        )  # fmt: skip
        return None
    return CollisionGeom(
        joint=joint,
        name=f"{JOINT_NAMES[joint]}_collision",
        type="mesh",
        size=np.zeros(3),
        pos=np.zeros(3),
        quat=np.array([1.0, 0.0, 0.0, 0.0]),
        vertices=np.asarray(hull.vertices, dtype=np.float64),
        faces=np.asarray(hull.faces, dtype=np.int64),
    )


def fit_collision_geoms(
    points: np.ndarray, owner: np.ndarray, kind: str = "capsules"
) -> list[CollisionGeom]:
    """Collision geoms from points (N, 3) owned by joints ``owner`` (N,) (rest frame)."""
    if kind not in COLLISION_KINDS:
        raise ValueError(f"unknown collision kind {kind!r}; choose from {COLLISION_KINDS}")
    geoms = []
    feet = np.isin(owner, FOOT_BOX_JOINTS)
    sole = float(points[feet, 1].min()) if feet.any() else None  # one plane for both feet
    for joint in range(NUM_JOINTS):
        pts = points[owner == joint]
        if len(pts) < _MIN_VERTICES:
            continue
        if kind == "capsules" and joint in FOOT_BOX_JOINTS:
            geoms.append(fit_foot_box(pts, joint, sole))
        elif kind == "capsules":
            geoms.append(fit_capsule(pts, joint))
        else:
            geom = hull_geom(pts, joint)
            if geom is not None:
                geoms.append(geom)
    return geoms


def collision_geoms(model, betas: np.ndarray, kind: str = "capsules") -> list[CollisionGeom]:
    """Collision geoms for ``model`` (a SkelModel) with shape ``betas`` (rest frame).

    ``capsules``/``hulls`` fit the shaped rest skin, each vertex owned by the joint with the
    largest skin weight; ``bones`` uses the bone meshes at q = 0, each vertex owned by its
    bone (``skel_weights_rigid``).
    """
    from skel2mjcf.skel.forward import SkelReference

    if kind not in COLLISION_KINDS:
        raise ValueError(f"unknown collision kind {kind!r}; choose from {COLLISION_KINDS}")
    ref = SkelReference(model)
    betas = np.asarray(betas, dtype=np.float64).reshape(1, -1)
    if kind == "bones":
        points = ref.aligned_skeleton(betas)[0]
        owner = np.argmax(np.asarray(model.skel_weights_rigid), axis=1)
    else:
        points = ref.shaped_vertices(betas)[0]
        owner = np.argmax(np.asarray(model.skin_weights), axis=1)
    return fit_collision_geoms(points, owner, kind)


def add_collision_geoms(
    spec: mujoco.MjSpec,
    geoms: list[CollisionGeom],
    rest_joints: np.ndarray,
    self_collision: bool = False,
    frictionless_floor: bool = False,
) -> None:
    """Add ``geoms`` to the bodies named after their SKEL joints in ``spec``.

    ``rest_joints`` (24, 3) are the rest joint centres J_i; body i's frame has SKEL world
    axes and origin J_i, so a rest-frame point p sits at p - J_i. Geoms get zero density
    (the inertia comes from :mod:`skel2mjcf.mjcf.inertia`), group 3, and the contact bits,
    condim and (with ``frictionless_floor``) priority described in the module docstring.
    """
    contype, conaffinity = SELF_COLLIDING if self_collision else FLOOR_ONLY
    for g in geoms:
        body = spec.body(JOINT_NAMES[g.joint])
        if body is None:
            raise KeyError(f"spec has no body {JOINT_NAMES[g.joint]!r} for {g.name}")
        origin = np.asarray(rest_joints[g.joint], dtype=np.float64)
        geom = body.add_geom(name=g.name)
        if g.type == "mesh":
            mesh = spec.add_mesh(name=g.name)
            mesh.uservert = (g.vertices - origin).ravel().tolist()
            mesh.userface = g.faces.ravel().tolist()
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = g.name
        else:
            geom.type = {
                "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
                "box": mujoco.mjtGeom.mjGEOM_BOX,
            }[g.type]
            geom.size = g.size
            geom.pos = g.pos - origin
            geom.quat = g.quat
        geom.contype, geom.conaffinity = contype, conaffinity
        if g.joint in FRICTION_JOINTS:
            geom.condim = FRICTION_CONDIM
        else:
            geom.condim = FRICTIONLESS_CONDIM
            if frictionless_floor:
                geom.priority = FRICTIONLESS_PRIORITY
        geom.group = COLLISION_GROUP
        geom.density = 0.0
        geom.mass = 0.0
        geom.rgba = COLLISION_RGBA


def add_self_collision_excludes(spec: mujoco.MjSpec) -> list[tuple[str, str]]:
    """Exclude contacts between SKEL parent-child bodies and between bodies touching at rest.

    Needed with self-collision because the ``*_offset`` bodies between a spine/scapula
    joint and its parent defeat MuJoCo's own parent-child filter, and fitted geoms of
    neighbouring segments overlap at the joints. Compiles ``spec`` once; returns the pairs.
    """
    pairs = {tuple(sorted((JOINT_NAMES[i], JOINT_NAMES[PARENTS[i]]))) for i in range(1, NUM_JOINTS)}
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom[0]], model.geom_bodyid[c.geom[1]]
        if b1 == 0 or b2 == 0:
            continue
        pairs.add(tuple(sorted((model.body(b1).name, model.body(b2).name))))
    for body1, body2 in sorted(pairs):
        spec.add_exclude(bodyname1=body1, bodyname2=body2)
    return sorted(pairs)
