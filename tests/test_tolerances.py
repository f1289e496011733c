"""The numeric cut-offs of the pipeline live in vecillus.tolerances, each named once with its reason."""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import vecillus.tolerances as tolerances

ROOT = Path(__file__).resolve().parents[1]
CORE = ("projection", "visibility", "lines", "cull", "cover", "panels", "geom", "clip", "layers", "scene",
        "stlfile", "yamlfile", "names", "progress", "interrupt", "confine", "errors", "paint", "models", "shading",
        "compose", "drawing", "svg", "illustration", "export", "camera", "callouts", "explode", "__init__",
        "section")


def _is_tolerance(value: object) -> bool:
    """A literal that reads as a tolerance or a range guard: tiny (<= 1e-5) or huge (>= 1e100)."""
    return isinstance(value, float) and value != 0 and (abs(value) <= 1e-5 or abs(value) >= 1e100)


def test_core_modules_write_no_tolerance_inline():
    found = []
    for name in CORE:
        path = ROOT / "vecillus" / f"{name}.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and _is_tolerance(node.value):
                found.append(f"{name}.py:{node.lineno}: {node.value!r}")
    assert found == []


def test_every_tolerance_has_a_reason_and_is_used():
    source = (ROOT / "vecillus" / "tolerances.py").read_text(encoding="utf-8")
    comments = {tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                if tok.type == tokenize.COMMENT}
    used = "\n".join((ROOT / "vecillus" / f"{n}.py").read_text(encoding="utf-8")
                     for n in CORE)
    names = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            name = node.target.id
            names.append(name)
            assert isinstance(getattr(tolerances, name), float), name
            # a comment on the line above (a block of two shares one: COORD_LIMIT, MIN_EXTENT)
            assert {node.lineno - 1, node.lineno - 2} & comments, f"{name} has no reason given"
    assert len(names) >= 20
    unused = [n for n in names if n not in used]
    assert unused == []
