"""Faults the contract fuzzer (benchmarks/fuzz.py) found after the reliability fixes, one test
each: every one was a traceback or a stray exception type before its fix."""

import numpy as np
import pytest

import vecillus
from vecillus import cli
from vecillus.errors import VecillusError

TRIANGLE = (np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))


@pytest.mark.parametrize("value", ["!!float x", "!!int 1.5", "!!timestamp x"])
def test_a_tagged_value_that_cannot_be_built_is_one_error_line(tmp_path, capsys, value):
    # PyYAML's constructors raise plain ValueError (not YAMLError) for explicit tags
    (tmp_path / "s.yaml").write_text(f"shading:\n  color: [0.5, {value}, 0.5]\n", encoding="utf-8")
    (tmp_path / "part.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", encoding="utf-8")
    out = tmp_path / "out.svg"
    code = cli.main(["render", str(tmp_path / "part.obj"), "--style", str(tmp_path / "s.yaml"), "-o", str(out)])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith(f"vecillus: error: {tmp_path / 's.yaml'}: invalid YAML")
    assert not out.exists()


def test_an_obj_whose_scene_cannot_be_placed_is_an_error_naming_the_file(tmp_path):
    # a truncated OBJ (the second vertex lost its z) loads, but placing its geometry fails
    p = tmp_path / "sheet.obj"
    p.write_bytes(b"# https://github.com/mikedh/trimesh\nv 0.00000000 0.00000000 0.00000000\n"
                  b"v 1.00000000 0.00000000 ")
    with pytest.raises(VecillusError) as e:
        vecillus.render(p)
    assert e.value.source == str(p) and "cannot read OBJ file" in e.value.problem


@pytest.mark.parametrize("overrides", [True, 3, object(), {1, 2}])
def test_overrides_of_the_wrong_type_are_a_vecillus_error(overrides):
    with pytest.raises(VecillusError, match="overrides: must be a mapping"):
        vecillus.render(TRIANGLE, overrides=overrides)


@pytest.mark.parametrize("style", [{1: "x"}, 3, ["gooch"]])
def test_a_style_of_the_wrong_type_is_a_vecillus_error(style):
    with pytest.raises(VecillusError, match="style: must be a bundled style name"):
        vecillus.render(TRIANGLE, style=style)
