"""Depth layers: a deep scene that can be cut into layers lying wholly one behind another.

Stacked parts seen along the stack (plates, sheets, open triangles over one spot) overlap
every one of their neighbours on the page, so pair by pair the exact stage meets n^2 / 2 pairs,
and each face's occluders union into the whole outline of the stack above it. But such a scene
has a depth order: sorted by their nearest depth, the triangles fall into *layers*, cut wherever
everything so far lies deeper than nothing that follows, by more than 2 eps. A triangle of a
later layer is then hidden wherever any triangle of an earlier layer covers it, whatever the
tie rule (it is behind by more than eps everywhere), so

    visible(t) = visible within its own layer(t) - union of the earlier layers' triangles.

Within a layer (the faces of one plate, say) the exact stage runs on that layer's pairs only.
Across layers the unions are built front to back, in chunks of layers (FIRST_CHUNK, then
each twice the one before, up to CHUNK_LAYERS). Before a chunk is resolved, its triangles
meet the union of all the chunks in front, one prepared containment test each: deep in a
stack most lie inside it. Those are hidden, and, lying inside
what every layer behind them takes away anyway, they are left out of every union from then
on, so a deep stack pays a union only for the few faces that show. Within the chunk the
unions are merged by halving: block b of step k holds the chunk's layers b 2^k ..
(b + 1) 2^k - 1, and its union is the union of two blocks of step k - 1; a layer's covers are
the union of the chunks in front and, per step, the block in front of its own (at most
1 + log2(CHUNK_LAYERS) of them, Layering.fronts). A triangle inside one of them is hidden;
the others take the union of the chunks in front away first, clipped to a box just beyond
the triangle (that union is large, and what a difference costs follows the edges it meets),
then the blocks the smallest first, skipping the blocks that miss what is left (a prepared
intersection test): what the chunks in front leave of a face deep in a stack is the thin part
that shows, and most blocks do not reach it. A face alone in its layer (no pair in it) is
untied (visibility.Fragments.untied), and its edges' visible pieces are read from its
fragments (lines._along_fragments). The lines of the other faces take the same covers away,
unless the unions of the chunks in front (a new polygon per chunk) would hold too many edges,
as on a wide, deep scene, where they take the chunks' own unions merged by halving instead.
The answer is the exact stage's answer; only the order of the work changes.

Seen at a slant, a stack has no such cut: each plate's depth range overlaps its neighbours'.
It still has a depth order, pair by pair: where two triangles overlap on the page, one lies in
front of the other over the whole overlap (two convex faces that do not cross). The
*occlusion layers* follow that order: every overlapping pair is classed by its depth
difference over the convex overlap (tri_i clipped by tri_j's edges; the difference is affine,
so its least and greatest values are at the overlap's corners): j in front by more than 2 eps
everywhere, i in front so, or neither (the two cross, tie, or are too near to tell), and
those last are joined into one group. The groups, ordered so that each comes after every
group in front of it (Kahn's algorithm, a round per step of the longest chain), are the
layers: where a triangle of an earlier layer overlaps one of a later layer, it is in front of
it there, which is all the halving needs. Inside a group the exact stage runs on the group's
pairs. Two triangles apart by the separating-axis test (they overlap by less than
SEPARATION_PX) have no order; taking one from the other takes away less than the snapping
grid holds.

A scene with neither order (a group or a depth-range layer larger than MAX_LAYER, groups in a
cycle of overlaps, more than MAX_PAIRS overlapping pairs, or more than MAX_ROUNDS steps) is
left to the general path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from vecillus.cull import components
from vecillus.geom import distinct, grouped_union, only_polygons, rows_max, rows_min, triangle_polygons
from vecillus import threads
from vecillus.records import frozen
from vecillus.tolerances import CLIP_SLACK_PX, GRID

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints

MAX_LAYER = 32  # triangles at most in one layer (all its pairs are tried)
MAX_PAIRS = 4_000_000  # occlusion layers: overlapping pairs at most
MAX_ROUNDS = 20_000  # occlusion layers: steps of the longest chain of groups, at most
CHUNK_LAYERS = 64  # layers resolved together, at most; the chunks in front are one cover
FIRST_CHUNK = 8  # layers in the first chunk (each next one twice as many, up to CHUNK_LAYERS)
CLIP_PAD_PX = 1.0  # a cover clipped this far beyond what it is taken from
# the lines take the chunks in front away by halving (chunk_halving) where the unions of the
# chunks in front would hold more edges than this many per face, and this many more
LINE_EDGES_PER_FACE, LINE_EDGES_MIN = 20, 20_000


@frozen
class Layering:
    """A scene's depth layers: `layer` per render triangle (-1: not in any, as the culled or
    too small); `covers`, polygons each the union of some layers' triangles, and `fronts`, per
    layer the indices of the covers (-1 pads) that together hold every layer in front of it,
    so that whatever lies in a layer can take away everything in front of it in a few
    differences (lines.py does so for edges); `buried`, the render triangles that lie whole
    inside one of their layer's covers (their edges too: lines.py need not cut those)."""
    layer: np.ndarray
    covers: np.ndarray
    fronts: np.ndarray
    buried: np.ndarray


