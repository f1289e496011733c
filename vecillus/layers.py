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
Across layers the unions are merged by halving: block b of step k holds layers b 2^k ..
(b + 1) 2^k - 1, and its union is the union of two blocks of step k - 1, so every union is
built once per step; a triangle takes away the union of each block in front of its own
block, one per step (at most log2(layers) differences). Deep in a stack most faces lie
wholly inside one of those blocks, which a prepared containment test tells at a fraction of
a difference's cost, so those faces meet no difference at all; the others take the blocks
away the smallest first (seen at a slant, the nearest layers hide most of a face, and
what is left of it then meets only a corner of the larger blocks).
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

from typing import TYPE_CHECKING
from dataclasses import dataclass

import numpy as np
import shapely

from vecillus.cull import components
from vecillus.geom import grouped_union, only_polygons, rows_max, rows_min, triangle_polygons
from vecillus.tolerances import CLIP_SLACK_PX, GRID

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints

MAX_LAYER = 32  # triangles at most in one layer (all its pairs are tried)
MAX_PAIRS = 4_000_000  # occlusion layers: overlapping pairs at most
MAX_ROUNDS = 20_000  # occlusion layers: steps of the longest chain of groups, at most


@dataclass(frozen=True)
class Layering:
    """A scene's depth layers: `layer` per render triangle (-1: not in any, as the culled or
    too small), and per halving step the union of each block's triangles (block b of a step
    holds layers b * 2^step .. (b + 1) * 2^step - 1), so that whatever lies in a layer can take
    away everything in front of it in log2(layers) differences (lines.py does so for edges);
    `buried`, the render triangles that lie whole inside one block in front of their layer
    (their edges too: lines.py need not cut those against the blocks)."""
    layer: np.ndarray
    steps: list[Geoms]
    buried: np.ndarray

    def in_front(self, layer: Ints) -> list[Ints]:
        """Per step, the index of the block in front of `layer`'s block to take away (-1: none)."""
        out = []
        for k in range(len(self.steps)):
            b = layer >> k
            out.append(np.where((layer >= 0) & (b % 2 == 1), b - 1, -1))
        return out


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
    key = np.unique(gf[apart] * G + gb[apart])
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
        t = np.unique(out)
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
    # front to back by halving: blocks of 2^k layers at step k; block 2m is in front of 2m + 1
    ids, cover = grouped_union(whole, layer, grid_size=None)
    n = len(ids)  # (the layers are 0 .. n-1)
    steps = []  # the unions of every step's blocks (also for the lines: Layering)
    while n > 1:
        steps.append(cover)
        m = (n + 1) // 2
        first = np.arange(m) * 2
        pair = first + 1 < n
        joined = cover[first].copy()
        joined[pair] = shapely.union(cover[first[pair]], cover[first[pair] + 1])
        cover, n = joined, m
    # a triangle wholly inside one of its blocks in front is hidden (deep in a stack, most
    # are): a prepared containment test per block tells it at a fraction of a difference's
    # cost, the largest block first (it holds the most, and a face found hidden meets no
    # smaller block); the others take their blocks away, the smallest first
    cut = np.zeros(len(polys), dtype=bool)  # the triangles some block in front was taken from
    # a triangle found inside a block is buried if it is whole there (it has no pair inside its
    # layer), or if the whole of it lies inside the block as well
    paired = np.zeros(len(polys), dtype=bool)
    paired[ui] = paired[uj] = True
    buried = np.zeros(len(polys), dtype=bool)
    fronts = []
    for k in range(len(steps) - 1, -1, -1):
        blk = layer >> k  # each triangle's block at step k
        t = np.nonzero((blk % 2 == 1) & ~shapely.is_empty(polys))[0]
        front = steps[k][blk[t] - 1]
        hit = shapely.intersects(shapely.envelope(polys[t]), shapely.envelope(front))
        t, front = t[hit], front[hit]
        shapely.prepare(front)
        gone = shapely.contains(front, polys[t])
        polys[t[gone]] = shapely.Polygon()
        g, gf = t[gone], front[gone]
        pg = paired[g]
        buried[g[~pg]] = True
        buried[g[pg]] = shapely.contains(gf[pg], whole[g[pg]])
        fronts.append((t[~gone], front[~gone]))
    for t, front in reversed(fronts):
        live = ~shapely.is_empty(polys[t])
        t, front = t[live], front[live]
        if len(t):
            polys[t] = only_polygons(_take_away(polys[t], front))
            cut[t] = True
    # snapped once, at the end: a face cut by log2(layers) snapped overlays would have its
    # edges along the faces in front rounded as often, and each rounding leaves slivers
    # under the front faces' own edges
    polys[cut] = only_polygons(shapely.set_precision(polys[cut], GRID))
    if got is None:
        return polys, all_i, all_j, None
    return polys, ui, uj, Layering(layer=layer, steps=steps, buried=buried)


def _take_away(geoms: Geoms, cover: Geoms) -> Geoms:
    """geoms - cover, row by row, in floating point (the halving's overlays; the result is
    snapped once, after the last), or snapped to GRID where floating point fails on
    near-degenerate input (GEOS's robust path)."""
    try:
        out: Geoms = shapely.difference(geoms, cover)
    except shapely.errors.GEOSException:
        out = shapely.difference(geoms, cover, grid_size=GRID)
    return out
