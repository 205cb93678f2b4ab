"""Segment masses, centres of mass and inertias from the body's own skin volume.

Method: the closed rest skin is sampled on vertical columns of a regular grid (spacing
``h``, ~1 cm): each column's ray is intersected with the skin's triangles, and the sorted
crossings pair up into the exact inside intervals (ray parity; the grid is offset by an
irrational fraction of ``h`` so that no ray hits a vertex or an edge). The intervals are cut
into cells of height at most ``h``; each cell goes to one SKEL joint, by default the joint
whose bone segment (joint centre to child joint centre) is nearest to the cell's centre,
which puts the segment borders near the joint centres as anthropometric tables do; or the
joint dominating the skin weights of the nearest skin vertex. Mass, centre of mass and
inertia are sums over the cells (uniform density, each cell a box), scaled so that the
total volume equals the skin's exact volume (divergence theorem; skipped for a skin that
is not closed, where the two disagree). Takes ~0.1 s.

Everything is in the SKEL world REST frame (q = 0): metres, kilograms, Y up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.spatial
import trimesh

from skel2mjcf.skel.skeleton import CHILDREN, JOINT_NAMES, NUM_JOINTS

#: How the body volume is divided among the joints (see the module docstring).
SPLITS = ("segments", "weights")
#: The child whose joint ends a joint's bone segment, where it is not the first child.
_SEGMENT_CHILD = {0: 11, 12: 13}
DEFAULT_DENSITY = 1000.0  # kg/m^3, water; the human body's mean density is ~1010-1060
DEFAULT_SPACING = 0.01  # m, grid spacing of the volume sampling
#: Mass given to a joint that carries no volume (kg), with the inertia of a 2 cm sphere,
#: so every moving MuJoCo body has a positive mass and inertia.
MIN_SEGMENT_MASS = 0.01
_MIN_RADIUS = 0.02
#: Grid offset as a fraction of the spacing: irrational, so rays miss vertices and edges.
_GRID_OFFSET = (np.sqrt(2.0) - 1.0, np.sqrt(3.0) - 1.0)
#: The sampled volume is corrected to the exact one when they differ by less than this.
_MAX_CORRECTION = 0.1
_MAX_RAY_TESTS = 2e6
#: Points nearer than this (m) to two bone segments count as tied (see nearest_segment).
_TIE_DISTANCE = 1e-9
_POINT_CHUNK = 8192


@dataclass(frozen=True)
class SegmentInertia:
    """Inertial properties of the body part carried by one SKEL joint.

    ``com`` is in the SKEL world rest frame (m); ``inertia`` (kg·m²) is about the com, in
    SKEL world axes; ``volume`` (m³) is the body volume the joint carries (0 when it carries
    none and got the floor mass :data:`MIN_SEGMENT_MASS`).
    """

    joint: int
    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    volume: float


@dataclass(frozen=True)
class VolumeCells:
    """Box cells filling a closed mesh: centres (N, 3) and sizes (N, 3), metres."""

    centres: np.ndarray
    sizes: np.ndarray

    @property
    def volumes(self) -> np.ndarray:
        return np.prod(self.sizes, axis=1)


def volume_cells(
    vertices: np.ndarray, faces: np.ndarray, spacing: float = DEFAULT_SPACING
) -> VolumeCells:
    """Fill the closed, outward-oriented mesh with cells on vertical (Y) grid columns.

    Columns sit on an x-z grid of ``spacing``; each column's inside intervals are exact
    (ray parity), cut into cells no taller than ``spacing``. Columns with an odd number of
    crossings (a ray grazing the mesh) are dropped. A mesh of huge triangles that would
    need more than ~2 million ray-triangle tests is sampled on a coarser grid.
    """
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    xz = tri[:, :, [0, 2]]
    extent = xz.max(axis=1) - xz.min(axis=1)
    pairs = float(np.sum((extent[:, 0] / spacing + 1) * (extent[:, 1] / spacing + 1)))
    if pairs > _MAX_RAY_TESTS:  # huge triangles (not a skin): sample coarser
        spacing *= np.sqrt(pairs / _MAX_RAY_TESTS)
    origin = xz.reshape(-1, 2).min(axis=0) + spacing * np.asarray(_GRID_OFFSET)
    lo = np.ceil((xz.min(axis=1) - origin) / spacing).astype(np.int64)
    hi = np.floor((xz.max(axis=1) - origin) / spacing).astype(np.int64)
    span = np.maximum(hi - lo + 1, 0)
    counts = span[:, 0] * span[:, 1]
    face = np.repeat(np.arange(len(tri)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = lo[face, 0] + local // np.maximum(span[face, 1], 1)
    iz = lo[face, 1] + local % np.maximum(span[face, 1], 1)
    p = origin + spacing * np.stack([ix, iz], axis=1)
    a, b, c = xz[face, 0], xz[face, 1], xz[face, 2]

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    area = cross(b - a, c - a)
    ok = np.abs(area) > 1e-18
    u = cross(b - p, c - p) / np.where(ok, area, 1.0)
    v = cross(c - p, a - p) / np.where(ok, area, 1.0)
    w = 1.0 - u - v
    hit = ok & (u >= 0) & (v >= 0) & (w >= 0)
    ty = tri[face, :, 1]
    y = (u * ty[:, 0] + v * ty[:, 1] + w * ty[:, 2])[hit]
    ix, iz = ix[hit], iz[hit]
    column = (ix - ix.min()) * (iz.max() - iz.min() + 1) + (iz - iz.min())
    order = np.lexsort((y, column))
    column, y, ix, iz = column[order], y[order], ix[order], iz[order]
    starts = np.flatnonzero(np.r_[True, column[1:] != column[:-1]])
    n_hits = np.diff(np.r_[starts, len(column)])
    even = np.repeat(n_hits % 2 == 0, n_hits)
    column, y, ix, iz = column[even], y[even], ix[even], iz[even]
    y0, y1 = y[0::2], y[1::2]
    cx = origin[0] + spacing * ix[0::2]
    cz = origin[1] + spacing * iz[0::2]
    n_cells = np.maximum(np.ceil((y1 - y0) / spacing).astype(np.int64), 1)
    interval = np.repeat(np.arange(len(y0)), n_cells)
    k = np.arange(n_cells.sum()) - np.repeat(np.cumsum(n_cells) - n_cells, n_cells)
    height = ((y1 - y0) / n_cells)[interval]
    centres = np.stack([cx[interval], y0[interval] + (k + 0.5) * height, cz[interval]], axis=1)
    sizes = np.stack([np.full(len(k), spacing), height, np.full(len(k), spacing)], axis=1)
    return VolumeCells(centres, sizes)


def bone_segments(
    joints: np.ndarray, vertices: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (24, 3) of each joint's bone line segment, SKEL world rest frame.

    A joint's segment runs from its centre to its child's (the pelvis to the lumbar joint,
    the thorax to the head joint, otherwise the first child); a leaf's (toes, head, hands)
    runs to twice the offset of the centroid of the skin vertices it dominates.
    """
    joints = np.asarray(joints, dtype=np.float64)
    ends = joints.copy()
    owner = np.argmax(np.asarray(weights), axis=1)
    for j in range(NUM_JOINTS):
        child = _SEGMENT_CHILD.get(j, int(CHILDREN[j]))
        if child:
            ends[j] = joints[child]
        elif np.any(owner == j):
            ends[j] = 2.0 * vertices[owner == j].mean(axis=0) - joints[j]
    return joints, ends


