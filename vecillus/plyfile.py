"""A numpy-only PLY reader, so that rendering a PLY file (scans, most often) need not import
trimesh (~0.5 s of start-up, more than the whole render of a small mesh).

`read_ply` returns what `trimesh.load(path, force="mesh", process=False)` gives for the files
it accepts: the same float64 vertices (a float property rounded to float32 first, in ASCII
files too, as trimesh casts each value to its declared type) and the same int64 faces, in file
order, unmerged. It answers only the plain case -- a `vertex` element with scalar x, y and z,
then a `face` element whose one list (`vertex_indices` or `vertex_index`) holds three indices
of those vertices on every face, binary (either byte order, of exactly the size the header
declares) or ASCII (one element row per line) -- and returns None for everything else: quads
and polygons, texture coordinates (trimesh splits vertices by them), edges and other
elements, point clouds, lists other than the indices, truncated or garbled files. The caller
then gives those to trimesh, so they keep trimesh's behaviour.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any
import os
from pathlib import Path

import numpy as np

from vecillus.stlfile import numbers_of

if TYPE_CHECKING:
    from vecillus.geom import Floats, Ints

# the PLY property types trimesh reads, as numpy types
_TYPES = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4", "uint": "u4",
          "float": "f4", "double": "f8", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2",
          "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8", "float16": "f2",
          "float32": "f4", "float64": "f8"}
_INDICES = ("vertex_indices", "vertex_index")
_TEXTURE = {"texture_u", "texture_v", "u", "v", "s", "t", "texcoord"}  # (trimesh re-indexes by them)
_END = b"\nend_header\n"


def read_ply(source: bytes | bytearray | memoryview | str | os.PathLike[str]) -> tuple[Floats, Ints] | None:
    """(vertices (V, 3) float64, faces (F, 3) int64) of a PLY file (a path, or its bytes), or
    None (ask trimesh)."""
    data = bytes(source) if isinstance(source, (bytes, bytearray, memoryview)) else Path(source).read_bytes()
    header = _header(data)
    if header is None:
        return None
    form, vertex, face, col, start = header
    got = (_binary(data, start, form, vertex, face, col) if form != "ascii"
           else _ascii(data, start, vertex, face, col))
    if got is None:
        return None
    v, f = got
    if f.min() < 0 or f.max() >= len(v):
        return None
    return v, f


Element = tuple[int, list[tuple[str, str, str | None]]]  # (count, [(name, type, list count type)])


def _header(data: bytes) -> tuple[str, Element, Element, int, int] | None:
    """(format, vertex element, face element, the face's index list (its place among the
    face's properties), offset of the data) of a plain PLY header."""
    end = data.find(_END)
    if not data.startswith(b"ply\n") or end < 0:
        return None
    try:
        lines = data[4:end + 1].decode("ascii").split("\n")
    except UnicodeDecodeError:
        return None
    fmt = lines[0].split()
    if len(fmt) != 3 or fmt[0] != "format" or fmt[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
        return None
    elements: list[tuple[str, Element]] = []
    for line in lines[1:]:
        w = line.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "element" and len(w) == 3 and w[2].isdigit():
            elements.append((w[1], (int(w[2]), [])))
        elif w[0] == "property" and elements and len(w) == 3 and w[1] in _TYPES:
            elements[-1][1][1].append((w[2], _TYPES[w[1]], None))
        elif (w[0] == "property" and elements and len(w) == 5 and w[1] == "list" and w[2] in _TYPES
              and w[3] in _TYPES):
            elements[-1][1][1].append((w[4], _TYPES[w[3]], _TYPES[w[2]]))
        else:
            return None
    if [e[0] for e in elements] != ["vertex", "face"]:
        return None
    vertex, face = elements[0][1], elements[1][1]
    if vertex[0] == 0 or face[0] == 0:  # (trimesh reads no mesh from it)
        return None
    names = [p[0] for p in vertex[1]]
    if (any(p[2] is not None for p in vertex[1]) or not {"x", "y", "z"} <= set(names)
            or _TEXTURE & set(names) or len(set(names)) != len(names)):
        return None
    names = [p[0] for p in face[1]]
    lists = [k for k, p in enumerate(face[1]) if p[2] is not None]
    if len(lists) != 1 or len(set(names)) != len(names) or _TEXTURE & set(names):
        return None
    name, t, count = face[1][lists[0]]
    if name not in _INDICES or t[0] not in "iu" or str(count)[0] not in "iu":
        return None  # (one list: integer indices, an integer count)
    return fmt[1], vertex, face, lists[0], end + len(_END)


def _xyz(table: Any) -> Floats:
    """The vertices of a vertex table (a structured array, or columns by name), as float64."""
    return np.stack([table[c] for c in "xyz"], axis=1).astype(np.float64)


def _binary(data: bytes, start: int, form: str, vertex: Element, face: Element,
            col: int) -> tuple[Floats, Ints] | None:
    """Both elements of a binary file, every face a list of three: the file's size must be
    exactly what the header declares then (trimesh reads no file of another size)."""
    order = "<" if form == "binary_little_endian" else ">"
    vt = np.dtype([(name, order + t) for name, t, _ in vertex[1]])
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    for name, t, count in face[1]:
        if count is None:
            fields.append((name, order + t))
        else:
            fields += [("(count)", order + count), (name, order + t, (3,))]
    ft = np.dtype(fields)
    if len(data) - start != vertex[0] * vt.itemsize + face[0] * ft.itemsize:
        return None
    v = np.frombuffer(data, dtype=vt, count=vertex[0], offset=start)
    f = np.frombuffer(data, dtype=ft, count=face[0], offset=start + vertex[0] * vt.itemsize)
    if (f["(count)"] != 3).any():
        return None
    return _xyz(v), f[face[1][col][0]].astype(np.int64)


def _ascii(data: bytes, start: int, vertex: Element, face: Element, col: int) -> tuple[Floats, Ints] | None:
    """Both elements of an ASCII file, a row per line (trimesh parses a line as a row): each
    vertex line as many numbers as the vertex has properties, each face line a list of three
    (its count, three indices) and the face's other properties. x, y, z and the indices are
    cast to their declared types, as trimesh casts them."""
    nv, nf = vertex[0], face[0]
    if any(t[0] != "f" for name, t, _ in vertex[1] if name in ("x", "y", "z")):
        return None  # (integer coordinates: a cast out of range is the platform's, not ours to copy)
    try:
        lines = data[start:].decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return None
    if len(lines) < nv + nf:
        return None
    lines = lines[: nv + nf]
    width = [len(vertex[1])] * nv + [len(face[1]) + 3] * nf
    if [len(line.split()) for line in lines] != width:
        return None
    values = numbers_of(" ".join(lines))
    if values is None or len(values) != sum(width) or not np.isfinite(values).all():
        return None
    rows = values[: nv * len(vertex[1])].reshape(nv, -1)
    with np.errstate(over="ignore"):  # (a coordinate beyond float32 is inf, as trimesh reads it)
        table = {name: rows[:, k].astype(t) for k, (name, t, _) in enumerate(vertex[1]) if name in ("x", "y", "z")}
    rows = values[nv * len(vertex[1]):].reshape(nf, -1)
    t = face[1][col][1]  # (the list's columns follow the scalars before it, one each)
    index = rows[:, col + 1: col + 4]
    if (rows[:, col] != 3).any() or index.min() < 0 or index.max() > np.iinfo(t).max:
        return None  # (out of the type's range the cast would wrap, as trimesh's does: not ours)
    return _xyz(table), index.astype(t).astype(np.int64)
