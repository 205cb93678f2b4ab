"""Residual reduction: a root path that the floor can carry (after OpenSim's RRA).

A clip whose centre of mass accelerates in ways no ground reaction can produce (a synthetic
or retargeted walk, IK noise) asks the tracker for a residual force on the root, the
reference's own residual ``F(t)`` (:func:`~skel2mjcf.tracking.tracker.reference_residual`:
the root force the floor's contacts, unilateral and within friction, cannot supply at the
followed reference state; the bodies the reference has on the floor are its contact
phases). As the Residual Reduction Algorithm does with the trunk (Delp et al. 2007,
"OpenSim: open-source software to create and analyze dynamic simulations of movement"),
the root path is changed so that this residual falls: a root offset ``Δ(t)`` changes the
force the root needs by ``m·Δ̈``, so :func:`root_correction` finds the smooth horizontal
``Δ`` that cancels the horizontal residual, ``Δ̈ ≈ -F/m``, by sparse least squares over the
whole clip, kept small (:data:`OFFSET_COST`). Before that, the clip's horizontal root
path is low-passed (:func:`root_filter`, :data:`ROOT_FILTER` s): a synthetic or
retargeted walk whose root is solved frame by frame from the stance foot changes its
speed within one frame when the support passes to the other foot (the bundled walk: by
0.23 m/s forward and 0.16 m/s sideways, 2-3 g for one frame), a jump no ground force
produces. Each step's residual enters clipped to
:data:`RESIDUAL_CLIP` body weights, so the impulsive spikes at a change of support foot do
not throw the path about, and the correction is repeated on what is left (:data:`PASSES`
times), the followed reference rebuilt each time with the feet kept where the clip puts
them. The passes do not always converge: on a short overground walk of OpenCap subject 4
(trunk sway) the residual went 18.1, 16.1, 14.7, 20.0, 16.2, 37.8 % BW, so the last pass's
reference is followed only when its residual is within :data:`DIVERGED` times the lowest
pass's; otherwise the lowest pass's is (:func:`followed_pass`). The vertical residual is
left alone: lowering or raising the root would have to bend the nearly straight stance
knee, where the inverse kinematics that keeps the feet is singular.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from scipy.ndimage import gaussian_filter1d

from skel2mjcf.tracking.balance import second_difference

#: Least-squares weights relative to the acceleration error (m/s²): an offset of 6 cm costs
#: as much as 1 m/s² of residual acceleration left.
OFFSET_COST = (1.0 / 0.06) ** 2
#: How many times the residual is measured and corrected.
PASSES = 5
#: Each step's residual force enters the correction clipped to this many body weights.
RESIDUAL_CLIP = 0.3
#: Width (s) of the Gaussian that low-passes the clip's horizontal root path.
ROOT_FILTER = 0.03
#: The last pass has diverged when its mean residual exceeds the lowest pass's this many times.
DIVERGED = 1.25


def followed_pass(mean_residuals: list[float]) -> int:
    """Index of the pass whose reference is followed, given each pass's mean residual
    (any unit, in pass order): the last one, unless it left more than :data:`DIVERGED`
    times the lowest, then the lowest (the first of equals). A cap rather than always the
    lowest: a small rise is noise in a chaotic tracker's input, measured in
    docs/experiments.md."""
    if not mean_residuals:
        raise ValueError("no residual reduction pass was made")
    lowest = int(np.argmin(mean_residuals))
    diverged = mean_residuals[-1] > DIVERGED * mean_residuals[lowest]
    return lowest if diverged else len(mean_residuals) - 1


def root_filter(trans: np.ndarray, dt: float) -> np.ndarray:
    """The root offset (T, 3) m, MuJoCo world (z: 0), that low-passes the horizontal part
    of the root path ``trans`` (T, 3) m, SKEL world (y up), sampled every ``dt`` s, by a
    Gaussian of :data:`ROOT_FILTER` s; the height is left alone (see the module doc). The
    path is continued past its ends by point reflection (``2·x₀ - x₋ₖ``), so that a body
    walking on at a steady speed is not pulled back there, and the ends stay put."""
    width = ROOT_FILTER / dt
    pad = int(np.ceil(4 * width))
    padded = np.pad(trans, ((pad, pad), (0, 0)), mode="reflect", reflect_type="odd")
    change = gaussian_filter1d(padded, width, axis=0, mode="nearest")[pad : pad + len(trans)]
    change -= trans
    return np.stack([change[:, 0], -change[:, 2], np.zeros(len(trans))], axis=1)


def root_correction(
    residual_force: np.ndarray,
    times: np.ndarray,
    mass: float,
    gravity: float,
    dt: float,
    n: int,
) -> np.ndarray:
    """The smooth horizontal root offset Δ (n, 3) m, MuJoCo world (z: 0), every ``dt`` s,
    minimising ``Σ |Δ̈ + F/m|² + OFFSET_COST·|Δ|²`` for the horizontal residual force ``F``
    (T', 3) N measured at ``times`` (T',) s (clipped to :data:`RESIDUAL_CLIP` body weights,
    linearly interpolated to every step); ``mass`` kg, ``gravity`` m/s²."""
    if n < 3:
        return np.zeros((n, 3))
    force = np.array(residual_force, dtype=float)
    force[:, 2] = 0.0
    size = np.linalg.norm(force, axis=1, keepdims=True)
    limit = RESIDUAL_CLIP * mass * gravity
    force *= np.minimum(1.0, limit / np.maximum(size, 1e-12))
    grid = np.arange(n) * dt
    target = -np.stack([np.interp(grid, times, force[:, k]) for k in range(3)], axis=1)
    second = second_difference(n, dt)
    lhs = scipy.sparse.vstack([second, np.sqrt(OFFSET_COST) * scipy.sparse.identity(n)]).tocsc()
    normal = (lhs.T @ lhs).tocsc()
    rhs = lhs.T @ np.vstack([target / mass, np.zeros((n, 3))])
    return np.stack([scipy.sparse.linalg.spsolve(normal, rhs[:, k]) for k in range(3)], axis=1)
