"""Loading meshes into a Scene: vertices, faces, a part per face, and topology.

Face index convention: the index into the faces of
`trimesh.load(path, force="mesh", process=False)`; for several parts, parts in order and
faces concatenated. Degenerate faces are dropped but every kept face remembers its index.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat
import sys
import threading
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Callable, Iterator, Sequence

import numpy as np
from numpy.typing import ArrayLike

from vecillus.errors import VecillusError
from vecillus.geom import distinct, rows_norm
from vecillus.interrupt import deferred
from vecillus.names import printable
from vecillus.records import frozen
from vecillus.shading import cross
from vecillus.plyfile import read_ply
from vecillus.stlfile import read_stl, stl_problem
from vecillus.tolerances import COORD_LIMIT, DEGENERATE, MERGE_QUANTUM, MIN_EXTENT

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Ints



@frozen
class Scene:
    """A loaded mesh, ready to render: its vertices, its non-degenerate faces and where each came
    from, its parts and which of them are closed, and what loading it warned of."""
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64, non-degenerate faces only
    face_index: np.ndarray  # (F,) index of each face in the loaded mesh
    part: np.ndarray  # (F,) part id per face
    closed: np.ndarray  # (P,) bool: part is watertight and consistently wound
    flip: np.ndarray  # (F,) bool: face winding is inward on a closed part (normal reversed)
    vertex_id: np.ndarray  # (V,) merged vertex id (coincident vertices share one id)
    source: str  # the file (or "<arrays>", ...), printable: for messages
    warnings: tuple[str, ...] = ()
    n_loaded: int = 0  # faces in the file, degenerate ones included
    # (P,) each part's name: a scene file's part names, a multi-geometry file's geometry
    # names, a one-part file's stem; () where the input names none (arrays)
    part_names: tuple[str, ...] = ()
    # the unit of the coordinates where the file says it: a STEP file comes in metres (its
    # B-rep is converted to glTF, whose unit is the metre); None: not known (mm is assumed)
    unit: str | None = None

    @property
    def n_parts(self) -> int:
        """The number of parts (closed or not)."""
        return len(self.closed)


_QUIET_LOCK = threading.Lock()
_quiet_depth = 0  # nesting depth of quiet_trimesh (threads may load at once)
_quiet_saved = 0  # trimesh's level before the outermost quiet_trimesh (0: logging.NOTSET)
_NULL: Any = None  # a logging.NullHandler, made on first use (a render without trimesh needs no logging)


@contextlib.contextmanager
def quiet_trimesh() -> Iterator[None]:
    """trimesh's records below ERROR dropped while vecillus loads a mesh with it, and its
    logger's level restored afterwards. trimesh logs a warning for every quirk of a file it
    works around, and vecillus reports what matters in its own words; outside these calls the
    logger is the user's to configure (nothing is changed at import).

    Signals are held back meanwhile (interrupt.deferred) and acted upon when trimesh returns:
    trimesh catches BaseException around its optional imports and in its readers, so the
    Interrupted that a SIGTERM raises there would be swallowed, and the run go on to the end."""
    global _quiet_depth, _quiet_saved, _NULL
    import logging

    log = logging.getLogger("trimesh")
    with _QUIET_LOCK:
        if _NULL is None:
            _NULL = logging.NullHandler()
        if _quiet_depth == 0:
            _quiet_saved = log.level
            log.setLevel(logging.ERROR)
            log.addHandler(_NULL)  # with no handler anywhere, Python's last resort prints to stderr
        _quiet_depth += 1
    try:
        with deferred():
            yield
    finally:
        with _QUIET_LOCK:
            _quiet_depth -= 1
            if _quiet_depth == 0:
                log.removeHandler(_NULL)
                log.setLevel(_quiet_saved)


def import_trimesh() -> Any:
    """trimesh, imported on first use (it costs ~0.5 s of start-up), quietly (quiet_trimesh)."""
    with quiet_trimesh():
        import trimesh
    return trimesh


@frozen
class MeshParts:
    """Meshes read already, each with the name its errors give it (a scene file's parts):
    `load_scene(MeshParts(...))` names `source` and the part's label in every message."""
    meshes: tuple[tuple[ArrayLike, ArrayLike], ...]  # ((vertices, faces), ...), one per part
    source: str  # what every message names first, e.g. the scene file
    labels: tuple[str, ...]  # per part, e.g. "'parts[1]' (shaft)"
    names: tuple[str, ...] = ()  # per part, its name (e.g. "shaft"), or () for none


# ------------------------------------------------------------------ reading files

ARCHIVES = ("zip", "bz2", "tar.bz2", "tar.gz")  # read here, with their size capped
# formats read in numpy for the plain files (None: the file is trimesh's to read)
NATIVE_READERS: dict[str, Callable[[bytes], tuple[Floats, Ints] | None]] = {"stl": read_stl, "ply": read_ply}
MAX_DECOMPRESSED_ENV = "VECILLUS_MAX_DECOMPRESSED"
MIN_DECOMPRESSED = 64 * 2 ** 20  # a compressed mesh may always expand to 64 MiB ...
DECOMPRESSED_RATIO = 20  # ... or to 20 times its own size, whichever is more
_CHUNK = 2 ** 20


def mesh_format(name: str | os.PathLike[str]) -> str:
    """The format of a mesh file by its name: its extension, lower case, or tar.gz/tar.bz2."""
    low = str(name).lower()
    for two in ("tar.gz", "tar.bz2"):
        if low.endswith("." + two):
            return two
    return low.rsplit(".", 1)[-1] if "." in low else ""


def _os_problem(e: OSError, path: str | os.PathLike[str]) -> str:
    """A phrase for an OSError met opening or reading a mesh file."""
    if e.errno == errno.ENOENT:
        return "broken symlink (its target does not exist)" if os.path.islink(path) else "no such file"
    return {errno.ELOOP: "symlink loop (too many levels of symbolic links)",
            errno.EACCES: "permission denied", errno.EPERM: "permission denied",
            errno.ENOTDIR: "a folder in the path is a file", errno.ENAMETOOLONG: "file name too long",
            errno.EISDIR: "is a directory, not a mesh file"}.get(e.errno or 0, f"cannot read: {e.strerror or e}")


def _stat_file(path: str | os.PathLike[str]) -> os.stat_result:
    """os.stat of a mesh file that must be a regular file; every OS error (missing, symlink
    loop, permission) and a folder, device or pipe as one VecillusError naming the file."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise VecillusError(path, _os_problem(e, path)) from None
    if stat.S_ISDIR(st.st_mode):
        raise VecillusError(path, "is a directory, not a mesh file")
    if not stat.S_ISREG(st.st_mode):
        raise VecillusError(path, "not a regular file (a device, pipe or socket)")
    return st


def decompressed_limit(compressed_size: int) -> int:
    """How many bytes a compressed mesh of `compressed_size` bytes may expand to: at least
    MIN_DECOMPRESSED, else DECOMPRESSED_RATIO times its size; VECILLUS_MAX_DECOMPRESSED
    (bytes, or with a K, M or G suffix: powers of 1024) sets the limit instead."""
    text = os.environ.get(MAX_DECOMPRESSED_ENV, "").strip()
    if not text:
        return max(MIN_DECOMPRESSED, DECOMPRESSED_RATIO * int(compressed_size))
    scale = {"k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30}.get(text[-1].lower(), 1)
    number = text[:-1] if scale > 1 else text
    try:
        value = float(number) * scale
    except ValueError:
        value = float("nan")
    if not (value >= 0 and value < 2 ** 62):
        raise VecillusError(MAX_DECOMPRESSED_ENV, f"must be a number of bytes, e.g. 2G, got {text[:40]!r}")
    return int(value)


def _size(n: float) -> str:
    """A byte count for messages: `n` in GiB, MiB or KiB (4 significant digits), or bytes."""
    for unit, k in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= k:
            return f"{n / k:.4g} {unit}"
    return f"{n} bytes"


class _Budget:
    """Counts the bytes an archive expands to; past the limit, one error naming the file."""

    def __init__(self, path: str | os.PathLike[str], compressed_size: int) -> None:
        """The budget of the archive `path`, `compressed_size` bytes on disk (decompressed_limit)."""
        self.path, self.limit, self.used = path, decompressed_limit(compressed_size), 0

    def take(self, n: int) -> None:
        """Count `n` more bytes; past the limit, a VecillusError naming the file and the limit."""
        self.used += n
        if self.used > self.limit:
            how = (f"the limit {MAX_DECOMPRESSED_ENV} sets" if os.environ.get(MAX_DECOMPRESSED_ENV, "").strip()
                   else f"the limit: {DECOMPRESSED_RATIO}x its size, at least {_size(MIN_DECOMPRESSED)}")
            raise VecillusError(self.path, f"decompresses to more than {_size(self.limit)} ({how}; "
                                f"set {MAX_DECOMPRESSED_ENV}=BYTES to allow more)")

    def read(self, stream: IO[bytes] | io.BufferedIOBase, declared: int | None = None) -> bytes:
        """All of `stream`, a chunk at a time, each chunk counted before the next is read."""
        if declared is not None and self.used + declared > self.limit:
            self.take(declared)  # refused before reading: a ZIP member gives at most its declared size
        out = bytearray()
        while True:
            chunk = stream.read(_CHUNK)
            if not chunk:
                return bytes(out)
            self.take(len(chunk))
            out += chunk


def _unpack(data: bytes, kind: str, path: str | os.PathLike[str]) -> dict[str, bytes]:
    """{member name: bytes} of an archive, in the archive's order (trimesh's), expanded a
    chunk at a time within the decompressed_limit."""
    import bz2
    import gzip
    import tarfile
    import zipfile
    budget = _Budget(path, len(data))
    if kind == "zip":
        try:
            archive = zipfile.ZipFile(io.BytesIO(data))
            members = {}
            for info in archive.infolist():
                if not info.is_dir():
                    with archive.open(info) as f:
                        members[info.filename] = budget.read(f, info.file_size)
            return members
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError, EOFError) as e:
            raise VecillusError(path, f"cannot read ZIP archive: {_first_line(e)}") from None
    try:
        stream = gzip.GzipFile(fileobj=io.BytesIO(data)) if kind == "tar.gz" else bz2.BZ2File(io.BytesIO(data))
        raw = budget.read(stream)
    except VecillusError:  # (a ValueError too): the size limit, already worded
        raise
    except (OSError, EOFError, ValueError) as e:
        raise VecillusError(path, f"cannot decompress {kind.split('.')[-1].upper()} data: {_first_line(e)}") from None
    if kind == "bz2":
        return {Path(path).name[:-4]: raw}
    try:
        with tarfile.open(fileobj=io.BytesIO(raw), mode="r:") as tar:
            return {info.name: (tar.extractfile(info) or io.BytesIO()).read() for info in tar.getmembers() if info.isfile()}
    except (tarfile.TarError, OSError, EOFError) as e:
        raise VecillusError(path, f"cannot read TAR archive: {_first_line(e)}") from None


def _first_line(e: BaseException) -> str:
    """The first line of an exception's message, or its class name if it has none."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def _obj_problem(data: bytes) -> str | None:
    """The first face of an OBJ file that refers to a vertex the file lacks, or None."""
    lines = [ln.split() for ln in bytes(data).decode("utf-8", "replace").splitlines()]
    total = sum(1 for words in lines if words and words[0] == "v")
    seen = face = 0
    for k, words in enumerate(lines, 1):
        if not words:
            continue
        if words[0] == "v":
            seen += 1
        elif words[0] == "f":
            face += 1
            for w in words[1:]:
                try:
                    ref = int(w.split("/")[0])
                except ValueError:
                    shown = w if len(w) <= 40 else w[:37] + "..."
                    return f"face {face} has a vertex reference {shown!r} that is not a number (line {k})"
                index = ref if ref > 0 else seen + ref + 1  # negative: counted back from this line
                if ref == 0 or not 1 <= index <= total:
                    return f"face {face} refers to vertex {ref} of {total} (line {k})"
    return None


