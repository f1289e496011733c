"""Loading meshes into a Scene: vertices, faces, a part per face, and topology.

Face index convention (DESIGN.md): the index into the faces of
`trimesh.load(path, force="mesh", process=False)`; for several parts, parts in order and
faces concatenated. Degenerate faces are dropped but every kept face remembers its index.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vecillus.errors import VecillusError
from vecillus.stlfile import read_stl

# Relative area below which a face counts as degenerate: area <= DEGENERATE * diag**2.
DEGENERATE = 1e-14


@dataclass(frozen=True)
class Scene:
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64, non-degenerate faces only
    face_index: np.ndarray  # (F,) index of each face in the loaded mesh
    part: np.ndarray  # (F,) part id per face
    closed: np.ndarray  # (P,) bool: part is watertight and consistently wound
    flip: np.ndarray  # (F,) bool: face winding is inward on a closed part (normal reversed)
    vertex_id: np.ndarray  # (V,) merged vertex id (coincident vertices share one id)
    source: str
    warnings: tuple = ()
    n_loaded: int = 0  # faces in the file, degenerate ones included

    @property
    def n_parts(self):
        return len(self.closed)


def import_trimesh():
    """trimesh, imported on first use (it costs ~0.5 s of start-up), its logging quietened."""
    import logging

    import trimesh
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    return trimesh


def _read(path):
    path = Path(path)
    if not path.exists():
        raise VecillusError(path, "no such file")
    if path.is_dir():
        raise VecillusError(path, "is a directory, not a mesh file")
    ext = path.suffix.lower().lstrip(".")
    if ext != "stl":  # STL is read here (vecillus.stlfile), so a render need not import trimesh
        formats = set(import_trimesh().available_formats())
        if ext not in formats:
            known = ", ".join(sorted(f for f in formats if "." not in f and f != "stl_ascii"))
            raise VecillusError(path, f"unknown mesh format '.{ext}' (readable: {known})")
    try:
        if path.stat().st_size == 0:
            raise VecillusError(path, "file is empty")
        arrays = read_stl(path) if ext == "stl" else None
        if arrays is not None:
            return [arrays]
        trimesh = import_trimesh()  # other formats, and the STL files read_stl leaves to trimesh
        loaded = trimesh.load_scene(str(path), process=False)
    except VecillusError:
        raise
    except PermissionError:
        raise VecillusError(path, "permission denied") from None
    except Exception as e:  # trimesh raises many kinds for corrupt files
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise VecillusError(path, f"cannot read {ext.upper()} file: {msg}") from None
    parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
    return [(np.asarray(g.vertices, dtype=np.float64), np.asarray(g.faces)) for g in parts]


def _parts_of(obj):
    if isinstance(obj, (str, Path)):
        return _read(obj), str(obj)
    trimesh = sys.modules.get("trimesh")  # a trimesh object means trimesh is imported already
    if trimesh is not None and isinstance(obj, trimesh.Trimesh):
        return [(np.asarray(obj.vertices, np.float64), np.asarray(obj.faces))], "<trimesh>"
    if trimesh is not None and isinstance(obj, trimesh.Scene):
        parts = [g for g in obj.dump() if isinstance(g, trimesh.Trimesh)]
        return [(np.asarray(g.vertices, np.float64), np.asarray(g.faces)) for g in parts], "<scene>"
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return [(real_array(obj[0], "<arrays>", "vertices"), np.asarray(obj[1]))], "<arrays>"
    raise VecillusError(repr(type(obj).__name__), "expected a path, a trimesh object or (vertices, faces)")


def real_array(values, source, what):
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


def _transform(v, T, source):
    T = real_array(T, source, "a part transform")
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise VecillusError(source, "a part transform must be a finite 4x4 matrix")
    h = v @ T[:3, :3].T + T[:3, 3]
    w = v @ T[3, :3] + T[3, 3]
    return h / w[:, None]


def merge_vertices(vertices, scale):
    """Merged id per vertex: vertices equal after quantising to 1e-9 of the scene scale."""
    lo = vertices.min(axis=0)
    q = np.round((vertices - lo) / (scale * 1e-9)).astype(np.int64)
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


def edge_keys(part, a, b, n_vertices):
    """One int64 key per (part, a, b), ordered like the rows (fast 1D unique and sort)."""
    nv = np.int64(max(int(n_vertices), 1))
    if (int(part.max()) + 1 if len(part) else 1) * int(nv) * int(nv) >= 2 ** 62:
        raise VecillusError("<mesh>", "too many vertices and parts to index edges")
    return (part.astype(np.int64) * nv + a) * nv + b


def _closed_parts(faces_m, part, n_parts):
    """Per part: is every directed edge matched by exactly one reverse edge?"""
    closed = np.zeros(n_parts, dtype=bool)
    if len(faces_m) == 0:
        return closed
    a = faces_m.reshape(-1)
    b = faces_m[:, [1, 2, 0]].reshape(-1)
    p = np.repeat(part, 3)
    nv = int(faces_m.max()) + 1
    key = np.sort(edge_keys(p, a, b, nv))
    rev = edge_keys(p, b, a, nv)
    # every directed edge once...
    dup = np.zeros(n_parts, dtype=bool)
    repeated = np.unique(key[1:][key[1:] == key[:-1]] // (nv * nv))
    dup[repeated] = True
    # ...and its reverse present
    pos = np.clip(np.searchsorted(key, rev), 0, len(key) - 1)
    unmatched = np.zeros(n_parts, dtype=bool)
    unmatched[np.unique(p[key[pos] != rev])] = True
    return ~(dup | unmatched)


def load_scene(obj, transforms=None):
    """Read a mesh file, trimesh object or (vertices, faces) into a validated Scene.

    `transforms`: optional 4x4 matrices (or None) per part, applied to its vertices first.
    """
    parts, source = _parts_of(obj)
    if transforms is not None:
        if len(transforms) != len(parts):
            raise VecillusError(source, f"{len(transforms)} transforms given for {len(parts)} parts")
        parts = [(v if T is None else _transform(v, T, source), f) for (v, f), T in zip(parts, transforms)]
    verts, faces, part, offset = [], [], [], 0
    for k, (v, f) in enumerate(parts):
        if v.ndim != 2 or v.shape[1] != 3 or (len(v) and not np.issubdtype(v.dtype, np.number)):
            raise VecillusError(source, "vertices must be an array of shape (N, 3)")
        if f.size == 0:
            continue
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise VecillusError(source, "faces must be an integer array of shape (M, 3) (triangles)")
        if f.min() < 0 or f.max() >= len(v):
            raise VecillusError(source, f"a face refers to vertex {int(f.max()) if f.max() >= len(v) else int(f.min())}, "
                                f"but there are only {len(v)} vertices")
        verts.append(v)
        faces.append(f.astype(np.int64) + offset)
        part.append(np.full(len(f), k, dtype=np.int64))
        offset += len(v)
    if not faces:
        raise VecillusError(source, "mesh is empty: it has no triangles")
    V = np.concatenate(verts)
    F = np.concatenate(faces)
    P = np.concatenate(part)
    if not np.isfinite(V[F]).all():
        raise VecillusError(source, "mesh has NaN or infinite vertex coordinates")
    used = V[np.unique(F)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    if not np.isfinite(diag):
        raise VecillusError(source, "mesh coordinates are too large to represent")
    warnings = []
    tri = V[F]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    good = ~repeated & (area2 > 2 * DEGENERATE * diag * diag)
    if diag == 0 or not good.any():
        raise VecillusError(source, "mesh has no triangle of non-zero area")
    if not good.all():
        warnings.append(f"{source}: dropped {int((~good).sum())} degenerate face(s) of {len(F)}")
    face_index = np.nonzero(good)[0]
    F, P = F[good], P[good]
    vid = merge_vertices(V, diag)
    Fm = vid[F]
    closed = _closed_parts(Fm, P, len(parts))
    flip = np.zeros(len(F), dtype=bool)
    if closed.any():
        # Signed volume per part: a closed part wound inward has its normals reversed.
        c = V[F]
        vol = np.einsum("ij,ij->i", c[:, 0] - lo, np.cross(c[:, 1] - lo, c[:, 2] - lo))
        pv = np.bincount(P, weights=vol, minlength=len(parts))
        flip = (closed & (pv < 0))[P]
    return Scene(vertices=V, faces=F, face_index=face_index, part=P, closed=closed,
                 flip=flip, vertex_id=vid, source=source, warnings=tuple(warnings),
                 n_loaded=int(len(good)))


def parts_around(scene, point, chunk=200_000):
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