def nearest_segment(
    points: np.ndarray, starts: np.ndarray, ends: np.ndarray, tie: float = _TIE_DISTANCE
) -> np.ndarray:
    """Index of the line segment (starts[j], ends[j]) nearest to each point (N, 3), metres.

    Segments that meet at a joint are equally near to every point whose nearest point on
    both is that joint: a whole cone of the body. Left to argmin, such exact ties are decided
    by the last bit of round-off, so the mass split would move with the BLAS kernel or a
    1e-10 change of the joint regressor. Segments within ``tie`` (m) of the nearest one are
    therefore ranked by the point's distance to each segment's line: a point in the cone
    beyond a joint goes to the segment whose extension it lies along.
    """
    points = np.asarray(points, dtype=np.float64)
    axis = ends - starts
    length = np.maximum(np.linalg.norm(axis, axis=1), 1e-12)
    unit = axis / length[:, None]
    labels = np.empty(len(points), dtype=np.int64)
    for lo in range(0, len(points), _POINT_CHUNK):
        rel = points[lo : lo + _POINT_CHUNK, None, :] - starts[None]  # (n, J, 3)
        along = np.einsum("njk,jk->nj", rel, unit)
        closest = np.clip(along, 0.0, length)
        dist = np.linalg.norm(rel - closest[..., None] * unit, axis=2)
        off_line = np.linalg.norm(rel - along[..., None] * unit, axis=2)
        near = dist <= dist.min(axis=1, keepdims=True) + tie
        labels[lo : lo + _POINT_CHUNK] = np.argmin(np.where(near, off_line, np.inf), axis=1)
    return labels


def cell_labels(
    cells: VolumeCells,
    vertices: np.ndarray,
    weights: np.ndarray,
    joints: np.ndarray,
    split: str = "segments",
) -> np.ndarray:
    """Joint id per cell: nearest bone segment, or the nearest skin vertex's dominant joint."""
    if split == "segments":
        starts, ends = bone_segments(joints, vertices, weights)
        return nearest_segment(cells.centres, starts, ends)
    if split == "weights":
        _, nearest = scipy.spatial.cKDTree(vertices).query(cells.centres)
        return np.argmax(np.asarray(weights)[nearest], axis=1)
    raise ValueError(f"split={split!r}: expected one of {', '.join(SPLITS)}")


