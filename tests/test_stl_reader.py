"""The numpy-only STL reader (vecillus/stlfile.py) against trimesh, and what a render imports.

A render of an STL file reads it with `vecillus.stlfile.read_stl` instead of trimesh (whose
import costs ~0.5 s of start-up, issue 9). The face index convention must not move: for
every STL file the reader answers, its vertices and faces are those of
`trimesh.load(path, force="mesh", process=False)`, and the render is byte-identical to the
one read through trimesh. Files it does not answer (several solids, truncated, garbled)
go to trimesh, so they end as before: the same parts, or the same one-line error, exit 2.
"""

from __future__ import annotations

import struct
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import vecillus
import vecillus.scene
from vecillus.scene import load_scene
from vecillus.stlfile import read_stl
from tests.support.helpers import CAD_MODELS, cli_in_fork, describe

CAD_STL = sorted(p.name for p in CAD_MODELS.iterdir() if p.suffix.lower() == ".stl")
SMALL = [n for n in CAD_STL if (CAD_MODELS / n).stat().st_size < 1_000_000]  # rendered twice below

ASCII = """solid part
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
facet normal 0 0 1
 outer loop
  vertex 1 0 0
  vertex 1 1 0
  vertex 0 1 0
 endloop
endfacet
endsolid part
"""


def _trimesh_arrays(path):
    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _assert_same_as_trimesh(path, reader=read_stl):
    """`reader` (read_stl, or plyfile.read_ply) answers for `path` with trimesh's arrays."""
    got = reader(path)
    assert got is not None, f"{path}: the reader left a plain file to trimesh"
    v, f = got
    tv, tf = _trimesh_arrays(path)
    assert v.dtype == np.float64 and v.shape == tv.shape and np.array_equal(v, tv), path
    assert f.dtype == np.int64 and np.array_equal(f, tf), path


def _via_trimesh(monkeypatch):
    """Make load_scene read STL files through trimesh, as before the fast reader."""
    monkeypatch.setitem(vecillus.scene.NATIVE_READERS, "stl", lambda data: None)


def test_cad_models_are_there():
    assert len(CAD_STL) >= 6, f"expected the CAD STL files in {CAD_MODELS}"


@pytest.mark.parametrize("name", CAD_STL)
def test_binary_cad_stl_same_as_trimesh(name):
    _assert_same_as_trimesh(CAD_MODELS / name)


@pytest.mark.parametrize("name", CAD_STL)
def test_ascii_cad_stl_same_as_trimesh(name, tmp_path):
    p = tmp_path / "ascii.stl"
    p.write_text(trimesh.exchange.stl.export_stl_ascii(trimesh.load(CAD_MODELS / name, process=False)))
    _assert_same_as_trimesh(p)


@pytest.mark.parametrize("text", [
    ASCII,
    ASCII.replace("\n", "\r\n"),  # Windows line ends
    ASCII.upper(),  # SOLID, FACET, VERTEX
    ASCII.replace("vertex 1 1 0", "vertex\t1.0E+00  1e0\t-0.0"),  # exponents, tabs, -0
    ASCII.replace("solid part", "solid my part: v2").replace("endsolid part\n", "endsolid"),
    "\n\n  " + ASCII + "\n\n",  # blank lines around
], ids=["plain", "crlf", "upper", "numbers", "name-no-newline", "blank-lines"])
def test_ascii_variants_same_as_trimesh(text, tmp_path):
    p = tmp_path / "a.stl"
    p.write_bytes(text.encode())
    _assert_same_as_trimesh(p)


def test_scene_same_as_trimesh_path(monkeypatch):
    """Every array of the loaded Scene, on the largest model too."""
    for name in CAD_STL:
        fast = load_scene(CAD_MODELS / name)
        with monkeypatch.context() as m:
            _via_trimesh(m)
            slow = load_scene(CAD_MODELS / name)
        for field in ("vertices", "faces", "face_index", "part", "closed", "flip", "vertex_id"):
            a, b = getattr(fast, field), getattr(slow, field)
            assert a.dtype == b.dtype and np.array_equal(a, b), f"{name}: Scene.{field} differs"
        assert (fast.warnings, fast.n_loaded, fast.source) == (slow.warnings, slow.n_loaded, slow.source)


@pytest.mark.parametrize("name", SMALL)
def test_render_bytes_same_as_trimesh_path(name, monkeypatch):
    kw = dict(size="400x300", azimuth=30, elevation=25)
    fast = vecillus.render(CAD_MODELS / name, **kw).to_svg()
    _via_trimesh(monkeypatch)
    assert vecillus.render(CAD_MODELS / name, **kw).to_svg() == fast


