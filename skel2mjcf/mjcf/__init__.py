"""MJCF generation: :func:`build` turns a SKEL shape β into a MuJoCo model (``MjSpec``).

The names below load :mod:`skel2mjcf.mjcf.assemble` on first use, so that the stage
modules (``skel2mjcf.mjcf.kinematic_tree`` ...) can be imported on their own, e.g. by
:mod:`skel2mjcf.mapping`, which the assembler itself uses.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skel2mjcf.mjcf.assemble import BuildOptions, BuiltModel, build

__all__ = ["BuildOptions", "BuiltModel", "build"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from skel2mjcf.mjcf import assemble

        return getattr(assemble, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
