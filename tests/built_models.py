"""Built MuJoCo models of the synthetic stand-in, cached for the whole test session.

The β set of the build, mapping and report tests: 0, ±2 along the first two shape
directions and one random shape.
"""

from __future__ import annotations

import functools

import numpy as np

from skel2mjcf.mjcf import BuiltModel, build_from_model
from skel2mjcf.skel.source import load_model

BETA_SET: dict[str, np.ndarray] = {
    "zero": np.zeros(10),
    "+2e0": 2.0 * np.eye(10)[0],
    "-2e0": -2.0 * np.eye(10)[0],
    "+2e1": 2.0 * np.eye(10)[1],
    "-2e1": -2.0 * np.eye(10)[1],
    "random": np.random.default_rng(7).normal(size=10),
}


@functools.cache
def synthetic(gender: str):
    return load_model(None, gender)


@functools.cache
def built(gender: str, beta_key: str, root: str = "free", full: bool = False) -> BuiltModel:
    """A model of the synthetic stand-in; ``full`` adds collision geoms, actuators and
    keyframes (they do not change the kinematics, so most tests leave them out)."""
    extra = {} if full else {"collision": None, "actuators": "none"}
    return build_from_model(BETA_SET[beta_key], model=synthetic(gender), root=root, **extra)
