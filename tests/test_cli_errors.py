"""Every user error ends the CLI cleanly (CONTRACT.md, "Errors").

Each case runs `vecillus render ...` in its own folder, with stdin closed, and checks the
contract: exit code 2; exactly one non-empty stderr line `vecillus: error: <path>: <problem>`
naming the offending file or setting; no traceback; an output file that existed before is
byte-for-byte untouched and no temporary file is left next to it.  A few cases (`real=True`:
one of each kind of input) run `python -m vecillus` as a real subprocess, so that the whole
program, from interpreter start-up to exit, is held to the contract; the others run in a fork
of the test process that runs the CLI's main as `python -m vecillus` does
(tests/support/helpers.cli_in_fork), which saves the ~1 s start-up of each.  All are started
concurrently by one module fixture, and each case is then checked by its own parametrised
test.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.support.helpers import ORIGINAL_OUTPUTS, cli, cli_in_fork, snapshot

pytestmark = [pytest.mark.slow, pytest.mark.cli]


# ---------------------------------------------------------------- input files


def _obj(vertices, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def _box_obj(d: Path, name="box.obj"):
    box = trimesh.creation.box()
    (d / name).write_text(_obj(box.vertices.tolist(), (box.faces + 1).tolist()))
    return name


def _box_stl_bytes():
    return trimesh.creation.box().export(file_type="stl")


TRI = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]


@dataclass
class Case:
    id: str
    setup: object  # callable(dir) -> list of CLI args after "render"
    out: str = "out.svg"  # pre-created output file, relative to the case folder
    names: tuple = ()  # substrings the error line must contain
    any_of: tuple = ()  # tuples of alternatives: at least one of each must appear
    regex: tuple = ()  # regexes the error line must match
    drop_ok: bool = False  # a handled drop with a warning (exit 0) is also acceptable
    real: bool = False  # run as a real `python -m vecillus` subprocess, not in a fork
    result: object = field(default=None, repr=False)
    before: dict = field(default=None, repr=False)
    dir: Path = field(default=None, repr=False)


def _missing(d):
    return ["missing.stl"]


def _garbage(d):
    rng = np.random.default_rng(1234)
    data = bytearray(rng.bytes(4096))
    # make sure the binary-STL triangle count cannot match the size by accident
    data[80:84] = (999_999).to_bytes(4, "little")
    (d / "garbage.stl").write_bytes(bytes(data))
    return ["garbage.stl"]


def _truncated_whole(d):
    b = _box_stl_bytes()  # header says 12 triangles
    (d / "trunc.stl").write_bytes(b[: 84 + 50 * 5])  # only 5 are present
    return ["trunc.stl"]


def _truncated_partial(d):
    b = _box_stl_bytes()
    (d / "cut.stl").write_bytes(b[: 84 + 50 * 5 + 17])  # 5 and a part of a 6th
    return ["cut.stl"]


def _unknown_ext(d):
    (d / "mesh.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n")
    return ["mesh.xyz"]


def _no_faces(d):
    (d / "nofaces.obj").write_text(_obj(TRI[:3], []))
    return ["nofaces.obj"]


def _empty_obj(d):
    (d / "empty.obj").write_bytes(b"")
    return ["empty.obj"]


def _empty_stl(d):
    (d / "empty.stl").write_bytes(b"")
    return ["empty.stl"]


def _nan(d):
    (d / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 2 3 4\nf 1 2 3\n")
    return ["nan.obj"]


def _inf(d):
    (d / "inf.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 inf 0\nv 0 0 1\nf 1 2 4\nf 1 2 3\n")
    return ["inf.obj"]


def _oob_only(d):
    # the only face uses a vertex that does not exist: nothing valid is left
    (d / "oob.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n")
    return ["oob.obj"]


def _oob_mixed(d):
    # one good face and one that indexes a missing vertex
    (d / "oobmix.obj").write_text(_obj(TRI, [(1, 2, 3), (1, 2, 99)]))
    return ["oobmix.obj"]


def _bad_yaml(d):
    mesh = _box_obj(d)
    (d / "bad.yaml").write_text("shading:\n  b: [0.4, 0.5\n  y: : :\n")
    return [mesh, "--style", "bad.yaml"]


def _unknown_key_yaml(d):
    mesh = _box_obj(d)
    (d / "mystyle.yaml").write_text("shading:\n  b: 0.5\n  bogus_key: 1\n")
    return [mesh, "--style", "mystyle.yaml"]


def _set_wrong_type(d):
    return [_box_obj(d), "--set", "shading.b=abc"]


def _set_out_of_range(d):
    return [_box_obj(d), "--set", "shading.b=2"]


def _set_unknown_key(d):
    return [_box_obj(d), "--set", "shading.bogus_key=1"]


def _unknown_style(d):
    return [_box_obj(d), "--style", "nosuch"]


def _size_zero(d):
    return [_box_obj(d), "--size", "0x100"]


def _size_garbage(d):
    return [_box_obj(d), "--size", "abc"]


def _unknown_view(d):
    return [_box_obj(d), "--view", "sideways"]


def _missing_dir(d):
    return [_box_obj(d), "-o", "nodir/out.svg"]


def _visibility_fast(d):  # fast mode was removed (issue 9)
    return [_box_obj(d), "--visibility", "fast"]


def _visibility_fast_scene(d):  # with a scene file too (it was silently ignored there)
    mesh = _box_obj(d)
    (d / "scene.yaml").write_text(f"parts:\n  - mesh: {mesh}\n")
    return ["scene.yaml", "--visibility", "fast"]


RANGE_0_1 = r"0(\.0+)?\s*(,|\.\.|to|-|–|and|<=?|≤)\s*1(\.0+)?"

CASES = [
    Case("missing-file", _missing, names=("missing.stl",), real=True),
    Case("garbage-stl", _garbage, names=("garbage.stl",), real=True),
    Case("truncated-stl", _truncated_whole, out="out.png", names=("trunc.stl",)),
    Case("truncated-stl-partial", _truncated_partial, names=("cut.stl",)),
    Case("unknown-extension", _unknown_ext, out="out.pdf", names=("mesh.xyz",)),
    Case("obj-without-faces", _no_faces, names=("nofaces.obj",)),
    Case("empty-obj", _empty_obj, names=("empty.obj",)),
    Case("empty-stl", _empty_stl, out="out.png", names=("empty.stl",)),
    Case("nan-vertex", _nan, out="out.pdf", names=("nan.obj",)),
    Case("inf-vertex", _inf, names=("inf.obj",)),
    Case("face-index-out-of-range", _oob_only, names=("oob.obj",)),
    Case("face-index-out-of-range-mixed", _oob_mixed, names=("oobmix.obj",), drop_ok=True),
    Case("invalid-yaml", _bad_yaml, names=("bad.yaml",), real=True),
    Case(
        "unknown-key-in-yaml",
        _unknown_key_yaml,
        names=("mystyle.yaml", "bogus_key"),
        any_of=(("alpha", "beta", "shading.b"),),  # what is allowed
    ),
    Case(
        "set-wrong-type",
        _set_wrong_type,
        names=("shading.b",),
        any_of=(("number", "float", "numeric", "real"),),
    ),
    Case("set-out-of-range", _set_out_of_range, out="out.png", names=("shading.b",),
         regex=(RANGE_0_1,)),
    Case(
        "set-unknown-key",
        _set_unknown_key,
        names=("bogus_key",),
        any_of=(("alpha", "beta", "shading.b"),),
        real=True,
    ),
    Case("unknown-style", _unknown_style, names=("nosuch", "gooch")),  # names the bundled ones
    Case("size-zero", _size_zero, names=("0x100",), any_of=(("size", "Size", "SIZE"),)),
    Case("size-garbage", _size_garbage, names=("abc",), any_of=(("size", "Size", "SIZE"),), real=True),
    Case("unknown-view", _unknown_view, names=("sideways", "iso", "front")),
    Case("output-dir-missing", _missing_dir, names=("nodir",), real=True),
    Case("visibility-fast", _visibility_fast, names=("--visibility fast", "removed", "exact")),
    Case("visibility-fast-scene", _visibility_fast_scene, out="out.png",
         names=("--visibility fast", "removed", "exact")),
]



@pytest.fixture(scope="module")
def results(run_error_cases):
    """Every case in its own folder, all run a few at a time: the real subprocesses, then the forks."""
    workers = max(2, min(4, (os.cpu_count() or 2) + 1))
    return {**run_error_cases([c for c in CASES if c.real], cli, workers),
            **run_error_cases([c for c in CASES if not c.real], cli_in_fork, workers)}


def _describe(case):
    r = case.result
    return (f"\n$ cd {case.dir} && vecillus {' '.join(case.args)}\nexit {r.returncode}\n"
            f"--- stderr ---\n{r.stderr}--- stdout ---\n{r.stdout}")


def _check_clean_error(case):
    r = case.result
    info = _describe(case)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, info
    assert r.returncode == 2, info
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, "stderr must be exactly one line" + info
    line = lines[0]
    assert line.startswith("vecillus: error: "), info
    assert len(line) > len("vecillus: error: ") + 3, info
    for name in case.names:
        assert name in line, f"error line must name {name!r}" + info
    for alternatives in case.any_of:
        assert any(a in line for a in alternatives), f"error line must name one of {alternatives}" + info
    for rx in case.regex:
        assert re.search(rx, line), f"error line must match {rx!r}" + info
    # the existing output is untouched and nothing was left beside it
    after = snapshot(case.dir)
    assert after.keys() == case.before.keys(), f"files changed: {sorted(after.keys() ^ case.before.keys())}" + info
    assert after[case.out] == ORIGINAL_OUTPUTS[Path(case.out).suffix], "existing output was modified" + info
    assert after == case.before, "an input or output file was modified" + info


@pytest.mark.parametrize("case_id", [c.id for c in CASES if not c.drop_ok])
def test_clean_error(results, case_id):
    _check_clean_error(results[case_id])


def test_face_index_out_of_range_with_a_good_face(results):
    """`f 1 2 99` beside a good face: a clean error, or the bad face dropped with a warning."""
    case = results["face-index-out-of-range-mixed"]
    r = case.result
    info = _describe(case)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, info
    assert r.returncode in (0, 2), info
    if r.returncode == 2:
        _check_clean_error(case)
        return
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines, "dropping a face must be reported" + info
    assert all(ln.startswith("vecillus: warning: ") for ln in lines), info
    assert any(re.search(r"\b1\b", ln) for ln in lines), "the warning must give the count (1)" + info
    after = snapshot(case.dir)
    assert set(after) == set(case.before), f"files changed: {sorted(set(after) ^ set(case.before))}" + info
    svg = after["out.svg"]
    assert svg != ORIGINAL_OUTPUTS[".svg"] and b"<svg" in svg, info


def test_missing_output_dir_is_not_created(results):
    case = results["output-dir-missing"]
    assert not (case.dir / "nodir").exists(), _describe(case)
