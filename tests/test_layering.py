"""The import graph of the packages: no cycles, and only the arrows the architecture allows.

Every module of ``sim``, ``learning``, ``server`` and ``web`` is parsed with :mod:`ast` (nothing is
imported); an edge A → B means A's source imports B, wherever the import statement is (function bodies
and ``TYPE_CHECKING`` blocks included: a type-only import is still a dependency).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "learning", "server", "web")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))}


MODULES = _modules()


def _imported(module: str, path: Path) -> Iterator[str]:
    """Names of the project modules ``module`` imports (a ``from X import name`` of a submodule counts it)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for name in targets:
            known = name
            while known and known not in MODULES:
                known = known.rpartition(".")[0]
            if known and known != module:
                yield known


GRAPH = {module: set(_imported(module, path)) for module, path in MODULES.items()}


def _is_ancestor_package(importer: str, imported: str) -> bool:
    """``a.b.c`` importing its own package ``a.b`` (its ``__init__``) is how Python loads it, not a layer arrow."""
    return importer.startswith(imported + ".")


def _cycles() -> list[list[str]]:
    """One representative cycle per strongly connected component with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0

    def edges(node: str) -> list[str]:
        return sorted(m for m in GRAPH[node] if not _is_ancestor_package(node, m))

    def visit(node: str) -> None:
        nonlocal counter
        index[node] = low[node] = counter
        counter += 1
        stack.append(node)
        on_stack.add(node)
        for succ in edges(node):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for module in sorted(GRAPH):
        if module not in index:
            visit(module)
    return components


def _arrows(source: str, targets: tuple[str, ...]) -> list[str]:
    return sorted(
        f"{importer} -> {imported}"
        for importer, imports in GRAPH.items()
        if importer == source or importer.startswith(source + ".")
        for imported in imports
        if any(imported == t or imported.startswith(t + ".") for t in targets)
    )


def test_the_graph_is_read_from_every_package():
    assert all(any(m == p or m.startswith(p + ".") for m in MODULES) for p in PACKAGES)
    assert "server.workflows.insertion" in GRAPH["server.workflows.paper"]


def test_no_import_cycle_between_modules():
    assert _cycles() == []


def test_sim_imports_no_learning_server_or_web():
    assert _arrows("sim", ("learning", "server", "web")) == []


def test_learning_imports_no_server_or_web():
    assert _arrows("learning", ("server", "web")) == []


def test_workflows_import_no_database_api_jobs_or_services():
    forbidden = ("server.db", "server.api", "server.jobs", "server.services")
    assert _arrows("server.workflows", forbidden) == []


def test_server_imports_no_web():
    assert _arrows("server", ("web",)) == []
