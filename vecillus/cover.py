"""Triangles hidden whole, proved without an overlay.

Most triangles that the exact stage has to cut are in the end hidden whole: behind one flat
face of a CAD part, or behind a few triangles of a curved wall that overlap one another.
Cutting such a triangle by every occluder and subtracting the union of the pieces costs two
overlays. Two proofs here cost less, and each is taken only where its reasoning holds.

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

**A lower bound of the union** (hidden_by_overlap_bound). For the convex pieces P_1..P_m of t
(the part of t each occluder hides, visibility.hidden_pieces), Bonferroni's inequality
    area(P_1 ∪ ... ∪ P_m) >= Σ area(P_a) - Σ_{a<b} area(P_a ∩ P_b)
holds for any sets. Each P_a ∩ P_b is P_a clipped by the three edges and the depth half-plane
of b's occluder, in numpy. Where the bound leaves less than the smallest area shown uncovered,
t is hidden, by the same rule as visibility.hidden_by_area, which is this bound's special case
with no overlaps. It serves the triangles whose occluders overlap one another, where plain
adding up would count twice.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from vecillus.geom import expanded_ranges, grouped_union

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
        hit = np.unique(t[a][shapely.covers(outline[ids][inv.reshape(-1)], polys[t[a]])])
    rest = together & ~np.isin(t, hit)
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
    sets = np.unique(inv[exact])
    m = n[rep[sets]]
    members = np.repeat(first[rep[sets]], m) + np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)
    ids, ginv = np.unique(gg[members], return_inverse=True)
    _, cover = grouped_union(outline[ids][ginv.reshape(-1)], np.repeat(sets, m), grid_size=None)
    shapely.prepare(cover)
    which = np.searchsorted(sets, inv[exact])
    more = owner[exact][shapely.covers(cover[which], polys[owner[exact]])]
    return np.union1d(hit, more)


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
    return key // P, key % P, ahead, ahead & ~np.isin(key, behind[0].astype(np.int64) * P + behind[1])


MAX_PIECES = 16  # pieces of a triangle up to which the bound is tried (more overlap in threes and up)
EXPAND = 4_000_000  # (piece, overlapping occluder) probes at a time (bounds memory)


def hidden_by_overlap_bound(tri: Floats, planes: Floats, lines: Floats, rank: Ints, eps: float, area: Floats,
                            V: Floats, n: Ints, owner: Ints, occ: Ints, piece_area: Floats, ui: Ints, uj: Ints,
                            which: Bools, area_eps: float) -> Ints:
    """Triangles among `which` (a mask) that their convex pieces hide whole by Bonferroni's
    bound (module docstring): pieces as padded polygons V, n, with their owner triangle, the
    occluder `occ` that makes each, and their areas. Two pieces of one triangle can overlap
    only where their occluders do, so the pairs of pieces come from the overlapping pairs of
    triangles (ui, uj) (_piece_pairs). Returns the triangle indices."""
    from vecillus.clip import clip_halfspace, polygon_area

    k = which[owner]
    V, n, owner, occ, piece_area = V[k], n[k], owner[k], occ[k], piece_area[k]
    if len(owner) == 0:
        return np.zeros(0, dtype=np.int64)
    cand, inv = np.unique(owner, return_inverse=True)
    total = np.bincount(inv, weights=piece_area, minlength=len(cand))
    # worth a try only where the pieces' areas add up to the triangle's, and where there are
    # few of them (with many, overlaps of three and more make the bound too weak to pay)
    m = np.bincount(inv, minlength=len(cand))
    worth = (total >= area[cand] - area_eps) & (m <= MAX_PIECES)
    k = worth[inv]
    V, n, owner, occ, piece_area, inv = V[k], n[k], owner[k], occ[k], piece_area[k], inv[k]
    if len(owner) == 0:
        return np.zeros(0, dtype=np.int64)
    pa, pb = _piece_pairs(len(tri), V, n, owner, occ, ui, uj)
    both: Floats = np.zeros(len(cand))
    if len(pa):
        # P_a ∩ P_b: P_a clipped by the three edges and the depth half-plane of b's occluder
        W, c = V[pa], n[pa]
        t, j = owner[pa], occ[pb]
        for e in range(3):
            L = lines[j, e]
            W, c = clip_halfspace(W, c, W[..., 0] * L[:, None, 0] + W[..., 1] * L[:, None, 1] + L[:, None, 2])
        D = planes[t] - planes[j]
        off = np.where(rank[t] < rank[j], eps, -eps)
        W, c = clip_halfspace(W, c, W[..., 0] * D[:, None, 0] + W[..., 1] * D[:, None, 1] + (D[:, 2] - off)[:, None])
        inter = np.where(c >= 3, np.abs(polygon_area(W, c)), 0.0)
        both = np.bincount(inv[pa], weights=inter, minlength=len(cand)).astype(np.float64, copy=False)
    return cand[worth & (total - both >= area[cand] - area_eps)]


def _piece_pairs(T: int, V: Floats, n: Ints, owner: Ints, occ: Ints, ui: Ints, uj: Ints) -> tuple[Ints, Ints]:
    """The unordered pairs (pa, pb) of pieces of one triangle whose occluders overlap (by the
    overlapping triangle pairs (ui, uj) of the T triangles) and whose boxes meet: the only
    pairs that can overlap. Found by sorted keys, EXPAND probes at a time."""
    keys = owner.astype(np.int64) * T + occ
    by_key = np.argsort(keys, kind="stable")
    skeys = keys[by_key]
    by_occ = np.argsort(occ, kind="stable")
    socc = occ[by_occ]
    # both orders of each overlapping pair: pieces made by u, probed for a piece made by v
    u, v = np.concatenate([ui, uj]), np.concatenate([uj, ui])
    lo, hi = np.searchsorted(socc, u, "left"), np.searchsorted(socc, u, "right")
    has = hi > lo
    u, v, lo, hi = u[has], v[has], lo[has], hi[has]
    count = hi - lo
    pa_all, pb_all = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for s0, s1, r in expanded_ranges(lo, count, EXPAND):
        pa = by_occ[r]
        probe = owner[pa].astype(np.int64) * T + np.repeat(v[s0:s1], count[s0:s1])
        pos = np.minimum(np.searchsorted(skeys, probe), len(skeys) - 1)
        found = skeys[pos] == probe
        pa, pb = pa[found], by_key[pos[found]]
        first = pa < pb  # each unordered pair of pieces once
        pa_all.append(pa[first])
        pb_all.append(pb[first])
    pa, pb = np.concatenate(pa_all), np.concatenate(pb_all)
    # boxes first: pieces apart on the page overlap in nothing
    K = V.shape[1]
    valid = (np.arange(K)[None, :] < n[:, None])[..., None]
    lo, hi = np.where(valid, V, np.inf).min(axis=1), np.where(valid, V, -np.inf).max(axis=1)
    meet = (lo[pa] < hi[pb]).all(axis=1) & (lo[pb] < hi[pa]).all(axis=1)
    return pa[meet], pb[meet]
