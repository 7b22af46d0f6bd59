"""The package's layout: no import cycles, the pipeline's direction, thin CLI, small modules.

Imports are read from the source (every ``import`` statement, including those
inside functions; those under ``if TYPE_CHECKING:`` are types only and are
left out), so a lazy import that closes a cycle counts as a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import cvatool

PACKAGE = Path(cvatool.__file__).parent
MAX_LINES = 400
OVER_LIMIT: dict[str, int] = {}
"""Modules allowed over the limit, with their own (none since issue 10 item 4's split)."""


def _name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(PACKAGE.rglob("*.py")) if p.name != "__main__.py"}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str, *, external: bool = False) -> set[str]:
    """The cvatool modules ``name`` imports at runtime, anywhere in its source.

    With ``external``, every module it imports, cvatool's or not.
    """
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for stmt in child.orelse:
                    visit(stmt)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")
                    root = ".".join(parts[: len(parts) - child.level + 1])
                    base = f"{root}.{base}" if base else root
                subs = {f"{base}.{a.name}" for a in child.names} & set(MODULES)
                found.update(subs)
                if len(subs) < len(child.names):  # some names are attributes of the module
                    found.add(base)
            visit(child)

    visit(ast.parse(path.read_text()))
    if external:
        return found
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name) for name in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def _package(module: str) -> str:
    parts = module.split(".")
    return (
        ".".join(parts[:2])
        if len(parts) > 1
        and f"cvatool.{parts[1]}" in MODULES
        and MODULES[f"cvatool.{parts[1]}"].name == "__init__.py"
        else "cvatool"
    )


def test_the_scan_sees_the_imports() -> None:
    assert "cvatool.ident.model" in GRAPH["cvatool.io._model"]
    assert "cvatool.ident.procedure" in GRAPH["cvatool.ident.agents"]


def test_no_import_cycles_between_modules() -> None:
    assert _cycles(GRAPH) == []


def test_no_import_cycles_between_subpackages() -> None:
    packages: dict[str, set[str]] = {}
    for module, deps in GRAPH.items():
        here = _package(module)
        packages.setdefault(here, set()).update(p for p in map(_package, deps) if p != here)
    assert _cycles(packages) == []


def test_the_simulator_never_imports_the_learner() -> None:
    for module, deps in GRAPH.items():
        if module.startswith("cvatool.sim"):
            assert not [d for d in deps if d.startswith("cvatool.rl")], module


def test_the_identification_engine_touches_no_files_and_no_pandas() -> None:
    for module in MODULES:
        if module.startswith("cvatool.ident"):
            assert not [d for d in GRAPH[module] if d.startswith("cvatool.io")], module
            if module != "cvatool.ident.predict":  # a prediction table is a DataFrame
                assert "pandas" not in _imports(module, external=True), module


def test_only_the_cli_imports_typer_and_rich() -> None:
    for module, path in MODULES.items():
        if module.startswith("cvatool.cli"):
            continue
        tree = ast.parse(path.read_text())
        names = {
            a.name.split(".")[0]
            for n in ast.walk(tree)
            if isinstance(n, ast.Import)
            for a in n.names
        }
        names |= {
            (n.module or "").split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
        }
        assert not names & {"typer", "rich", "click"}, module


def test_modules_stay_small() -> None:
    for module, path in MODULES.items():
        lines = len(path.read_text().splitlines())
        assert lines <= OVER_LIMIT.get(module, MAX_LINES), f"{module}: {lines} lines"