def cell_mass_properties(
    cells: VolumeCells, labels: np.ndarray, n_segments: int, density: float
) -> list[tuple[float, np.ndarray, np.ndarray, float]]:
    """(mass, com, inertia about com, volume) of the cells of each label (boxes, uniform)."""
    out = []
    volumes = cells.volumes
    for seg in range(n_segments):
        sel = labels == seg
        vol = volumes[sel]
        total = float(vol.sum())
        if total <= 0:
            out.append((0.0, np.zeros(3), np.zeros((3, 3)), 0.0))
            continue
        mass = density * vol
        pos, size = cells.centres[sel], cells.sizes[sel]
        com = mass @ pos / mass.sum()
        rel = pos - com
        own = mass[:, None] * (size**2) / 12.0  # (N, 3): m·a²/12 per axis
        second = np.einsum("n,ni,nj->ij", mass, rel, rel) + np.diag(own.sum(axis=0))
        inertia = np.trace(second) * np.eye(3) - second
        out.append((float(mass.sum()), com, inertia, total))
    return out


def _floor_segment(joint: int, com: np.ndarray) -> SegmentInertia:
    i_sphere = 0.4 * MIN_SEGMENT_MASS * _MIN_RADIUS**2
    return SegmentInertia(
        joint, JOINT_NAMES[joint], MIN_SEGMENT_MASS, com, np.eye(3) * i_sphere, 0.0
    )


def inertias_from_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    skin_weights: np.ndarray,
    joints: np.ndarray,
    density: float = DEFAULT_DENSITY,
    total_mass: float | None = None,
    split: str = "segments",
    spacing: float = DEFAULT_SPACING,
) -> list[SegmentInertia]:
    """Per-joint inertial properties of the volume inside a closed skin.

    ``joints`` (24, 3) are the rest joint centres (bone segments; the com of a joint that
    carries no volume). ``split`` and ``spacing`` see the module docstring. ``total_mass``
    (kg) rescales the carried masses and inertias so that all 24 masses, the floor masses
    of empty joints included, sum to it.
    """
    if density <= 0:
        raise ValueError(f"density must be positive, got {density}")
    if total_mass is not None and total_mass <= 0:
        raise ValueError(f"total mass must be positive, got {total_mass}")
    if split not in SPLITS:
        raise ValueError(f"split={split!r}: expected one of {', '.join(SPLITS)}")
    cells = volume_cells(vertices, faces, spacing)
    sampled = float(cells.volumes.sum())
    if sampled <= 0:
        raise ValueError("the skin encloses no volume (is it closed and outward-oriented?)")
    exact = float(trimesh.triangles.mass_properties(np.asarray(vertices)[faces])["volume"])
    # exact only for a closed skin; for anything else keep the sampled volume
    correction = exact / sampled if abs(exact / sampled - 1.0) < _MAX_CORRECTION else 1.0
    labels = cell_labels(cells, vertices, skin_weights, joints, split)
    props = cell_mass_properties(cells, labels, NUM_JOINTS, density * correction)
    carries = [mass >= MIN_SEGMENT_MASS for mass, *_ in props]
    scale = 1.0
    if total_mass is not None:
        floors = MIN_SEGMENT_MASS * carries.count(False)
        carried = sum(p[0] for p, c in zip(props, carries, strict=True) if c)
        if total_mass <= floors + 1e-9:
            raise ValueError(f"cannot scale to a total mass of {total_mass} kg")
        scale = (total_mass - floors) / carried
    result = []
    for j, (mass, com, inertia, volume) in enumerate(props):
        if not carries[j]:
            result.append(_floor_segment(j, np.asarray(joints[j], dtype=np.float64)))
            continue
        result.append(
            SegmentInertia(
                j, JOINT_NAMES[j], mass * scale, com, inertia * scale, volume * correction
            )
        )
    return result


def segment_inertias(
    model,
    betas: np.ndarray,
    density: float = DEFAULT_DENSITY,
    total_mass: float | None = None,
    split: str = "segments",
) -> list[SegmentInertia]:
    """Mass, com and inertia of each of the 24 SKEL joints' body parts for shape ``betas``.

    ``model`` is a :class:`skel2mjcf.skel.model.SkelModel`; the volume is that of the shaped
    rest skin ``v_shaped`` (q = 0), in the SKEL world rest frame. ``density`` kg/m³;
    ``total_mass`` kg (e.g. a measured body weight) rescales the result to that mass;
    ``split`` see :func:`inertias_from_mesh`.
    """
    from skel2mjcf.skel.forward import SkelReference

    ref = SkelReference(model)
    betas = np.asarray(betas, dtype=np.float64).reshape(1, -1)
    verts = ref.shaped_vertices(betas)[0]
    joints = ref.rest_joints(betas)[0]
    return inertias_from_mesh(
        verts, model.skin_template_f, model.skin_weights, joints, density, total_mass, split
    )


