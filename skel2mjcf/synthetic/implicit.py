"""The skin of the synthetic stand-in as an implicit surface: a smooth union of primitives.

``field(points) < 0`` inside the body, ``= 0`` on the skin. Each primitive contributes an
approximate signed distance (metres); the union is the log-sum-exp smooth minimum with
blend length :data:`BLEND` so limbs merge into the trunk without creases. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skel2mjcf.synthetic.recipe import Primitives

#: Blend length of the smooth union (m): the fillet where two primitives meet.
BLEND = 0.010


def capsule_distances(prims: Primitives, points: np.ndarray) -> np.ndarray:
    """Approximate signed distance of ``points`` (N, 3) to each tapered capsule (N, Nc)."""
    axis = prims.cap_b - prims.cap_a  # (Nc, 3)
    length2 = np.maximum(np.sum(axis**2, axis=1), 1e-12)
    rel = points[:, None, :] - prims.cap_a[None]  # (N, Nc, 3)
    t = np.clip(np.einsum("nci,ci->nc", rel, axis) / length2, 0.0, 1.0)
    d = rel - t[..., None] * axis[None]
    along_e = np.einsum("nci,ci->nc", d, prims.cap_e)
    d = d + ((prims.cap_flat - 1.0) * along_e)[..., None] * prims.cap_e[None]
    radius = prims.cap_r0 + (prims.cap_r1 - prims.cap_r0) * t
    return np.linalg.norm(d, axis=-1) - radius


def ellipsoid_distances(prims: Primitives, points: np.ndarray) -> np.ndarray:
    """Approximate signed distance to each axis-aligned ellipsoid (N, Ne) (Quilez bound)."""
    rel = points[:, None, :] - prims.ell_c[None]
    k0 = np.linalg.norm(rel / prims.ell_r[None], axis=-1)
    k1 = np.linalg.norm(rel / prims.ell_r[None] ** 2, axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def primitive_distances(prims: Primitives, points: np.ndarray) -> np.ndarray:
    """Signed distances of ``points`` (N, 3) to all primitives, capsules first (N, Np)."""
    points = np.asarray(points, dtype=np.float64)
    return np.concatenate(
        [capsule_distances(prims, points), ellipsoid_distances(prims, points)], axis=1
    )


def primitive_joints(prims: Primitives) -> np.ndarray:
    """The SKEL joint carrying each primitive, in the order of :func:`primitive_distances`."""
    return np.concatenate([prims.cap_joint, prims.ell_joint])


def smooth_union(distances: np.ndarray, blend: float = BLEND) -> np.ndarray:
    """Log-sum-exp smooth minimum over the last axis (a stable ``-k·log Σ exp(-d/k)``)."""
    low = distances.min(axis=-1)
    return low - blend * np.log(np.sum(np.exp(-(distances - low[..., None]) / blend), axis=-1))


#: Beyond this distance a primitive no longer changes the smooth union (e^-10 weight).
_REACH = 10.0 * BLEND


def _bounds(prims: Primitives) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes (Np, 3) around each primitive, padded by :data:`_REACH`."""
    rmax = np.maximum(prims.cap_r0, prims.cap_r1)[:, None]
    lo = np.concatenate([np.minimum(prims.cap_a, prims.cap_b) - rmax, prims.ell_c - prims.ell_r])
    hi = np.concatenate([np.maximum(prims.cap_a, prims.cap_b) + rmax, prims.ell_c + prims.ell_r])
    return lo - _REACH, hi + _REACH


def subset(prims: Primitives, indices: np.ndarray) -> Primitives:
    """The primitives ``indices`` (in :func:`primitive_distances` order), same order."""
    indices = np.asarray(indices, dtype=int)
    n_cap = len(prims.cap_a)
    caps, ells = indices[indices < n_cap], indices[indices >= n_cap] - n_cap
    return Primitives(
        prims.cap_a[caps], prims.cap_b[caps], prims.cap_r0[caps], prims.cap_r1[caps],
        prims.cap_e[caps], prims.cap_flat[caps], prims.cap_joint[caps],
        prims.ell_c[ells], prims.ell_r[ells], prims.ell_joint[ells],
    )  # fmt: skip


def field(prims: Primitives, points: np.ndarray, chunk: int = 100_000) -> np.ndarray:
    """The skin's implicit function at ``points`` (N, 3): negative inside, metres."""
    points = np.asarray(points, dtype=np.float64)
    out = np.empty(len(points))
    for start in range(0, len(points), chunk):
        out[start : start + chunk] = smooth_union(
            primitive_distances(prims, points[start : start + chunk])
        )
    return out


def field_sampled(prims: Primitives, points: np.ndarray) -> np.ndarray:
    """:func:`field` for many points, fast: each primitive is evaluated only inside its
    padded bounding box (points far from every primitive get :data:`_REACH`).

    Equal to :func:`field` to ~1e-4 m near the skin but not smooth at the box faces, so
    only for sampling volumes (meshing), never for gradients or projection.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = _bounds(prims)
    total = np.zeros(len(points))
    low = np.full(len(points), _REACH)
    dists = []
    for p in range(len(lo)):
        idx = np.flatnonzero(np.all((points >= lo[p]) & (points <= hi[p]), axis=1))
        d = primitive_distances(subset(prims, [p]), points[idx])[:, 0]
        np.minimum.at(low, idx, d)
        dists.append((idx, d))
    for idx, d in dists:
        total[idx] += np.exp(-(d - low[idx]) / BLEND)
    value = low.copy()
    covered = total > 0
    value[covered] = low[covered] - BLEND * np.log(total[covered])
    return value


def numeric_gradient(
    value: Callable[[np.ndarray], np.ndarray], points: np.ndarray, step: float = 1e-5
) -> np.ndarray:
    """Central-difference gradient (N, 3) of the scalar field ``value`` at ``points``."""
    grad = np.empty((len(points), 3))
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        grad[:, axis] = (value(points + offset) - value(points - offset)) / (2.0 * step)
    return grad


def gradient(prims: Primitives, points: np.ndarray, step: float = 1e-5) -> np.ndarray:
    """Central-difference gradient of :func:`field` at ``points`` (N, 3)."""
    return numeric_gradient(lambda p: field(prims, p), points, step)


def project_to_zero(
    value: Callable[[np.ndarray], np.ndarray], points: np.ndarray, iterations: int = 8
) -> np.ndarray:
    """Newton-project ``points`` onto the zero level set of ``value`` along its gradient."""
    points = np.array(points, dtype=np.float64)
    for _ in range(iterations):
        level = value(points)
        grad = numeric_gradient(value, points)
        points -= (level / np.maximum(np.sum(grad**2, axis=1), 1e-12))[:, None] * grad
    return points


def project(prims: Primitives, points: np.ndarray, iterations: int = 8) -> np.ndarray:
    """Newton-project ``points`` onto the skin (the zero level set of :func:`field`)."""
    return project_to_zero(lambda p: field(prims, p), points, iterations)
