"""Shading primitives: the vector and tone helpers that the shading models and paint share.

- `unit`: vectors scaled to length 1 (zero vectors kept).
- `cool_warm`: the paper's Equation 3, k_cool = (0, 0, b) + alpha k_d and
  k_warm = (y, y, 0) + beta k_d, the two ends of every cool-to-warm tone.
- `tangent_frame`: two unit vectors spanning the plane perpendicular to a direction.
- `vertex_star`: the corners around each vertex of a part, their angles, and the
  angle-weighted mean of the face normals there (smooth-shading normals, curvature fits).

The models themselves, one ramp builder per `shading.model`, are in `vecillus.models`. The
paper's equations in their direct form are the tests' oracle, which the ramps are held to.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vecillus.geom import rows_norm
from vecillus.records import frozen

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def unit(v: ArrayLike) -> FloatArray:
    """`v` (..., 3) scaled to unit length along its last axis; zero vectors stay zero."""
    v = np.asarray(v)
    n = rows_norm(v)[..., None] if v.ndim and v.shape[-1] <= 4 else np.linalg.norm(v, axis=-1, keepdims=True)
    out: FloatArray = v / np.where(n > 0, n, 1.0)
    return out


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """np.cross of rows of 3-vectors, the same products in the same order (so the same
    values), without np.cross's moving of axes: three times as fast on a million rows."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(a[..., i], b[..., j], out=out[..., k])
        out[..., k] -= a[..., j] * b[..., i]
    return out


def cool_warm(s: Any) -> tuple[FloatArray, FloatArray]:
    """Equation 3 for shading settings `s`: k_cool = (0, 0, b) + alpha k_d, k_warm = (y, y, 0) + beta k_d."""
    kd = np.asarray(s.color, dtype=np.float64)
    return np.array([0.0, 0.0, s.b]) + s.alpha * kd, np.array([s.y, s.y, 0.0]) + s.beta * kd


def tangent_frame(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors u, w (each shaped like `n`, (3,) or (K, 3)) with (u, w, n) right-handed
    and orthogonal, for unit `n`: u = n x e with e the x axis, or the y axis where n lies
    near x (|n_x| >= 0.9), so the cross product never vanishes."""
    e = np.where(np.abs(n[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    u = unit(np.cross(n, e))
    w: FloatArray = np.cross(n, u)
    return u, w


@frozen
class VertexStar:
    """The corners around each vertex of a part (a vertex being a merged vertex id within a
    part, so parts never share one). F faces, K vertices; corners in face order, 3 per face."""

    corner_vertex: IntArray  # (F, 3) the vertex of each corner, in [0, K)
    angle: FloatArray  # (3F,) the corner's angle (radians)
    face_normal: FloatArray  # (3F, 3) the normal of the corner's own face
    normal: FloatArray  # (K, 3) unit angle-weighted mean of the face normals at each vertex
    position: FloatArray | None  # (K, 3) each vertex's position, with `merged_positions` only


def ranks(key: IntArray) -> IntArray:
    """Each key's place among the distinct keys in increasing order (np.unique's inverse):
    by a table of the keys present where they are non-negative and their range is at most a
    few times their number (vertex ids: one pass, no sort), else by np.unique."""
    if len(key) and key.min() >= 0 and key.max() < 4 * len(key) + 1024:
        present = np.zeros(int(key.max()) + 1, dtype=bool)
        present[key] = True
        out: IntArray = (np.cumsum(present) - 1)[key]
        return out
    _, inv = np.unique(key, return_inverse=True)
    out = inv.reshape(-1)
    return out


def vertex_star(scene: Any, face_normals: FloatArray, merged_positions: bool = False) -> VertexStar:
    """The corners of `scene`'s faces grouped by vertex, with angle-weighted vertex normals.

    `scene` has faces (F, 3), vertex_id, part (F,) and vertices. Corner angles are measured
    on the faces' own vertices, or with `merged_positions` on one position per merged vertex
    (the one a corner of the last face using it has), so that all corners at a vertex agree;
    that position is then kept in `position`."""
    F = scene.faces
    nf = len(F)
    vid = scene.vertex_id[F].reshape(-1)
    key = scene.part[np.repeat(np.arange(nf), 3)].astype(np.int64) * (int(vid.max()) + 1) + vid
    inv = ranks(key)
    inv = inv.reshape(nf, 3)
    K = int(inv.max()) + 1
    pos = None
    if merged_positions:
        pos = np.zeros((K, 3))
        pos[inv.reshape(-1)] = scene.vertices[F].reshape(-1, 3)
    tri = scene.vertices[F] if pos is None else pos[inv]
    e1 = unit(np.roll(tri, -1, axis=1) - tri)
    e2 = unit(np.roll(tri, 1, axis=1) - tri)
    ang = np.arccos(np.clip(np.einsum("ijk,ijk->ij", e1, e2), -1, 1)).reshape(-1)
    nc = np.repeat(face_normals, 3, axis=0)
    flat = inv.reshape(-1)
    normal = unit(np.stack([np.bincount(flat, weights=ang * nc[:, ax], minlength=K) for ax in range(3)], axis=1))
    return VertexStar(corner_vertex=inv, angle=ang, face_normal=nc, normal=normal, position=pos)