# Formats trimesh reads only with an optional reader: (what the format is called, the
# reader's package(s)); `pip install 'vecillus[cad]'` installs them all.
OPTIONAL_READERS = {"step": ("STEP", "cascadio"), "stp": ("STEP", "cascadio"),
                    "3mf": ("3MF", "lxml and networkx"), "dae": ("COLLADA", "pycollada"),
                    "zae": ("COLLADA", "pycollada")}
CAD_EXTRA = "pip install 'vecillus[cad]'"
STEP_KINDS = ("step", "stp")


@frozen
class Tessellation:
    """How finely a STEP file's B-rep surfaces are cut into triangles (OpenCASCADE through
    cascadio): `linear`, the largest distance of a triangle from its surface as a fraction of
    the size of the edge or face it comes from (OpenCASCADE's relative deflection, so the
    setting means the same in a file in inches or metres); `angular`, the largest angle in
    degrees between the normals of neighbouring triangles (style keys mesh.linear_tolerance
    and mesh.angular_tolerance)."""
    linear: float = 0.001
    angular: float = 30.0

    def loader_args(self) -> dict[str, Any]:
        """The keywords trimesh's STEP loader hands to cascadio.step_to_glb."""
        import math
        return {"tol_linear": float(self.linear), "tol_angular": math.radians(self.angular), "tol_relative": True}


