"""A numpy-only STL reader, so that rendering an STL file need not import trimesh (~0.5 s).

`read_stl` returns what `trimesh.load(path, force="mesh", process=False)` gives for the
files it accepts -- the same float64 vertices (three per triangle, in file order, unmerged)
and the same faces -- by the same rules as trimesh's own STL loader: a file whose size is
84 + 50 * (the triangle count in its header) is binary, anything else is ASCII. It answers
only for the plain cases (a binary file with triangles, or one UTF-8 ASCII solid whose
every `vertex` has three numbers) and returns None for all else (several solids, an empty
file, a truncated or garbled one), which the caller then gives to trimesh, so that those
keep trimesh's behaviour. Where trimesh reads no triangles either, `stl_problem` says what
is wrong with the file (truncated, trailing data, not an STL file, ...).
"""

from __future__ import annotations

from typing import TYPE_CHECKING
import os
from pathlib import Path

import warnings

import numpy as np

if TYPE_CHECKING:
    from vecillus.geom import Floats, Ints

_HEADER = 84  # 80 bytes of anything, then the uint32 triangle count
_TRIANGLE = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def read_stl(source: bytes | bytearray | memoryview | str | os.PathLike[str]) -> tuple[Floats, Ints] | None:
    """(vertices (3F, 3) float64, faces (F, 3) int64) of an STL file (a path, or its bytes),
    or None (ask trimesh)."""
    data = source if isinstance(source, (bytes, bytearray, memoryview)) else Path(source).read_bytes()
    if len(data) >= _HEADER:
        count = int.from_bytes(data[80:84], "little")
        if len(data) - _HEADER == count * _TRIANGLE.itemsize:
            return _binary(data, count)
    return _ascii(data)


def _binary(data: bytes | bytearray | memoryview, count: int) -> tuple[Floats, Ints] | None:
    """The triangles of a binary STL of `count` triangles (its size checked by the caller), or
    None for none: three vertices per triangle, as trimesh loads them with process=False."""
    if count == 0:
        return None
    tri = np.frombuffer(data, dtype=_TRIANGLE, count=count, offset=_HEADER)
    vertices = tri["vertices"].reshape(-1, 3).astype(np.float64)
    return vertices, np.arange(3 * count, dtype=np.int64).reshape(-1, 3)


def numbers_of(text: str) -> Floats | None:
    """The whitespace-separated numbers of `text` as float64, or None where some text is not a
    number: numpy 2 raises ValueError there, numpy 1.x only warns (DeprecationWarning) after
    reading up to it; both mean "not ours to read" (the STL and PLY readers' ASCII files)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)
            numbers: Floats = np.fromstring(text, sep=" ", dtype=np.float64)
    except (ValueError, DeprecationWarning):
        return None
    return numbers


def _ascii(data: bytes | bytearray | memoryview) -> tuple[Floats, Ints] | None:
    """One solid, parsed the way trimesh.exchange.stl.load_stl_ascii parses it."""
    try:
        text = bytes(data).decode("utf-8").strip().lower()
    except UnicodeDecodeError:
        return None
    end = text.find("endsolid")
    if not text.startswith("solid") or end < 0 or text.find("endsolid", end + 8) >= 0:
        return None
    chunks = text[:end].split("vertex")[1:]
    if not chunks or len(chunks) % 3:
        return None
    # as trimesh: each vertex's numbers are the rest of its line
    numbers = numbers_of(" ".join(c[: c.find("\n")] for c in chunks))
    if numbers is None or len(numbers) != 3 * len(chunks):
        return None
    return numbers.reshape(-1, 3), np.arange(len(chunks), dtype=np.int64).reshape(-1, 3)


def _looks_ascii(data: bytes | bytearray | memoryview) -> bool:
    """Does the file begin like an ASCII STL ('solid', then text)? Binary headers may begin
    with 'solid' too, so the first kilobyte must also be text."""
    head = bytes(data[:1024])
    if not head.lstrip().lower().startswith(b"solid"):
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start > len(head) - 4  # a character cut by the 1 KiB window only
    return b"\0" not in head


def stl_problem(data: bytes | bytearray | memoryview) -> str | None:
    """What is wrong with an STL file that neither reader gives triangles: one phrase, or
    None when nothing more specific than the reader's own message can be said."""
    n = len(data)
    if _looks_ascii(data):
        return _ascii_problem(bytes(data))
    if n < _HEADER:
        return (f"not an STL file: {n} bytes is shorter than a binary STL header ({_HEADER} bytes), "
                "and it does not begin with 'solid' (ASCII STL)")
    count = int.from_bytes(data[80:84], "little")
    held, extra = divmod(n - _HEADER, _TRIANGLE.itemsize)
    part = f" and {extra} bytes" if extra else ""
    if count == 0 and held == 0 and not extra:
        return "mesh is empty: the binary STL header says 0 triangles"
    if count > held:
        return f"truncated: header says {count} triangles, file holds {held}{part}"
    surplus = n - _HEADER - count * _TRIANGLE.itemsize
    return (f"trailing data: header says {count} triangles ({_HEADER + count * _TRIANGLE.itemsize} bytes), "
            f"the file has {surplus} bytes more")


def _ascii_problem(data: bytes) -> str | None:
    """What is wrong with an ASCII STL trimesh read no triangles from (text not UTF-8, no
    'endsolid', a vertex line without three numbers, no vertex, vertices not three per
    facet), or None."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        return f"ASCII STL with bytes that are not UTF-8 text (at byte {e.start})"
    low = text.lower()
    if "endsolid" not in low:
        return "ASCII STL without 'endsolid': the file is cut short"
    lines = low.splitlines()
    vertices = 0
    for k, line in enumerate(lines, 1):
        words = line.split()
        if not words or words[0] != "vertex":
            continue
        try:
            ok = len([float(w) for w in words[1:]]) == 3
        except ValueError:
            ok = False
        if not ok:
            shown = " ".join(words[1:])
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            return f"ASCII STL line {k}: 'vertex' needs three numbers, got '{shown}'"
        vertices += 1
    if vertices == 0:
        return "mesh is empty: the ASCII STL has no vertex"
    if vertices % 3:
        return f"ASCII STL has {vertices} vertices, not three per facet"
    return None