# ------------------------------------------------------------------------------------------
# Comparison with published segment mass fractions.
# ------------------------------------------------------------------------------------------

#: de Leva P. (1996) "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
#: J. Biomech. 29(9):1223-1230, Table 4: segment mass in % of body mass (one side for the
#: limbs). Values as tabulated on the Visual3D wiki page "Adjusted Zatsiorsky-Seluyanov's
#: segment inertia parameters" (wiki.has-motion.com).
DE_LEVA_MASS_PERCENT: dict[str, tuple[float, float]] = {
    # segment: (male, female)
    "head+neck": (6.94, 6.68),
    "trunk": (43.46, 42.57),
    "upper arm": (2.71, 2.55),
    "forearm": (1.62, 1.38),
    "hand": (0.61, 0.56),
    "thigh": (14.16, 14.78),
    "shank": (4.33, 4.81),
    "foot": (1.37, 1.29),
}
DE_LEVA_CITATION = (
    "de Leva P. (1996), Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters, "
    "J. Biomech. 29(9):1223-1230"
)

#: SKEL joints forming each de Leva segment, (right side, left side) for the limbs.
SEGMENT_JOINTS: dict[str, tuple[tuple[int, ...], ...]] = {
    "head+neck": ((13,),),
    "trunk": ((0, 11, 12, 14, 19),),
    "upper arm": ((15,), (20,)),
    "forearm": ((16, 17), (21, 22)),
    "hand": ((18,), (23,)),
    "thigh": ((1,), (6,)),
    "shank": ((2,), (7,)),
    "foot": ((3, 4, 5), (8, 9, 10)),
}


def mass_fractions_from_masses(masses: Sequence[float]) -> list[dict]:
    """Rows ``{segment, model_percent, de_leva_male, de_leva_female, mass_kg}``.

    ``masses`` (24,) kg per SKEL joint. ``model_percent`` is the segment's share of their
    total (for a limb, the mean of the two sides, as de Leva tabulates one side);
    ``mass_kg`` likewise per side.
    """
    masses = np.asarray(masses, dtype=np.float64)
    total = float(masses.sum())
    rows = []
    for segment, sides in SEGMENT_JOINTS.items():
        mass = float(np.mean([masses[list(joints)].sum() for joints in sides]))
        male, female = DE_LEVA_MASS_PERCENT[segment]
        rows.append(
            {
                "segment": segment,
                "model_percent": 100.0 * mass / total,
                "de_leva_male": male,
                "de_leva_female": female,
                "mass_kg": mass,
            }
        )
    return rows


def mass_fraction_table(inertias: Sequence[SegmentInertia]) -> list[dict]:
    """:func:`mass_fractions_from_masses` of the 24 segments ``inertias``."""
    masses = np.zeros(NUM_JOINTS)
    for s in inertias:
        masses[s.joint] = s.mass
    return mass_fractions_from_masses(masses)


def format_mass_fraction_table(rows: Sequence[dict]) -> str:
    """The rows of :func:`mass_fraction_table` as a fixed-width text table."""
    lines = [f"{'segment':<10} {'model %':>8} {'de Leva M %':>12} {'de Leva F %':>12} {'kg':>7}"]
    for r in rows:
        lines.append(
            f"{r['segment']:<10} {r['model_percent']:8.2f} {r['de_leva_male']:12.2f} "
            f"{r['de_leva_female']:12.2f} {r['mass_kg']:7.2f}"
        )
    return "\n".join(lines)


def format_mass_fraction_markdown(tables: Mapping[str, Sequence[dict]]) -> str:
    """A Markdown table of segment shares (% of body mass) beside de Leva's male and female.

    ``tables`` maps a column header (e.g. "this model", "stand-in male") to rows of
    :func:`mass_fraction_table`; every table lists the same segments in the same order.
    Model READMEs and the project's docs both print their tables with this function.
    """
    columns = list(tables.values())
    header = [*tables, "de Leva male", "de Leva female"]
    lines = ["| segment | " + " | ".join(header) + " |", "|---" * (len(header) + 1) + "|"]
    for i, first in enumerate(columns[0]):
        shares = [f"{rows[i]['model_percent']:.2f}" for rows in columns]
        leva = [f"{first['de_leva_male']:.2f}", f"{first['de_leva_female']:.2f}"]
        lines.append(f"| {first['segment']} | " + " | ".join(shares + leva) + " |")
    return "\n".join(lines)
