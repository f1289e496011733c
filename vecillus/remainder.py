"""What a triangle keeps when its convex pieces are taken away, as convex cells, in numpy.

The exact stage ends, for each partly hidden triangle, in a union of the pieces its occluders
hide and a difference: two GEOS overlays per triangle, some 200 to 800 µs. On CAD parts and
open scans most of those triangles turn out hidden whole, and most of the others keep a few
convex pieces. This module finds both without an overlay.

A convex cell C less a convex polygon P = h_1 ∩ ... ∩ h_k (h_a the closed half-plane of P's
edge a) is the union of the convex cells

    C ∩ h_1',  C ∩ h_1 ∩ h_2',  ...,  C ∩ h_1 ∩ ... ∩ h_{k-1} ∩ h_k'

(h' the closed outside of h), which meet only on their edges: what C keeps outside P, edge by
edge. Taking a triangle's pieces away one after another (largest first) leaves what shows of
it as interior-disjoint convex cells, and its area is their sum. Each step cuts the cells by
the piece's edges that cross them (split: both sides of a line in one pass), for all the
cells of all the triangles at once; a cell whose box misses the piece, or that lies wholly
outside one of its edges, passes unchanged, and one inside all of them is taken away whole.

Two answers come of it. A triangle is hidden where the cells left (with every cell dropped
along the way as too small counted in) add up to no more than the smallest area shown. A
piece that is not convex is taken away as the intersection of its edges' half-planes, which
lies inside it, and a piece with holes not at all: less is taken away, which can only leave
more, never prove too much. And a triangle all of whose pieces were convex shows as exactly
the cells left of it. A triangle is given up (left to the overlays) where its cells outgrow
CELLS, and where, in more than SHOWN_CELLS cells, they already outweigh all its pieces still
to come.

The cells of a triangle shown in several are joined into one fragment by cell_union. GEOS's
coverage union dissolves the edges two polygons share, some 20x faster than an overlay, but
only edges that match corner for corner; a cut that splits one cell leaves its corners in the
middle of the neighbour's edge (T-junctions). So each cell's edges first take in the corners
of the triangle's other cells that lie on them (within GRID), in order along the edge.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from vecillus.clip import polygon_area
from vecillus.geom import (as_points, distinct, expanded_ranges, from_points, grouped_union, kept_first, rows_max,
                           rows_min, snap, take_rows)
from vecillus.tolerances import GRID

if TYPE_CHECKING:
    from typing import TypeAlias

    from vecillus.geom import Bools, Floats, Geoms, Ints

    # pieces' outer rings: the corners of all of them in order (N, 2), each one's corner
    # count, area, and whether it is whole (False: left out, as a piece with holes is)
    Rings: TypeAlias = tuple[Floats, Ints, Floats, Bools]

SHORT = GRID / 4  # px: a corner this close to the one before it is the same corner
STRAIGHT = 1e-12  # sine of the angle a corner may turn backwards and still count as straight
CELLS = 48  # cells of one triangle beyond which it is left to the overlays
WINDOW = 16  # pieces looked ahead at a time for the next one a cell meets
PIECES_AT_ONCE = 100_000  # pieces taken away at a time (bounds the cells' memory)
SHOWN_CELLS = 8  # cells beyond which a triangle that shows already is left to the overlays


def remainder(tri: Floats, owners: Ints, rings: Rings, owner: Ints,
              area_eps: float) -> tuple[Bools, Ints, Floats, Ints]:
    """For the triangles `owners` (tri: all render triangles, page coordinates) less their
    pieces (`rings`: the pieces' outer rings, from padded_rings or shapely_rings; `owner`
    gives each one's index into `owners`), as in the module docstring: (hidden, shown, V, n).
    hidden: per triangle, True where the pieces leave no more than `area_eps` of it; V, n:
    the cells left of the triangles shown exactly (all their pieces convex, not given up),
    padded, and `shown` the triangle of each (an index into `owners`). The other triangles
    are not decided. The triangles are taken in blocks of about PIECES_AT_ONCE pieces
    (bounds memory)."""
    O = len(owners)
    if len(owner) <= PIECES_AT_ONCE:
        return _remainder(tri, owners, rings, owner, area_eps)
    xy, k, area, whole = rings
    corner = np.repeat(np.arange(len(k)), k)
    block = (np.cumsum(np.bincount(owner, minlength=O)) - 1) // PIECES_AT_ONCE  # (per triangle)
    hidden = np.zeros(O, dtype=bool)
    got: list[tuple[Floats, Ints, Ints]] = []
    for b in distinct(block).tolist():
        mine = np.flatnonzero(block == b)
        sel = block[owner] == b
        h, shown, V, n = _remainder(tri, owners[mine], (xy[sel[corner]], k[sel], area[sel], whole[sel]),
                                    np.searchsorted(mine, owner[sel]), area_eps)
        hidden[mine] = h
        got.append((V, n, mine[shown]))
    V, n, shown = _gather([g[0] for g in got], [g[1] for g in got], [g[2] for g in got])
    return hidden, shown, V, n


def _remainder(tri: Floats, owners: Ints, rings: Rings, owner: Ints,
               area_eps: float) -> tuple[Bools, Ints, Floats, Ints]:
    """remainder for one block of triangles."""
    O = len(owners)
    hidden = np.zeros(O, dtype=bool)
    none = (hidden, np.zeros(0, dtype=np.int64), np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64))
    if O == 0 or len(owner) == 0:
        return none
    PV, pk, L, parea, convex = _piece_edges(rings)
    # (a piece left out takes nothing away, a piece not convex less than itself: less is
    # taken, which can never prove too much, but what is left of its triangle is then more
    # than what shows)
    inexact = np.zeros(O, dtype=bool)
    inexact[owner[~convex]] = True
    use = pk >= 3
    PV, pk, L, parea, owner = PV[use], pk[use], L[use], parea[use], owner[use]
    if len(owner) == 0:
        return none
    # each triangle's pieces together, largest first
    order = np.lexsort((-parea, owner))
    PV, pk, L, parea, powner = PV[order], pk[order], L[order], parea[order], owner[order]
    pcount = np.bincount(powner, minlength=O)
    pstart = np.cumsum(pcount) - pcount
    cs = np.cumsum(parea)
    end = pstart + pcount
    lo_p, hi_p = rows_min(PV), rows_max(PV)  # (boxes: the padding repeats the first corner)
    tiny = area_eps / (4 * CELLS)

    V = tri[owners].astype(np.float64, copy=True)
    n = np.full(O, 3)
    cown = np.arange(O)
    ptr = pstart.copy()  # each cell's next piece
    lost = np.zeros(O)  # area of the cells dropped as too small
    done = np.zeros(O, dtype=bool)  # decided shown in more than one cell, or given up
    left = np.zeros(O)  # area of the cells with no pieces to come
    final: list[tuple[Floats, Ints, Ints]] = []  # those cells
    parked = np.zeros(O, dtype=np.int64)  # how many of them each triangle has
    while True:
        live = (ptr < end[cown]) & ~done[cown]
        np.add.at(left, cown[~live], _areas(V[~live]))  # (those cells change no more)
        final.append((V[~live], n[~live], cown[~live]))
        parked += np.bincount(cown[~live], minlength=O)
        V, n, cown, ptr = V[live], n[live], cown[live], ptr[live]
        if len(cown) == 0:
            break
        # the first of the next WINDOW pieces whose box meets the cell's
        # (most cells meet their next piece: the window is walked for those that do not)
        lo_c, hi_c = rows_min(V), rows_max(V)
        w = np.minimum(end[cown] - ptr, WINDOW)
        p = np.where((lo_c <= hi_p[ptr]).all(axis=1) & (lo_p[ptr] <= hi_c).all(axis=1), ptr, -1)
        look = np.flatnonzero((p < 0) & (w > 1))
        if len(look):  # (the rest of the window at once: few cells)
            j = np.arange(1, WINDOW)
            ok = j[None, :] < w[look, None]
            q = np.where(ok, ptr[look, None] + j[None, :], 0)
            hit = ok & (lo_c[look, None] <= hi_p[q]).all(axis=2) & (lo_p[q] <= hi_c[look, None]).all(axis=2)
            got = hit.any(axis=1)
            p[look[got]] = q[got, hit[got].argmax(axis=1)]
        meets = p >= 0
        skip = ~meets
        keepV, keepn, keepo, keepp = [V[skip]], [n[skip]], [cown[skip]], [ptr[skip] + w[skip]]
        V, n, cown, p = V[meets], n[meets], cown[meets], p[meets]
        # each edge of the piece against the cell's corners: a cell wholly outside one edge
        # keeps itself, one inside every edge goes whole, and only the edges that cross a
        # cell cut it (an edge the cell lies inside of leaves nothing outside)
        E = L[p, :max(int(pk[p].max()), 3) if len(p) else 3]
        F = (V[:, None, :, 0] * E[:, :, None, 0] + V[:, None, :, 1] * E[:, :, None, 1] + E[:, :, None, 2])
        fmin, fmax = rows_min(F, 2), rows_max(F, 2)
        apart: Bools = np.any(fmax <= 0, axis=1)
        keepV.append(V[apart])
        keepn.append(n[apart])
        keepo.append(cown[apart])
        keepp.append(p[apart] + 1)
        cut = (fmin < 0) & (fmax > 0) & ~apart[:, None]
        rows = cut.any(axis=1)  # (the other cells lie inside the piece: taken away whole)
        W, c, o, E, cut, p = V[rows], n[rows], cown[rows], E[rows], cut[rows], p[rows]
        # the crossing edges of each cell first, in order
        E = take_rows(E, kept_first(cut))
        ncut = cut.sum(axis=1)
        for a in range(int(ncut.max()) if len(ncut) else 0):
            go = ncut > a  # (the others are now inside the piece: taken away)
            W, c, o, E, ncut, p = W[go], c[go], o[go], E[go], ncut[go], p[go]
            Ea = E[:, a]
            f = W[..., 0] * Ea[:, None, 0] + W[..., 1] * Ea[:, None, 1] + Ea[:, None, 2]
            W, c, out, m = split(W, c, f)
            keepV.append(out)
            keepn.append(m)
            keepo.append(o)
            keepp.append(p + 1)
        # (what is left in W is the part of the cell inside the piece: taken away)
        V, n, cown = _gather(keepV, keepn, keepo)
        ptr = np.concatenate(keepp)
        size = _areas(V)
        small = size <= tiny
        np.add.at(lost, cown[small], size[small])
        V, n, cown, ptr, size = V[~small], n[~small], cown[~small], ptr[~small], size[~small]
        V, n = _trim(V, n)
        # given up where the cells are too many; shown where they hold more than all the
        # pieces still to come could cover
        low = end.copy()
        np.minimum.at(low, cown, ptr)
        to_come = np.where(low < end, cs[np.maximum(end - 1, 0)] - np.where(low > 0, cs[np.maximum(low - 1, 0)], 0.0), 0.0)
        have = np.bincount(cown, weights=size, minlength=O) + left + lost
        cells = np.bincount(cown, minlength=O) + parked
        done |= (cells > CELLS) | ((have - to_come > area_eps) & (cells > SHOWN_CELLS))
    hidden = ~done & (left + lost <= area_eps)
    FV, fn, fo = _gather([f[0] for f in final], [f[1] for f in final], [f[2] for f in final])
    keep = ~done[fo] & ~hidden[fo] & ~inexact[fo] & (fn >= 3)
    return hidden, fo[keep], FV[keep], fn[keep]


def cell_union(V: Floats, n: Ints, owner: Ints) -> tuple[Ints, Geoms]:
    """The cells (V, n: padded, from remainder) of each triangle `owner` joined into one
    polygon (a single cell is that cell), snapped to GRID, as in the module docstring:
    (triangles, geometries), for the
    triangles whose cells GEOS joins into a valid (Multi)Polygon; the others are left out (to
    the overlays)."""
    order = np.argsort(owner, kind="stable")
    V, n, owner = snap(V[order]), n[order], owner[order]
    M, K, _ = V.shape
    cell, corner = np.nonzero(np.arange(K)[None, :] < n[:, None])
    P = V[cell, corner]  # every cell's corners; edge e runs from P[e] to Q[e]
    Q = V[cell, np.where(corner + 1 < n[cell], corner + 1, 0)]
    own = owner[cell]
    lo = np.searchsorted(own, own, side="left")  # (the triangle's corners: P[lo:hi])
    count = np.searchsorted(own, own, side="right") - lo
    edges, at = [np.arange(len(P))], [np.zeros(len(P))]  # corners, then the points put in
    points = [P]
    for s, stop, v in expanded_ranges(lo, count, 1 << 21):  # (edge, corner) of one triangle
        e = np.repeat(np.arange(s, stop), count[s:stop])
        d, w = Q[e] - P[e], P[v] - P[e]
        L2 = (d * d).sum(axis=1)
        t = (w * d).sum(axis=1) / np.where(L2 > 0, L2, 1.0)
        cross = np.abs(d[:, 0] * w[:, 1] - d[:, 1] * w[:, 0])
        on = np.flatnonzero((L2 > 0) & (t > 0) & (t < 1) & (cross <= GRID * np.sqrt(L2)) & (cell[v] != cell[e]))
        e, v, t = e[on], v[on], t[on]
        on = ~((P[v] == P[e]).all(axis=1) | (P[v] == Q[e]).all(axis=1))
        edges.append(e[on])
        at.append(t[on])
        points.append(P[v[on]])
    edge, t, xy = np.concatenate(edges), np.concatenate(at), np.concatenate(points)
    order = np.lexsort((t, edge))
    xy, ring = xy[order], cell[edge[order]]
    # a corner that two cells put in, or one there already, once (a ring's last corner
    # against its first too)
    again = np.zeros(len(xy), dtype=bool)
    again[1:] = (xy[1:] == xy[:-1]).all(axis=1) & (ring[1:] == ring[:-1])
    last = np.flatnonzero(np.diff(np.append(ring, -1)) != 0)
    first = np.concatenate([[0], last[:-1] + 1])[:len(last)]
    again[last] |= (xy[last] == xy[first]).all(axis=1) & (last != first)
    xy, ring = xy[~again], ring[~again]
    cells = np.full(M, None, dtype=object)
    fine = np.bincount(ring, minlength=M) >= 3
    if fine.any():
        use = fine[ring]
        cells[fine] = shapely.polygons(shapely.linearrings(xy[use], indices=np.cumsum(fine)[ring[use]] - 1))
    fine[fine] = shapely.area(cells[fine]) > 0  # (a cell of no area is left out: it covers nothing)
    bad = fine.copy()
    bad[fine] = ~shapely.is_valid(cells[fine])
    spoilt = np.zeros(int(owner.max()) + 1 if M else 0, dtype=bool)
    spoilt[owner[bad]] = True
    keep = fine & ~spoilt[owner]
    if not keep.any():
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=object)
    done, geoms = grouped_union(cells[keep], owner[keep], coverage=True, isolate=True)
    good = shapely.is_valid(geoms) & np.isin(shapely.get_type_id(geoms), (3, 6))
    return done[good], geoms[good]


def _areas(V: Floats) -> Floats:
    """Areas of padded polygons padded with their first corner (0 for fewer than 3): every
    slot counts as a corner, the padding's edges having no length."""
    return np.abs(polygon_area(V, np.full(len(V), V.shape[1])))


def padded_rings(V: Floats, n: Ints, area: Floats) -> Rings:
    """Rings of pieces given as padded polygons (M, K, 2) with vertex counts, and their areas."""
    valid = np.arange(V.shape[1])[None, :] < n[:, None]
    return V[valid], np.asarray(n, dtype=np.int64), np.asarray(area, dtype=float), np.ones(len(n), dtype=bool)


def shapely_rings(pieces: Geoms) -> Rings:
    """Rings of shapely Polygons; a piece with holes is given no ring (it is left out)."""
    xy, which = shapely.get_coordinates(pieces, return_index=True)
    count = np.bincount(which, minlength=len(pieces))
    last = np.cumsum(count) - 1
    keep = np.ones(len(xy), dtype=bool)
    keep[last[count > 0]] = False  # (rings are closed: the last point repeats the first)
    holed = shapely.get_num_interior_rings(pieces) > 0
    keep &= ~holed[which]
    k = np.where(holed, 0, np.maximum(count - 1, 0))
    return xy[keep], k, shapely.area(pieces), ~holed


def join_rings(*rings: Rings) -> Rings:
    """Rings of several sets of pieces, in order, as one."""
    xy, k, area, whole = (np.concatenate(x) for x in zip(*rings))
    return xy, k, area, whole


def _piece_edges(rings: Rings) -> tuple[Floats, Ints, Floats, Floats, Bools]:
    """The pieces' outer rings as padded polygons (P, K, 2) with vertex counts (0 for a piece
    left out), their edges as lines (P, K, 3) (A, B, C: A x + B y + C >= 0 on the inner side;
    padding 0, 0, 1), their areas, and whether each is convex (the intersection of its edges'
    half-planes is then the piece itself). A corner within SHORT of the one before it is
    dropped (the edge between them has no direction to speak of; SHORT is below the grid the
    overlays round to)."""
    xy, k, area, whole = rings
    P = len(k)
    start = np.cumsum(k) - k
    row = np.repeat(np.arange(P), k)
    prev = np.arange(len(xy)) - 1
    first = start[k > 0]
    prev[first] = first + k[k > 0] - 1
    step = xy - xy[prev]
    keep = np.abs(step).max(axis=1) > SHORT
    xy, row = xy[keep], row[keep]
    k = np.bincount(row, minlength=P)
    k[k < 3] = 0
    keep = k[row] > 0
    xy, row = xy[keep], row[keep]
    start = np.cumsum(k) - k
    e = np.arange(len(xy))
    col = e - start[row]
    nxt = np.where(col + 1 < k[row], e + 1, e + 1 - k[row])  # (the ring's next corner)
    p, q = xy, xy[nxt]
    orient = np.sign(np.bincount(row, weights=p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1], minlength=P))
    sign = orient[row]
    A, B = (p[:, 1] - q[:, 1]) * sign, (q[:, 0] - p[:, 0]) * sign
    K = max(int(k.max()) if P else 0, 3)
    PV = np.zeros((P, K, 2))
    PV[row, col] = p
    PV = _pad_with_first(PV, k)
    L = np.zeros((P, K, 3))
    L[..., 2] = 1.0
    L[row, col] = np.stack([A, B, -(A * p[:, 0] + B * p[:, 1])], axis=1)
    # convex: no corner turns against the ring's orientation (beyond STRAIGHT of the edges)
    d = q - p
    dn = d[nxt]
    turn = (d[:, 0] * dn[:, 1] - d[:, 1] * dn[:, 0]) * sign
    bent = turn < -STRAIGHT * np.hypot(d[:, 0], d[:, 1]) * np.hypot(dn[:, 0], dn[:, 1])
    convex = whole & (k >= 3) & (orient != 0) & (np.bincount(row, weights=bent, minlength=P) == 0)
    return PV, k, L, area, convex


