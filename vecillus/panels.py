"""Flat panels: the coplanar triangles of one CAD face, merged into one occluder and cut into tiles.

CAD exports cut every planar face into long slivers and fans. Seen from the front, the walls
behind such a face (through its holes, past its edges) overlap dozens of its slivers each, and
exact visibility triangle by triangle pays for every one of those pairs. Merged, the face is
one polygon (holes allowed); cut by a grid of square tiles it becomes a few small polygons,
and a triangle behind it meets only the tiles it touches.

A panel (cull.panels: neighbouring triangles whose depth planes agree to a tiny fraction of the
depth range)
is used this way only where it is *flat*: all its triangles' planes lie within its slack of its
reference plane everywhere on the page, and the slack is at most FLAT of the depth range (the
rounding of a float32 CAD export, ~1e-7 relative in the corners, gives panel slacks of 1e-12 to
1e-10); and its triangles do not overlap one another on the page (their areas add up to the area
of their union), so the union is exactly the set of points they cover. The reference plane then
stands for all of them: a face nearer or farther than the panel by more than eps + slack is in
front or behind, as it is with each triangle's own plane; one that comes within eps + slack is a
tie, decided by rank as everywhere else (the panel ranks as its first triangle), so a face lying
on a panel never shows through it in specks. A tie band of 1e-9 of the depth range is a band of
about 1e-9 of the page on the page, far below what any output resolves.

Seen through holes. A triangle whose only occluders are one panel's tiles, all in front of it,
shows as the triangle less the panel; inside the panel's outer ring that is what lies in the
panel's holes, and where those are convex (a drilled plate's bolt holes) each part is the
triangle clipped by the few hole edges that meet it, in numpy, with no overlay
(seen_through_holes).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from vecillus.cull import panels
from vecillus.clip import clip_halfspace, edge_halfplanes, polygon_area
from vecillus.geom import (distinct, grouped_union, is_in, polygons_from_padded, rows_max, rows_min, rows_norm, take_rows,
                           triangle_polygons)
from vecillus import threads
from vecillus.records import frozen
from vecillus.tolerances import FLAT, OVERLAP_AREA_PX2, OVERLAP_TOL, PLANE_BIN, SEPARATION_PX, STRAIGHT_TURN

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints

TILE = 32.0  # px: side of the tiles a panel is cut into (small enough that a tile has few vertices)
FEW_VERTICES = 32  # a panel or tile with no more vertices than this is not cut (further)
MIN_TILE = 1.0  # px: the smallest tile
MIN_MEMBERS = 3  # smaller panels gain nothing from merging


@frozen
class Tiles:
    """The flat panels of a scene as convex tiles that occlude in place of their triangles,
    with each tile's depth plane and range (module docstring)."""
    member: np.ndarray  # (T,) bool: the triangle belongs to a flat panel (its tiles occlude for it)
    panel: np.ndarray  # (T,) panel id of each triangle (-1: none)
    geometry: np.ndarray  # (K,) shapely (Multi)Polygons, page units
    tile_panel: np.ndarray  # (K,) panel of each tile
    plane: np.ndarray  # (K, 3) the panel's reference depth plane
    dmin: np.ndarray  # (K,) least depth over the tile (less the panel's slack)
    dmax: np.ndarray  # (K,) greatest depth over the tile (plus the slack)
    rank: np.ndarray  # (K,) tie rank: the panel's first triangle's
    slack: np.ndarray  # (K,) the panel's slack: depths within eps + slack of it tie
    outline: np.ndarray  # (P,) each flat panel's whole polygon (prepared), by panel id (None: not flat)


