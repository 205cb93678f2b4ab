"""Muscle paths in the MjSpec: sites, wrapping geoms and one spatial tendon per muscle.

Each active path point becomes a ``<site>`` ``<muscle>_p<k>`` on its SKEL bone
(:mod:`skel2mjcf.muscles.placement`), on a joint-end body (:mod:`skel2mjcf.muscles.joint_ends`)
or, for a moving point, at the origin of its own body
(:mod:`skel2mjcf.muscles.moving_points`); each wrap surface a massless, non-colliding
``<geom>`` ``wrap_<surface>`` (sphere or cylinder; shared by every muscle that wraps over
it) on its bone or joint-end body.

MuJoCo wraps a tendon over a geom only between two sites, so each wrap surface goes into
the path segment (between consecutive points, within the surface's OpenSim point range)
that passes nearest its centre at the neutral pose, among the segments that cross the
surface's body where there are any: one end on that body or above it in the body tree,
the other below it (or on it, from above). A segment between two points of one body, or of
two bodies below the surface's, turns with the surface's joint as a whole and does not
wrap it: Rajagopal 2016's quadriceps, whose femur cylinder is nearest the segments between
their patella points and on to the tibia, wrap where they pass from the femur or the
pelvis to the patella. A segment takes one surface (the nearest; the others are dropped
and counted). A surface with an OpenSim quadrant gets a side site ``wrap_<surface>_side``
one radius outside it on that side, which makes MuJoCo wrap the tendon round that side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.muscles.joint_ends import EndPlacement, point_placement
from skel2mjcf.muscles.osim_muscles import OsimMuscle, WrapSurface
from skel2mjcf.muscles.placement import BodyPlacement

#: Group of the muscle sites and wrapping geoms (hidden by default in MuJoCo's viewer).
MUSCLE_GROUP = 3
SITE_SIZE = 0.004  # m
TENDON_WIDTH = 0.003  # m
TENDON_RGBA = (0.75, 0.125, 0.125, 1.0)
WRAP_RGBA = (0.25, 0.5, 0.75, 0.25)
#: Distance of a side site from the wrap surface's centre, in radii.
SIDE_SITE_RADII = 2.0


@dataclass
class PathStats:
    """What the paths left out: the wrap surfaces (by muscle and surface name) that found
    no free path segment."""

    dropped_wraps: list[str] = field(default_factory=list)


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = np.clip(np.dot(point - a, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * d)))


def _side(body: str, of: str, ancestors: dict[str, tuple[str, ...]]) -> int | None:
    """Where OpenSim body ``body`` is from body ``of`` in the body tree: -1 above it, 0 on
    it, 1 below it, None on another branch."""
    if body == of:
        return 0
    if body in ancestors.get(of, ()):
        return -1
    return 1 if of in ancestors.get(body, ()) else None


def wrap_segments(
    muscle: OsimMuscle, ancestors: dict[str, tuple[str, ...]]
) -> dict[int, WrapSurface]:
    """Path segment index (between points k and k+1) → the wrap surface it takes.
    ``ancestors``: each OpenSim body's bodies up to ground (the tree the path crosses)."""
    points = [p.ground for p in muscle.points]
    chosen: dict[int, tuple[float, WrapSurface]] = {}
    for wrap in muscle.wraps:
        first, last = wrap.segments
        lo = 0 if first < 1 else first - 1
        hi = len(points) - 1 if last < 1 else min(last, len(points)) - 1
        sides = [_side(p.body, wrap.body, ancestors) for p in muscle.points]
        crossing = [
            k for k in range(lo, hi)
            if None not in sides[k : k + 2] and sides[k] != sides[k + 1]
        ]  # fmt: skip
        candidates = [
            (_segment_distance(wrap.centre, points[k], points[k + 1]), k)
            for k in (crossing or range(lo, hi))
        ]
        if not candidates:
            continue
        distance, k = min(candidates)
        if k not in chosen or distance < chosen[k][0]:
            chosen[k] = (distance, wrap)
    return {k: wrap for k, (_, wrap) in chosen.items()}


