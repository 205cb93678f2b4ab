"""Mesh the synthetic stand-in's implicit skin into a 6890-vertex closed genus-0 mesh.

Build-time only (optional dependencies scikit-image and fast-simplification, the
``build-synthetic`` extra): marching cubes on a narrow band around the skin, quadric
decimation below 6890 vertices, then edge splits (longest edge first, new vertex on the
implicit surface) to exactly 6890 vertices, tangential relaxation, Delaunay edge flips,
repair of any folded or self-intersecting face, and the vertices of SKEL_MATH.md 4.9 moved
to their ids. The result is committed as ``skel2mjcf/data/synthetic/skin_<gender>.npz`` so that
loading the model needs numpy only.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage
import scipy.sparse
import trimesh

from skel2mjcf.synthetic import implicit, meshcheck
from skel2mjcf.synthetic.landmarks import place_named_vertices
from skel2mjcf.synthetic.recipe import Body

NUM_VERTS = 6890
_FINE = 0.0045  # marching-cubes voxel (m)
_FOLD_COS = 0.0  # a face whose normal points against the field's gradient is folded
_RATIO = 3  # the band around the skin is found on a grid this many times coarser


def _missing(name: str, extra: str) -> ImportError:
    return ImportError(
        f"rebuilding the synthetic stand-in mesh needs {name}; "
        f"install it with `pip install skel2mjcf[build-synthetic]` ({extra})"
    )


def _sample_field(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """The implicit field on a fine grid (volume, origin): exact in a band around the skin
    (found on a grid :data:`_RATIO` times coarser), the nearest coarse value elsewhere."""
    prims = body.primitives
    lo = np.minimum(prims.cap_a.min(0), prims.ell_c.min(0)) - 0.15
    hi = np.maximum(prims.cap_b.max(0), prims.ell_c.max(0)) + 0.15
    coarse_step = _RATIO * _FINE
    cells = np.ceil((hi - lo) / coarse_step).astype(int)
    axes = [lo[i] + coarse_step * np.arange(cells[i] + 1) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    coarse = implicit.field_sampled(prims, grid).reshape(cells + 1)
    band = scipy.ndimage.binary_dilation(np.abs(coarse) < coarse_step, iterations=1)
    volume = coarse.astype(np.float32)
    for axis in range(3):  # nearest coarse value: the right sign away from the skin
        band = np.repeat(band, _RATIO, axis=axis)
        volume = np.repeat(volume, _RATIO, axis=axis)
    points = lo + _FINE * np.argwhere(band)
    volume[band] = implicit.field_sampled(prims, points)
    return volume, lo


def marching_cubes_mesh(body: Body) -> trimesh.Trimesh:
    """The zero level set of the body's field as a watertight triangle mesh."""
    try:
        from skimage.measure import marching_cubes
    except ImportError as exc:
        raise _missing("scikit-image", "marching cubes") from exc
    volume, origin = _sample_field(body)
    verts, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(_FINE,) * 3)
    mesh = trimesh.Trimesh(verts + origin, faces[:, ::-1], process=True)
    parts = mesh.split(only_watertight=False)
    mesh = max(parts, key=lambda m: len(m.faces))
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def decimate(mesh: trimesh.Trimesh, target_verts: int) -> trimesh.Trimesh:
    """Quadric decimation to at most ``target_verts`` vertices (fast-simplification)."""
    try:
        import fast_simplification
    except ImportError as exc:
        raise _missing("fast-simplification", "mesh decimation") from exc
    target_faces = 2 * target_verts - 4
    reduction = 1.0 - target_faces / len(mesh.faces)
    verts, faces = fast_simplification.simplify(
        mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32), target_reduction=reduction
    )
    out = trimesh.Trimesh(verts.astype(np.float64), faces, process=True)
    return out


def split_to_count(
    verts: np.ndarray, faces: np.ndarray, count: int, body: Body
) -> tuple[np.ndarray, np.ndarray]:
    """Split the longest edge (new vertex projected on the skin) until ``count`` vertices."""
    verts = [tuple(v) for v in verts]
    faces = [list(f) for f in faces]
    edge_faces: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for k in range(3):
            a, b = f[k], f[(k + 1) % 3]
            edge_faces.setdefault((min(a, b), max(a, b)), []).append(fi)
    while len(verts) < count:
        keys = list(edge_faces)
        vv = np.asarray(verts)
        ends = np.asarray(keys)
        lengths = np.linalg.norm(vv[ends[:, 0]] - vv[ends[:, 1]], axis=1)
        order = np.argsort(-lengths, kind="stable")
        # Split a batch of long edges that share no face (their order does not matter).
        used: set[int] = set()
        batch = []
        for e in order[: 4 * (count - len(verts)) + 8]:
            fs = edge_faces[keys[e]]
            if used.isdisjoint(fs):
                used.update(fs)
                batch.append(keys[e])
            if len(batch) >= count - len(verts):
                break
        mids = np.array([(vv[a] + vv[b]) / 2.0 for a, b in batch])
        mids = implicit.project(body.primitives, mids)
        for (a, b), mid in zip(batch, mids, strict=True):
            m = len(verts)
            verts.append(tuple(mid))
            for fi in list(edge_faces.pop((a, b))):
                f = faces[fi]
                k = next(i for i in range(3) if {f[i], f[(i + 1) % 3]} == {a, b})
                p, q, r = f[k], f[(k + 1) % 3], f[(k + 2) % 3]
                # Face (p, q, r) with edge p-q becomes (p, m, r) and (m, q, r).
                new = len(faces)
                faces[fi] = [p, m, r]
                faces.append([m, q, r])
                for e2 in ((min(q, r), max(q, r)),):
                    lst = edge_faces[e2]
                    lst[lst.index(fi)] = new
                edge_faces.setdefault((min(p, m), max(p, m)), []).append(fi)
                edge_faces.setdefault((min(m, q), max(m, q)), []).append(new)
                edge_faces.setdefault((min(m, r), max(m, r)), []).extend([fi, new])
    return np.asarray(verts), np.asarray(faces, dtype=np.int64)


