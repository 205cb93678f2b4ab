"""The converter's batched least-squares solver: Jacobians kept across refused steps, and
the memo that shares a residual's work with the Jacobian at the same point."""

from __future__ import annotations

import numpy as np

from skel2mjcf.convert.solver import RowMemo, least_squares

#: Rosenbrock-like problems, one per row: r = (a·(x1 - x0²), 1 - x0), a per problem.
SCALE = np.array([10.0, 30.0, 100.0])


def _residual(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return np.stack([SCALE[rows] * (x[:, 1] - x[:, 0] ** 2), 1.0 - x[:, 0]], axis=1)


def _jacobian(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    jac = np.zeros((len(x), 2, 2))
    jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0] = -2 * SCALE[rows] * x[:, 0], SCALE[rows], -1.0
    return jac


def test_jacobians_are_computed_only_where_the_parameters_moved() -> None:
    """A problem's Jacobian is never evaluated twice at the same point (a refused step keeps
    it), so it is evaluated less often than the problem iterates along the curved valley;
    every problem still reaches the minimum (1, 1)."""
    at: dict[int, list[tuple[float, ...]]] = {0: [], 1: [], 2: []}
    iterated = np.zeros(3, dtype=int)

    def jacobian(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        for row, point in zip(rows, x, strict=True):
            at[int(row)].append(tuple(point))
        return _jacobian(x, rows)

    def residual(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        iterated[rows] += 1  # the first call is the start, each later one an iteration
        return _residual(x, rows)

    start = np.array([[-1.2, 1.0], [0.5, -0.5], [-0.5, 0.8]])
    solution = least_squares(residual, start, np.full(2, -5.0), np.full(2, 5.0),
                             iterations=200, jacobian=jacobian)  # fmt: skip
    np.testing.assert_allclose(solution.x, 1.0, atol=1e-4)
    for row, points in at.items():
        assert len(set(points)) == len(points), row
    counts = np.array([len(at[row]) for row in range(3)])
    assert np.all(counts <= iterated - 1)
    assert np.any(counts < iterated - 1)


def test_row_memo_reuses_exact_points_only() -> None:
    """The memo computes a row again when its parameters differ by one ulp, returns the
    stored result when they are equal, and stores nothing from a batch naming a row twice."""
    calls = []

    def compute(x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray]:
        calls.append(rows.copy())
        return (x.sum(axis=1) * 2.0,)

    memo = RowMemo(4, 2, compute)
    x = np.array([[1.0, 2.0], [3.0, 4.0]])
    (first,) = memo(x, np.array([0, 2]))
    (again,) = memo(x, np.array([0, 2]))
    np.testing.assert_array_equal(first, again)
    assert len(calls) == 1
    nudged = x.copy()
    nudged[1, 0] = np.nextafter(3.0, 4.0)
    (moved,) = memo(nudged, np.array([0, 2]))
    np.testing.assert_array_equal(calls[-1], [2])
    assert moved[1] == 2.0 * (nudged[1].sum())
    memo(np.array([[5.0, 5.0], [6.0, 6.0]]), np.array([1, 1]))
    memo(np.array([[6.0, 6.0]]), np.array([1]))
    np.testing.assert_array_equal(calls[-1], [1])  # not stored from the repeated batch
