"""Issue 10, reading meshes: file names of any bytes, decompression bombs, coordinates that
overflow, numpy warnings, and messages that say what is wrong with a mesh file.

Contract: bad input gives exactly one line `vecillus: error: <source>: <problem>` and exit 2;
a success prints nothing on stderr; a file name is printed with backslash escapes for the
bytes that are not UTF-8 (and for control characters), never breaking the line.
"""

from __future__ import annotations

import bz2
import io
import os
import struct
import subprocess
import sys
import tarfile
import warnings
import zipfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import trimesh

import vecillus
from vecillus.errors import VecillusError, VecillusWarning
from vecillus.scene import load_scene
from tests.support.helpers import cli_env, cli_in_fork, describe

BAD = os.fsdecode(b"bad\xff")  # a name that is not UTF-8: Python holds the byte as '\udcff'
ESCAPED = "bad\\xff"  # ... and messages must print it so


def _box():
    return trimesh.creation.box()


def _stl(mesh=None):
    return (mesh or _box()).export(file_type="stl")


def _ascii_stl(rows):
    """An ASCII STL of triangles given as three (x, y, z) each."""
    out = ["solid t"]
    for tri in rows:
        out += ["facet normal 0 0 1", "outer loop", *(f"vertex {x} {y} {z}" for x, y, z in tri), "endloop", "endfacet"]
    return ("\n".join(out + ["endsolid t"]) + "\n").encode()


def _obj(mesh=None):
    m = mesh or _box()
    return "".join(f"v {x} {y} {z}\n" for x, y, z in m.vertices) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces)


def _ply_with_stray_vertices(mesh):
    """An ASCII PLY of `mesh` with two more vertices no face uses: NaN and 1e300."""
    V = np.vstack([mesh.vertices, [[np.nan, 0, 0], [1e300, 0, 0]]])
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty double x\nproperty double y\n"
            f"property double z\nelement face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    return head + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in V.tolist()) + "".join(
        f"3 {a} {b} {c}\n" for a, b, c in mesh.faces.tolist())


def _binary_triangles(count, present):
    tri = struct.pack("<12f", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0) + b"\0\0"
    return b"\0" * 80 + struct.pack("<I", count) + tri * present


def _run(args, cwd, env=None, python=()):
    """`vecillus render ARGS`: in a fork of this process (tests/support/helpers.cli_in_fork),
    or, with interpreter options such as `-W error`, in a real subprocess."""
    if not python:
        return cli_in_fork(["render", *args], cwd, env_extra=env, timeout=240)
    return subprocess.run([sys.executable, *python, "-m", "vecillus", "render", *args], cwd=cwd, env=cli_env(env),
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=240)


