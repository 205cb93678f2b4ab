"""The package's shape: what sits at its root, no import cycles, a stable public API."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import numpy as np

import skel2mjcf

PACKAGE = Path(skel2mjcf.__file__).parent
#: The only modules at the package root; everything else lives in a subpackage.
ROOT_MODULES = {"__init__", "api", "processes", "validation", "version"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The package modules ``path`` imports at any level (functions included), except
    those imported only for type checking."""
    tree = ast.parse(path.read_text())
    typing_only = {
        id(node)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        for statement in block.body
        for node in ast.walk(statement)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("skel2mjcf"):
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                found.add(child if child in modules else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("skel2mjcf")}
    return found & modules


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in graph[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while not component or component[-1] != node:
                component.append(stack.pop())
            if len(component) > 1:
                out.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return out


def test_root_holds_only_the_api():
    assert {p.stem for p in PACKAGE.glob("*.py")} == ROOT_MODULES


def test_no_import_cycle():
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {name: _imports(path, set(files)) - {name} for name, path in files.items()}
    assert _cycles(graph) == []
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_imports():
    for info in pkgutil.walk_packages(skel2mjcf.__path__, "skel2mjcf."):
        importlib.import_module(info.name)


def test_public_api():
    """The names users build on keep their place and their call signatures."""
    from skel2mjcf.dm_control import SkelWalker, make_environment

    for name in ("build", "write", "load_model", "match_report", "SkelReference",
                 "SkelModel", "BuiltModel", "MatchReport", "__version__"):  # fmt: skip
        assert name in skel2mjcf.__all__ and hasattr(skel2mjcf, name)
    assert list(inspect.signature(skel2mjcf.build).parameters)[:4] == [
        "betas", "gender", "model", "model_dir"
    ]  # fmt: skip
    built = skel2mjcf.build(np.zeros(10), collision=None, actuators="none")
    reference = skel2mjcf.SkelReference(skel2mjcf.load_model())
    joints = reference.forward(np.zeros((1, 46)), np.zeros((1, 10))).joints
    assert joints.shape == (1, 24, 3) and built.compile().nbody > 24
    assert callable(make_environment) and inspect.isclass(SkelWalker)