def _angle(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Angle at ``p`` of the triangles (p, q, r), vectorised."""
    u, v = q - p, r - p
    cos = np.sum(u * v, axis=1) / np.maximum(
        np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-30
    )
    return np.arccos(np.clip(cos, -1.0, 1.0))


def flip_edges(verts: np.ndarray, faces: np.ndarray, rounds: int = 30) -> np.ndarray:
    """Delaunay edge flips (no fold, no duplicate edge): removes sliver triangles.

    Keeps the vertices, the face count, the orientation and the genus.
    """
    faces = faces.copy()
    n = len(verts)
    for _ in range(rounds):
        half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        opposite = faces[:, [2, 0, 1]].reshape(-1)
        key = np.minimum(half[:, 0], half[:, 1]) * n + np.maximum(half[:, 0], half[:, 1])
        order = np.argsort(key, kind="stable")
        first, second = order[0::2], order[1::2]  # closed mesh: each edge twice
        a, b = half[first, 0], half[first, 1]
        c, d = opposite[first], opposite[second]
        excess = _angle(verts[c], verts[a], verts[b]) + _angle(verts[d], verts[a], verts[b]) - np.pi
        cand = np.flatnonzero(excess > 1e-6)
        if len(cand) == 0:
            break
        existing = set(key.tolist())
        used: set[int] = set()
        flipped = 0
        for e in cand[np.argsort(-excess[cand], kind="stable")]:
            f1, f2 = int(first[e] // 3), int(second[e] // 3)
            ea, eb, ec, ed = int(a[e]), int(b[e]), int(c[e]), int(d[e])
            new_key = min(ec, ed) * n + max(ec, ed)
            if f1 in used or f2 in used or ec == ed or new_key in existing:
                continue
            old_n = np.cross(verts[eb] - verts[ea], verts[ec] - verts[ea]) + np.cross(
                verts[ea] - verts[eb], verts[ed] - verts[eb]
            )
            n1 = np.cross(verts[ed] - verts[ea], verts[ec] - verts[ea])
            n2 = np.cross(verts[ec] - verts[eb], verts[ed] - verts[eb])
            if n1 @ old_n <= 0.0 or n2 @ old_n <= 0.0:
                continue
            faces[f1], faces[f2] = (ea, ed, ec), (eb, ec, ed)
            used.update((f1, f2))
            existing.add(new_key)
            existing.discard(min(ea, eb) * n + max(ea, eb))
            flipped += 1
        if flipped == 0:
            break
    return faces


def _defective_faces(verts: np.ndarray, faces: np.ndarray, body: Body) -> np.ndarray:
    """Faces that intersect another face or fold over (normal against the field's)."""
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-15)
    grad = implicit.gradient(body.primitives, tri.mean(axis=1))
    grad /= np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-15)
    folded = np.flatnonzero(np.sum(normal * grad, axis=1) < _FOLD_COS)
    crossing = meshcheck.self_intersecting_pairs(verts, faces).ravel()
    return np.union1d(folded, crossing)


def untangle(
    verts: np.ndarray, faces: np.ndarray, body: Body, rounds: int = 30
) -> tuple[np.ndarray, np.ndarray]:
    """Repair folded or self-intersecting faces: move their vertices to the mean of their
    neighbours (back on the skin) and flip edges, until none is left."""
    for _ in range(rounds):
        bad = _defective_faces(verts, faces, body)
        if len(bad) == 0:
            return verts, faces
        mean_of = meshcheck.neighbour_mean(faces, len(verts))
        region = np.zeros(len(verts), dtype=bool)
        region[faces[bad].ravel()] = True
        verts = np.where(region[:, None], mean_of @ verts, verts)
        verts[region] = implicit.project(body.primitives, verts[region], iterations=4)
        faces = flip_edges(verts, faces)
    raise RuntimeError("the skin mesh still folds or self-intersects after repair")


def relax(verts: np.ndarray, faces: np.ndarray, body: Body, iterations: int = 6) -> np.ndarray:
    """Tangential Laplacian relaxation, each step projected back onto the skin."""
    mean_of = meshcheck.neighbour_mean(faces, len(verts))
    for _ in range(iterations):
        normal = trimesh.Trimesh(verts, faces, process=False).vertex_normals
        step = mean_of @ verts - verts
        step -= np.sum(step * normal, axis=1, keepdims=True) * normal
        verts = implicit.project(body.primitives, verts + 0.5 * step, iterations=3)
    return verts


def build_skin_mesh(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """The stand-in's skin for one body: (6890, 3) vertices, (13776, 3) faces."""
    mesh = marching_cubes_mesh(body)
    mesh = decimate(mesh, NUM_VERTS - 400)
    if len(mesh.vertices) > NUM_VERTS:
        raise RuntimeError(f"decimation left {len(mesh.vertices)} vertices (> {NUM_VERTS})")
    verts = implicit.project(body.primitives, mesh.vertices)
    verts, faces = split_to_count(verts, mesh.faces, NUM_VERTS, body)
    verts = relax(verts, faces, body)
    faces = flip_edges(verts, faces)
    verts, faces = untangle(relax(verts, faces, body, iterations=2), faces, body)
    return place_named_vertices(verts, faces, body)
