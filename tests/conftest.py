"""Shared fixtures (models are built once per test session) and the skip policy.

A test may skip only for a reason on :data:`ALLOWED_SKIPS`: the licensed SKEL files are
absent, an optional extra is not installed, or (only where the machine has no library for
the chosen ``MUJOCO_GL`` backend) there is no OpenGL. Any other skip fails the run, so a
broken import or a real rendering error cannot pass as "skipped".
"""

from __future__ import annotations

import ctypes.util
import functools
import os
import re
import sys
from pathlib import Path

# Offscreen rendering without a display; tests that render skip when no GL backend loads.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from random_model import random_model_dict

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel, model_from_dict
from skel2mjcf.skel.source import load_model

#: Backend named by MUJOCO_GL -> the system library it loads.
_GL_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "glfw"}


def _no_gl_library() -> bool:
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    return ctypes.util.find_library(_GL_LIBRARIES.get(backend, backend)) is None


#: Skip reasons a run may contain (regular expressions, searched in the reason) and whether
#: each is allowed on this machine.
ALLOWED_SKIPS: dict[str, bool] = {
    r"^licensed SKEL files not available": True,
    r"is not installed \(pip install skel2mjcf\[[a-z-]+\]\)$": True,
    r"^no OpenGL backend": _no_gl_library(),
}
_unexpected_skips: list[str] = []


def skip_is_allowed(reason: str) -> bool:
    """True when ``reason`` matches an allowed entry of :data:`ALLOWED_SKIPS`."""
    return any(ok and re.search(pattern, reason) for pattern, ok in ALLOWED_SKIPS.items())


def _note_skip(report: pytest.CollectReport | pytest.TestReport) -> None:
    if not report.skipped or hasattr(report, "wasxfail"):
        return
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) else str(longrepr)
    reason = reason.removeprefix("Skipped: ")
    if not skip_is_allowed(reason):
        _unexpected_skips.append(f"{report.nodeid}: {reason}")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Start every session without cached models or results of the package and the test
    helpers. A no-op in a normal run; mutation testing runs many sessions in one process,
    and a cache filled by the unmutated code would hide a mutant."""
    roots = (str(Path(__file__).parent), str(Path(__file__).parents[1] / "skel2mjcf"))
    for module in list(sys.modules.values()):
        if not str(getattr(module, "__file__", "")).startswith(roots):
            continue
        for value in list(vars(module).values()):
            if callable(getattr(value, "cache_clear", None)):
                value.cache_clear()


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _note_skip(report)


def pytest_collectreport(report: pytest.CollectReport) -> None:
    _note_skip(report)


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    if _unexpected_skips:
        terminalreporter.section("skips outside the allow-list (tests/conftest.py)", red=True)
        for line in _unexpected_skips:
            terminalreporter.line(line)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _unexpected_skips and exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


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