def _one_error_line(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("vecillus: error: "), describe(r)
    assert "Traceback" not in r.stderr, describe(r)
    return lines[0]


def _problem(obj, **kw):
    """The VecillusError message of loading `obj`, with every Python warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(VecillusError) as e:
            load_scene(obj, **kw)
    return str(e.value)


# ---------------------------------------------------------------- CLI runs, a few at a time

@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    """Every CLI case of this module, run two at a time: id -> (folder, CompletedProcess)."""
    d = tmp_path_factory.mktemp("cli")
    box = _box()
    (d / f"{BAD}.obj").write_text(_obj(box))
    (d / f"{BAD}.stl").write_bytes(_stl(box))
    (d / f"{BAD}a.stl").write_bytes(trimesh.exchange.stl.export_stl_ascii(box).encode())
    (d / "box.stl").write_bytes(_stl(box))
    sub = d / BAD  # a folder that is not UTF-8, a scene in it, its parts beside it
    sub.mkdir()
    (sub / "part.obj").write_text(_obj(box))
    (sub / "scene.yaml").write_text("parts:\n  - mesh: part.obj\n  - mesh: part.obj\n    translate: [2, 0, 0]\n")
    (sub / "gone.yaml").write_text("parts:\n  - mesh: missing.obj\n")
    (d / "bomb.stl.bz2").write_bytes(bz2.compress(bytes(300 * 2 ** 20), 9))  # 242 bytes, 300 MB of zeros
    (d / "huge.stl").write_bytes(_ascii_stl([[(0, 0, 0), (1e308, 0, 0), (0, 1e308, 0)]]))
    (d / "scale.yaml").write_text("parts:\n  - mesh: box.stl\n    scale: 1.0e+300\n")
    (d / "metal.yaml").write_text("parts:\n  - mesh: box.stl\n    scale: 1.0e+300\n"
                                  "    material: {type: metal, axis: [0, 0, 1]}\n")
    (d / "two.yaml").write_text("parts:\n  - mesh: box.stl\n  - mesh: box.stl\n    rotate: [0, 0, 30]\n"
                                "    material: {type: metal}\n")
    (d / "stray.ply").write_text(_ply_with_stray_vertices(box))
    we = ("-W", "error")  # any Python warning would be a traceback
    runs = {
        "bad-obj": ([f"{BAD}.obj", "-o", "o1.svg"], None, ()),
        "bad-stl": ([f"{BAD}.stl"], None, ()),  # default output: bad\xff.svg
        "bad-ascii-stl": ([f"{BAD}a.stl", "-o", "o3.pdf"], None, ()),
        "bad-scene": ([f"{BAD}/scene.yaml", "-o", "o4.svg"], None, ()),
        "bad-scene-missing-part": ([f"{BAD}/gone.yaml", "-o", "o5.svg"], None, ()),
        "bad-missing": ([f"nope{BAD}.stl", "-o", "o6.svg"], None, ()),
        "newline-missing": (["two\nlines.stl", "-o", "o7.svg"], None, ()),
        "bomb-bz2": (["bomb.stl.bz2", "-o", "o8.svg"], None, ()),
        "huge-coordinates": (["huge.stl", "-o", "o9.svg"], None, we),
        "scene-scale-1e300": (["scale.yaml", "-o", "o10.svg"], None, we),
        "scene-scale-1e300-metal": (["metal.yaml", "-o", "o11.svg"], None, we),
        "ok-top-30": (["box.stl", "--elevation", "90", "--azimuth", "30", "-o", "w1.svg"], None, we),
        "ok-bottom": (["box.stl", "--view", "bottom", "--style", "metal", "-o", "w2.png"], None, we),
        "ok-perspective": (["box.stl", "--perspective", "40", "--distance", "1.5", "--style", "lines",
                            "-o", "w3.pdf"], None, we),
        "ok-scene": (["two.yaml", "--elevation", "-90", "--azimuth", "30", "-o", "w4.svg"], None, we),
        "ok-stray-vertices": (["stray.ply", "-o", "w6.svg"], None, ()),
        "ok-demo": (["--elevation", "90", "--azimuth", "30", "--face-ids", "-o", "w5.svg"], None, we),
        "bad-option": ([f"{BAD}.stl", "--view", f"side{BAD}", "-o", "o12.svg"], None, ()),
    }
    # the bomb's run reports its own peak memory: VmHWM, the peak resident size of this
    # program (ru_maxrss would count the forking pytest's own, kept across exec)
    code = ("import re, sys\nfrom vecillus.cli import main\nrc = main(sys.argv[1:])\n"
            "print(re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read()).group(1))\nsys.exit(rc)\n")

    def one(item):
        key, (args, env, python) = item
        if key == "bomb-bz2":
            full = dict(os.environ)
            full.pop("VECILLUS_MAX_DECOMPRESSED", None)
            return key, subprocess.run([sys.executable, "-c", code, "render", *args], cwd=d, env=full, stdin=subprocess.DEVNULL,
                                       capture_output=True, text=True, timeout=240)
        return key, _run(args, d, env, python)

    with ThreadPoolExecutor(2) as pool:
        return d, dict(pool.map(one, runs.items()))


# ---------------------------------------------------------------- item 5: file names of any bytes

@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("key, out", [("bad-obj", "o1.svg"), ("bad-stl", f"{BAD}.svg"),
                                      ("bad-ascii-stl", "o3.pdf"), ("bad-scene", "o4.svg")])
def test_a_name_that_is_not_utf8_renders(cli_runs, key, out):
    d, runs = cli_runs
    r = runs[key]
    assert r.returncode == 0 and r.stderr == "", describe(r)
    assert (d / out).stat().st_size > 0


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("key, shown", [("bad-missing", f"nope{ESCAPED}.stl"),
                                        ("bad-scene-missing-part", f"{ESCAPED}/gone.yaml"),
                                        ("newline-missing", "two\\nlines.stl"),
                                        ("bad-option", f"side{ESCAPED}")])
def test_messages_print_any_name_on_one_line_with_escapes(cli_runs, key, shown):
    line = _one_error_line(cli_runs[1][key])
    assert shown in line, line


def test_api_reads_a_name_that_is_not_utf8(tmp_path):
    (tmp_path / f"{BAD}.obj").write_text(_obj())
    (tmp_path / f"{BAD}.zip").write_bytes(_zip({"box.obj": _obj().encode()}))
    for name in (f"{BAD}.obj", f"{BAD}.zip"):
        ill = vecillus.render(tmp_path / name, size="200x150")
        assert len(ill.fragments.geometry) > 0


def test_error_text_is_printable():
    e = VecillusError(f"{BAD}\x1b[2J.stl", "line one\nline two")
    assert str(e) == f"{ESCAPED}\\x1b[2J.stl: line one\\nline two" and str(e).isprintable()


# ---------------------------------------------------------------- item 8: decompression bombs

def _zip(members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _tar(members, mode):
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode=mode) as t:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
    return buf.getvalue()


@pytest.mark.cli
@pytest.mark.slow
def test_bz2_bomb_fails_in_one_line_within_bounded_memory(cli_runs):
    d, runs = cli_runs
    r = runs["bomb-bz2"]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, describe(r)
    assert lines[0].startswith("vecillus: error: bomb.stl.bz2: decompresses to more than"), lines[0]
    assert "VECILLUS_MAX_DECOMPRESSED" in lines[0]
    peak_mb = int(r.stdout.split()[-1]) / 1024
    assert peak_mb < 400, f"reading a 242-byte file took {peak_mb:.0f} MB"
    assert not (d / "o8.svg").exists()


@pytest.mark.parametrize("kind", ["zip", "tar.bz2", "tar.gz", "bz2"])
def test_archive_past_the_limit_is_refused(tmp_path, monkeypatch, kind):
    zeros = bytes(3 * 2 ** 20)
    data = {"zip": lambda: _zip({"a.stl": _stl(), "zeros.stl": zeros}),
            "tar.bz2": lambda: _tar({"a.stl": _stl(), "zeros.stl": zeros}, "w:bz2"),
            "tar.gz": lambda: _tar({"a.stl": _stl(), "zeros.stl": zeros}, "w:gz"),
            "bz2": lambda: bz2.compress(zeros)}[kind]()
    path = tmp_path / ("zeros.stl.bz2" if kind == "bz2" else f"bomb.{kind}")
    path.write_bytes(data)
    monkeypatch.setenv("VECILLUS_MAX_DECOMPRESSED", "1M")
    msg = _problem(path)
    assert msg.startswith(f"{path}: decompresses to more than 1 MiB"), msg
    monkeypatch.setenv("VECILLUS_MAX_DECOMPRESSED", "4M")  # the setting raises the limit
    if kind == "bz2":
        assert "trailing data: header says 0 triangles" in _problem(path)  # read, and found to be no mesh
    else:
        with pytest.raises(VecillusError, match="zeros.stl: trailing data"):
            load_scene(path)


def test_decompressed_limit_setting_is_checked(tmp_path, monkeypatch):
    (tmp_path / "box.stl.bz2").write_bytes(bz2.compress(_stl()))
    monkeypatch.setenv("VECILLUS_MAX_DECOMPRESSED", "lots")
    assert "VECILLUS_MAX_DECOMPRESSED" in _problem(tmp_path / "box.stl.bz2")
    monkeypatch.setenv("VECILLUS_MAX_DECOMPRESSED", "100")  # bytes: the box needs 684
    assert "decompresses to more than 100 bytes" in _problem(tmp_path / "box.stl.bz2")


@pytest.mark.parametrize("name, data", [
    ("box.stl.bz2", lambda: bz2.compress(_stl())),
    ("parts.zip", lambda: _zip({"a/box.stl": _stl(), "b.obj": _obj(trimesh.creation.icosphere(1)).encode(),
                                "notes.txt": b"not a mesh"})),
    ("parts.tar.gz", lambda: _tar({"box.stl": _stl(), "b.obj": _obj(trimesh.creation.icosphere(1)).encode()}, "w:gz")),
])
def test_compressed_meshes_within_the_limit_read_as_trimesh_reads_them(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data())
    scene = load_scene(path)
    if name.endswith(".tar.gz"):  # trimesh reads .tar.gz too; the parts are those of its members
        ref = [trimesh.load(io.BytesIO(_stl()), file_type="stl", process=False),
               trimesh.load(io.BytesIO(_obj(trimesh.creation.icosphere(1)).encode()), file_type="obj", process=False)]
        ref = trimesh.util.concatenate(ref)
    else:
        ref = trimesh.load(path, force="mesh", process=False)
    assert np.array_equal(scene.vertices, ref.vertices)
    assert np.array_equal(scene.faces, ref.faces[scene.face_index])


def test_archive_without_a_mesh_says_so(tmp_path):
    (tmp_path / "notes.zip").write_bytes(_zip({"notes.txt": b"hello"}))
    assert "holds no mesh file" in _problem(tmp_path / "notes.zip")
    (tmp_path / "broken.zip").write_bytes(b"PK\x03\x04 not really a zip")
    assert "cannot read ZIP archive" in _problem(tmp_path / "broken.zip")


# ---------------------------------------------------------------- item 18: overflow, numpy warnings

@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "1e308", "1e200", "1e60"])
def test_coordinates_that_overflow_are_refused_without_warnings(tmp_path, value):
    p = tmp_path / "c.stl"
    p.write_bytes(_ascii_stl([[(0, 0, 0), (value, 0, 0), (0, 1, 0)], [(0, 0, 0), (1, 0, 0), (0, 0, 1)]]))
    msg = _problem(p)
    assert msg.startswith(f"{p}: ") and ("NaN or infinite" in msg or "beyond the 1e+50" in msg), msg


def test_binary_stl_infinity_is_refused_without_warnings(tmp_path):
    tri = struct.pack("<12f", 0, 0, 1, 0, 0, 0, float("inf"), 0, 0, 0, 1, 0) + b"\0\0"
    (tmp_path / "inf.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 1) + tri)
    assert "NaN or infinite" in _problem(tmp_path / "inf.stl")


@pytest.mark.cli
@pytest.mark.slow
def test_cli_overflowing_coordinates_one_line_even_with_warnings_as_errors(cli_runs):
    line = _one_error_line(cli_runs[1]["huge-coordinates"])
    assert "huge.stl" in line and "1e+308" in line, line


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("key", ["scene-scale-1e300", "scene-scale-1e300-metal"])
def test_scene_scale_that_overflows_is_refused_naming_the_part(cli_runs, key):
    d, runs = cli_runs
    line = _one_error_line(runs[key])
    assert "yaml: 'parts[0]' (box): vertex coordinates after its transform reach 5e+299" in line, line
    assert not (d / ("o10.svg" if key == "scene-scale-1e300" else "o11.svg")).exists()


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("key", ["ok-top-30", "ok-bottom", "ok-perspective", "ok-scene", "ok-demo",
                                 "ok-stray-vertices"])
def test_successful_renders_print_nothing_even_with_warnings_as_errors(cli_runs, key):
    r = cli_runs[1][key]
    assert r.returncode == 0 and r.stderr == "", describe(r)


def test_scale_is_relative_to_the_mesh(tmp_path):
    """A tiny model scaled up a lot, or a big one scaled down, is fine; the bound is on the result."""
    box = _box()
    small = (box.vertices * 1e-40, box.faces)
    T = np.diag([1e40, 1e40, 1e40, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = load_scene(small, transforms=[T])
        assert np.allclose(scene.vertices, box.vertices)
        ill = vecillus.render(small, transforms=[T], elevation=90, azimuth=30, size="200x150")
        ill.to_svg()
    assert "after its transform reach 5e+59" in _problem((box.vertices, box.faces), transforms=[np.diag([1e60, 1e60, 1e60, 1.0])])
    assert "spans only 1e-60" in _problem((box.vertices * 1e-60, box.faces))


def test_scene_matrix_with_a_small_scale_is_not_singular(tmp_path):
    (tmp_path / "box.stl").write_bytes(_stl())
    (tmp_path / "mm.yaml").write_text("parts:\n  - mesh: box.stl\n"
                                      "    matrix: [[1.0e-5, 0, 0, 0], [0, 1.0e-5, 0, 0], [0, 0, 1.0e-5, 0], [0, 0, 0, 1]]\n")
    from vecillus.scenefile import render_scene
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(render_scene(tmp_path / "mm.yaml", size="200x150").fragments.geometry) > 0


def test_vertices_no_face_uses_change_nothing():
    """A NaN or huge vertex that no face uses is no error; it must not spoil the merge of the
    others (it did: the box lost its closedness and drew differently, with a numpy warning)."""
    box = _box()
    V = np.vstack([box.vertices, [[np.nan, 0, 0], [1e300, 0, 0]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stray = vecillus.render((V, box.faces), size="200x150").to_svg()
    assert stray == vecillus.render((box.vertices, box.faces), size="200x150").to_svg()


def test_api_renders_raise_no_numpy_warning():
    box = _box()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", VecillusWarning)  # vecillus's own (the camera inside the box), kept in ill.warnings
        for kw in (dict(elevation=90, azimuth=30), dict(elevation=-90, azimuth=30), dict(view="top"),
                   dict(perspective=40, distance=0.8), dict(style="metal", elevation=90)):
            ill = vecillus.render((box.vertices, box.faces), size="200x150", **kw)
            ill.to_svg()
            assert bool(ill.warnings) == ("distance" in kw)


# ---------------------------------------------------------------- smaller: what is wrong with the file

@pytest.mark.parametrize("data, expect", [
    (_binary_triangles(100, 3), "truncated: header says 100 triangles, file holds 3"),
    (_binary_triangles(3, 3) + b"\0" * 17, "trailing data: header says 3 triangles"),
    (_binary_triangles(3, 3)[:-17], "truncated: header says 3 triangles, file holds 2 and 33 bytes"),
    (_binary_triangles(0, 0), "the binary STL header says 0 triangles"),
    (b"\1" * 40, "not an STL file"),
    (b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", "without 'endsolid'"),
    (b"solid x\nouter loop\nvertex 0 0 0\nvertex 1 x 0\nvertex 0 1 0\nendloop\nendsolid x\n",
     "line 4: 'vertex' needs three numbers, got '1 x 0'"),
], ids=["truncated", "trailing", "cut", "zero", "short", "unended", "bad-number"])
def test_broken_stl_says_what_is_wrong(tmp_path, data, expect):
    (tmp_path / "m.stl").write_bytes(data)
    msg = _problem(tmp_path / "m.stl")
    assert expect in msg and "mesh is empty: it has no triangles" not in msg, msg


def test_random_bytes_stl_is_not_called_empty(tmp_path):
    data = bytearray(np.random.default_rng(5).bytes(4096))
    data[80:84] = (999_999).to_bytes(4, "little")
    (tmp_path / "r.stl").write_bytes(bytes(data))
    assert "truncated: header says 999999 triangles, file holds 80" in _problem(tmp_path / "r.stl")


@pytest.mark.parametrize("faces, expect", [
    ("f 1 2 99\n", "face 1 refers to vertex 99 of 3"),
    ("f 1 2 3\nf 1 2 99\n", "face 2 refers to vertex 99 of 3"),
    ("f -1 -2 -5\n", "face 1 refers to vertex -5 of 3"),
])
def test_obj_face_index_out_of_range_names_the_face_and_the_vertex(tmp_path, faces, expect):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + faces)
    msg = _problem(tmp_path / "m.obj")
    assert expect in msg, msg


def test_arrays_face_index_out_of_range_names_the_face():
    v = np.eye(3)
    assert "faces[1] refers to vertex 7, but there are only 3 vertices (0 to 2)" in _problem(
        (v, np.array([[0, 1, 2], [0, 1, 7]])))


def test_symlink_loop_and_other_os_errors_are_named(tmp_path):
    (tmp_path / "a.stl").symlink_to("b.stl")
    (tmp_path / "b.stl").symlink_to("a.stl")
    (tmp_path / "dangling.stl").symlink_to("nowhere.stl")
    (tmp_path / "zero.stl").symlink_to("/dev/zero")
    (tmp_path / "file").write_text("x")
    assert "symlink loop" in _problem(tmp_path / "a.stl")
    assert "broken symlink" in _problem(tmp_path / "dangling.stl")
    assert "not a regular file" in _problem(tmp_path / "zero.stl")  # not read for ever
    assert "a folder in the path is a file" in _problem(tmp_path / "file" / "m.stl")


def _scene(d, parts_yaml):
    (d / "box.stl").write_bytes(_stl())
    (d / "s.yaml").write_text("parts:\n  - mesh: box.stl\n" + parts_yaml)
    return d / "s.yaml"


@pytest.mark.parametrize("part, files, expect", [
    ("  - {name: lid, mesh: nan.obj}\n", {"nan.obj": "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"},
     "s.yaml: 'parts[1]' (lid): mesh has NaN or infinite vertex coordinates"),
    ("  - {mesh: oob.ply}\n", {"oob.ply": "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                          "property float y\nproperty float z\nelement face 1\n"
                                          "property list uchar int vertex_indices\nend_header\n"
                                          "0 0 0\n1 0 0\n0 1 0\n3 0 1 98\n"},
     "s.yaml: 'parts[1]' (oob): faces[0] refers to vertex 98"),
    ("  - {mesh: loop.stl}\n", {}, "s.yaml: 'parts[1].mesh': "),
    ("  - {mesh: cut.stl}\n", {"cut.stl": _binary_triangles(100, 3)},
     "truncated: header says 100 triangles, file holds 3"),
])
def test_part_errors_name_the_scene_file_and_the_part(tmp_path, part, files, expect):
    from vecillus.scenefile import render_scene
    for name, data in files.items():
        (tmp_path / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    (tmp_path / "loop.stl").symlink_to("loop.stl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(VecillusError) as e:
            render_scene(_scene(tmp_path, part), size="200x150")
    msg = str(e.value)
    assert msg.startswith(str(tmp_path / "s.yaml")) and expect in msg and "<scene>" not in msg, msg


def test_part_warnings_name_the_scene_file(tmp_path):
    from vecillus.scenefile import render_scene
    (tmp_path / "deg.obj").write_text(_obj() + "f 1 1 2\n")  # one degenerate face
    ill = render_scene(_scene(tmp_path, "  - {mesh: deg.obj, translate: [3, 0, 0]}\n"), size="200x150")
    assert ill.warnings == (f"{tmp_path / 's.yaml'}: 'parts[1]' (deg): dropped 1 degenerate face(s) of 13",), ill.warnings


def test_warnings_kept_holds_back_only_its_own_thread():
    """errors.warnings_kept (what the CLI and builds render in) keeps mesh warnings in
    ill.warnings without issuing them, in its own thread only: a render in another thread at
    the same time still issues its VecillusWarning (catch_warnings would swap the filters of
    the whole process)."""
    import threading
    import warnings as w

    import numpy as np

    import vecillus
    from vecillus.errors import VecillusWarning, warnings_kept
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2]], float)
    F = np.array([[0, 1, 2], [0, 0, 3]])  # the second face is degenerate: a warning
    inside, outside = threading.Event(), threading.Event()
    seen = {}

    def kept():
        with warnings_kept():
            inside.set()
            outside.wait(10)
            seen["kept"] = len(vecillus.render((V, F), size="80x60").warnings)

    t = threading.Thread(target=kept)
    t.start()
    inside.wait(10)
    with w.catch_warnings(record=True) as got:
        w.simplefilter("always")
        ill = vecillus.render((V, F), size="80x60")
    outside.set()
    t.join(30)
    assert ill.warnings and any(issubclass(g.category, VecillusWarning) for g in got)
    assert seen["kept"] >= 1  # (kept in the Illustration all the same)