def flat_tiles(tri: Floats, planes: Floats, polys: Geoms, area: Floats, rank: Ints, eps: float, width: float,
               height: float, drange: float, shared: tuple[Ints, Ints] | None = None) -> Tiles | None:
    """The flat panels' tiles, or None where there are none (`shared`: the triangles'
    cull.shared_edges, if the caller has them). Phases: the flat panels whose members do not
    overlap (_flat_unions), their tiles (_tile_cut), each tile's depth range over it."""
    if not may_share_planes(planes, width, height, drange):
        return None
    pid, ref, slack = panels(tri, planes, width, height, drange, shared)
    if len(ref) == 0:
        return None
    got = _flat_unions(pid, slack, polys, area, drange)
    if got is None:
        return None
    member, ids, union = got
    first = np.full(len(ref), len(rank))
    np.minimum.at(first, pid[member], np.nonzero(member)[0])
    pieces, p = _tile_cut(union)
    tp = ids[p]
    pl = ref[tp]
    xy, which = shapely.get_coordinates(pieces, return_index=True)
    z = pl[which, 0] * xy[:, 0] + pl[which, 1] * xy[:, 1] + pl[which, 2]
    dmin = np.full(len(pieces), np.inf)
    dmax = np.full(len(pieces), -np.inf)
    np.minimum.at(dmin, which, z)
    np.maximum.at(dmax, which, z)
    s = slack[tp]
    outline = np.full(len(ref), None, dtype=object)
    outline[ids] = union
    shapely.prepare(union)
    return Tiles(member=member, panel=pid, geometry=pieces, tile_panel=tp, plane=pl,
                 dmin=dmin - s, dmax=dmax + s, rank=rank[first[tp]], slack=s, outline=outline)


def _flat_unions(pid: Ints, slack: Floats, polys: Geoms, area: Floats,
                 drange: float) -> tuple[Bools, Ints, Geoms] | None:
    """The flat panels of at least MIN_MEMBERS triangles whose members do not overlap one
    another (their union's area is their sum, to OVERLAP_TOL): (member mask per triangle,
    panel ids, each panel's union), or None where there is none."""
    count = np.bincount(pid[pid >= 0], minlength=len(slack))
    flat = (count >= MIN_MEMBERS) & (slack <= FLAT * drange)
    member = (pid >= 0) & flat[np.maximum(pid, 0)]
    if not member.any():
        return None
    mi = np.nonzero(member)[0]
    ids, union = grouped_union(polys[mi], pid[mi], coverage=True, repair="union")
    # members that overlap one another: their union is smaller than their sum
    total = np.bincount(pid[mi], weights=area[mi], minlength=len(slack))[ids]
    ok = shapely.area(union) >= total * (1.0 - OVERLAP_TOL) - OVERLAP_AREA_PX2
    ids, union = ids[ok], union[ok]
    member &= is_in(pid, ids)
    if not member.any():
        return None
    return member, ids, union


