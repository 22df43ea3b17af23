"""The project's import graph has no cycle, counting imports inside functions, and keeps its layers.

Read from the source (AST), not by importing: an import inside a function counts as much as one
at the top of a module, since a function-level import that exists only to break a cycle hides
the cycle without removing it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the repository's folders and the part of the one import package each holds (pyproject's package-dir)
PACKAGES = {"isu_bench": "isu_bench", "rig": "isu_bench.rig", "identify": "isu_bench.identify",
            "reports": "isu_bench.reports"}


def _modules() -> dict[str, Path]:
    out = {}
    for folder, package in PACKAGES.items():
        for path in (ROOT / folder).rglob("*.py"):
            name = ".".join([package, *path.relative_to(ROOT / folder).with_suffix("").parts])
            out[name.removesuffix(".__init__")] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> set[str]:
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            target = _resolve(name)
            # a package's __init__ importing its own submodules is how a package exports them
            if target and target != module and not (path.name == "__init__.py" and target.startswith(module + ".")):
                found.add(target)
    return found


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_graph_reader_finds_a_cycle_it_is_shown():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_among_the_projects_modules():
    assert len(MODULES) > 60
    assert _cycles(GRAPH) == []


def _reaches(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for w in GRAPH.get(todo.pop(), ()):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


CLI = ("cli", "commands", "__main__")
LAYERS = [
    ("rig", ("identify", "reports", *CLI)),
    ("identify", ("reports", *CLI)),
    ("reports", CLI),
    ("identify.core", ("identify.models", "identify.io", "identify.tables", "identify.fit", "rig")),
    ("identify.io", ("identify.models", "identify.core", "identify.tables", "identify.fit")),
    ("identify.tables", ("identify.models", "identify.core", "identify.fit")),
    ("identify.models", ("identify.fit", "identify.tables")),
]


def test_the_package_root_imports_nothing():
    """isu_bench/__init__ holds the version only: every part of the package imports it first."""
    assert GRAPH["isu_bench"] == set()


@pytest.mark.parametrize("lower, forbidden", [(f"isu_bench.{a}", tuple(f"isu_bench.{f}" for f in b)) for a, b in LAYERS])
def test_dependencies_point_one_way(lower, forbidden):
    """No module outside the command line imports it; rig imports nothing of ours; identify's rooms keep their layers."""
    for module in (m for m in MODULES if m == lower or m.startswith(lower + ".")):
        bad = sorted(t for t in _reaches(module) if any(t == f or t.startswith(f + ".") for f in forbidden))
        assert bad == [], f"{module} reaches {bad}"
