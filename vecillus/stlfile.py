"""A numpy-only STL reader, so that rendering an STL file need not import trimesh (~0.5 s).

`read_stl` returns what `trimesh.load(path, force="mesh", process=False)` gives for the
files it accepts -- the same float64 vertices (three per triangle, in file order, unmerged)
and the same faces -- by the same rules as trimesh's own STL loader: a file whose size is
84 + 50 * (the triangle count in its header) is binary, anything else is ASCII. It answers
only for the plain cases (a binary file with triangles, or one UTF-8 ASCII solid whose
every `vertex` has three numbers) and returns None for all else (several solids, an empty
file, a truncated or garbled one), which the caller then gives to trimesh, so that those
keep trimesh's behaviour and error messages exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_HEADER = 84  # 80 bytes of anything, then the uint32 triangle count
_TRIANGLE = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def read_stl(path):
    """(vertices (3F, 3) float64, faces (F, 3) int64) of an STL file, or None (ask trimesh)."""
    data = Path(path).read_bytes()
    if len(data) >= _HEADER:
        count = int.from_bytes(data[80:84], "little")
        if len(data) - _HEADER == count * _TRIANGLE.itemsize:
            return _binary(data, count)
    return _ascii(data)


def _binary(data, count):
    if count == 0:
        return None
    tri = np.frombuffer(data, dtype=_TRIANGLE, count=count, offset=_HEADER)
    vertices = tri["vertices"].reshape(-1, 3).astype(np.float64)
    return vertices, np.arange(3 * count, dtype=np.int64).reshape(-1, 3)


def _ascii(data):
    """One solid, parsed the way trimesh.exchange.stl.load_stl_ascii parses it."""
    try:
        text = data.decode("utf-8").strip().lower()
    except UnicodeDecodeError:
        return None
    end = text.find("endsolid")
    if not text.startswith("solid") or end < 0 or text.find("endsolid", end + 8) >= 0:
        return None
    chunks = text[:end].split("vertex")[1:]
    if not chunks or len(chunks) % 3:
        return None
    try:
        # as trimesh: each vertex's numbers are the rest of its line
        numbers = np.fromstring(" ".join(c[: c.find("\n")] for c in chunks), sep=" ", dtype=np.float64)
    except ValueError:
        return None
    if len(numbers) != 3 * len(chunks):
        return None
    return numbers.reshape(-1, 3), np.arange(len(chunks), dtype=np.int64).reshape(-1, 3)