def _trim(V: Floats, n: Ints) -> tuple[Floats, Ints]:
    """Padded polygons cut to as many slots as the longest one needs."""
    K = max(int(n.max()) if len(n) else 0, 3)
    return V[:, :K], n


def _gather(Vs: list[Floats], ns: list[Ints], os: list[Ints]) -> tuple[Floats, Ints, Ints]:
    """Padded polygons of different widths joined into one array."""
    K = max(v.shape[1] for v in Vs)
    out = np.zeros((sum(len(v) for v in Vs), K, 2))
    at = 0
    for v in Vs:
        out[at:at + len(v), :v.shape[1]] = v
        out[at:at + len(v), v.shape[1]:] = v[:, :1]  # (padded with the first corner)
        at += len(v)
    return out, np.concatenate(ns), np.concatenate(os)


def split(V: Floats, n: Ints, f: Floats) -> tuple[Floats, Ints, Floats, Ints]:
    """Convex polygons V (M, K, 2) with counts n cut by the line f = 0 (f (M, K): an affine
    function at each corner) into the part with f >= 0 and the part with f <= 0, as clip.py's
    clip_halfspace does each, in one pass. A corner on the line goes to both parts, and the
    crossing points of the edges that cross it strictly. Returns (inside, n_in, outside,
    n_out), each as wide as its longest polygon."""
    M, K, _ = V.shape
    idx = np.arange(K)
    valid = idx[None, :] < n[:, None]
    nxt = np.where(idx[None, :] + 1 < n[:, None], idx[None, :] + 1, 0)
    Vn, fn = take_rows(V, nxt), take_rows(f, nxt)
    cross = valid & (((f > 0) & (fn < 0)) | ((f < 0) & (fn > 0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, f / (f - fn), 0.0)
    X = V + t[..., None] * (Vn - V)
    cand = np.stack([V, X], axis=2).reshape(M, 2 * K, 2)
    # (both parts in one pass: the inside rows first, then the outside ones)
    keep = np.stack([valid & (f >= 0), cross, valid & (f <= 0), cross], axis=1).reshape(M, 2, 2, K)
    W, count = _kept(np.concatenate([cand, cand]), keep.transpose(1, 0, 3, 2).reshape(2 * M, 2 * K))
    return W[:M], count[:M], W[M:], count[M:]


def _kept(cand: Floats, keep: Bools) -> tuple[Floats, Ints]:
    """The kept points of each row of `cand` (M, L, 2), in order, as padded polygons as wide
    as the longest."""
    r, c = np.nonzero(keep)
    count = keep.sum(axis=1)
    W = np.zeros((len(cand), max(int(count.max()) if len(cand) else 0, 3)), dtype=np.complex128)
    W[r, np.arange(len(r)) - np.repeat(np.cumsum(count) - count, count)] = as_points(cand)[r, c]
    return _pad_with_first(from_points(W), count), count


def _pad_with_first(V: Floats, n: Ints) -> Floats:
    """Padded polygons with their padding slots holding the first corner: boxes, ranges of
    an affine function and areas then need no mask (an edge from a corner to itself adds
    nothing)."""
    pad = np.arange(V.shape[1])[None, :] >= n[:, None]
    z = as_points(V)
    return from_points(np.where(pad, z[:, :1], z))