def _add_wrap_geom(
    spec: mujoco.MjSpec, wrap: WrapSurface, placement: BodyPlacement
) -> tuple[str, str]:
    """The wrapping geom (and side site, "" if none) of ``wrap``, added once."""
    name = f"wrap_{wrap.name}"
    side = f"{name}_side" if wrap.side is not None else ""
    if spec.geom(name) is not None:
        return name, side
    body = spec.body(placement.body)
    axes = placement.orientation(wrap.frame)
    centre = placement.position(wrap.centre)
    radius = placement.scale * wrap.radius
    geom = body.add_geom(
        name=name,
        pos=centre,
        quat=Rotation.from_matrix(axes).as_quat()[[3, 0, 1, 2]],
        contype=0,
        conaffinity=0,
        group=MUSCLE_GROUP,
        rgba=list(WRAP_RGBA),
    )
    geom.mass = 0.0
    geom.density = 0.0
    if wrap.shape == "cylinder":
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = [radius, placement.scale * wrap.half_length, 0.0]
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [radius, 0.0, 0.0]
    if side:
        body.add_site(
            name=side, pos=centre + SIDE_SITE_RADII * radius * (axes @ wrap.side),
            size=[SITE_SIZE, 0.0, 0.0], group=MUSCLE_GROUP,
        )  # fmt: skip
    return name, side


def site_name(muscle: OsimMuscle, k: int) -> str:
    """The MuJoCo site of path point ``k`` of ``muscle``."""
    return f"{muscle.name}_p{k}"


def moving_body_name(site: str) -> str:
    """The MuJoCo body that carries the site ``site`` of a moving path point."""
    return f"{site}_moving"


@dataclass(frozen=True)
class PathPlacements:
    """Where muscle paths go: ``bodies`` (OpenSim body → its placement), ``ancestors``
    (OpenSim body → its bodies up to ground, for :func:`wrap_segments`), ``ends``
    (OpenSim body → its joint-end bodies' placements, :mod:`skel2mjcf.muscles.joint_ends`) and
    ``moving`` (the (muscle, point index) pairs whose site rides at the origin of a body of
    its own, :mod:`skel2mjcf.muscles.moving_points`)."""

    bodies: dict[str, BodyPlacement]
    ancestors: dict[str, tuple[str, ...]]
    ends: dict[str, tuple[EndPlacement, ...]] = field(default_factory=dict)
    moving: frozenset[tuple[str, int]] = frozenset()

    def of(self, muscle: OsimMuscle, body: str, ground: np.ndarray) -> BodyPlacement:
        """The placement of a point or surface centre of ``muscle`` on OpenSim ``body``."""
        return point_placement(muscle, body, ground, self.bodies, self.ends)


def add_muscle_path(
    spec: mujoco.MjSpec, muscle: OsimMuscle, where: PathPlacements, stats: PathStats
) -> str:
    """Add ``muscle``'s sites, wrapping geoms and spatial tendon to ``spec``; returns the
    tendon's name (the muscle's). Every path point's body must be in ``where.bodies``."""
    tendon = spec.add_tendon(
        name=muscle.name, width=TENDON_WIDTH, rgba=list(TENDON_RGBA), group=MUSCLE_GROUP
    )
    wraps = wrap_segments(muscle, where.ancestors)
    stats.dropped_wraps += [
        f"{muscle.name}/{w.name}" for w in muscle.wraps if all(w is not v for v in wraps.values())
    ]
    for k, point in enumerate(muscle.points):
        site = site_name(muscle, k)
        if (muscle.name, k) in where.moving:
            body, pos = moving_body_name(site), np.zeros(3)
        else:
            placement = where.of(muscle, point.body, point.ground)
            body, pos = placement.body, placement.position(point.ground)
        spec.body(body).add_site(name=site, pos=pos, size=[SITE_SIZE, 0.0, 0.0], group=MUSCLE_GROUP)
        tendon.wrap_site(site)
        if k in wraps:
            wrap = wraps[k]
            geom, side = _add_wrap_geom(spec, wrap, where.of(muscle, wrap.body, wrap.centre))
            tendon.wrap_geom(geom, side)
    return muscle.name
