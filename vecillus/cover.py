"""Triangles hidden whole, proved without an overlay.

Most triangles that the exact stage has to cut are in the end hidden whole: behind one flat
face of a CAD part, or behind a few triangles of a curved wall that overlap one another.
Cutting such a triangle by every occluder and subtracting the union of the pieces costs two
overlays. The proof here costs less, and is taken only where its reasoning holds.

**Panels in front** (hidden_under). A triangle t is hidden whole if the outlines of a set of
flat panels (panels.py) cover it on the page, and every point of those panels over t lies
more than eps in front of t's nearest point: each point of t is then behind one of them,
beyond any tie. The depths are read from the tile pairs (panels.tile_pairs), which drop the
tiles wholly behind t. For one panel alone that loses nothing: its outline then covers t, t is
convex and the panel's depth is affine, so if some of the panel over t were behind t and some
in front, a tile between (open sets, so one meeting t's interior) would have a depth behind
t's nearest point and one in front of its farthest, and would be among the pairs and not in
front. In a set of two or more panels the part of a panel over t need not be convex, so there
a panel must also have no dropped tile whose box meets t's. Sets are tried as each panel
alone, then as the union of all of a triangle's panels that qualify for sets; triangles with
the same set share one union (neighbours lie behind the same few faces).

The triangles behind curved walls, whose occluders overlap one another, are proved hidden by
remainder.py, which takes their pieces away in convex cells.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from vecillus.geom import distinct, grouped_union, is_in

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints
    from vecillus.panels import Tiles


def hidden_under(t: Ints, g: Ints, alone: Bools, together: Bools, outline: Geoms, polys: Geoms) -> Ints:
    """The triangles, among the candidate (triangle t, panel g) pairs, that the panels
    hide whole: first each pair with `alone` (the surface may be tested by itself), then for
    the rest the union of their pairs with `together`. `outline`: the surfaces' prepared
    outlines, by surface id; `polys`: the triangles' polygons. Returns the triangle indices
    (sorted)."""
    hit = np.zeros(0, dtype=np.int64)
    if alone.any():
        a = np.nonzero(alone)[0]
        ids, inv = np.unique(g[a], return_inverse=True)
        hit = distinct(t[a][shapely.covers(outline[ids][inv.reshape(-1)], polys[t[a]])])
    rest = together & ~is_in(t, hit)
    if not rest.any():
        return hit
    order = np.lexsort((g[rest], t[rest]))
    tt, gg = t[rest][order], g[rest][order]
    first = np.flatnonzero(np.r_[True, tt[1:] != tt[:-1]])
    n = np.diff(np.r_[first, len(tt)])
    many = np.repeat(n >= 2, n)  # (a set of one was tested alone, or could not be)
    tt, gg = tt[many], gg[many]
    if len(tt) == 0:
        return hit
    first = np.flatnonzero(np.r_[True, tt[1:] != tt[:-1]])
    owner, n = tt[first], np.diff(np.r_[first, len(tt)])
    # the same set: grouped by size and two hashes of the set, then checked member by member
    # against the group's first triangle (a collision only loses the shortcut)
    rng = np.random.default_rng(0)
    G = int(gg.max()) + 1
    h1, h2 = (np.add.reduceat(rng.integers(0, 2 ** 62, G)[gg], first) for _ in range(2))
    _, rep, inv = np.unique(np.stack([n, h1, h2], axis=1), axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    pos = np.arange(len(tt)) - np.repeat(first, n)
    exact = np.logical_and.reduceat(gg == gg[np.repeat(first[rep[inv]], n) + pos], first)
    sets = distinct(inv[exact])
    m = n[rep[sets]]
    members = np.repeat(first[rep[sets]], m) + np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)
    ids, ginv = np.unique(gg[members], return_inverse=True)
    _, cover = grouped_union(outline[ids][ginv.reshape(-1)], np.repeat(sets, m), grid_size=None)
    shapely.prepare(cover)
    which = np.searchsorted(sets, inv[exact])
    more = owner[exact][shapely.covers(cover[which], polys[owner[exact]])]
    return distinct(np.concatenate([hit, more]))


def all_per_pair(key: Ints, ok: Bools) -> tuple[Ints, Bools]:
    """For pairs keyed by (triangle, surface) as one integer, the distinct keys and whether
    `ok` holds for every pair of the key."""
    if len(key) == 0:
        return key, ok
    order = np.argsort(key, kind="stable")
    key, ok = key[order], ok[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    return key[start], np.logical_and.reduceat(ok, start)


def panel_candidates(tiles: Tiles, dmin: Floats, eps: float, ti: Ints, tk: Ints,
                     behind: tuple[Ints, Ints]) -> tuple[Ints, Ints, Bools, Bools]:
    """(triangle, panel, alone, together) from the tile pairs: alone where every tile of the
    panel that meets the triangle lies in front of it, together where moreover none of its
    tiles was dropped as lying behind it (`behind`: (triangle, panel) arrays, tile_pairs)."""
    P = len(tiles.outline)
    key, ahead = all_per_pair(ti.astype(np.int64) * P + tiles.tile_panel[tk], tiles.dmax[tk] + eps < dmin[ti])
    return key // P, key % P, ahead, ahead & ~is_in(key, behind[0].astype(np.int64) * P + behind[1])