def tessellation_of(style: Any) -> Tessellation:
    """The Tessellation a style's mesh section sets (mesh.linear_tolerance, mesh.angular_tolerance)."""
    return Tessellation(linear=float(style.mesh.linear_tolerance), angular=float(style.mesh.angular_tolerance))


def _missing_reader(kind: str) -> str | None:
    """The one-line problem for a format whose optional reader is not installed, or None."""
    if kind not in OPTIONAL_READERS:
        return None
    what, reader = OPTIONAL_READERS[kind]
    return f"reading {what} needs the optional reader{'s' if ' and ' in reader else ''} {reader}: {CAD_EXTRA}"


def _load_one(data: bytes, kind: str, path: str | os.PathLike[str], resolver: Any,
              where: str = "", names: list[str | None] | None = None,
              tessellation: Tessellation | None = None) -> list[tuple[Floats, Ints]]:
    """Parts of one mesh file's bytes (not an archive) in trimesh's order; their geometry
    names (None where trimesh gives none) are appended to `names` if given. A STEP file is
    tessellated by `tessellation` (default: Tessellation()); an assembly's parts come as
    trimesh's scene graph places them (each instance of a product at its world placement),
    named after their nodes."""
    if kind in NATIVE_READERS:  # read here, so a render need not import trimesh
        arrays = NATIVE_READERS[kind](data)
        if arrays is not None:
            if names is not None:
                names.append(None)
            return [arrays]
    trimesh = import_trimesh()
    try:
        with quiet_trimesh():
            extra = (tessellation or Tessellation()).loader_args() if kind in STEP_KINDS else {}
            loaded = trimesh.load_scene(io.BytesIO(data), file_type=kind, resolver=resolver, process=False, **extra)
            # (placing a scene's geometry can fail too: a broken OBJ gives a malformed transform)
            geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
            parts = [(np.asarray(g.vertices, dtype=np.float64), np.asarray(g.faces)) for g in geoms]
            if names is not None:
                names += [g.metadata.get("name") if isinstance(g.metadata.get("name"), str) else None for g in geoms]
    except MemoryError:
        raise
    except Exception as e:  # trimesh raises many kinds for corrupt files
        problem = (stl_problem(data) if kind == "stl" else _obj_problem(data) if kind == "obj" else None)
        raise VecillusError(path, where + (problem or f"cannot read {kind.upper()} file: {_first_line(e)}")) from None
    if kind == "stl" and not any(len(f) for _, f in parts):
        problem = stl_problem(data)
        if problem:
            raise VecillusError(path, where + problem)
    return parts