def layers_of(dmin: Floats, dmax: Floats, eps: float) -> tuple[Ints, Ints, Ints] | None:
    """Layer index per triangle (front to back), or None if there are fewer than two layers or
    one holds more than MAX_LAYER triangles."""
    T = len(dmin)
    order = np.lexsort((np.arange(T), dmin))
    run = np.maximum.accumulate(dmax[order])
    cut = np.concatenate([[True], run[:-1] + 2.0 * eps < dmin[order][1:]])
    pos_layer = np.cumsum(cut) - 1
    n = int(pos_layer[-1]) + 1
    if n < 2 or np.bincount(pos_layer).max() > MAX_LAYER:
        return None
    layer = np.empty(T, dtype=np.int64)
    layer[order] = pos_layer
    return layer, order, pos_layer


def occlusion_layers(tri: Floats, planes: Floats, lines: Floats,
                     eps: float) -> tuple[Ints, Ints, Ints, Ints, Ints] | None:
    """Layer per triangle in the occlusion order (module docstring), the overlapping pairs
    (ui, uj) inside layers, and all the overlapping pairs; None where the scene has no such
    order."""
    from vecillus.visibility import CHUNK, TooManyPairs, overlapping_pairs  # (visibility imports this module)

    T = len(tri)
    try:
        ui, uj = overlapping_pairs(tri, lines, limit=MAX_PAIRS)
    except TooManyPairs:
        return None
    j_front = np.zeros(len(ui), dtype=bool)
    i_front = np.zeros(len(ui), dtype=bool)
    for s in range(0, len(ui), CHUNK):
        j_front[s:s + CHUNK], i_front[s:s + CHUNK] = _in_front(tri, planes, lines, ui[s:s + CHUNK], uj[s:s + CHUNK], eps)
    join = ~(j_front | i_front)
    root = components(T, ui[join], uj[join])
    _, group = np.unique(root, return_inverse=True)
    group = group.reshape(-1)
    G = int(group.max()) + 1
    if np.bincount(group).max() > MAX_LAYER:
        return None
    # the groups in front of others: edges front -> back, each once
    front = np.concatenate([uj[j_front], ui[i_front]])
    back = np.concatenate([ui[j_front], uj[i_front]])
    gf, gb = group[front], group[back]
    apart = gf != gb
    key = distinct(gf[apart] * G + gb[apart])
    src, dst = key // G, key % G
    rank = _topological_rank(G, src, dst)
    if rank is None:
        return None
    inside = group[ui] == group[uj]
    return rank[group], ui[inside], uj[inside], ui, uj


def _in_front(tri: Floats, planes: Floats, lines: Floats, i: Ints, j: Ints, eps: float) -> tuple[Bools, Bools]:
    """Per overlapping pair: (j in front of i, i in front of j) by more than 2 eps over the whole
    overlap, from the depth difference (affine) at the corners of the convex overlap, with
    CLIP_SLACK_PX of margin per unit of its slope for the clipping's rounding. Both False where
    the two cross, tie, or the overlap clips to nothing."""
    from vecillus.visibility import overlap_pieces  # (visibility imports this module)

    V, n = overlap_pieces(tri, lines, i, j)
    D = planes[i] - planes[j]  # depth_i - depth_j, affine on the page
    d = V[..., 0] * D[:, None, 0] + V[..., 1] * D[:, None, 1] + D[:, None, 2]
    valid = np.arange(V.shape[1])[None, :] < n[:, None]
    with np.errstate(invalid="ignore"):
        lo = np.where(valid, d, np.inf).min(axis=1)
        hi = np.where(valid, d, -np.inf).max(axis=1)
        margin = 2.0 * eps + (np.abs(D[:, 0]) + np.abs(D[:, 1])) * CLIP_SLACK_PX
        j_front: Bools = (n >= 3) & (lo > margin)  # (NaN and inf compare False: such pairs join)
        i_front: Bools = (n >= 3) & (hi < -margin)
    return j_front, i_front


