"""A batched, bounded Levenberg-Marquardt solver for many small independent problems.

Each row of ``x`` (B, P) is one problem (e.g. one frame of a motion) with residuals
``residual(x, rows)`` (B', M) for parameter rows ``x`` (B', P) belonging to problems
``rows`` (B',). Jacobians are forward differences, evaluated for all problems and a
chunk of parameters in one call of ``residual``, so the cost is one batched evaluation
per parameter and iteration instead of a Python loop over problems. Bounds are kept by
projecting each step; the damping adapts per problem (a step is kept only where it
lowers that problem's cost).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Residual = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: ``jacobian(x, rows)`` -> (B, M, P), an analytic alternative to forward differences.
Jacobian = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: Most problem rows evaluated in one call (bounds the memory of one batch).
_MAX_ROWS = 12000


@dataclass(frozen=True)
class Solution:
    """Solved parameters (B, P), final cost ``½|r|²`` per problem (B,), iterations run."""

    x: np.ndarray
    cost: np.ndarray
    iterations: int


def _jacobian(residual: Residual, x: np.ndarray, r0: np.ndarray, step: float) -> np.ndarray:
    batch, n_params = x.shape
    jac = np.empty((batch, r0.shape[1], n_params))
    rows = np.arange(batch)
    chunk = max(1, _MAX_ROWS // batch)
    for start in range(0, n_params, chunk):
        params = np.arange(start, min(n_params, start + chunk))
        probe = np.repeat(x[None], len(params), axis=0)  # (k, B, P)
        probe[np.arange(len(params)), :, params] += step
        out = residual(probe.reshape(-1, n_params), np.tile(rows, len(params)))
        jac[:, :, params] = ((out.reshape(len(params), batch, -1) - r0[None]) / step).transpose(
            1, 2, 0
        )
    return jac


def least_squares(
    residual: Residual,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    iterations: int = 30,
    step: float = 1e-6,
    tolerance: float = 1e-8,
    jacobian: Jacobian | None = None,
) -> Solution:
    """Minimise ``½|residual(x)|²`` for every row of ``x0`` within ``[lower, upper]``.

    ``jacobian`` replaces the forward differences (step ``step``) when given.
    """
    x = np.clip(np.array(x0, dtype=np.float64), lower, upper)
    r = residual(x, np.arange(x.shape[0]))
    cost = 0.5 * np.sum(r**2, axis=1)
    damping = np.full(x.shape[0], 1e-3)
    active = np.arange(x.shape[0])  # problems still improving
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 (the count is returned)
        xa, ra = x[active], r[active]
        jac = jacobian(xa, active) if jacobian is not None else _jacobian(residual, xa, ra, step)
        normal = np.einsum("bmi,bmj->bij", jac, jac)
        gradient = np.einsum("bmi,bm->bi", jac, ra)
        diagonal = np.einsum("bii->bi", normal)
        damp = damping[active]
        system = normal + (damp[:, None] * (diagonal + 1e-9))[:, :, None] * np.eye(x.shape[1])
        delta = -np.linalg.solve(system, gradient[..., None])[..., 0]
        trial = np.clip(xa + delta, lower, upper)
        r_trial = residual(trial, active)
        cost_trial = 0.5 * np.sum(r_trial**2, axis=1)
        better = cost_trial < cost[active]
        gain = np.where(better, cost[active] - cost_trial, 0.0)
        kept = active[better]
        x[kept], r[kept], cost[kept] = trial[better], r_trial[better], cost_trial[better]
        damping[active] = np.where(better, damp * 0.3, damp * 10.0).clip(1e-9, 1e9)
        # A problem is done when a kept step gains little, or when no step is found.
        finished = (better & (gain <= tolerance * (1.0 + cost[active]))) | (damping[active] > 1e6)
        active = active[~finished]
        if len(active) == 0:
            break
    return Solution(x, cost, done)
