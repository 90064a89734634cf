"""The service's import graph has no cycle (issue 13).

Every ``import``/``from ... import`` of a ``service`` module counts, the ones
inside functions included (only ``if TYPE_CHECKING:`` imports, which never
run, are left out): an import moved into a function hides a cycle from
Python's loader, not from the reader, and the next module-level import brings
it back as a partially initialised module. The graph is read with ``ast``
(nothing is imported), so this test fails on a cycle even when the package
still happens to import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import service

PACKAGE_DIR = Path(service.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _is_type_checking_block(node: ast.AST) -> bool:
    """``if TYPE_CHECKING:``: imports that never run (annotations only)."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def import_graph() -> dict[str, set[str]]:
    """{module: the service modules it imports}, over every .py file of the package."""
    files = {_module_name(p): p for p in PACKAGE_DIR.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        type_only = {id(n) for block in ast.walk(tree) if _is_type_checking_block(block)
                     for n in ast.walk(block)}
        for node in ast.walk(tree):
            if id(node) in type_only:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node)
                # `from . import x` imports the module x; `from .m import name` imports m.
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            for target in targets:
                # The module itself, or (for `import a.b.c`) the deepest package module that exists.
                while target and target not in files:
                    target = target.rpartition(".")[0]
                if target and target != name and target.split(".")[0] == "service":
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as [a, b, ..., a], or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for root in sorted(graph):
        if state.get(root):
            continue
        path: list[str] = [root]
        stack = [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def test_find_cycle_finds_one_and_only_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    assert "service.settings" in graph["service.app"]  # `from .settings import Settings`
    assert "service.routers.jobs" in graph["service.app"]  # `from .routers import ..., jobs, ...`


# Edges being removed elsewhere, each with the reason; the test below fails once
# an edge is gone, so the allowance is deleted with it and can never go stale.
# operations -> jobs.runner (``JobCancelled``, imported inside a function) closes
# runner -> motion_input -> operations -> runner; issue 13 moves JobCancelled
# and Progress to the job contract (service/jobs/base.py).
ALLOWED_EDGES: set[tuple[str, str]] = {("service.operations", "service.jobs.runner")}


def test_the_service_import_graph_has_no_cycle():
    graph = import_graph()
    for importer, imported in ALLOWED_EDGES:
        graph[importer].discard(imported)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_every_allowed_edge_still_exists():
    graph = import_graph()
    gone = {(a, b) for a, b in ALLOWED_EDGES if b not in graph.get(a, set())}
    assert not gone, f"remove {sorted(gone)} from ALLOWED_EDGES: the import is gone"
