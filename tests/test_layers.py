"""The layers of the package (docs/development.md, "Package layout"): the import graph of castor,
computed from the source with ast, has no cycle between packages, and castor.spec (the contract)
imports nothing else of castor.

Every import counts, also the ones inside functions (most of castor's imports of a heavy module are
deferred into the function that needs it, and a deferred import is still a dependency: a cycle
through one is a module that cannot be understood, tested or moved apart from the other). The
public API's names, which castor/__init__.py imports on first use from a table of module names,
count as imports of the root package.
"""

from __future__ import annotations

import ast
import functools
import pathlib
from collections import defaultdict

import castor

PACKAGE = pathlib.Path(castor.__file__).resolve().parent      # the tree under test (also installed)


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str) -> bool:
    """Whether ``name`` (castor.a.b) is a module or package of the tree."""
    rel = pathlib.Path(*name.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def _imports(path: pathlib.Path) -> set[str]:
    """The castor modules that the module at ``path`` imports, wherever in it (absolute names)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            # from castor.spec import schema: the submodule; from castor import __version__: the package
            modules = {f"{base}.{alias.name}" for alias in node.names if _is_module(f"{base}.{alias.name}")}
            found.update(modules if len(modules) == len(node.names) else modules | {base})
    if name == "castor":
        found.update(f"castor{module}" for module in castor._LAZY.values())
    return {module for module in found if module == "castor" or module.startswith("castor.")}


def _unit(module: str) -> str:
    """The package a module belongs to: castor.x for castor.x.y..., the root for castor."""
    return ".".join(module.split(".")[:2])


@functools.cache
def _graph() -> dict[str, frozenset[str]]:
    return {_module_name(path): frozenset(_imports(path)) for path in sorted(PACKAGE.rglob("*.py"))}


def module_graph() -> dict[str, set[str]]:
    """module -> the castor modules it imports (computed once per session)."""
    return {module: set(imported) for module, imported in _graph().items()}


def package_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = defaultdict(set)
    for module, imported in module_graph().items():
        graph[_unit(module)]
        graph[_unit(module)].update(_unit(other) for other in imported if _unit(other) != _unit(module))
    return dict(graph)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_finds_a_cycle():
    """The check below can fail: a planted cycle of three and a self-contained pair are found."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"f"}, "f": {"e"}}
    assert _cycles(graph) == [["a", "b", "c"], ["e", "f"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_deferred_and_relative_imports():
    """Known edges, one of each kind: a function-level import (the command line's of the builder), a
    relative import across packages (the binding's of the schema), the public API's table."""
    graph = module_graph()
    assert "castor.build.builder" in graph["castor.cli"], "cmd_build imports the builder inside the function"
    assert "castor.spec.schema" in graph["castor.native.component"], "from ..spec.schema import ..."
    assert "castor.physics.simulation" in graph["castor"], "castor.simulate, imported on first use"


def test_no_cycle_between_packages():
    cycles = _cycles(package_graph())
    assert cycles == [], f"packages that import each other (directly or around a loop): {cycles}"


def test_the_contract_imports_nothing_else_of_castor():
    graph = module_graph()
    outside = {module: sorted(other for other in imported if _unit(other) != "castor.spec")
               for module, imported in graph.items() if _unit(module) == "castor.spec"}
    assert graph.keys() >= {"castor.spec.variables", "castor.spec.schema"}, sorted(graph)
    assert {module: others for module, others in outside.items() if others} == {}


# docs/development.md's layers, bottom up: a package imports only its own layer's and those below
LAYERS = (
    ("castor.spec", "castor.io", "castor.version", "castor.progress", "castor.vehicle"),   # leaves
    ("castor.native", "castor.oracle"),
    ("castor.physics",),
    ("castor.build", "castor.host", "castor.cosim"),
    ("castor.analysis",),
    ("castor", "castor.cli", "castor.__main__"),            # the public API and the command line
)


def test_every_package_imports_only_its_layer_and_below():
    level = {package: k for k, packages in enumerate(LAYERS) for package in packages}
    graph = package_graph()
    assert graph.keys() <= level.keys(), f"packages in no layer: {sorted(graph.keys() - level.keys())}"
    upward = sorted((a, b) for a, imported in graph.items() for b in imported if level[b] > level[a])
    assert upward == [], f"imports of a higher layer: {upward}"