def _tile_cut(union: Geoms) -> tuple[Geoms, Ints]:
    """The tiles of the panels `union`: a panel with few vertices is one tile; the others are
    cut by the grid squares of side TILE over their box (and further, _cut). Returns (tiles,
    index into `union` of each)."""
    simple = shapely.get_num_coordinates(union) <= FEW_VERTICES
    whole, whole_p = union[simple], np.nonzero(simple)[0]
    cut_p = np.nonzero(~simple)[0]
    b = shapely.bounds(union[cut_p])
    lo, hi = b[:, :2], b[:, 2:]
    c0, c1 = np.floor(lo[:, 0] / TILE).astype(np.int64), np.floor(hi[:, 0] / TILE).astype(np.int64)
    r0, r1 = np.floor(lo[:, 1] / TILE).astype(np.int64), np.floor(hi[:, 1] / TILE).astype(np.int64)
    w, h = c1 - c0 + 1, r1 - r0 + 1
    n = w * h
    q = np.repeat(np.arange(len(cut_p)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    x0 = (c0[q] + k % w[q]) * TILE
    y0 = (r0[q] + k // w[q]) * TILE
    boxes = shapely.box(x0, y0, x0 + TILE, y0 + TILE)
    p = cut_p[q]
    shapely.prepare(union[cut_p])
    meet = shapely.intersects(union[p], boxes)
    pieces, p = _cut(union, p[meet], x0[meet], y0[meet], TILE)
    return np.concatenate([whole, pieces]), np.concatenate([whole_p, p])


def may_share_planes(planes: Floats, width: float, height: float, drange: float) -> bool:
    """Whether MIN_MEMBERS triangles may lie in one plane: their planes rounded coarsely (to
    PLANE_BIN of the depth range over the page) and counted. A smooth mesh, where no two triangles
    share a plane, skips the panels at the cost of one sort of T numbers."""
    q = PLANE_BIN * drange
    with np.errstate(over="ignore", invalid="ignore"):
        k = np.round(np.stack([planes[:, 0] * width / q, planes[:, 1] * height / q, planes[:, 2] / q], axis=1))
        ok = np.isfinite(k).all(axis=1) & (np.abs(k) < 2.0 ** 40).all(axis=1)
    k = k[ok].astype(np.int64)
    key = (k[:, 0] * 1_000_003 + k[:, 1]) * 998_244_353 + k[:, 2]  # wraps: a hash, collisions only err toward yes
    _, count = np.unique(key, return_counts=True)
    return bool(len(count)) and int(count.max()) >= MIN_MEMBERS


def _cut(union: Geoms, p: Ints, x0: Floats, y0: Floats, side: float) -> tuple[Geoms, Ints]:
    """The panels `union[p]` cut by the squares (x0, y0, side); a piece with more than
    FEW_VERTICES vertices is cut again by the four quarters of its square (a quadtree, down to
    MIN_TILE), so that no tile carries much of a panel's outline. Returns (pieces, panel index)."""
    out, out_p = [np.empty(0, dtype=object)], [np.zeros(0, dtype=np.int64)]
    src = union[p]  # each square is cut from its parent's piece, not from the whole panel
    while len(p):
        # (no fixed grid: tiles only occlude, and the difference that makes a fragment snap-rounds)
        pieces = threads.rows(shapely.intersection, src, shapely.box(x0, y0, x0 + side, y0 + side))
        keep = shapely.area(pieces) > 0
        pieces, p, x0, y0 = pieces[keep], p[keep], x0[keep], y0[keep]
        busy = (shapely.get_num_coordinates(pieces) > FEW_VERTICES) & (side / 2 >= MIN_TILE)
        out.append(pieces[~busy])
        out_p.append(p[~busy])
        side = side / 2
        src = np.repeat(pieces[busy], 4)
        p = np.repeat(p[busy], 4)
        x0 = np.repeat(x0[busy], 4) + np.tile([0.0, side, 0.0, side], int(busy.sum()))
        y0 = np.repeat(y0[busy], 4) + np.tile([0.0, 0.0, side, side], int(busy.sum()))
    return np.concatenate(out), np.concatenate(out_p)


def tile_pairs(tiles: Tiles, polys: Geoms, dmax: Floats, eps: float,
               tri: Floats | None = None) -> tuple[Ints, Ints, tuple[Ints, Ints]]:
    """(owner triangle, tile) pairs where the tile may hide part of the triangle: their
    interiors meet on the page, the tile is of another panel, and it reaches in front of the
    triangle's deepest point. Also the distinct (triangle, panel) of the pairs dropped for
    lying wholly behind the triangle, boxes overlapping (cover.py needs to know where a panel
    is not wholly in front).

    Given the triangles' corners (`tri`, with `polys` their polygons), the interiors meet
    where the tile meets the triangle inset by SEPARATION_PX (_inset): one prepared test,
    where GEOS's test that two geometries only touch is a full relate (most of the time of
    this step on a drilled plate, whose tiles by the holes have many corners). An overlap
    thinner than that counts as none, as it does for two triangles (visibility's
    separating-axis test): it is far thinner than GRID, and no output can show it. A
    triangle too thin to inset, and every triangle without `tri`, by GEOS's exact tests."""
    tree = shapely.STRtree(tiles.geometry)
    i, k = threads.query(tree, polys)
    other = tiles.tile_panel[k] != tiles.panel[i]
    reach = tiles.dmin[k] < dmax[i] + eps
    P = len(tiles.outline)
    b = distinct(i[other & ~reach].astype(np.int64) * P + tiles.tile_panel[k[other & ~reach]])
    i, k = i[other & reach], k[other & reach]
    # boxes that overlap, and interiors that meet (neighbours that only touch a panel along its
    # edges have no piece): the tile meets the inset triangle, or (GEOS's exact tests, two
    # prepared predicates being faster than one general relate) they meet and do not only touch
    g = tiles.geometry
    shapely.prepare(g)
    exact = np.ones(len(i), dtype=bool)
    inner = np.zeros(len(i), dtype=bool)
    if tri is not None and len(i):
        used, slot = np.unique(i, return_inverse=True)
        corners, ok = _inset(tri[used], SEPARATION_PX)
        inset = triangle_polygons(corners)
        exact = ~ok[slot]
        r = np.flatnonzero(~exact)
        inner[r] = shapely.intersects(g[k[r]], inset[slot[r]])
    r = np.flatnonzero(exact)
    meet = shapely.intersects(g[k[r]], polys[i[r]])
    meet[meet] = ~shapely.touches(g[k[r[meet]]], polys[i[r[meet]]])
    inner[r] = meet
    return i[inner], k[inner], (b // P, b % P)


def _inset(tri: Floats, d: float) -> tuple[Floats, Bools]:
    """Triangles (T, 3, 2) with every edge moved d inward (each corner drawn toward the
    incentre, by d / the inradius of its distance), and whether each could be: its inradius is
    over 4 d (else its corners are returned as they are)."""
    a = rows_norm(tri[:, 1] - tri[:, 2])
    b = rows_norm(tri[:, 2] - tri[:, 0])
    c = rows_norm(tri[:, 0] - tri[:, 1])
    per = a + b + c
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 2.0 * area / per
        centre = (a[:, None] * tri[:, 0] + b[:, None] * tri[:, 1] + c[:, None] * tri[:, 2]) / per[:, None]
    ok = r > 4.0 * d
    scale = np.where(ok, 1.0 - d / np.where(ok, r, 1.0), 1.0)
    out = np.where(ok[:, None, None], centre[:, None] + (tri - centre[:, None]) * scale[:, None, None], tri)
    return out, ok


def seen_through_holes(tiles: Tiles, tri: Floats, polys: Geoms, owner: Ints, panel: Ints) -> tuple[Ints, Geoms]:
    """What shows of triangles that lie wholly behind one flat panel (`owner`, and `panel` for
    each: every part of the panel over the triangle is in front of it), where that is cheap to
    get exactly. A triangle inside the panel's outer ring shows only through the panel's
    holes; where every hole it meets is convex, each part that shows is the triangle (`tri`,
    page corners) clipped by the hole's edges, in numpy, with no overlay (a drilled plate's
    bolt holes, and the walls seen down them). Returns (the owners done, their visible
    polygons, empty for a triangle that meets no hole); the others are left to the caller."""
    none = np.zeros(0, dtype=np.int64), np.empty(0, dtype=object)
    if len(owner) == 0:
        return none
    used = distinct(panel)
    outline = tiles.outline[used]
    rings, ring_of = shapely.get_rings(outline, return_index=True)
    first = np.concatenate([[True], ring_of[1:] != ring_of[:-1]])
    shell = np.full(len(used), None, dtype=object)
    simple = shapely.get_type_id(outline) == 3
    shell[simple] = shapely.polygons(rings[first][simple[ring_of[first]]])
    holes, hole_panel = rings[~first], used[ring_of[~first]]
    hole_panel = np.where(simple[ring_of[~first]], hole_panel, -1)
    slot = np.searchsorted(used, panel)
    inside = simple[slot]
    shapely.prepare(shell[simple])
    inside[inside] = shapely.covers(shell[slot[inside]], polys[owner[inside]])
    if not inside.any():
        return none
    V, n, convex = _ring_vertices(holes)
    hole_polys = shapely.polygons(holes)
    o, h = shapely.STRtree(hole_polys).query(polys[owner], predicate="intersects")
    mine = hole_panel[h] == panel[o]
    o, h = o[mine], h[mine]
    bad = np.zeros(len(owner), dtype=bool)
    bad[o[~convex[h]]] = True
    done = inside & ~bad
    take = done[o]
    o, h = o[take], h[take]
    out = np.full(len(owner), None, dtype=object)
    out[done] = shapely.Polygon()
    if len(o):
        got, geom = _clip_by_holes(tri[owner[o]], V, n, h, o)
        out[got] = geom
    return owner[done], out[done]


def _clip_by_holes(T: Floats, V: Floats, n: Ints, h: Ints, o: Ints) -> tuple[Ints, Geoms]:
    """Triangles T (P, 3, 2) clipped by the convex holes h (padded rings V, counts n) that
    they meet (a triangle apart from its hole would come back whole), each by only the
    hole's edges that meet it: every point of a triangle outside a hole lies beyond
    an edge that meets the triangle (the segment from it to a point inside crosses the ring
    there, and beyond that crossing stays beyond that edge's line), and a thin wall triangle
    meets a few of a round hole's hundreds. The edges come from an STRtree of their boxes and
    a separating-axis test, the clips in rounds over the pairs that still have an edge.
    Returns (the distinct `o` with a part, one (Multi)Polygon each: holes are apart)."""
    hole, a, b, A, B, C, _ = _ring_edges(V, n)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    pair, e = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])).query(
        shapely.box(*rows_min(T).T, *rows_max(T).T))
    keep = hole[e] == h[pair]
    pair, e = pair[keep], e[keep]
    # the edge cuts the triangle (a corner beyond it), and no edge line of the triangle has the
    # whole segment beyond it
    W = T[pair]
    f = A[e, None] * W[..., 0] + B[e, None] * W[..., 1] + C[e, None]
    L = edge_halfplanes(T)[pair]
    ga = L[..., 0] * a[e, 0, None] + L[..., 1] * a[e, 1, None] + L[..., 2]
    gb = L[..., 0] * b[e, 0, None] + L[..., 1] * b[e, 1, None] + L[..., 2]
    meet = (f < 0).any(axis=1) & ~((ga < 0) & (gb < 0)).any(axis=1)
    pair, e = pair[meet], e[meet]
    order = np.argsort(pair, kind="stable")
    pair, e = pair[order], e[order]
    count = np.bincount(pair, minlength=len(T))
    W, c = _clip_in_rounds(T, np.full(len(T), 3), e, np.cumsum(count) - count, count, A, B, C)
    ok = (c >= 3) & (np.abs(polygon_area(W, c)) > 0)
    return grouped_union(polygons_from_padded(W[ok], c[ok]), o[ok], coverage=True)


def convex_tiles(tiles: Geoms) -> tuple[Floats, Ints, Bools]:
    """The tiles' outer rings as padded vertices (K, R, 2) with their counts, and whether each
    tile is convex (a Polygon with no holes whose ring turns one way only: it is then the
    intersection of its edges' half-planes)."""
    simple = (shapely.get_type_id(tiles) == 3) & (shapely.get_num_interior_rings(tiles) == 0)
    V, n, convex = _ring_vertices(shapely.get_exterior_ring(tiles))
    return V, n, convex & simple


def clip_by_rings(W: Floats, c: Ints, V: Floats, n: Ints, h: Ints) -> tuple[Floats, Ints]:
    """Convex polygons W (M, K, 2), counts c, each clipped by every edge of the convex ring
    h of (V, n) (padded vertices, either orientation). Returns (W', c')."""
    _, _, _, A, B, C, start = _ring_edges(V, n)
    return _clip_in_rounds(W, c, np.arange(len(A)), start[h], n[h], A, B, C)


def _ring_edges(V: Floats, n: Ints) -> tuple[Ints, Floats, Floats, Floats, Floats, Floats, Ints]:
    """The edges of padded rings (V, n), ring by ring: each one's ring, its ends a and b
    (E, 2), its line A x + B y + C >= 0 on the ring's inner side (either orientation), and
    each ring's first edge."""
    K = V.shape[1]
    valid = np.arange(K)[None, :] < n[:, None]
    nxt = np.roll(V, -1, axis=1)
    nxt = np.where((np.arange(K)[None, :] == n[:, None] - 1)[..., None], V[:, :1], nxt)
    sign = np.sign(polygon_area(V, n))
    ring, col = np.nonzero(valid)
    a, b = V[ring, col], nxt[ring, col]
    A, B = (a[:, 1] - b[:, 1]) * sign[ring], (b[:, 0] - a[:, 0]) * sign[ring]
    C = -(A * a[:, 0] + B * a[:, 1])
    count = valid.sum(axis=1)  # (an empty ring's count n is -1)
    return ring, a, b, A, B, C, np.cumsum(count) - count


def _clip_in_rounds(W: Floats, c: Ints, edge: Ints, first: Ints, count: Ints, A: Floats, B: Floats,
                    C: Floats) -> tuple[Floats, Ints]:
    """Convex polygons W (M, K, 2), counts c, polygon p clipped by the half-planes of lines
    edge[first[p]], ..., edge[first[p] + count[p] - 1] (of A, B, C), a round per line: round r
    clips every polygon that has an r-th line and still three corners. Returns (W', c')."""
    R = int(count.max()) if len(count) else 0
    width = W.shape[1]  # (slots in use: a clip adds at most one)
    W = np.concatenate([W, np.zeros((len(W), R, 2))], axis=1)
    c = c.copy()
    for r in range(R):
        act = np.nonzero((count > r) & (c >= 3))[0]
        if len(act) == 0:
            break
        k = edge[first[act] + r]
        Wa = W[act, :width]
        Wc, cc = clip_halfspace(Wa, c[act], A[k, None] * Wa[..., 0] + B[k, None] * Wa[..., 1] + C[k, None])
        W[act, :width + 1] = Wc
        c[act] = cc
        width += 1
    return W, c


def _ring_vertices(rings: Geoms) -> tuple[Floats, Ints, Bools]:
    """Closed rings as padded vertices (R, K, 2) without the closing repeat, their counts, and
    whether each is convex (every turn the same way, or straight)."""
    xy, which = shapely.get_coordinates(rings, return_index=True)
    count = np.bincount(which, minlength=len(rings)) - 1
    start = np.concatenate([[0], np.cumsum(count + 1)[:-1]])
    K = int(count.max()) if len(count) else 0
    V = np.zeros((len(rings), K, 2))
    col = np.arange(len(xy)) - np.repeat(start, count + 1)
    keep = col < np.repeat(count, count + 1)
    V[which[keep], col[keep]] = xy[keep]
    idx = np.arange(K)[None, :]
    valid = idx < count[:, None]
    nxt = np.where(idx + 1 < count[:, None], idx + 1, 0)
    nn = np.where(idx + 2 < count[:, None], idx + 2, idx + 2 - count[:, None])
    a = V
    b = take_rows(V, nxt)
    c = take_rows(V, np.clip(nn, 0, max(K - 1, 0)))
    cross = (b[..., 0] - a[..., 0]) * (c[..., 1] - b[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - b[..., 0])
    scale = np.abs(V).max(axis=(1, 2))[:, None] ** 2 if K else np.zeros((len(rings), 1))
    tol = STRAIGHT_TURN * scale
    pos = ((cross > tol) & valid).any(axis=1)
    neg = ((cross < -tol) & valid).any(axis=1)
    return V, count, ~(pos & neg) & (count >= 3)
