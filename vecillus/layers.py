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
Across layers the unions are merged front to back by halving: at each step a block of layers
takes away the union of the block in front of it, and the two unions join, so every triangle
meets log2(layers) differences and every union is built once per step. The answer is the
exact stage's answer; only the order of the work changes. A scene with no such order (faces
that cross in depth, a layer larger than MAX_LAYER) is left to the general path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
from dataclasses import dataclass

import numpy as np
import shapely

from vecillus.geom import grouped_union, rows_max, rows_min, triangle_polygons
from vecillus.tolerances import GRID

if TYPE_CHECKING:
    from vecillus.geom import Floats, Geoms, Ints

MAX_LAYER = 32  # triangles at most in one layer (all its pairs are tried)


@dataclass(frozen=True)
class Layering:
    """A scene's depth layers: `layer` per render triangle (-1: not in any, as the culled or
    too small), and per halving step the union of each block's triangles (block b of a step
    holds layers b * 2^step .. (b + 1) * 2^step - 1), so that whatever lies in a layer can take
    away everything in front of it in log2(layers) differences (lines.py does so for edges)."""
    layer: np.ndarray
    steps: list[Geoms]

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


def layered_visible(tri: Floats, planes: Floats, lines: Floats, area: Floats, rank: Ints, depth: Floats,
                    eps: float, area_eps: float, piece_eps: float) -> tuple[Geoms, Ints, Ints, Layering] | None:
    """Each triangle's visible polygon, the overlapping pairs (within layers) and the
    Layering, or None where the scene has no layers (module docstring)."""
    from vecillus.visibility import _SeparatingAxes, resolve  # (visibility imports this module)

    dmin, dmax = rows_min(depth), rows_max(depth)
    got = layers_of(dmin, dmax, eps)
    if got is None:
        return None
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
    whole = triangle_polygons(tri)
    polys = resolve(tri, planes, lines, whole.copy(), area, rank, dmin, dmax, eps, ui, uj,
                    area_eps=area_eps, piece_eps=piece_eps)
    # front to back by halving: blocks of w layers; block 2m is in front of block 2m + 1
    ids, cover = grouped_union(whole, layer, grid_size=None)
    n = len(ids)  # (the layers are 0 .. n-1)
    blk = layer.copy()  # each triangle's block at this step; block 2m lies in front of 2m + 1
    steps = []  # the unions of every step's blocks, for the lines (Layering)
    while n > 1:
        steps.append(cover)
        t = np.nonzero((blk % 2 == 1) & ~shapely.is_empty(polys))[0]
        if len(t):
            front = cover[blk[t] - 1]
            hit = shapely.intersects(shapely.envelope(polys[t]), shapely.envelope(front))
            t, front = t[hit], front[hit]
            polys[t] = shapely.difference(polys[t], front, grid_size=GRID)
        m = (n + 1) // 2
        first = np.arange(m) * 2
        pair = first + 1 < n
        joined = cover[first].copy()
        joined[pair] = shapely.union(cover[first[pair]], cover[first[pair] + 1])
        cover, n, blk = joined, m, blk // 2
    return polys, ui, uj, Layering(layer=layer, steps=steps)