def _topological_rank(G: int, src: Ints, dst: Ints) -> Ints | None:
    """Each of G nodes' place in an order where every edge src -> dst (sorted by src) runs
    forward: Kahn's algorithm, all the nodes with no edge left into them at once, a round per
    step of the longest chain. None where a cycle leaves nodes unplaced or the rounds exceed
    MAX_ROUNDS."""
    indeg = np.bincount(dst, minlength=G)
    ptr = np.searchsorted(src, np.arange(G + 1))
    placed = []
    frontier = np.flatnonzero(indeg == 0)
    for _ in range(MAX_ROUNDS):
        if len(frontier) == 0:
            break
        placed.append(frontier)
        start, count = ptr[frontier], ptr[frontier + 1] - ptr[frontier]
        out = dst[np.repeat(start, count) + (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count))]
        np.subtract.at(indeg, out, 1)
        t = distinct(out)
        frontier = t[indeg[t] == 0]
    else:
        return None
    order = np.concatenate(placed) if placed else np.zeros(0, dtype=np.int64)
    if len(order) < G:  # (a cycle)
        return None
    rank = np.empty(G, dtype=np.int64)
    rank[order] = np.arange(G)
    return rank


def layered_visible(tri: Floats, planes: Floats, lines: Floats, area: Floats, rank: Ints, depth: Floats,
                    eps: float, area_eps: float, piece_eps: float
                    ) -> tuple[Geoms, Ints, Ints, Layering | None] | None:
    """Each triangle's visible polygon, the overlapping pairs and the Layering, or None
    where the scene has no layers (module docstring): depth-range layers where the scene can
    be cut so (the pairs within layers; the lines take the layers' covers away as the faces
    do), else occlusion layers (all the pairs, and no Layering: seen at a slant, a stack's
    edges meet few faces each, and the lines' own pass over them costs less than taking
    the covers of hundreds of plates away from every edge)."""
    from vecillus.visibility import _SeparatingAxes, resolve  # (visibility imports this module)

    dmin, dmax = rows_min(depth), rows_max(depth)
    got = layers_of(dmin, dmax, eps)
    if got is not None:
        layer, order, pos_layer = got
        T = len(tri)
        # every pair inside a layer (layers are consecutive in `order`), then the separating axes
        end = np.searchsorted(pos_layer, pos_layer, side="right")
        cnt = end - np.arange(T) - 1
        p = np.repeat(np.arange(T), cnt)
        q = p + 1 + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        a, b = order[p], order[q]
        ui, uj = np.minimum(a, b), np.maximum(a, b)
        if len(ui):
            keep = _SeparatingAxes(tri, lines).overlapping(ui, uj)
            ui, uj = ui[keep], uj[keep]
    else:
        occluded = occlusion_layers(tri, planes, lines, eps)
        if occluded is None:
            return None
        layer, ui, uj, all_i, all_j = occluded
    whole = triangle_polygons(tri)
    polys = only_polygons(resolve(tri, planes, lines, whole.copy(), area, rank, dmin, dmax, eps, ui, uj,
                                  area_eps=area_eps, piece_eps=piece_eps))
    paired = np.zeros(len(polys), dtype=bool)
    paired[ui] = paired[uj] = True
    covers, fronts, buried, starts, tops = front_to_back(whole, polys, layer, paired)
    # each triangle less every cover in front of its layer: the chunks in front first (clipped
    # near the triangle: they are large), then its chunk's own blocks, the smallest first; what
    # the chunks in front leave is the thin part that shows, and most blocks miss it (a
    # prepared test tells, at a fraction of a difference's cost)
    cut = np.zeros(len(polys), dtype=bool)  # the triangles some cover in front was taken from
    mine = fronts[np.maximum(layer, 0)]
    mine[layer < 0] = -1
    K = fronts.shape[1] - 1
    for k in [K, *range(K)]:
        t = np.flatnonzero((mine[:, k] >= 0) & ~shapely.is_empty(polys))
        cov = covers[mine[t, k]]
        shapely.prepare(cov)
        meets = shapely.intersects(cov, polys[t])
        t, cov = t[meets], cov[meets]
        if len(t) == 0:
            continue
        if k == K:
            cov = _near(cov, polys[t])
        polys[t] = only_polygons(_take_away(polys[t], cov))
        cut[t] = True
    # snapped once, at the end: a face cut by log2(layers) snapped overlays would have its
    # edges along the faces in front rounded as often, and each rounding leaves slivers
    # under the front faces' own edges
    polys[cut] = only_polygons(shapely.set_precision(polys[cut], GRID))
    if got is None:
        return polys, all_i, all_j, None
    ahead = distinct(fronts[:, -1][fronts[:, -1] >= 0])
    if int(shapely.get_num_coordinates(covers[ahead]).sum()) > LINE_EDGES_PER_FACE * len(tri) + LINE_EDGES_MIN:
        covers, fronts = chunk_halving(covers, fronts, starts, tops)
    return polys, ui, uj, Layering(layer=layer, covers=covers, fronts=fronts, buried=buried)


