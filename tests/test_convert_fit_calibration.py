"""The converter's calibration fit: its analytic Jacobian against central differences."""

from __future__ import annotations

import numpy as np

from skel2mjcf.convert.opensim_fit import ARM_DOFS, HINGES, LONG_BONES, CalibrationFit, J
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, LEG_DOFS


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    vec = rng.normal(size=(n, 3))
    return vec / np.linalg.norm(vec, axis=1, keepdims=True)


def test_calibration_jacobian_matches_central_differences(synthetic_male) -> None:
    """Every column of ``CalibrationFit.jacobian`` (legs and arms free, random targets far
    from the pose, random β, scapulae off zero) equals the central difference of its
    residual to 1e-6 of the largest entry: central differences with a step of 1e-6 are
    accurate to ~1e-9 here, and a DOF left out of an axis's or a direction's derivative
    changes a column by O(1)."""
    rng = np.random.default_rng(0)
    reference = SkelReference(synthetic_male)
    free = np.array(list(LEG_DOFS["r"] + LEG_DOFS["l"]) + list(ARM_DOFS["r"] + ARM_DOFS["l"]))
    pairs = np.array([(J[a], J[b]) for _, a, b in LONG_BONES])
    hinges = [DOF_NAMES.index(name) for name in HINGES]
    base = np.zeros((1, len(DOF_NAMES)))
    base[0, 26:29] = 0.1
    fit = CalibrationFit(reference, 0.5 * rng.normal(size=10), base, free, pairs,
                         _unit(rng, len(pairs)), hinges, _unit(rng, len(hinges)), 3)  # fmt: skip
    low, high = DOF_RANGES[free, 0], DOF_RANGES[free, 1]
    x = low + (high - low) * rng.uniform(0.2, 0.8, (3, len(free)))
    rows = np.arange(3)
    analytic = fit.jacobian(x, rows)
    step = 1e-6 * np.eye(len(free))
    numeric = np.stack(
        [(fit.residual(x + s, rows) - fit.residual(x - s, rows)) / 2e-6 for s in step], axis=-1
    )
    assert analytic.shape == numeric.shape
    assert np.abs(analytic - numeric).max() <= 1e-6 * np.abs(numeric).max()
