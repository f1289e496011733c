"""The numpy-only PLY reader (vecillus/plyfile.py) against trimesh, and what a render imports.

For every PLY file the reader answers, its vertices and faces must be those of
`trimesh.load(path, force="mesh", process=False)` (same dtype, same values, same order), and
a render byte-identical to one read through trimesh. The files it leaves (quads, texture
coordinates, edges, point clouds, odd lists, broken files) go to trimesh, so they end as
before."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import vecillus
import vecillus.scene
from vecillus.plyfile import read_ply
from tests.support.helpers import ROOT
from tests.test_stl_reader import _assert_same_as_trimesh, _imported_by_cli

DEMO = ROOT / "vecillus" / "data" / "demo.ply"

# a small mesh whose coordinates float32 rounds (0.1 is not a float32)
V = np.array([[0.1, 0.2, 0.3], [1.1, 0.0, 0.7], [0.0, 1.3, 0.0], [1.0, 1.0, 1.0 / 3.0]])
F = np.array([[0, 1, 2], [1, 3, 2], [0, 3, 1]])


def _ply(fmt="ascii", vprops=(("float", "x"), ("float", "y"), ("float", "z")), vextra=None,
         face="property list uchar int vertex_indices", fextra=(), faces=F, verts=V, elements_after="",
         comments=("comment made by a test", "obj_info none")):
    """PLY bytes: the vertices' properties `vprops` (with `vextra` columns after x, y, z), each
    face a list of its corners, then the face's scalar properties `fextra` ((type, name, value))."""
    names = [n for _, n in vprops]
    head = ["ply", f"format {fmt} 1.0", *comments, f"element vertex {len(verts)}"]
    head += [f"property {t} {n}" for t, n in vprops]
    head += [f"element face {len(faces)}", face] + [f"property {t} {n}" for t, n, _ in fextra]
    head += [elements_after] if elements_after else []
    head += ["end_header"]
    cols = {"x": verts[:, 0], "y": verts[:, 1], "z": verts[:, 2], **(vextra or {})}
    if fmt == "ascii":
        rows = [" ".join(repr(float(cols[n][k])) if t in ("float", "double") else str(int(cols[n][k]))
                         for t, n in vprops) for k in range(len(verts))]
        rows += [" ".join([str(len(f)), *map(str, f), *(str(v) for _, _, v in fextra)]) for f in faces]
        return ("\n".join(head + rows) + "\n").encode()
    order = "<" if fmt == "binary_little_endian" else ">"
    kinds = {"float": "f4", "double": "f8", "uchar": "u1", "int": "i4", "uint": "u4", "ushort": "u2", "short": "i2"}
    vt = np.dtype([(n, order + kinds[t]) for t, n in vprops])
    table = np.zeros(len(verts), dtype=vt)
    for n in names:
        table[n] = cols[n]
    _, _, ctype, itype, _ = face.split()
    body = table.tobytes()
    for f in faces:
        body += np.array([len(f)], order + kinds[ctype]).tobytes() + np.array(f, order + kinds[itype]).tobytes()
        body += b"".join(np.array([v], order + kinds[t]).tobytes() for t, _, v in fextra)
    return ("\n".join(head) + "\n").encode() + body


COLOURS = {"red": np.array([255, 0, 10, 20]), "green": np.array([1, 2, 3, 4]), "blue": np.array([9, 9, 9, 9])}
NORMALS = {"nx": np.zeros(4), "ny": np.zeros(4), "nz": np.ones(4)}
PLAIN = {
    "ascii": {},
    "little": {"fmt": "binary_little_endian"},
    "big": {"fmt": "binary_big_endian"},
    "double": {"fmt": "binary_little_endian", "vprops": (("double", "x"), ("double", "y"), ("double", "z"))},
    "ascii-double": {"vprops": (("double", "x"), ("double", "y"), ("double", "z"))},
    "colours-normals": {"fmt": "binary_big_endian",
                        "vprops": (("float", "x"), ("float", "nx"), ("float", "y"), ("float", "ny"), ("float", "z"),
                                   ("float", "nz"), ("uchar", "red"), ("uchar", "green"), ("uchar", "blue")),
                        "vextra": {**COLOURS, **NORMALS}},
    "ascii-colours": {"vprops": (("float", "x"), ("float", "y"), ("float", "z"), ("uchar", "red"), ("uchar", "green"),
                                 ("uchar", "blue")), "vextra": COLOURS},
    "int-count-uint-index": {"fmt": "binary_little_endian", "face": "property list int uint vertex_index"},
    "ushort-index": {"fmt": "binary_little_endian", "face": "property list uchar ushort vertex_indices"},
    "face-properties": {"fmt": "binary_little_endian", "fextra": (("uchar", "red", 7), ("int", "flags", -3))},
    "ascii-face-properties": {"fextra": (("uchar", "red", 7),)},
    "no-comments": {"fmt": "binary_little_endian", "comments": ()},
}


@pytest.mark.parametrize("case", sorted(PLAIN))
def test_plain_ply_same_as_trimesh(case, tmp_path):
    p = tmp_path / f"{case}.ply"
    p.write_bytes(_ply(**PLAIN[case]))
    _assert_same_as_trimesh(p, read_ply)
    double = "double" in case
    assert np.array_equal(read_ply(p)[0], V) == double  # float properties are rounded to float32, as trimesh does