def _near(covers: Geoms, geoms: Geoms) -> Geoms:
    """Each cover clipped to a box CLIP_PAD_PX beyond its geometry's box: the same where the
    geometry is, so the same difference, at the cost of the cover's edges near it only (GEOS's
    rectangle clip is a pass over the edges, no overlay). Where the clip is not valid, the
    whole cover."""
    box = shapely.bounds(geoms)
    box[:, :2] -= CLIP_PAD_PX
    box[:, 2:] += CLIP_PAD_PX
    # (row by row: shapely's clip_by_rect takes one box per call)
    out = np.asarray([shapely.clip_by_rect(c, *b) for c, b in zip(covers, box.tolist())], dtype=object)
    bad = ~shapely.is_valid(out)  # (the clip is GEOS's fast one, and may leave a ring crossing itself)
    out[bad] = covers[bad]
    return out


def _take_away(geoms: Geoms, cover: Geoms) -> Geoms:
    """geoms - cover, row by row, in floating point (the covers' overlays; the result is
    snapped once, after the last), or snapped to GRID where floating point fails on
    near-degenerate input (GEOS's robust path)."""
    try:
        out: Geoms = threads.rows(shapely.difference, geoms, cover)
    except shapely.errors.GEOSException:
        out = threads.rows(shapely.difference, geoms, cover, grid_size=GRID)
    return out


def front_to_back(whole: Geoms, polys: Geoms, layer: Ints, paired: Bools
                  ) -> tuple[Geoms, Ints, Bools, Ints, list[Any]]:
    """The covers that take the layers in front away (module docstring), front to back in
    chunks (_chunk_starts): (covers, fronts, buried, the chunks' starts, each chunk's union or
    None; the last two for chunk_halving). fronts[l] lists the covers that together hold
    every layer in front of layer l (-1 pads): by halving, the blocks of l's own chunk in
    front of it, the smallest first, then the union of all the chunks in front.
    `polys` loses every triangle found inside one of its covers (it is hidden), and `buried`
    marks those of them whole inside it; a triangle buried by the chunks in front adds nothing
    to any later cover and is left out of them."""
    T = len(whole)
    n = int(layer.max()) + 1
    starts = _chunk_starts(n)
    K = int(np.ceil(np.log2(np.diff(starts).max())))  # halving steps inside a chunk
    order = np.argsort(layer, kind="stable")
    bounds = np.searchsorted(layer[order], starts)
    covers: list[Any] = []
    fronts = np.full((n, K + 1), -1, dtype=np.int64)
    buried = np.zeros(T, dtype=bool)
    ahead = None  # the union of the chunks so far
    tops: list[Any] = []  # each chunk's union (None: empty)
    for c, (c0, c1) in enumerate(zip(starts[:-1].tolist(), starts[1:].tolist())):
        size = c1 - c0
        ts = order[bounds[c]:bounds[c + 1]]
        if ahead is not None:
            fronts[c0:c1, K] = len(covers)
            covers.append(ahead)
            shapely.prepare(ahead)
            _inside(np.full(len(ts), ahead, dtype=object), ts, polys, whole, paired, buried)
            ts = ts[~buried[ts]]
        # the chunk's blocks by halving: block 2j of step k lies in front of block 2j + 1
        block = np.full(size, None, dtype=object)
        if len(ts):
            ids, cov = grouped_union(whole[ts], layer[ts] - c0, grid_size=None)
            block[ids] = cov
        rel = np.arange(size)
        for k in range(K):
            idx, block = _halving_step(block, covers)
            b = rel >> k
            odd = b % 2 == 1
            fronts[c0 + rel[odd], k] = idx[b[odd] - 1]
        tops.append(block[0])
        if block[0] is not None:
            ahead = block[0] if ahead is None else shapely.union(ahead, block[0])
    out = np.asarray(covers, dtype=object)
    # inside the chunks' own blocks in front: the largest first (it holds the most)
    lay = np.maximum(layer, 0)
    for k in range(K - 1, -1, -1):
        t = np.flatnonzero((layer >= 0) & (fronts[lay, k] >= 0) & ~shapely.is_empty(polys))
        if len(t):
            g = out[fronts[lay[t], k]]
            shapely.prepare(g)
            _inside(g, t, polys, whole, paired, buried)
    return out, fronts, buried, starts, tops