def test_ascii_render_bytes_same_as_trimesh_path(tmp_path, monkeypatch):
    p = tmp_path / "block.stl"
    p.write_text(trimesh.exchange.stl.export_stl_ascii(trimesh.load(CAD_MODELS / SMALL[0], process=False)))
    fast = vecillus.render(p, size="300x200", face_ids=True).to_svg()
    _via_trimesh(monkeypatch)
    assert vecillus.render(p, size="300x200", face_ids=True).to_svg() == fast


def test_several_solids_go_to_trimesh(tmp_path):
    """Several ASCII solids are several parts, in trimesh's order: trimesh reads them."""
    p = tmp_path / "two.stl"
    p.write_text(ASCII + ASCII.replace("solid part", "solid lid").replace(" 0\n", " 1\n"))
    assert read_stl(p) is None
    scene = load_scene(p)
    assert scene.n_parts == 2 and len(scene.faces) == 4


def _triangles(n, count=None):
    tri = struct.pack("<12f", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0) + b"\0\0"
    return b"\0" * 80 + struct.pack("<I", n if count is None else count) + tri * n


MALFORMED = {
    "truncated.stl": _triangles(3)[:-50],  # the header promises 3 triangles, 2 are there
    "cut.stl": _triangles(3)[:-17],  # and part of a third
    "lying.stl": _triangles(1, count=10 ** 9),
    "none.stl": _triangles(0),
    "short.stl": b"\0" * 40,
    "garbage.stl": np.random.default_rng(9).bytes(3001),
    "words.stl": b"hello world\n" * 20,
    "unended.stl": ASCII.replace("endsolid part\n", "").encode(),
    "bad-number.stl": ASCII.replace("vertex 1 1 0", "vertex 1 x 0").encode(),
    "two-vertices.stl": ASCII.replace("  vertex 0 1 0\n", "", 1).encode(),
    "four-numbers.stl": ASCII.replace("vertex 1 1 0", "vertex 1 1 0 1").encode(),
    "one-line.stl": ASCII.replace("\n", " ").encode(),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_stl_is_left_to_trimesh(name, tmp_path):
    (tmp_path / name).write_bytes(MALFORMED[name])
    assert read_stl(tmp_path / name) is None


@pytest.mark.cli
@pytest.mark.slow
def test_malformed_stl_one_line_error_exit_2(tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    for name, data in MALFORMED.items():
        (tmp_path / name).write_bytes(data)
    with ThreadPoolExecutor(2) as pool:
        runs = dict(zip(MALFORMED, pool.map(lambda n: cli_in_fork(["render", n, "-o", n + ".svg"], tmp_path),
                                            MALFORMED)))
    for name, r in runs.items():
        info = f"\n[{name}]" + describe(r)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1, info
        assert lines[0].startswith(f"vecillus: error: {name}: "), info
        assert not (tmp_path / (name + ".svg")).exists(), info


HEAVY = ("trimesh", "scipy", "cairosvg", "cairocffi", "svgwrite", "dask", "distributed", "sphinx", "docutils",
         "yaml",  # (the bundled styles are read by vecillus.plainyaml)
         "logging", "hashlib")  # (for trimesh's logger and a build's digests only)


OWN = ("vecillus.build", "vecillus.sphinx",  # for `vecillus build` and Sphinx only
       "numpy.ma")  # (np.unique imports it on its first call: the package calls geom.distinct)


def _imported_by_cli(args, cwd):
    code = ("import sys\nfrom vecillus.cli import main\n"
            f"assert main({args!r}) == 0\n"
            f"heavy = {{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})\n"
            f"print(' '.join(sorted(heavy | (set(sys.modules) & set({OWN!r})))))")
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


@pytest.mark.cli
def test_rendering_an_stl_imports_no_heavy_module(tmp_path):
    """Start-up (issue 9): an STL to SVG needs neither trimesh, scipy, svgwrite, cairosvg nor
    the build, Sphinx and Dask modules."""
    (tmp_path / "one.stl").write_bytes(_triangles(1))
    assert _imported_by_cli(["render", "one.stl", "-o", "x.svg"], tmp_path) == set()
    assert _imported_by_cli(["render", "one.stl", "-o", "x.png"], tmp_path) <= {"cairosvg", "cairocffi", "hashlib",
                                                                                 "logging"}  # (cairosvg's)