def test_demo_and_a_scan_same_as_trimesh(tmp_path):
    scan = trimesh.creation.icosphere(4)
    scan.update_faces(scan.face_normals[:, 2] < 0.3)  # an open bowl, as a scan is
    for enc in ("binary", "ascii"):
        (tmp_path / f"scan_{enc}.ply").write_bytes(trimesh.exchange.ply.export_ply(scan, encoding=enc))
    for p in [DEMO, tmp_path / "scan_binary.ply", tmp_path / "scan_ascii.ply"]:
        _assert_same_as_trimesh(p, read_ply)


LEFT = {
    "quads": {"faces": np.array([[0, 1, 3, 2]])},
    "ascii-quads": {"faces": np.array([[0, 1, 2], [0, 1, 3, 2]], dtype=object)},
    "texture-uv": {"vprops": (("float", "x"), ("float", "y"), ("float", "z"), ("float", "u"), ("float", "v")),
                   "vextra": {"u": np.zeros(4), "v": np.ones(4)}},
    "edges-after": {"elements_after": "element edge 0\nproperty int vertex1\nproperty int vertex2"},
    "other-index-name": {"fmt": "binary_little_endian", "face": "property list uchar int corners"},
    "float-index": {"face": "property list uchar float vertex_indices"},
    "index-out-of-range": {"faces": np.array([[0, 1, 4]])},
    "negative-index": {"fmt": "binary_little_endian", "faces": np.array([[0, 1, -1]])},
    "no-faces": {"faces": np.zeros((0, 3), dtype=int)},
    "a face property twice": {"fmt": "binary_little_endian", "fextra": (("uchar", "red", 1), ("uchar", "red", 2))},
    "ascii-integer-coordinates": {"vprops": (("int", "x"), ("int", "y"), ("int", "z")), "verts": np.eye(3) * 300,
                                  "faces": np.array([[0, 1, 2]])},
}


@pytest.mark.parametrize("case", sorted(LEFT))
def test_ply_the_reader_does_not_answer_goes_to_trimesh(case):
    assert read_ply(_ply(**LEFT[case])) is None


def test_broken_and_unusual_files_go_to_trimesh():
    good = _ply(fmt="binary_little_endian")
    assert read_ply(good) is not None
    body = good.index(b"end_header\n") + len(b"end_header\n")
    assert read_ply(good[:-1]) is None  # truncated
    assert read_ply(good + b"\0") is None  # trailing bytes (trimesh reads no file of another size)
    assert read_ply(good[:body - 3]) is None  # cut inside the header
    assert read_ply(good.replace(b"\n", b"\r\n", 3)) is None  # CRLF header
    assert read_ply(good.replace(b"property float y", b"property half y")) is None  # unknown type
    assert read_ply(good.replace(b"format binary_little_endian 1.0\n", b"")) is None
    assert read_ply(b"solid x\nendsolid x\n") is None  # an STL named .ply
    text = _ply()
    assert read_ply(text) is not None
    lines = text.split(b"\n")
    k = lines.index(b"end_header") + 1
    assert read_ply(b"\n".join(lines[:k] + [lines[k] + b" 0.5"] + lines[k + 1:])) is None  # a vertex row too long
    assert read_ply(b"\n".join(lines[:k] + [b""] + lines[k:])) is None  # a blank row
    assert read_ply(text.replace(lines[k], b"0.1 zero 0.3")) is None  # not a number


def test_scene_and_render_same_as_trimesh_path(tmp_path, monkeypatch):
    p = tmp_path / "part.ply"
    p.write_bytes(_ply(fmt="binary_big_endian", **{k: PLAIN["colours-normals"][k] for k in ("vprops", "vextra")}))
    kw = dict(size="300x200", azimuth=30, elevation=25, face_ids=True)
    fast = [vecillus.scene.load_scene(q) for q in (p, DEMO)]
    fast_svg = [vecillus.render(q, **kw).to_svg() for q in (p, DEMO)]
    monkeypatch.setitem(vecillus.scene.NATIVE_READERS, "ply", lambda data: None)
    slow = [vecillus.scene.load_scene(q) for q in (p, DEMO)]
    for a, b in zip(fast, slow):
        for field in ("vertices", "faces", "face_index", "part", "closed", "flip", "vertex_id"):
            x, y = getattr(a, field), getattr(b, field)
            assert x.dtype == y.dtype and np.array_equal(x, y), field
        assert (a.warnings, a.n_loaded, a.source, a.part_names) == (b.warnings, b.n_loaded, b.source, b.part_names)
    assert [vecillus.render(q, **kw).to_svg() for q in (p, DEMO)] == fast_svg


@pytest.mark.cli
def test_rendering_a_ply_imports_no_heavy_module(tmp_path):
    """Start-up (issue 9): a PLY (the demo, a scan) to SVG needs no trimesh either."""
    (tmp_path / "demo.ply").write_bytes(DEMO.read_bytes())
    assert _imported_by_cli(["render", "demo.ply", "-o", "x.svg"], tmp_path) == set()