def read_mesh(path: str | os.PathLike[str], tessellation: Tessellation | None = None) -> list[tuple[Floats, Ints]]:
    """Parts (vertices, faces) of a mesh file (read_named_mesh without the names)."""
    return read_named_mesh(path, tessellation)[0]


def part_names_of(path: str | os.PathLike[str], names: list[str | None]) -> tuple[str, ...]:
    """Each part's name: the file's stem for a one-part file; else the geometry's name, or
    the stem and the part's number where it has none (names made unique the same way)."""
    stem = printable(Path(path).name.split(".")[0] or Path(path).name)
    if len(names) == 1:
        return (stem,)
    out: list[str] = []
    for k, n in enumerate(names):
        base = printable(n) if n else f"{stem}-{k + 1}"
        name, j = base, 2
        while name in out:
            name, j = f"{base}-{j}", j + 1
        out.append(name)
    return tuple(out)


def read_named_mesh(path: str | os.PathLike[str],
                    tessellation: Tessellation | None = None) -> tuple[list[tuple[Floats, Ints]], tuple[str, ...]]:
    """Parts (vertices, faces) of a mesh file, by the same rules as
    `trimesh.load(path, force="mesh", process=False)`: any file name (bytes that are not UTF-8
    included), archives expanded within `decompressed_limit`, every failure one VecillusError;
    and their names (part_names_of). A format whose optional reader is missing (STEP, 3MF,
    COLLADA: OPTIONAL_READERS) is one VecillusError naming the reader and the `cad` extra.
    STEP files are tessellated by `tessellation` (default: Tessellation())."""
    path = Path(path)
    names: list[str | None] = []
    st = _stat_file(path)
    kind = mesh_format(path.name)
    if kind not in NATIVE_READERS:  # (those are read here, so a render need not import trimesh)
        formats = set(import_trimesh().available_formats())
        if kind not in formats:
            missing = _missing_reader(kind)
            if missing:
                raise VecillusError(path, missing)
            known = ", ".join(sorted(f for f in formats if "." not in f and f != "stl_ascii"))
            raise VecillusError(path, f"unknown mesh format '.{kind}' (readable: {known})")
    if st.st_size == 0:
        raise VecillusError(path, "file is empty")
    try:
        with open(path, "rb") as f:  # trimesh gets bytes, never the name (it cannot encode every name)
            data = f.read()
    except OSError as e:
        raise VecillusError(path, _os_problem(e, path)) from None
    if kind not in ARCHIVES:
        resolver = None
        if kind not in NATIVE_READERS:  # files a mesh refers to (OBJ materials, glTF buffers) beside it
            resolver = import_trimesh().resolvers.FilePathResolver(str(path))
            resolver.file_name = printable(resolver.file_name)  # trimesh names parts after it, in UTF-8
        parts = _load_one(data, kind, path, resolver, names=names, tessellation=tessellation)
        return parts, part_names_of(path, names)
    members = _unpack(data, kind, path)
    trimesh = import_trimesh()
    from trimesh.exchange.load import mesh_formats
    resolver = trimesh.resolvers.ZipResolver({n: io.BytesIO(b) for n, b in members.items()})
    readable = set(mesh_formats())
    parts, meshes = [], 0
    for name, blob in members.items():
        member_kind = mesh_format(name)
        if member_kind in readable:
            meshes += 1
            got: list[str | None] = []
            parts += _load_one(blob, member_kind, path, resolver, where=f"{name}: ", names=got,
                               tessellation=tessellation)
            stem = Path(name).name.split(".")[0]
            names += [n or (stem if len(got) == 1 else None) for n in got]
    if not meshes:
        raise VecillusError(path, "the archive holds no mesh file")
    return parts, part_names_of(path, names)