def chunk_halving(covers: Geoms, fronts: Ints, starts: Ints, tops: list[Any]) -> tuple[Geoms, Ints]:
    """(covers, fronts) as front_to_back gives them, with the union of the chunks in front of
    a layer (its last column) replaced by the chunks' own unions merged by halving, one column
    per step: more differences for an edge, but each cover is built once, where the union
    of the chunks in front is a new polygon for every chunk (and on a wide, deep scene, with
    its edges all over the page, the lines would meet every one of them)."""
    C = len(tops)
    J = max(1, int(np.ceil(np.log2(max(C, 2)))))
    every = list(covers)
    cols = np.full((fronts.shape[0], J), -1, dtype=np.int64)
    chunk = np.searchsorted(starts, np.arange(fronts.shape[0]), side="right") - 1  # each layer's
    block = np.empty(C, dtype=object)
    block[:] = tops
    for j in range(J):
        idx, block = _halving_step(block, every)
        b = chunk >> j
        odd = b % 2 == 1
        cols[odd, j] = idx[b[odd] - 1]
    return np.asarray(every, dtype=object), np.concatenate([fronts[:, :-1], cols], axis=1)


def _halving_step(block: Geoms, covers: list[Any]) -> tuple[Ints, Geoms]:
    """One step of halving over blocks in order (None where a block is empty): the blocks
    there are appended to `covers`; returns each block's index there (-1: empty) and the next
    step's blocks, block j the union of blocks 2j and 2j + 1."""
    have = ~shapely.is_missing(block)
    idx = np.full(len(block), -1, dtype=np.int64)
    idx[have] = len(covers) + np.arange(int(have.sum()))
    covers.extend(block[have])
    front, back = block[0::2], block[1::2]
    hf, hb = have[0::2][:len(back)], have[1::2]
    joined = front.copy()
    lone = np.flatnonzero(~hf & hb)
    joined[lone] = back[lone]
    both = np.flatnonzero(hf & hb)
    if len(both):
        joined[both] = shapely.union(front[both], back[both])
    return idx, joined


def _chunk_starts(n: int) -> Ints:
    """Where the chunks of n layers start (and n): FIRST_CHUNK layers, then each chunk twice
    the one before, up to CHUNK_LAYERS (the nearest layers are the ones that show: small
    chunks there keep their unions small, the sooner the union in front can take over)."""
    out, c0, size = [0], 0, FIRST_CHUNK
    while c0 < n:
        c0 = min(c0 + size, n)
        out.append(c0)
        size = min(2 * size, CHUNK_LAYERS)
    return np.asarray(out, dtype=np.int64)


def _inside(cover: Geoms, t: Ints, polys: Geoms, whole: Geoms, paired: Bools, buried: Bools) -> None:
    """Triangles t whose visible polygon lies inside its cover (prepared) are hidden: emptied
    in `polys`; buried where the whole triangle is inside (it is, where it has no pair in its
    layer: its polygon is the triangle)."""
    hit = shapely.intersects(shapely.envelope(polys[t]), shapely.envelope(cover))
    gone = np.zeros(len(t), dtype=bool)
    gone[hit] = shapely.contains(cover[hit], polys[t[hit]])
    g = t[gone]
    polys[g] = shapely.Polygon()
    pg = paired[g]
    buried[g[~pg]] = True
    buried[g[pg]] = shapely.contains(cover[gone][pg], whole[g[pg]])
