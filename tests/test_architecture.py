"""The package's shape (docs/architecture.md): who may import whom, and one job per module.

Read from the source with ast, so the checks see every import, including the ones made inside
functions to keep start-up short and the ones made only for type checking.
"""

from __future__ import annotations

import ast

import pytest

from tests.support.helpers import ROOT


def _imports():
    """{module: vecillus modules it imports} for vecillus/*.py, from the source (ast)."""
    paths = {("vecillus" if p.stem == "__init__" else f"vecillus.{p.stem}"): p
             for p in sorted((ROOT / "vecillus").glob("*.py"))}
    graph = {}
    for name, path in paths.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):  # function-level imports too
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # `from vecillus import export` imports the module; `from vecillus import render`, the package
                deps |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in paths else node.module
                         for a in node.names}
        graph[name] = {d for d in deps if d in paths} - {name}
    return graph


def test_no_library_module_imports_the_cli():
    graph = _imports()
    assert [m for m, deps in graph.items() if "vecillus.cli" in deps] == ["vecillus.__main__"]


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan), as sets."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    # The one cycle left: layers imports visibility's resolver inside a function while
    # visibility imports layers (the visibility split of issue 11 owns both modules). No
    # other cycle may appear; when that one is gone, this list becomes empty.
    assert _cycles(_imports()) == [{"vecillus.layers", "vecillus.visibility"}]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]  # the check finds one


def test_svg_imports_no_shading_visibility_or_lines():
    tree = ast.parse((ROOT / "vecillus" / "svg.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module)
    for banned in ("vecillus.paint", "vecillus.shading", "vecillus.visibility", "vecillus.lines"):
        assert not any(n == banned or n.startswith(banned + ".") for n in names), names
    assert names <= {"__future__", "numpy", "shapely", "vecillus.drawing", "vecillus.geom"}, names


@pytest.mark.parametrize("path", sorted((ROOT / "vecillus").glob("*.py")), ids=lambda p: p.name)
def test_every_module_opens_with_a_docstring_that_says_its_job(path):
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    assert doc and len(doc.split("\n")[0].split()) >= 4, f"{path.name}: no opening docstring saying its one job"