def _parts_of(obj: Any, tessellation: Tessellation | None = None
              ) -> tuple[list[tuple[Floats, Ints]], str, tuple[str, ...] | None, tuple[str, ...]]:
    """(parts, source, labels, names): labels name each part in messages, or None; names
    are the parts' names (Scene.part_names). A STEP path is tessellated by `tessellation`."""
    if isinstance(obj, MeshParts):
        return ([(np.asarray(v, np.float64), np.asarray(f)) for v, f in obj.meshes], obj.source, tuple(obj.labels),
                tuple(obj.names))
    if isinstance(obj, (str, Path)):
        parts, names = read_named_mesh(obj, tessellation)
        return parts, str(obj), None, names
    trimesh = sys.modules.get("trimesh")  # a trimesh object means trimesh is imported already
    if trimesh is not None and isinstance(obj, trimesh.Trimesh):
        return [(np.asarray(obj.vertices, np.float64), np.asarray(obj.faces))], "<trimesh>", None, ()
    if trimesh is not None and isinstance(obj, trimesh.Scene):
        with quiet_trimesh():
            geoms = [g for g in obj.dump() if isinstance(g, trimesh.Trimesh)]
        named = [g.metadata.get("name") if isinstance(g.metadata.get("name"), str) else None for g in geoms]
        return ([(np.asarray(g.vertices, np.float64), np.asarray(g.faces)) for g in geoms], "<scene>", None,
                part_names_of("part", named) if len(geoms) > 1 else ())
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return [(real_array(obj[0], "<arrays>", "vertices"), np.asarray(obj[1]))], "<arrays>", None, ()
    raise VecillusError(repr(type(obj).__name__), "expected a path, a trimesh object or (vertices, faces)")


