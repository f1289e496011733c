"""Exact hidden-surface removal: the visible part of every render triangle, as polygons.

Depth is affine on the page across each triangle (see projection.py), so for two overlapping
triangles i and j the part of i that j hides is convex:
    hidden_j(i) = tri_i  ∩  tri_j  ∩  {depth_i - depth_j > eps}
and visible(i) = tri_i - ⋃_j hidden_j(i). No depth order is needed, so cyclic overlaps and
faces that pass through each other come out right with no splitting beforehand. Candidate
pairs come from an STRtree over the triangles' boxes; the convex pieces are clipped for all
pairs at once in numpy (clip.py); shapely, snap-rounded to geom.GRID, does only the final
union and difference for the triangles that have occluders.

Two shortcuts give the same region with less work, and are taken only where their reasoning
holds. (1) Where every occluder of a triangle lies wholly in front of it and no two of them
overlap on the page, hidden(i) = tri_i ∩ ⋃ tri_j, and the occluders are a coverage (mesh
neighbours share bit-identical snapped corners): visible(i) = tri_i - coverage_union(tri_j),
with no clipping (GEOS's coverage union is some 20x faster than a general one; a result that
is not valid, as at a T-junction, is unioned in full). (2) A triangle whose occluders do not
overlap each other and whose pieces leave less than the smallest area shown uncovered is
hidden, by adding up areas, with no overlay; tried first on the triangles of (1) with few
occluders (most of them are hidden whole), and on every triangle that gets convex pieces.
Where occluders overlap one another, more triangles are proved hidden whole without an
overlay: behind flat panels whose outlines cover them (cover.py), or, for the rest, by
taking their pieces away from the triangle in convex cells, in numpy (remainder.py; on CAD
parts and open scans, most of the triangles left to the overlays are hidden whole), which
also gives what shows of nearly all the others, as the cells left or their coverage union.

Before that, two steps cut the pairs down to those that matter, without changing the answer:
flat panels (panels.py: the coplanar slivers of one CAD face occlude as a few tiles of their
union), and occlusion culling (cull.py: a conservative z-pyramid drops triangles proved hidden
at every point, as faces and as occluders, covered by flat panels or, on a fine mesh, by
sheets of small triangles), where the scene is deep enough for it to pay; a
deep scene that falls into depth layers (layers.py: stacked parts seen along the stack) is
resolved layer by layer instead, front to back, the union of the layers in front taken away.

Coplanar overlapping faces (z-fighting) are decided by index: where depths agree within eps
the face with the lower index is in front. The two half-planes of a pair are built from the
same coefficients with opposite signs, so each point is hidden for exactly one of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
import shapely

from vecillus.clip import clip_halfspace, edge_halfplanes, polygon_area
from vecillus.cull import depth_complexity, edge_pairs, fine_for_sheets, hidden_by_cells
from vecillus.geom import (distinct, expanded_ranges, grouped_union, is_in, polygon_parts, polygons_from_padded,
                           rows_max, rows_min, snap, triangle_polygons)
from vecillus.layers import Layering, layered_visible
from vecillus.cover import hidden_under, panel_candidates
from vecillus import threads
from vecillus.records import frozen
from vecillus.remainder import cell_union, join_rings, padded_rings, remainder, shapely_rings
from vecillus.panels import Tiles, clip_by_rings, convex_tiles, flat_tiles, may_share_planes, seen_through_holes, tile_pairs
from vecillus.tolerances import DEPTH_EPS, GRID, SEPARATION_PX, TINY

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints

    Pairs: TypeAlias = tuple[Ints, Ints]  # pairs of render triangles, as two (M,) arrays
    # everything _visible indexes by render triangle, and the pairs (see _drop_culled)
    Culled: TypeAlias = tuple[Ints, Floats, Floats, Ints, Floats, Floats, Floats, Geoms, Floats, Floats,
                              Bools | None, Ints, Ints, Ints, Ints, Tiles | None, Pairs]
    from vecillus.projection import Projected
    from vecillus.remainder import Rings

CHUNK = 400_000  # triangle pairs clipped per numpy pass (bounds peak memory)
FEW = 32  # occluders up to which a triangle is first tested for being hidden whole by area
EXPAND = 4_000_000  # (owner, occluder) pairs probed at a time in clashing_owners
CLASH_ROUNDS = 4  # clashing_owners' rounds of one probe per (owner, occluder) pair
QUERY_CHUNK = 20_000  # triangles whose box pairs are found and tested at a time (bounds memory)
SAT_CHUNK = 50_000  # candidate pairs per separating-axis pass (small enough to stay in cache)
DEEP = 2.0  # mean triangles over a covered point from which a scene is culled before any pair
CULL_WORTH = 0.25  # fraction of triangles with an occluder wholly in front, from which culling pays
CULL_MIN = 10_000  # render triangles below which the z-pyramid's fixed cost (a pass over every
# cell of the page) outweighs what it saves, unless the scene is deep


@frozen
class Fragments:
    """The visible fragments, N of them, in no particular order: the one fragments type.

    The visibility stage fills in geometry, ordinal and depth (and pairs and layering for the
    lines stage); `vecillus.render` adds each fragment's input face index and flat colour, and
    that is what `Illustration.fragments` holds."""
    geometry: Geoms  # (N,) shapely Polygons, page units (SVG user units, y down)
    ordinal: Ints  # (N,) the fragment's face among the scene's kept faces (indexes paint, projection)
    depth: Floats  # (N,) depth at each fragment's representative point, nearer = smaller
    # (N,) the input face index of each fragment (docs/architecture.md, "The face index")
    face: Ints | None = None
    color: Floats | None = None  # (N, 3) the fragment's flat colour, RGB in [0, 1]
    # unordered overlapping render-triangle pairs (i < j), as two (M,) arrays
    pairs: Pairs | None = None
    layering: Layering | None = None  # the depth layers of a scene resolved in them, else None
    # (T,) per render triangle of the projection: its fragments were found with no occluder
    # within a depth tie of it anywhere over it (untied), so its edges show exactly where they
    # border its fragments (the lines read them there); None: unknown
    untied: Bools | None = None


def depth_planes(tri: Floats, depth: Floats) -> Floats:
    """Per triangle (a, b, c) with depth = a x + b y + c on the page; (T, 3)."""
    e1 = np.concatenate([tri[:, 1] - tri[:, 0], (depth[:, 1] - depth[:, 0])[:, None]], axis=1)
    e2 = np.concatenate([tri[:, 2] - tri[:, 0], (depth[:, 2] - depth[:, 0])[:, None]], axis=1)
    N = np.cross(e1, e2)
    with np.errstate(divide="ignore", invalid="ignore"):  # edge-on triangles: inf, filtered
        a = -N[:, 0] / N[:, 2]
        b = -N[:, 1] / N[:, 2]
        c = depth[:, 0] - a * tri[:, 0, 0] - b * tri[:, 0, 1]
    return np.stack([a, b, c], axis=1)


def depth_eps(depth: Floats) -> float:
    """The depth tie tolerance of a scene's render triangles (depth per corner): DEPTH_EPS of
    the depth range, or of the largest depth where that is larger (1.0 for no triangles)."""
    if len(depth) == 0:
        return DEPTH_EPS
    drange = max(float(depth.max() - depth.min()), TINY)
    return DEPTH_EPS * max(drange, float(np.abs(depth).max()))


class TooManyPairs(Exception):
    """overlapping_pairs found more pairs than its `limit`."""


def overlapping_pairs(tri: Floats, lines: Floats, polys: Geoms | None = None, among: Bools | None = None,
                      reach: tuple[Floats, Floats, float] | None = None, limit: int | None = None) -> Pairs:
    """Unordered pairs (i < j) of triangles whose interiors may overlap on the page: boxes
    from an STRtree, then the separating-axis test. Visibility and intersection lines both
    start from these, so they are found once per render. `polys`, the triangles as shapely
    polygons if the caller has them (a tree and a query without a predicate use only the
    envelopes, so they serve as the boxes). `among` (bool per triangle): only pairs with at
    least one triangle among these; each such pair comes as (i, j) with j among them, and
    i < j where both are. `reach` (dmin, dmax, eps): pairs (i, j) with i not among them are
    kept only where j reaches in front of i's deepest point (no other use is made of them:
    such an i hides nothing, and two faces apart in depth cannot cross). `limit`: TooManyPairs is raised
    as soon as more pairs than that are found."""
    if polys is None:
        lo, hi = rows_min(tri), rows_max(tri)
        polys = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    sub = np.arange(len(polys)) if among is None else np.nonzero(among)[0]
    tree = shapely.STRtree(polys[sub])
    sat = _SeparatingAxes(tri, lines)
    out_i, out_j = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    found = 0

    def block(s: int) -> Callable[[], Pairs]:
        def pairs() -> Pairs:
            i, j = tree.query(polys[s:s + QUERY_CHUNK])
            i += s
            j = sub[j]
            k = (i < j) if among is None else ((i < j) | ~among[i]) & (i != j)
            if reach is not None and among is not None:  # (reach is given with among)
                dmin, dmax, eps = reach
                k &= among[i] | (dmin[j] < dmax[i] + eps)
            i, j = i[k], j[k]
            keep = np.zeros(len(i), dtype=bool)
            for t in range(0, len(i), SAT_CHUNK):
                keep[t:t + SAT_CHUNK] = sat.overlapping(i[t:t + SAT_CHUNK], j[t:t + SAT_CHUNK])
            return i[keep], j[keep]
        return pairs

    # the tree is queried a block of triangles at a time (the blocks on the threads), so the
    # box pairs (most of them touching neighbours) never all exist at once; the pairs come
    # out in the same order
    tree.query(polys[:1])  # (GEOS builds the tree on its first query: here, not on a thread)
    for i, j in threads.each([block(s) for s in range(0, len(polys), QUERY_CHUNK)]):
        out_i.append(i)
        out_j.append(j)
        found += len(i)
        if limit is not None and found > limit:
            raise TooManyPairs(found)
    return np.concatenate(out_i), np.concatenate(out_j)


def ordered_pairs(i: Ints, j: Ints, dmin: Floats, dmax: Floats, eps: float,
                  occluder: Bools | None = None) -> Pairs:
    """From unordered overlapping pairs, the ordered (i, j) where j may hide part of i (and
    j is an `occluder`, if a mask is given)."""
    a = dmin[j] < dmax[i] + eps
    b = dmin[i] < dmax[j] + eps
    if occluder is not None:
        a &= occluder[j]
        b &= occluder[i]
    return np.concatenate([i[a], j[b]]), np.concatenate([j[a], i[b]])


class _SeparatingAxes:
    """Separating-axis test on the page: pairs are apart where an edge line of one triangle
    has the whole other triangle on its outside (within SEPARATION_PX: pieces that
    thin are dropped anyway). Most candidate pairs are neighbours that only touch, so this cheap test saves
    most of the clipping. The corners are held as six rows (x0 x1 x2 y0 y1 y2) and the lines
    as twelve (A0..2 B0..2 C0..2 and the three tolerances), one column per triangle: a pair
    takes one column gather of each, and the arithmetic runs over long rows, not over rows of
    three (numpy's loops over a short axis cost several times as much). The second direction
    is tested only on the pairs the first leaves (a neighbour across an edge is always caught
    by the first)."""

    def __init__(self, tri: Floats, lines: Floats) -> None:
        """Page corners `tri` (T, 3, 2) and inside-positive edge lines `lines` (T, 3, 3)."""
        tol = SEPARATION_PX * np.hypot(lines[..., 0], lines[..., 1])
        self.corners = np.ascontiguousarray(np.concatenate([tri[..., 0], tri[..., 1]], axis=1).T)
        self.lines = np.ascontiguousarray(np.concatenate([lines[..., 0], lines[..., 1], lines[..., 2], tol], axis=1).T)

    def overlapping(self, i: Ints, j: Ints) -> Bools:
        """Per candidate pair (i[k], j[k]): False where an edge line of either triangle
        proves the two apart (the first direction for all pairs, the second for those left)."""
        keep = np.ones(len(i), dtype=bool)
        for a, b in ((i, j), (j, i)):
            at = np.nonzero(keep)[0]
            P, L = self.corners.take(a[at], axis=1), self.lines.take(b[at], axis=1)
            apart = np.zeros(len(at), dtype=bool)
            for k in range(3):  # the other's line k (A, B, C, tolerance) at the three corners
                A, B, C = L[k], L[3 + k], L[6 + k]
                f = P[0] * A + P[3] * B + C
                for c in (1, 2):
                    f = np.maximum(f, P[c] * A + P[3 + c] * B + C)
                apart |= f <= L[9 + k]
            keep[at[apart]] = False
        return keep


def overlap_pieces(tri: Floats, lines: Floats, i: Ints, j: Ints) -> tuple[Floats, Ints]:
    """Convex pieces tri_i ∩ tri_j, as padded polygons (M, 6, 2) and counts."""
    V = tri[i]
    n = np.full(len(i), 3)
    for k in range(3):
        L = lines[j, k]
        f = V[..., 0] * L[:, None, 0] + V[..., 1] * L[:, None, 1] + L[:, None, 2]
        V, n = clip_halfspace(V, n, f)
    return V, n


def hidden_pieces(tri: Floats, planes: Floats, lines: Floats, i: Ints, j: Ints, eps: float,
                  rank: Ints) -> tuple[Floats, Ints]:
    """Convex pieces tri_i ∩ tri_j ∩ {j in front}, as padded polygons (M, 7, 2) and counts.
    `rank` orders coplanar ties (the face index: the lower one is in front)."""
    V, n = overlap_pieces(tri, lines, i, j)
    # depth_i - depth_j > e, with e = +eps if i < j, -eps if j < i (lower index wins ties)
    D = planes[i] - planes[j]
    e = np.where(rank[i] < rank[j], eps, -eps)
    f = V[..., 0] * D[:, None, 0] + V[..., 1] * D[:, None, 1] + (D[:, 2] - e)[:, None]
    V, n = clip_halfspace(V, n, f)
    return V, n


def visible_fragments(tri: Floats, depth: Floats, area_eps: float, rank: Ints, piece_eps: float | None = None,
                      page: tuple[float, float] | None = None) -> tuple[Geoms, Ints, Floats, Pairs]:
    """The visible part of each render triangle: (polygons, triangle index, depth, the
    overlapping pairs as triangle indices); see _visible."""
    return _visible(tri, depth, area_eps, rank, piece_eps, page)[:4]


def _visible(tri: Floats, depth: Floats, area_eps: float, rank: Ints, piece_eps: float | None = None,
             page: tuple[float, float] | None = None
             ) -> tuple[Geoms, Ints, Floats, Pairs, tuple[Ints, Layering] | None, Ints]:
    """The visible part of each render triangle. Returns (polygons, triangle index, depth,
    the overlapping pairs as triangle indices, (index, Layering) where the scene was
    resolved in depth layers, else None, and the untied triangles' indices (Fragments)).

    Triangles and final fragments of area <= area_eps are dropped (they cannot show); the
    hidden pieces are kept down to piece_eps (far smaller), since a dropped piece would leave
    a sliver of a hidden face overlapping the face in front of it. Phases: the triangles kept
    (_kept_triangles); a deep scene in layers (layers.py) or culled first (cull.py); then the
    pairs, panels and culling of the general path, and the exact stage (_general)."""
    piece_eps = area_eps if piece_eps is None else piece_eps
    idx, tri, depth, rank, area, planes, lines = _kept_triangles(tri, depth, rank, area_eps)
    if len(tri) == 0:
        return _no_fragments(idx) + (idx[:0],)
    drange = max(float(depth.max() - depth.min()), TINY)
    eps = depth_eps(depth)
    culled, gone = False, idx[:0]
    if page is not None and depth_complexity(tri, page[0], page[1], area, enough=DEEP) >= DEEP:
        # a deep scene (stacked parts): in layers that lie wholly one behind another if it can
        # be cut so (layers.py), else culled before any pair is made
        layered = layered_visible(tri, planes, lines, area, rank, depth, eps, area_eps, piece_eps)
        if layered is not None:
            polys, ui, uj, lay = layered
            if lay is None:  # occlusion layers: untied by its pairs (every overlapping pair)
                alone = ~_maybe_tied(tri, planes, eps, ui, uj)
            else:  # untied: in a layer and in no pair (the covers in front lie beyond 2 eps)
                alone = lay.layer >= 0
                alone[ui] = alone[uj] = False
            return _fragments(polys, planes, idx, (idx[ui], idx[uj]), area_eps) + (
                None if lay is None else (idx, lay), idx[alone])
        kept = ~hidden_by_cells(tri, planes, lines, eps, page[0], page[1], drange)
        gone = idx[~kept]  # (untied: see _general)
        idx, rank = idx[kept], rank[kept]
        tri, depth, area, planes, lines = tri[kept], depth[kept], area[kept], planes[kept], lines[kept]
        culled = True
    if len(tri) == 0:
        return _no_fragments(idx) + (gone,)
    polys, planes, idx, pairs, untied = _general(idx, tri, depth, rank, area, planes, lines, eps, drange, area_eps,
                                                 piece_eps, page, culled)
    return _fragments(polys, planes, idx, pairs, area_eps) + (None, np.concatenate([untied, gone]))


def _kept_triangles(tri: Floats, depth: Floats, rank: Ints,
                    area_eps: float) -> tuple[Ints, Floats, Floats, Ints, Floats, Floats, Floats]:
    """The render triangles larger than `area_eps`, snapped to the grid: (their indices, tri,
    depth, rank, area (> 0), depth planes, edge lines). The depth planes come from the
    unsnapped corners: snapping moves a corner by up to 3e-8 px, which would put coplanar faces
    ~1e-10 apart in depth, above the tie tolerance."""
    exact_tri = tri
    tri = snap(tri)
    area = polygon_area(tri, np.full(len(tri), 3))
    ok = np.abs(area) > area_eps
    idx = np.nonzero(ok)[0]
    tri, depth, rank, exact_tri, area = tri[ok], depth[ok], rank[ok], exact_tri[ok], np.abs(area[ok])
    if len(tri) == 0:
        return idx, tri, depth, rank, area, np.zeros((0, 3)), np.zeros((0, 3, 3))
    return idx, tri, depth, rank, area, depth_planes(exact_tri, depth), edge_halfplanes(tri)


def _no_fragments(idx: Ints) -> tuple[Geoms, Ints, Floats, Pairs, None]:
    """_visible's answer where no triangle is left."""
    return np.empty(0, dtype=object), idx, np.empty(0), (idx, idx), None


def _general(idx: Ints, tri: Floats, depth: Floats, rank: Ints, area: Floats, planes: Floats, lines: Floats,
             eps: float, drange: float, area_eps: float, piece_eps: float, page: tuple[float, float] | None,
             culled: bool) -> tuple[Geoms, Floats, Ints, Pairs, Ints]:
    """The general path of _visible: flat panels (panels.py) occlude as tiles in place of their
    triangles, the overlapping pairs are found, the z-pyramid runs where it pays (unless the
    scene was culled already), and the exact stage resolves what is left. Returns (polygons,
    planes, index) for the triangles that remain, the overlapping pairs as triangle
    indices from before the culling (a culled face is hidden, but the lines it makes with
    another face are still drawn as hidden lines), and the untied triangles (as `idx` holds
    them): those that remain and no occluder may tie with (_maybe_tied, against their pairs
    and tiles), and those the z-pyramid proved hidden (hidden by faces in front by more than
    2 eps at every point, their edges as well: no fragment, no line)."""
    polys = triangle_polygons(tri)
    dmin, dmax = rows_min(depth), rows_max(depth)
    # (the shared edges serve both the panels and the culling that may follow)
    shared = joined = None
    if page is not None and not culled and len(tri) >= CULL_MIN and may_share_planes(planes, page[0], page[1], drange):
        h0, h1, across, consistent = edge_pairs(tri)
        shared, joined = (h0[across], h1[across]), (h0[consistent], h1[consistent])
    tiles = flat_tiles(tri, planes, polys, area, rank, eps, page[0], page[1], drange, shared) if page is not None else None
    occluder = None if tiles is None else ~tiles.member
    ui, uj = overlapping_pairs(tri, lines, polys, occluder, None if occluder is None else (dmin, dmax, eps))
    pairs = (idx[ui], idx[uj])
    ti = tk = np.zeros(0, dtype=np.int64)
    behind = (ti, ti)
    if tiles is not None:
        ti, tk, behind = tile_pairs(tiles, polys, dmax, eps, tri)
    # the z-pyramid where panels may cover (CAD), else with sheets where a fine mesh hides much
    # of itself (an open scan)
    pays = page is not None and not culled and _cull_pays(tri, dmin, dmax, eps, ui, uj, occluder, ti, tk, tiles)
    sheet = None
    if page is not None and not culled and not pays and fine_for_sheets(tri, page[0], page[1]):
        sheet = _sheet_pays(dmin, dmax, eps, ui, uj, occluder)
    gone = idx[:0]
    if page is not None and (pays or sheet is not None):
        kept = ~hidden_by_cells(tri, planes, lines, eps, page[0], page[1], drange, shared, sheet, joined)
        gone = idx[~kept]
        (idx, tri, depth, rank, area, planes, lines, polys, dmin, dmax,
         occluder, ui, uj, ti, tk, tiles, behind) = _drop_culled(kept, idx, tri, depth, rank, area, planes, lines,
                                                                polys, dmin, dmax, occluder, ui, uj, ti, tk, tiles,
                                                                behind)
    untied = np.concatenate([idx[~_maybe_tied(tri, planes, eps, ui, uj, tiles, ti, tk)], gone])
    polys = resolve(tri, planes, lines, polys, area, rank, dmin, dmax, eps, ui, uj, occluder, tiles, ti, tk,
                    area_eps, piece_eps, behind)
    return polys, planes, idx, pairs, untied


def _maybe_tied(tri: Floats, planes: Floats, eps: float, ui: Ints, uj: Ints, tiles: Tiles | None = None,
                ti: Ints | None = None, tk: Ints | None = None) -> Bools:
    """Per triangle: some occluder may lie within a depth tie of it somewhere they overlap,
    where the exact stage decides by rank and the lines by depth alone (a face a tie puts in
    front does not hide an edge). Depth differences are affine on the page, and an overlap lies
    inside each triangle of it, so a pair cannot tie where the difference of their planes
    exceeds 2 eps (plus a panel's slack, for a tile) with one sign at all three corners of
    the triangle (of either triangle, for a pair; both are marked, as either may be the one
    hidden), nor where the strip in which they tie (|difference| <= 2 eps, plus the slack)
    is narrower than GRID: faces that cross or meet at an angle tie only along a line, where
    the fragment's edge then lies within GRID of the face's own edge (lines.ON_EDGE_PX is 4
    GRID). Coplanar faces that overlap, and faces that meet at a shallow angle, are tied."""
    tied = np.zeros(len(tri), dtype=bool)
    for s in range(0, len(ui), CHUNK):
        i, j = ui[s:s + CHUNK], uj[s:s + CHUNK]
        D = planes[i] - planes[j]
        apart = _beyond(D, tri[i], 2 * eps) | _beyond(D, tri[j], 2 * eps)  # (at either one's corners)
        tied[i[~apart]] = True
        tied[j[~apart]] = True
    if tiles is not None and ti is not None and tk is not None:
        for s in range(0, len(ti), CHUNK):
            i, k = ti[s:s + CHUNK], tk[s:s + CHUNK]
            tied[i[~_beyond(planes[i] - tiles.plane[k], tri[i], 2 * eps + tiles.slack[k])]] = True
    return tied


def _beyond(D: Floats, corners: Floats, tol: Floats | float) -> Bools:
    """Per row (_maybe_tied): the plane difference D (D0 x + D1 y + D2) exceeds tol with one
    sign at all three corners (P, 3, 2), or lies within tol of zero only on a strip narrower
    than GRID."""
    d = D[:, None, 0] * corners[..., 0] + D[:, None, 1] * corners[..., 1] + D[:, 2, None]
    out: Bools = (d.min(axis=1) > tol) | (d.max(axis=1) < -tol) | (2 * tol <= GRID * np.hypot(D[:, 0], D[:, 1]))
    return out


def _fragments(polys: Geoms, planes: Floats, idx: Ints, pairs: Pairs,
               area_eps: float) -> tuple[Geoms, Ints, Floats, Pairs]:
    """visible_fragments' answer from each render triangle's visible polygon."""
    parts, src = polygon_parts(polys)
    keep = shapely.area(parts) > area_eps
    parts, src = parts[keep], src[keep]
    # representative depth, for painting order only: at a point inside each fragment (a
    # triangle's centroid; GEOS's point on the surface for the others)
    pt = np.empty((len(parts), 2))
    tri3 = shapely.get_num_coordinates(parts) == 4
    c = shapely.get_coordinates(parts[tri3]).reshape(-1, 4, 2)
    pt[tri3] = (c[:, 0] + c[:, 1] + c[:, 2]) / 3
    pt[~tri3] = shapely.get_coordinates(shapely.point_on_surface(parts[~tri3]))
    pl = planes[src]
    dep = pl[:, 0] * pt[:, 0] + pl[:, 1] * pt[:, 1] + pl[:, 2]
    return parts, idx[src], dep, pairs


def resolve(tri: Floats, planes: Floats, lines: Floats, polys: Geoms, area: Floats, rank: Ints, dmin: Floats,
            dmax: Floats, eps: float, ui: Ints, uj: Ints, occluder: Bools | None = None,
            tiles: Tiles | None = None, ti: Ints | None = None, tk: Ints | None = None, area_eps: float = 0.0,
            piece_eps: float = 0.0, behind: Pairs | None = None) -> Geoms:
    """The exact stage: each triangle's polygon (`polys`, changed in place and returned) less
    what the overlapping pairs (ui, uj) and the tile pairs (ti, tk) hide of it, with the two
    shortcuts of the module docstring and the covers test of cover.py first (`behind`: the
    (triangle, panel) pairs tile_pairs dropped as wholly behind).

    Phases: the ordered pairs and the triangles flat panels cover whole (_drop_covered); the
    pieces tiles cut; shortcut (2) where occluders are few (_hidden_by_few); shortcut (1) by a
    coverage union (_coverage_difference); convex pieces for the rest (_convex_pieces); the
    triangles their areas show hidden (hidden_by_area); those the convex cells left of them
    show hidden, or shown in convex cells (_in_cells); and the one difference per occluded
    triangle (_subtract_pieces)."""
    if ti is None or tk is None:
        ti = tk = np.zeros(0, dtype=np.int64)
    if behind is None:
        behind = (np.zeros(0, dtype=np.int64),) * 2
    T = len(tri)
    i, j = ordered_pairs(ui, uj, dmin, dmax, eps, occluder)
    # shortcut (1) of the module docstring, for most occluded triangles (on a torus at 100k
    # faces, 99 % of the occluding pairs lie wholly in front); only the others get pieces
    clash = clashing_owners(i, j, ui, uj, T)
    i, j, ti, tk = _drop_covered(polys, dmin, eps, tiles, ti, tk, behind, i, j)
    if tiles is not None:
        ti, tk = _behind_tiles_only(polys, tri, dmin, eps, tiles, ti, tk, i, behind, T)
    tile_cut = [_tile_pieces(tri, planes, tiles, ti[s:s + CHUNK], tk[s:s + CHUNK], eps, rank, piece_eps)
                for s in range(0, len(ti), CHUNK)] if tiles is not None else []
    tiled = np.zeros(T, dtype=bool)  # owners of tile pieces
    for _, o, _ in tile_cut:
        tiled[o] = True
    clash |= tiled  # (the shortcuts know only triangles: owners of tile pieces go the general way)
    general = clash.copy()
    general[i[dmax[j] + eps >= dmin[i]]] = True
    simple = ~general[i]
    simple = _hidden_by_few(tri, lines, polys, area, i, j, simple, clash, area_eps)
    polys, simple = _coverage_difference(tri, polys, i, j, simple)
    i, j = i[~simple], j[~simple]
    V, n, own, a = _convex_pieces(tri, planes, lines, i, j, eps, rank, piece_eps)
    geoms = np.concatenate([np.zeros(0, dtype=object)] + [p for p, _, _ in tile_cut])
    tile_own = np.concatenate([np.zeros(0, dtype=np.int64)] + [o for _, o, _ in tile_cut])
    tile_area = np.concatenate([np.zeros(0)] + [x for _, _, x in tile_cut])
    owner = np.concatenate([own, tile_own])
    if len(owner) == 0:
        return polys
    gone = hidden_by_area(area, owner, np.concatenate([a, tile_area]), clash, area_eps)
    polys[gone] = shapely.Polygon()
    rest = ~is_in(owner, gone)
    first, second = rest[:len(own)], rest[len(own):]
    V, n, own, a = V[first], n[first], own[first], a[first]
    geoms, tile_own, tile_area = geoms[second], tile_own[second], tile_area[second]
    done = _in_cells(tri, polys, join_rings(padded_rings(V, n, a), shapely_rings(geoms)),
                     np.concatenate([own, tile_own]), area_eps)
    # the rest by the overlays: the triangles' pieces as their convex hulls (rounding in the
    # clips can fold a near-degenerate piece into a bow-tie, and one invalid polygon derails
    # a GEOS overlay, a face lost whole to a 1e-6 px sliver: the hulls are the same pieces,
    # valid)
    first, second = ~is_in(own, done), ~is_in(tile_own, done)
    hull = shapely.convex_hull(polygons_from_padded(V[first], n[first]))
    ok = shapely.get_type_id(hull) == 3
    pieces = np.concatenate([hull[ok], geoms[second]])
    return _subtract_pieces(polys, pieces, np.concatenate([own[first][ok], tile_own[second]]))


def _drop_covered(polys: Geoms, dmin: Floats, eps: float, tiles: Tiles | None, ti: Ints, tk: Ints, behind: Pairs,
                  i: Ints, j: Ints) -> tuple[Ints, Ints, Ints, Ints]:
    """resolve's first phase: the triangles flat panels hide whole (_covered) emptied in
    `polys`, and their ordered pairs (i, j) and tile pairs (ti, tk) dropped. Returns
    (i, j, ti, tk)."""
    gone = _covered(polys, dmin, eps, tiles, ti, tk, behind)
    if len(gone):
        polys[gone] = shapely.Polygon()
        out = np.zeros(len(polys), dtype=bool)
        out[gone] = True
        ti, tk = ti[~out[ti]], tk[~out[ti]]
        i, j = i[~out[i]], j[~out[i]]
    return i, j, ti, tk


def _behind_tiles_only(polys: Geoms, tri: Floats, dmin: Floats, eps: float, tiles: Tiles, ti: Ints, tk: Ints,
                       i: Ints, behind: Pairs, T: int) -> tuple[Ints, Ints]:
    """Triangles that only tiles hide (no triangle among their occluders), every one of those
    tiles wholly in front of the triangle (the tile's greatest depth, slack included, nearer
    than the triangle's least by more than eps): what such a tile hides is exactly triangle ∩
    tile (the depth clip of _tile_pieces would keep it whole), so the visible part is the
    triangle less the union of its tiles (a coverage where they are one panel's), with no
    pieces: a union and a difference instead of an intersection per tile as well. Where
    those tiles are all one panel's, and no part of that panel over the triangle lies behind
    it, what shows is the triangle less the panel, and inside the panel's outer ring that is
    what lies in its holes: convex holes are clipped in numpy, with no overlay
    (panels.seen_through_holes). Done in `polys`; returns the tile pairs left for the general
    way."""
    front = tiles.dmax[tk] + eps < dmin[ti]
    mine = np.ones(T, dtype=bool)
    mine[i] = False  # (triangles with a triangle occluder go the general way)
    ok = np.ones(T, dtype=bool)
    ok[ti[~front]] = False
    take = mine[ti] & ok[ti]
    if not take.any():
        return ti, tk
    # those behind one panel alone, all of it over them in front, may be seen through its holes
    lone = _one_panel_in_front(tiles, ti[take], tk[take], behind, T)
    done, seen = seen_through_holes(tiles, tri, polys, np.nonzero(lone >= 0)[0], lone[lone >= 0])
    polys[done] = seen
    left = np.ones(T, dtype=bool)
    left[done] = False
    take &= left[ti]
    if take.any() and not _less_cover(polys, tiles.geometry[tk[take]], ti[take]):  # the general way
        return ti[left[ti]], tk[left[ti]]
    return ti[~take & left[ti]], tk[~take & left[ti]]


def _one_panel_in_front(tiles: Tiles, ti: Ints, tk: Ints, behind: Pairs, T: int) -> Ints:
    """Per render triangle, the panel whose tiles are all that hide it (the pairs (ti, tk),
    every tile in front), where they are one panel's and no tile of that panel was dropped as
    lying behind the triangle: then the panel hides exactly the triangle less what lies outside
    it. -1 elsewhere."""
    p = tiles.tile_panel[tk]
    lo = np.full(T, np.iinfo(np.int64).max)
    hi = np.full(T, -1)
    np.minimum.at(lo, ti, p)
    np.maximum.at(hi, ti, p)
    one = np.where(lo == hi, hi, -1)
    bt, bp = behind
    one[bt[one[bt] == bp]] = -1
    return one


def _less_cover(polys: Geoms, cover: Geoms, owner: Ints) -> bool:
    """Each owner's polygon in `polys` less the union of its `cover` geometries (a coverage
    union, unioned in full where that is not valid), snap-rounded; False, with `polys`
    untouched, where GEOS fails on near-degenerate input."""
    try:
        owned, union = grouped_union(cover, owner, coverage=True, repair="union")
        out = threads.rows(shapely.difference, polys[owned], union, grid_size=GRID)
    except shapely.errors.GEOSException:
        return False
    polys[owned] = out
    return True


def _hidden_by_few(tri: Floats, lines: Floats, polys: Geoms, area: Floats, i: Ints, j: Ints, simple: Bools,
                   clash: Bools, area_eps: float) -> Bools:
    """Shortcut (2) first where it is cheap: the `simple` pairs (occluders wholly in front, none
    overlapping another) of triangles with at most FEW occluders. Most of these triangles are
    hidden whole, and the areas of their pieces say so with no overlay; they are emptied in
    `polys`. Returns `simple` without the pairs of the triangles found hidden."""
    T = len(tri)
    few = np.nonzero(simple & (np.bincount(i, minlength=T)[i] <= FEW))[0]
    if len(few):
        fi, fj = i[few], j[few]
        # (these occluders are wholly in front: the depth clip would keep every piece whole)
        a = np.concatenate([np.abs(polygon_area(*overlap_pieces(tri, lines, fi[s:s + CHUNK], fj[s:s + CHUNK])))
                            for s in range(0, len(fi), CHUNK)])
        gone = hidden_by_area(area, fi, a, clash, area_eps)
        polys[gone] = shapely.Polygon()
        hidden = np.zeros(T, dtype=bool)
        hidden[gone] = True
        simple &= ~hidden[i]
    return simple


def _coverage_difference(tri: Floats, polys: Geoms, i: Ints, j: Ints, simple: Bools) -> tuple[Geoms, Bools]:
    """Shortcut (1): for the `simple` pairs, each owner less the coverage union of its
    occluders. Returns (polys, simple); where GEOS fails on near-degenerate input the polygons
    start again from the triangles and every pair goes the sure, general way (simple all
    False)."""
    if simple.any() and not _less_cover(polys, polys[j[simple]], i[simple]):  # all by the sure path
        polys = triangle_polygons(tri)
        simple[:] = False
    return polys, simple


def _convex_pieces(tri: Floats, planes: Floats, lines: Floats, i: Ints, j: Ints, eps: float, rank: Ints,
                   piece_eps: float) -> tuple[Floats, Ints, Ints, Floats]:
    """The convex pieces the ordered pairs (i, j) hide, CHUNK pairs at a time, larger than
    piece_eps: (V, n, owner, area), the pieces as padded polygons (M, 7, 2) with counts."""
    out: list[tuple[Floats, Ints, Ints, Floats]] = [(np.zeros((0, 7, 2)), np.zeros(0, dtype=np.int64),
                                                    np.zeros(0, dtype=np.int64), np.zeros(0))]
    for s in range(0, len(i), CHUNK):
        ii, jj = i[s:s + CHUNK], j[s:s + CHUNK]
        V, n = hidden_pieces(tri, planes, lines, ii, jj, eps, rank)
        a = np.abs(polygon_area(V, n))
        keep = (n >= 3) & (a > piece_eps)
        out.append((V[keep], n[keep], ii[keep], a[keep]))
    V, n, owner, area = (np.concatenate(x) for x in zip(*out))
    return V, n, owner, area


def _in_cells(tri: Floats, polys: Geoms, rings: Rings, owner: Ints, area_eps: float) -> Ints:
    """The triangles their pieces hide whole, and those shown in convex cells, found by taking
    the pieces away from the triangle in cells (remainder.py), with no overlay: a triangle
    shown in one cell is that cell, one shown in several their coverage union (both by
    cell_union).
    Done in `polys` (snapped to GRID, as the overlays' output is); returns the triangles
    done."""
    cand, inv = np.unique(owner, return_inverse=True)
    whole = shapely.get_num_coordinates(polys[cand]) == 4  # (still the triangle itself)
    hidden, shown, V, n = remainder(tri, cand, rings, inv.reshape(-1), area_eps)
    gone = cand[hidden & whole]
    polys[gone] = shapely.Polygon()
    ok = whole[shown]
    joined, geoms = cell_union(V[ok], n[ok], shown[ok])
    polys[cand[joined]] = geoms
    out: Ints = distinct(np.concatenate([gone, cand[joined]]))
    return out


def _subtract_pieces(polys: Geoms, pieces: Geoms, owner: Ints) -> Geoms:
    """The last phase: each occluded triangle less the union of its pieces. The union of a
    face's convex pieces needs no fixed grid (OverlayNG's own snapping copes); the difference
    that makes the fragment is snap-rounded. Returns `polys`."""
    if len(pieces):
        try:
            occluded, occluder = grouped_union(pieces, owner, grid_size=None)
            polys[occluded] = threads.rows(shapely.difference, polys[occluded], occluder, grid_size=GRID)
        except shapely.errors.GEOSException:
            occluded, polys[occluded] = _careful_difference(polys, pieces, owner)
    return polys


def _covered(polys: Geoms, dmin: Floats, eps: float, tiles: Tiles | None, ti: Ints, tk: Ints,
             behind: Pairs) -> Ints:
    """The triangles with tile pairs that flat panels hide whole (cover.py): they need no
    pieces. Returns their indices."""
    if tiles is None or len(ti) == 0:
        return np.zeros(0, dtype=np.int64)
    t, g, alone, together = panel_candidates(tiles, dmin, eps, ti, tk, behind)
    return hidden_under(t, g, alone, together, tiles.outline, polys)


def _sheet_pays(dmin: Floats, dmax: Floats, eps: float, ui: Ints, uj: Ints,
                occluder: Bools | None) -> tuple[Bools, Bools] | None:
    """Where a fine, smooth mesh hides much of itself (an open scan's far side behind its near
    side): from CULL_MIN triangles, where CULL_WORTH of them have an occluder wholly in front
    (beyond 2 eps), (those triangles, the occluders) for the z-pyramid's sheets (cull.py): only
    they can be proved hidden, and only those occluders can cover. Else None."""
    T = len(dmin)
    if T < CULL_MIN:
        return None
    a = dmax[uj] + 2 * eps < dmin[ui]
    b = dmax[ui] + 2 * eps < dmin[uj]
    if occluder is not None:
        a &= occluder[uj]
        b &= occluder[ui]
    behind = np.zeros(T, dtype=bool)
    behind[ui[a]] = True
    behind[uj[b]] = True
    if behind.mean() < CULL_WORTH:
        return None
    front = np.zeros(T, dtype=bool)
    front[uj[a]] = True
    front[ui[b]] = True
    return behind, front


def _cull_pays(tri: Floats, dmin: Floats, dmax: Floats, eps: float, ui: Ints, uj: Ints, occluder: Bools | None,
               ti: Ints, tk: Ints, tiles: Tiles | None) -> bool:
    """Whether to run the z-pyramid (cull.py says why what it drops is safe to drop): from
    CULL_MIN triangles, where a quarter of them lie wholly behind an occluder (a triangle or
    a tile) whose box holds theirs. A triangle that reaches out of every such box is seldom
    hidden whole, and the pyramid's fixed cost is a pass over every cell of the page."""
    if len(tri) < CULL_MIN:
        return False
    lo, hi = rows_min(tri), rows_max(tri)

    def behind(a: Ints, b_dmax: Floats, b_lo: Floats, b_hi: Floats) -> Bools:
        """Per pair: triangle `a` lies wholly behind an occluder of greatest depth
        `b_dmax` (beyond 2 eps) whose box [b_lo, b_hi] holds a's box."""
        held: Bools = ((b_dmax + 2 * eps < dmin[a]) & (b_lo[:, 0] <= lo[a, 0]) & (b_lo[:, 1] <= lo[a, 1])
                                 & (b_hi[:, 0] >= hi[a, 0]) & (b_hi[:, 1] >= hi[a, 1]))
        return held

    front = np.zeros(len(tri), dtype=bool)
    front[ui[behind(ui, dmax[uj], lo[uj], hi[uj])]] = True
    back = behind(uj, dmax[ui], lo[ui], hi[ui])
    front[uj[back if occluder is None else back & occluder[ui]]] = True
    if tiles is not None:
        b = shapely.bounds(tiles.geometry[tk])
        front[ti[behind(ti, tiles.dmax[tk], b[:, :2], b[:, 2:])]] = True
    return bool(front.mean() >= CULL_WORTH)


def _drop_culled(kept: Bools, idx: Ints, tri: Floats, depth: Floats, rank: Ints, area: Floats, planes: Floats,
                 lines: Floats, polys: Geoms, dmin: Floats, dmax: Floats, occluder: Bools | None, ui: Ints,
                 uj: Ints, ti: Ints, tk: Ints, tiles: Tiles | None, behind: Pairs) -> Culled:
    """Everything indexed by render triangle, with the culled ones gone and the pairs renumbered
    (the tiles stay whole: a panel's culled triangles are hidden surface, right as occluders)."""
    new = np.cumsum(kept) - 1
    both = kept[ui] & kept[uj]
    ui, uj = new[ui[both]], new[uj[both]]
    own = kept[ti]
    ti, tk = new[ti[own]], tk[own]
    own = kept[behind[0]]
    behind = (new[behind[0][own]], behind[1][own])
    if tiles is not None:
        tiles = dataclasses.replace(tiles, member=tiles.member[kept], panel=tiles.panel[kept])
        occluder = None if occluder is None else occluder[kept]  # (given with the tiles)
    idx, rank = idx[kept], rank[kept]
    tri, depth, area, planes, lines = tri[kept], depth[kept], area[kept], planes[kept], lines[kept]
    polys, dmin, dmax = polys[kept], dmin[kept], dmax[kept]
    return idx, tri, depth, rank, area, planes, lines, polys, dmin, dmax, occluder, ui, uj, ti, tk, tiles, behind


def _tile_pieces(tri: Floats, planes: Floats, tiles: Tiles, i: Ints, k: Ints, eps: float, rank: Ints,
                 piece_eps: float) -> tuple[Geoms, Ints, Floats]:
    """Pieces tri_i ∩ tile_k ∩ {the tile in front}: the triangle clipped by the depth
    half-plane in numpy (the tile's panel is one plane), then cut by the tile: by its edges
    in numpy where the tile is convex, else in GEOS. Returns (pieces, owner, area)."""
    V, n = tri[i], np.full(len(i), 3)
    D = planes[i] - tiles.plane[k]
    tol = eps + tiles.slack[k]
    e = np.where(rank[i] < tiles.rank[k], tol, -tol)
    f = V[..., 0] * D[:, None, 0] + V[..., 1] * D[:, None, 1] + (D[:, 2] - e)[:, None]
    V, n = clip_halfspace(V, n, f)
    ok = (n >= 3) & (np.abs(polygon_area(V, n)) > piece_eps)
    if not ok.any():
        return np.empty(0, dtype=object), np.zeros(0, dtype=np.int64), np.zeros(0)
    V, n, i, k = V[ok], n[ok], i[ok], k[ok]
    # by a convex tile, in numpy: clipped by its edges (most tiles of a CAD face are convex);
    # by the others, in GEOS
    used, slot = np.unique(k, return_inverse=True)
    RV, rn, convex = convex_tiles(tiles.geometry[used])
    cv = convex[slot]
    W, c = clip_by_rings(V[cv], n[cv], RV, rn, slot[cv])
    keep = c >= 3
    mine = shapely.convex_hull(polygons_from_padded(W[keep], c[keep]))  # (valid, as the GEOS pieces)
    half = shapely.convex_hull(polygons_from_padded(V[~cv], n[~cv]))
    parts, src = polygon_parts(threads.rows(shapely.intersection, half, tiles.geometry[k[~cv]]))
    poly = shapely.get_type_id(parts) == 3
    # in the pairs' order, as if all were cut alike
    parts = np.concatenate([mine, parts[poly]])
    src = np.concatenate([np.nonzero(cv)[0][keep], np.nonzero(~cv)[0][src[poly]]])
    order = np.argsort(src, kind="stable")
    parts, src = parts[order], src[order]
    a = shapely.area(parts)
    big = a > piece_eps
    return parts[big], i[src[big]], a[big]


def clashing_owners(i: Ints, j: Ints, ui: Ints, uj: Ints, T: int) -> Bools:
    """Per render triangle: True where two of the triangles that may hide part of it (the
    ordered pairs (i, j): j may hide i) overlap each other on the page, by the overlapping
    pairs (ui, uj). Where no two occluders of a triangle overlap, the parts of it they hide
    are interior-disjoint, and the occluders themselves form a coverage.

    First in CLASH_ROUNDS rounds: round r probes, for every (owner, occluder) pair whose owner
    has no clash yet, the occluder's r-th overlapping fellow occluder. Where occluders crowd
    (the wrinkles along a fine open scan's silhouette, where tens of slivers overlap one
    another and each hides the others' owners) a round or two find a clash for nearly every
    owner, where probing every fellow of every occluder for every owner grows with the cube
    of the crowd. Then, for the owners left, every pair of overlapping occluders is expanded
    from the one with fewer of those owners (on CAD parts a large face overlaps hundreds of
    slivers and hides few of their owners)."""
    clash = np.zeros(T, dtype=bool)
    occ = np.zeros(T, dtype=bool)
    occ[j] = True
    both = occ[ui] & occ[uj]
    if not both.any():  # (no two occluders overlap at all)
        return clash
    a, b = ui[both], uj[both]
    keys = np.sort(i.astype(np.int64) * T + j)  # the ordered pairs are distinct

    def probe(owner: Ints, other: Ints) -> None:
        """Mark the owners for which `other` is an occluder as well."""
        key = owner.astype(np.int64) * T + other
        pos = np.minimum(np.searchsorted(keys, key), len(keys) - 1)
        clash[owner[keys[pos] == key]] = True

    ends = np.concatenate([a, b])
    order = np.argsort(ends, kind="stable")
    fellow = np.concatenate([b, a])[order]  # each occluder's overlapping fellows, in one run per occluder
    deg = np.bincount(ends, minlength=T)
    first = np.cumsum(deg) - deg
    live = deg[j] > 0
    owner, occl = i[live], j[live]
    for r in range(CLASH_ROUNDS):
        if len(owner) == 0:
            break
        probe(owner, fellow[first[occl] + r])
        keep = ~clash[owner] & (deg[occl] > r + 1)
        owner, occl = owner[keep], occl[keep]
    if len(owner) == 0:
        return clash
    # the owners left: each pair of their occluders that overlap, from the side with fewer owners
    owned = np.bincount(occl, minlength=T)
    held = (owned[a] > 0) & (owned[b] > 0)
    a, b = a[held], b[held]
    swap = owned[a] > owned[b]
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    order = np.argsort(occl, kind="stable")
    js, owners = occl[order], owner[order]
    lo = np.searchsorted(js, a, "left")
    count = np.searchsorted(js, a, "right") - lo
    for s, e, at in expanded_ranges(lo, count, EXPAND):
        probe(owners[at], np.repeat(b[s:e], count[s:e]))
    return clash


def hidden_by_area(area: Floats, owner: Ints, piece_area: Floats, clash: Bools, area_eps: float) -> Ints:
    """Triangles shown hidden without an overlay: no two of their occluders overlap (so the
    pieces are interior-disjoint and their union's area is the sum of theirs) and the pieces
    leave less than `area_eps` uncovered (a remainder that small is dropped as too small to
    show anyway). Returns the triangle indices."""
    groups, inv = np.unique(owner, return_inverse=True)
    covered = np.bincount(inv, weights=piece_area, minlength=len(groups))
    return groups[(area[groups] - covered <= area_eps) & ~clash[groups]]


def _careful_difference(polys: Geoms, pieces: Geoms, owner: Ints) -> tuple[Ints, Geoms]:
    """The slow, sure path when an overlay fails on near-degenerate input: face by face,
    pieces made valid, snap-rounded throughout."""
    occluded = distinct(owner)
    out = np.empty(len(occluded), dtype=object)
    for k, t in enumerate(occluded):  # only reached after a GEOS failure
        mine = shapely.make_valid(pieces[owner == t])
        try:
            u = shapely.union_all(mine, grid_size=GRID)
            out[k] = shapely.difference(polys[t], u, grid_size=GRID)
        except shapely.errors.GEOSException:
            out[k] = polys[t]
            for p in mine:
                try:
                    out[k] = shapely.difference(out[k], p, grid_size=GRID)
                except shapely.errors.GEOSException:
                    continue
    return occluded, out


def on_page(tri: Floats, width: float, height: float) -> Bools:
    """Render triangles that reach the page at all (the rest can hide nothing on it)."""
    lo, hi = rows_min(tri), rows_max(tri)
    reach: Bools = (hi[:, 0] >= 0) & (lo[:, 0] <= width) & (hi[:, 1] >= 0) & (lo[:, 1] <= height)
    return reach


def compute_fragments(projected: Projected, area_eps: float, piece_eps: float | None = None) -> Fragments:
    """Visible fragments, each clipped to exactly what shows. Triangles off the page or
    smaller than `area_eps` never get this far."""
    keep = np.nonzero(on_page(projected.tri, projected.width, projected.height))[0]
    tri, depth = projected.tri[keep], projected.depth[keep]
    polys, t, dep, (pi, pj), lay, alone = _visible(tri, depth, area_eps, projected.tri_face[keep], piece_eps,
                                                   (projected.width, projected.height))
    untied = np.zeros(len(projected.tri), dtype=bool)
    untied[keep[alone]] = True
    layering = None
    if lay is not None:  # the layers, by render triangle of the projection
        idx, resolved = lay
        layer = np.full(len(projected.tri), -1, dtype=np.int64)
        layer[keep[idx]] = resolved.layer
        buried = np.zeros(len(projected.tri), dtype=bool)
        buried[keep[idx]] = resolved.buried
        layering = dataclasses.replace(resolved, layer=layer, buried=buried)
    return Fragments(geometry=polys, ordinal=projected.tri_face[keep[t]], depth=dep, pairs=(keep[pi], keep[pj]),
                     layering=layering, untied=untied)
