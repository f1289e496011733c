"""Fast mode (a depth sort) was removed (issue 9): `exact` is the only visibility mode.

`visibility="exact"` / `--visibility exact` are still accepted, and change nothing, so older
calls and scripts keep working; `fast` (or anything else) is a VecillusError naming the
setting, which the CLI prints as one line with exit code 2 (tests/test_cli_errors.py runs it
as a subprocess).
"""

from __future__ import annotations

import numpy as np
import pytest

import vecillus
from vecillus import VecillusError
from vecillus.cli import main

# two crossing triangles: what a depth sort got wrong
V = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, -0.5), (1, 0, 0.5), (0, 1, 0.5)], float)
F = np.array([(0, 1, 2), (3, 4, 5)])


def test_python_fast_is_an_error_naming_the_setting():
    with pytest.raises(VecillusError) as e:
        vecillus.render((V, F), visibility="fast")
    assert e.value.source == "visibility='fast'"
    assert "fast mode was removed" in e.value.problem and "exact" in e.value.problem


def test_python_unknown_mode_is_an_error():
    with pytest.raises(VecillusError, match="exact is the only mode"):
        vecillus.render((V, F), visibility="zbuffer")


def test_python_exact_is_accepted_and_changes_nothing():
    assert vecillus.render((V, F), visibility="exact").to_svg() == vecillus.render((V, F)).to_svg()


def test_cli_fast_is_one_error_line_and_exit_2(tmp_path, capsys):
    stl = tmp_path / "t.stl"
    import trimesh
    trimesh.Trimesh(V, F, process=False).export(stl)
    out = tmp_path / "t.svg"
    assert main(["render", str(stl), "-o", str(out), "--visibility", "fast"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vecillus: error: --visibility fast: fast mode was removed")
    assert not out.exists()
    assert main(["render", str(stl), "-o", str(out), "--visibility", "exact", "-q"]) == 0
    plain = tmp_path / "plain.svg"
    assert main(["render", str(stl), "-o", str(plain), "-q"]) == 0
    assert out.read_bytes() == plain.read_bytes()
