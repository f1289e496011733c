"""Sutherland-Hodgman clipping of many convex polygons at once.

Polygons are stored as a padded array `V` of shape (M, K, D) with a vertex count `n` (M,).
Clipping a convex polygon by one half-plane {p : f(p) >= 0} with f affine adds at most one
vertex, so a triangle clipped by c planes fits in 3 + c slots. Every operation is a numpy
array operation over all M polygons; there is no loop over polygons.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
import numpy as np

from vecillus.geom import kept_first, take_rows
from vecillus.tolerances import REPEAT

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Ints


def clip_halfspace(V: Floats, n: Ints, f: Floats) -> tuple[Floats, Ints]:
    """Clip polygons V (M,K,D) with counts n by {f >= 0}; f (M,K) is f at each vertex.

    f must be affine along edges (true for a half-plane in the polygon's own coordinates, and
    for a clip-space plane in homogeneous coordinates). Returns (V', n') with K+1 slots.
    """
    M, K, D = V.shape
    idx = np.arange(K)
    valid = idx[None, :] < n[:, None]
    nxt = np.where(idx[None, :] + 1 < n[:, None], idx[None, :] + 1, 0)
    Vn = take_rows(V, nxt)
    fn = take_rows(f, nxt)
    inside = f >= 0
    cross = valid & (inside != (fn >= 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, f / (f - fn), 0.0)
    X = V + t[:, :, None] * (Vn - V)
    # Output per edge k: V_k if inside, then the crossing point if the edge crosses.
    cand = np.stack([V, X], axis=2).reshape(M, 2 * K, D)
    keep = np.stack([valid & inside, cross], axis=2).reshape(M, 2 * K)
    count = keep.sum(axis=1)
    over = np.nonzero(count > K + 1)[0]
    if len(over):
        keep[over] = _without_repeats(cand[over], keep[over])
        count[over] = keep[over].sum(axis=1)
    out = take_rows(cand, kept_first(keep)[:, : K + 1])
    # A convex polygon crosses a line at most twice, so K + 1 slots hold the result; more
    # happens only where rounding repeats a vertex (a clip line through a corner makes
    # crossings within 1e-13 of it): those repeats are dropped above, and what is still
    # too long (a zero-area sliver) is cut back to the available slots.
    n_out = np.minimum(count, K + 1)
    return out, n_out


def _without_repeats(cand: Floats, keep: Bools) -> Bools:
    """`keep` (M, L) less each kept point that repeats the kept point before it (cyclically),
    to REPEAT of the coordinates' size: the crossings that rounding adds beside a corner."""
    M, L = keep.shape
    order = kept_first(keep)
    pts = take_rows(cand, order)
    count = keep.sum(axis=1)
    idx = np.arange(L)
    prev = np.where(idx[None, :] > 0, idx[None, :] - 1, count[:, None] - 1)
    before = take_rows(pts, prev)
    size = np.abs(pts).max(axis=2) + np.abs(before).max(axis=2)
    same = (np.abs(pts - before).max(axis=2) <= REPEAT * size) & (idx[None, :] < count[:, None])
    same &= count[:, None] > 3
    out = keep.copy()
    rows = np.nonzero(same)
    out[rows[0], order[rows]] = False
    return out


def polygon_area(V: Floats, n: Ints) -> Floats:
    """Signed area (counter-clockwise positive) of padded 2D polygons."""
    K = V.shape[1]
    idx = np.arange(K)
    nxt = np.where(idx[None, :] + 1 < n[:, None], idx[None, :] + 1, 0)
    valid = idx[None, :] < n[:, None]
    x, y = V[..., 0], V[..., 1]
    xn = take_rows(x, nxt)
    yn = take_rows(y, nxt)
    area: Floats = 0.5 * np.where(valid, x * yn - xn * y, 0.0).sum(axis=1)
    return area


def fan_triangles(V: Floats, n: Ints) -> tuple[Floats, Ints]:
    """Split padded convex polygons into triangles (fan from vertex 0).

    Returns (T, 3, D) triangles and the index of the polygon each came from.
    """
    M, K, _ = V.shape
    ks = np.arange(1, K - 1)
    use = ks[None, :] + 1 < n[:, None]  # triangle (0, k, k+1) exists
    src, col = np.nonzero(use)
    k = ks[col]
    tri = np.stack([V[src, 0], V[src, k], V[src, k + 1]], axis=1)
    return tri, src


def edge_halfplanes(tri: Floats) -> Floats:
    """Per triangle, 3 lines (A, B, C) with A x + B y + C >= 0 inside; (T, 3, 3)."""
    p = tri
    q = np.roll(tri, -1, axis=1)
    A = -(q[..., 1] - p[..., 1])
    B = q[..., 0] - p[..., 0]
    C = -(A * p[..., 0] + B * p[..., 1])
    s = np.sign(polygon_area(tri, np.full(len(tri), 3)))
    # A x + B y + C is cross(q - p, r - p): positive inside a counter-clockwise triangle
    return np.stack([A, B, C], axis=-1) * s[:, None, None]
