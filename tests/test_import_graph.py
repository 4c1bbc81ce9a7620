"""The import graph of ``src``: no circles, arrows only down the layers, detector alone.

Read from the source with :mod:`ast` (nothing is imported), so an import inside a
function counts like one at the top: a circle hidden by a lazy import is still a circle.
Imports under ``if TYPE_CHECKING:`` count too (they are arrows a reader follows).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: paddysim's layers, lowest first (the README's layout): a module may import its own
#: layer and the ones below it, never one above.  ``paddysim`` is the package's root
#: modules (the version, the engine's versions, the error types, the seed registry, the
#: paper's facts); the
#: command line's entry points (``cli``, ``__main__``) are the top layer.
LAYERS: dict[str, int] = {
    "paddysim": 0,
    "paddysim.physics": 1,
    "paddysim.trial": 2,
    "paddysim.sweep": 3,
    "paddysim.evaluation": 4,
    "paddysim.envs": 5,
    "paddysim.replicate": 6,
    "paddysim.studies": 7,
    "paddysim.commands": 8,
}
#: The root modules (everything else lives in a layer's package).
ROOT_MODULES = {
    "paddysim",
    "paddysim.__main__",
    "paddysim.cli",
    "paddysim.engine",
    "paddysim.markdown",
    "paddysim.errors",
    "paddysim.paper",
    "paddysim.seeds",
}
#: Root modules that belong to the top layer (the command line's entry points).
TOP_MODULES = {"paddysim.cli", "paddysim.__main__"}
#: What the physics layer must never reach, directly or not.
NOT_FROM_PHYSICS = ("paddysim.trial", "paddysim.evaluation", "paddysim.envs")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (``from pkg import mod`` counts as ``pkg.mod``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")
                anchor = anchor if is_package else anchor[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # ``from pkg import mod`` depends on ``pkg.mod``; ``from pkg import name`` on pkg
            subs = [f"{base}.{alias.name}" for alias in node.names]
            targets = [t for t in subs if t in known] or [base]
            if len(targets) < len(subs):
                targets.append(base)
        else:
            continue
        for target in targets:
            if target in known:
                out.add(target)
    out.discard(name)
    return out


@functools.cache
def _read_graph() -> dict[str, frozenset[str]]:
    """The graph as read from ``src``, once per session (the source does not change)."""
    modules = _modules()
    known = set(modules)
    return {name: frozenset(_imports(name, path, known)) for name, path in modules.items()}


def _graph() -> dict[str, set[str]]:
    """The import graph of ``src``: a fresh copy for each caller to change at will."""
    return {name: set(targets) for name, targets in _read_graph().items()}


def _layer(module: str) -> int | None:
    if not module.startswith("paddysim"):
        return None
    if module in TOP_MODULES:
        return LAYERS["paddysim.commands"]
    best = None
    for prefix in LAYERS:
        if (module == prefix or module.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best)
        ):
            best = prefix
    assert best is not None, module
    return LAYERS[best]


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (a list of modules, first == last), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)) is not None:
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)) is not None:
            return found
    return None


def _package_of(module: str) -> str:
    """The sub-package (layer) of a paddysim module, or the module for a root module."""
    parts = module.split(".")
    if parts[0] == "paddysim" and len(parts) > 2:
        return ".".join(parts[:2])
    if parts[0] == "paddysim" and len(parts) == 2 and f"paddysim.{parts[1]}" in LAYERS:
        return module
    return module


def test_the_graph_sees_lazy_imports() -> None:
    graph = _graph()
    # imports inside functions of commands/score.py
    assert "paddysim.evaluation.budget" in graph["paddysim.commands.score"]
    assert "paddysim.evaluation.plugin" in graph["paddysim.commands.score"]
    # ``from pkg import mod`` is an arrow to the module
    assert "paddysim.sweep.run" in graph["paddysim.commands.sweep"]


def test_no_import_circle_between_modules() -> None:
    graph = _graph()
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_no_import_circle_between_layers() -> None:
    graph = _graph()
    packages: dict[str, set[str]] = {}
    for module, targets in graph.items():
        if not module.startswith("paddysim"):
            continue
        src = _package_of(module)
        for target in targets:
            if target.startswith("paddysim") and _package_of(target) != src:
                packages.setdefault(src, set()).add(_package_of(target))
    assert _cycle(packages) is None, " -> ".join(_cycle(packages) or [])


def test_arrows_run_down_the_layers() -> None:
    wrong = []
    for module, targets in _graph().items():
        here = _layer(module)
        if here is None:
            continue
        for target in sorted(targets):
            there = _layer(target)
            if there is not None and there > here:
                wrong.append(f"{module} -> {target}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("forbidden", NOT_FROM_PHYSICS)
def test_physics_reaches_no_higher_layer(forbidden: str) -> None:
    graph = _graph()
    seen: set[str] = set()
    todo = [m for m in graph if m.startswith("paddysim.physics")]
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        todo.extend(graph[module])
    reached = sorted(m for m in seen if m == forbidden or m.startswith(forbidden + "."))
    assert not reached, reached


def test_detector_imports_no_paddysim() -> None:
    wrong = [
        f"{module} -> {target}"
        for module, targets in _graph().items()
        if module.startswith("detector")
        for target in targets
        if target.startswith("paddysim")
    ]
    assert not wrong, wrong


def test_every_paddysim_module_is_in_a_layer() -> None:
    loose = sorted(
        m
        for m in _modules()
        if m.startswith("paddysim")
        and m.count(".") <= 1
        and m not in ROOT_MODULES
        and m not in LAYERS
    )
    assert not loose, f"modules outside the layer packages: {loose}"


def test_the_checks_find_a_circle_and_an_upward_arrow() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    assert _layer("paddysim.physics.simulator") < _layer("paddysim.trial.results")
    assert _layer("paddysim.cli") == LAYERS["paddysim.commands"]