def real_array(values: Any, source: str, what: str) -> Floats:
    """`values` as a float64 array; complex numbers (numpy would drop their imaginary parts
    with only a warning) and anything not a number are a VecillusError."""
    try:
        raw = np.asarray(values)
        if raw.dtype.kind == "c" or (raw.dtype.kind == "O" and any(isinstance(x, complex) for x in raw.flat)):
            raise VecillusError(source, f"{what} must be real numbers, not complex ones")
        return np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as e:
        if isinstance(e, VecillusError):
            raise
        raise VecillusError(source, f"{what} must be numbers") from None


def _transform(v: Floats, T: Any, source: str, where: str = "") -> Floats:
    """Vertices `v` (N, 3) through the 4x4 `T` (checked: finite, that shape), divided by w."""
    T = real_array(T, source, "a part transform")
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise VecillusError(source, where + "a part transform must be a finite 4x4 matrix")
    h = v @ T[:3, :3].T + T[:3, 3]
    w = v @ T[3, :3] + T[3, 3]
    moved: Floats = h / w[:, None]
    return moved


# COORD_LIMIT and MIN_EXTENT (tolerances.py) bound the coordinates a transform gives too.


def merge_vertices(vertices: Floats, scale: float) -> Ints:
    """Merged id per vertex: vertices equal after quantising to MERGE_QUANTUM of the scene scale."""
    lo = vertices.min(axis=0)
    q = np.round((vertices - lo) / (scale * MERGE_QUANTUM)).astype(np.int64)
    if len(q) == 0:
        return np.zeros(0, dtype=np.int64)
    # np.unique(q, axis=0)'s ids (rows in lexicographic order), by a lexsort: 4x faster
    order = np.lexsort((q[:, 2], q[:, 1], q[:, 0]))
    qs = q[order]
    new = np.empty(len(q), dtype=bool)
    new[0] = True
    new[1:] = (qs[1:] != qs[:-1]).any(axis=1)
    inverse = np.empty(len(q), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return inverse


def used_vertices(vertices: Floats, faces: Ints) -> Floats:
    """The rows of `vertices` that `faces` use, in order (a bincount of the face corners: no
    sort of the 3F ids)."""
    out: Floats = vertices[np.bincount(np.asarray(faces).reshape(-1), minlength=len(vertices)) > 0]
    return out


def edge_keys(part: Ints, a: Ints, b: Ints, n_vertices: int) -> Ints:
    """One int64 key per (part, a, b), ordered like the rows (fast 1D unique and sort)."""
    nv = np.int64(max(int(n_vertices), 1))
    if (int(part.max()) + 1 if len(part) else 1) * int(nv) * int(nv) >= 2 ** 62:
        raise VecillusError("<mesh>", "too many vertices and parts to index edges")
    return (part.astype(np.int64) * nv + a) * nv + b


def _closed_parts(faces_m: Ints, part: Ints, n_parts: int) -> Bools:
    """Per part: is every directed edge matched by exactly one reverse edge?"""
    closed = np.zeros(n_parts, dtype=bool)
    if len(faces_m) == 0:
        return closed
    a = faces_m.reshape(-1)
    b = faces_m[:, [1, 2, 0]].reshape(-1)
    p = np.repeat(part, 3)
    nv = int(faces_m.max()) + 1
    key = np.sort(edge_keys(p, a, b, nv))
    rev = np.sort(edge_keys(p, b, a, nv))
    # every directed edge once...
    dup = np.zeros(n_parts, dtype=bool)
    repeated = distinct(key[1:][key[1:] == key[:-1]] // (nv * nv))
    dup[repeated] = True
    # ...and its reverse present (a part's keys and reversed keys are as many, so sorted they
    # fill the same stretch of both arrays; where its keys are distinct, they are the same
    # set exactly when every reverse is present: compared in place, with no search; the part
    # is a key's high digits)
    unmatched = np.zeros(n_parts, dtype=bool)
    unmatched[distinct(key[key != rev] // (nv * nv))] = True
    return ~(dup | unmatched)


@np.errstate(all="ignore")  # overflow and NaN are checked below, with one message each
def load_scene(obj: Any, transforms: Sequence[Any] | None = None, tessellation: Tessellation | None = None) -> Scene:
    """Read a mesh file, trimesh object or (vertices, faces) (or `MeshParts`) into a validated Scene.

    `transforms`: optional 4x4 matrices (or None) per part, applied to its vertices first.
    `tessellation`: how a STEP file is cut into triangles (default: Tessellation()).
    Phases: the parts read and moved; each part checked (_checked_parts); the model's extent
    checked; degenerate faces dropped, with a warning (_good_faces); vertices merged, closed
    parts found and inward-wound ones flipped (_flipped).
    """
    parts, source, labels, names = _parts_of(obj, tessellation)

    def where(k: int) -> str:  # a part's label in messages, if it has one
        """Part k's label and a colon, to begin a message with, if the parts have labels."""
        return f"{labels[k]}: " if labels else ""

    if transforms is not None:
        if len(transforms) != len(parts):
            raise VecillusError(source, f"{len(transforms)} transforms given for {len(parts)} parts")
        parts = [(v if T is None else _transform(v, T, source, where(k)), f)
                 for k, ((v, f), T) in enumerate(zip(parts, transforms))]
    moved = [transforms is not None and transforms[k] is not None and not np.array_equal(transforms[k], np.eye(4))
             for k in range(len(parts))]
    V, F, P = _checked_parts(parts, source, where, moved)
    used = used_vertices(V, F)
    lo, hi = used.min(axis=0), used.max(axis=0)
    span = float(np.abs(hi - lo).max())
    if 0 < span < MIN_EXTENT:
        raise VecillusError(source, f"the model spans only {span:.3g}, less than the {MIN_EXTENT:.0e} "
                            "vecillus computes with (a wrong unit or scale?)")
    diag = float(np.linalg.norm(hi - lo))
    loose = ~np.isfinite(V).all(axis=1) | (np.abs(V) > COORD_LIMIT).any(axis=1)
    if loose.any():  # only vertices no face uses can be so: put them where they cannot spoil the merge
        V = V.copy()
        V[loose] = used[0]
    good, warnings = _good_faces(V, F, P, diag, source, labels, where, len(parts))
    face_index = np.nonzero(good)[0]
    F, P = F[good], P[good]
    vid = merge_vertices(V, diag)
    closed = _closed_parts(vid[F], P, len(parts))
    return Scene(vertices=V, faces=F, face_index=face_index, part=P, closed=closed,
                 flip=_flipped(V, F, P, closed, lo, len(parts)), vertex_id=vid, source=printable(source),
                 warnings=tuple(warnings), n_loaded=int(len(good)),
                 part_names=names if len(names) == len(parts) else (),
                 unit="m" if isinstance(obj, (str, os.PathLike)) and mesh_format(obj) in STEP_KINDS else None)


def _checked_parts(parts: list[tuple[Floats, Ints]], source: str, where: Callable[[int], str],
                   moved: list[bool]) -> tuple[Floats, Ints, Ints]:
    """The parts' (vertices, faces) checked (shapes, face indices, finite coordinates within
    COORD_LIMIT) and concatenated: (vertices (V, 3), faces (F, 3) int64, part per face (F,)).
    Parts without faces are skipped; a scene with no face at all is an error."""
    verts, faces, part, offset = [], [], [], 0
    for k, (v, f) in enumerate(parts):
        if v.ndim != 2 or v.shape[1] != 3 or (len(v) and not np.issubdtype(v.dtype, np.number)):
            raise VecillusError(source, where(k) + "vertices must be an array of shape (N, 3)")
        if f.size == 0:
            continue
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise VecillusError(source, where(k) + "faces must be an integer array of shape (M, 3) (triangles)")
        bad = (f < 0) | (f >= len(v))
        if bad.any():
            row = int(np.nonzero(bad.any(axis=1))[0][0])
            index = int(f[row][bad[row]][0])
            raise VecillusError(source, where(k) + f"faces[{row}] refers to vertex {index}, but there are "
                                f"only {len(v)} vertices (0 to {len(v) - 1})" if len(v) else
                                where(k) + f"faces[{row}] refers to vertex {index}, but there are no vertices")
        used = used_vertices(v, f)
        after = " after its transform" if moved[k] else ""
        if not np.isfinite(used).all():
            raise VecillusError(source, where(k) + f"mesh has NaN or infinite vertex coordinates{after}")
        big = float(np.abs(used).max())
        if big > COORD_LIMIT:
            raise VecillusError(source, where(k) + f"vertex coordinates{after} reach {big:.3g}, beyond the "
                                f"{COORD_LIMIT:.0e} vecillus computes with (a wrong unit or scale?)")
        verts.append(v)
        faces.append(f.astype(np.int64) + offset)
        part.append(np.full(len(f), k, dtype=np.int64))
        offset += len(v)
    if not faces:
        raise VecillusError(source, "mesh is empty: it has no triangles")
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(part)


def _good_faces(V: Floats, F: Ints, P: Ints, diag: float, source: str, labels: tuple[str, ...] | None,
                where: Callable[[int], str], n_parts: int) -> tuple[Bools, list[str]]:
    """Per face: not degenerate (no repeated corner, area above DEGENERATE of the diagonal
    squared); and the warnings for the faces dropped (one per part for a scene file's parts).
    A mesh with no good face is an error."""
    warnings = []
    tri = V[F]
    area2 = rows_norm(cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    good = ~repeated & (area2 > 2 * DEGENERATE * diag * diag)
    if diag == 0 or not good.any():
        raise VecillusError(source, "mesh has no triangle of non-zero area")
    if not good.all() and labels:  # a scene file's parts: a warning for each part that lost faces
        dropped = np.bincount(P[~good], minlength=n_parts)
        total = np.bincount(P, minlength=n_parts)
        warnings += [f"{printable(source)}: {where(k)}dropped {int(dropped[k])} degenerate face(s) of {int(total[k])}"
                     for k in np.nonzero(dropped)[0].tolist()]
    elif not good.all():
        warnings.append(f"{printable(source)}: dropped {int((~good).sum())} degenerate face(s) of {len(F)}")
    return good, warnings


def _flipped(V: Floats, F: Ints, P: Ints, closed: Bools, lo: Floats, n_parts: int) -> Bools:
    """Per face: wound inward on a closed part (whose signed volume, from the corner `lo`,
    is negative), so that its normal is reversed."""
    flip = np.zeros(len(F), dtype=bool)
    if closed.any():
        c = V[F]
        vol = np.einsum("ij,ij->i", c[:, 0] - lo, cross(c[:, 1] - lo, c[:, 2] - lo))
        pv = np.bincount(P, weights=vol, minlength=n_parts)
        flip = (closed & (pv < 0))[P]
    return flip


def parts_around(scene: Scene, point: ArrayLike, chunk: int = 200_000) -> list[int]:
    """The closed parts that enclose `point` (world coordinates), as sorted part ids.

    A part encloses a point when its winding number there is about +-1: the solid angles
    its faces subtend at the point (Van Oosterom and Strackee's formula) sum to +-4 pi; a
    point outside gives 0. Only the faces of closed parts whose bounding box holds the point
    are summed, `chunk` faces at a time (faces are in part order, so boxes come by reduceat).
    """
    point = np.asarray(point, dtype=np.float64)
    F, P = scene.faces, scene.part
    if not scene.closed.any() or len(F) == 0:
        return []
    starts = np.flatnonzero(np.r_[True, P[1:] != P[:-1]])
    corners = scene.vertices[F]  # (F, 3, 3)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    lo = np.minimum.reduceat(np.minimum(np.minimum(a, b), c), starts)
    hi = np.maximum.reduceat(np.maximum(np.maximum(a, b), c), starts)
    ids = P[starts]
    near = scene.closed[ids] & ((lo <= point) & (point <= hi)).all(axis=1)
    if not near.any():
        return []
    wanted = np.zeros(scene.n_parts, dtype=bool)
    wanted[ids[near]] = True
    faces = np.flatnonzero(wanted[P])
    total = np.zeros(scene.n_parts)
    for s0 in range(0, len(faces), chunk):
        sel = faces[s0:s0 + chunk]
        tri = corners[sel] - point
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
               + np.einsum("ij,ij->i", a, c) * lb + np.einsum("ij,ij->i", b, c) * la)
        omega = 2.0 * np.arctan2(num, den)
        omega[scene.flip[sel]] *= -1
        total += np.bincount(P[sel], weights=omega, minlength=scene.n_parts)
    return [int(k) for k in np.flatnonzero(wanted & (np.abs(total) > 2.0 * np.pi))]  # winding > 1/2
