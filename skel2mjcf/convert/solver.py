"""A batched, bounded Levenberg-Marquardt solver for many small independent problems.

Each row of ``x`` (B, P) is one problem (e.g. one frame of a motion) with residuals
``residual(x, rows)`` (B', M) for parameter rows ``x`` (B', P) belonging to problems
``rows`` (B',). Jacobians are analytic when given, else forward differences, evaluated
for all problems and a chunk of parameters in one call of ``residual``, so the cost is one
batched evaluation per parameter and iteration instead of a Python loop over problems. A
problem whose step was refused keeps its Jacobian (its point did not move). Bounds are
kept by projecting each step; the damping adapts per problem (a step is kept only where
it lowers that problem's cost). :class:`RowMemo` lets a residual share its work (forward
kinematics, say) with the Jacobian asked for at the same point.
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


class RowMemo:
    """The last result of ``compute(x, rows)`` for each problem row, and the parameters it
    was computed at, so that a Jacobian asked for where the residual was just evaluated
    reuses that evaluation's work (forward kinematics, say). ``compute`` returns a tuple of
    arrays whose first axis is the batch; ``n_rows`` problems of ``n_params`` parameters.
    """

    def __init__(
        self,
        n_rows: int,
        n_params: int,
        compute: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, ...]],
    ) -> None:
        self._compute = compute
        self._at = np.full((n_rows, n_params), np.nan)
        self._values: tuple[np.ndarray, ...] | None = None

    def __call__(self, x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        unique = len(np.unique(rows)) == len(rows)  # a row twice: nothing is stored
        known = np.all(self._at[rows] == x, axis=1) if unique else np.zeros(len(rows), bool)
        if known.all():
            return tuple(stored[rows] for stored in self._values)
        fresh = self._compute(x[~known], rows[~known])
        if self._values is None:
            self._values = tuple(np.empty((len(self._at),) + f.shape[1:]) for f in fresh)
        out = []
        for stored, value in zip(self._values, fresh, strict=True):
            full = np.empty((len(rows),) + value.shape[1:])
            full[known], full[~known] = stored[rows[known]], value
            out.append(full)
            if unique:
                stored[rows[~known]] = value
        if unique:
            self._at[rows[~known]] = x[~known]
        return tuple(out)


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
    jac = np.empty((x.shape[0], r.shape[1], x.shape[1]))  # at x, for the rows of `active`
    stale = np.ones(x.shape[0], dtype=bool)  # problems whose x moved since their Jacobian
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 (the count is returned)
        xa, ra = x[active], r[active]
        todo = stale[active]  # a problem whose last step was refused keeps its Jacobian
        if todo.any():
            moved = active[todo]
            jac[todo] = (
                jacobian(xa[todo], moved)
                if jacobian is not None
                else _jacobian(residual, xa[todo], ra[todo], step)
            )
        stale[active] = False
        transposed = np.swapaxes(jac, 1, 2)  # batched BLAS products, not einsum loops
        normal = transposed @ jac
        gradient = (transposed @ ra[..., None])[..., 0]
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
        stale[kept] = True
        damping[active] = np.where(better, damp * 0.3, damp * 10.0).clip(1e-9, 1e9)
        # A problem is done when a kept step gains little, or when no step is found.
        finished = (better & (gain <= tolerance * (1.0 + cost[active]))) | (damping[active] > 1e6)
        active, jac = active[~finished], jac[~finished]
        if len(active) == 0:
            break
    return Solution(x, cost, done)
