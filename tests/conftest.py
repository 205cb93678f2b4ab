"""Shared fixtures: models are built once per test session."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

# Offscreen rendering without a display; tests that render skip when no GL backend loads.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from random_model import random_model_dict

from skel2mjcf.model import SkelModel, model_from_dict
from skel2mjcf.model_source import load_model
from skel2mjcf.reference import SkelReference


@functools.cache
def _random_model() -> SkelModel:
    return model_from_dict(random_model_dict(), "random test model", "male")


@pytest.fixture(scope="session")
def random_model() -> SkelModel:
    """A random, well-formed model (generic geometry, exercises every code path)."""
    return _random_model()


@functools.cache
def _synthetic(gender: str) -> SkelModel:
    return load_model(None, gender)


@pytest.fixture(scope="session", params=["male", "female"])
def synthetic_model(request: pytest.FixtureRequest) -> SkelModel:
    """The bundled synthetic stand-in model, both genders."""
    return _synthetic(request.param)


@pytest.fixture(scope="session")
def synthetic_male() -> SkelModel:
    return _synthetic("male")


@pytest.fixture(scope="session")
def random_reference(random_model: SkelModel) -> SkelReference:
    return SkelReference(random_model)
