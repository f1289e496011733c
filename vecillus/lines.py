"""Feature lines with exact hidden-line removal.

Feature edges of the vertex-merged mesh (per part): silhouettes (a front- and a back-facing
face meet), boundaries (one face), creases (the normals of the two faces differ by more than
the crease angle; non-manifold edges count as creases). Each edge is clipped in clip space
like the faces, then projected. Along a projected segment depth is affine in the segment
parameter t, and so are the three edge functions of any triangle, so the part of a segment
that one triangle hides is an interval: the intersection of four half-lines in t. The hidden
intervals of all (segment, triangle) pairs are found in one vectorised pass, merged per
segment, and the visible remainder is chained into polylines with shapely.line_merge.

A face never hides an edge of its own, so a line lying on a visible face stays visible.

Where visibility ran, the edges of the faces it found *untied* (no occluder within a depth
tie of them: visibility.Fragments.untied) are read from their visible fragments instead: a
point of such a face's edge shows exactly where the face shows beside it (what covers the
point covers the face around it), and only the other segments go through the pass above.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
import shapely

from vecillus import threads
from vecillus.clip import edge_halfplanes, polygon_area
from vecillus.geom import distinct, is_in, rows_max, rows_min, rows_norm
from vecillus.scene import edge_keys, used_vertices
from vecillus.projection import clip_planes, depth_of, page_xy
from vecillus.tolerances import (ALONG_SINE, COINCIDE, COVER_PAD_PX, CUT_SLACK, GRID, MIN_HIDDEN_PX, MIN_LINE_PX, ON_EDGE_PX,
                                 SWEEP_END, SWEEP_WIDEN, TINY)
from vecillus.shading import unit
from vecillus.visibility import depth_eps, depth_planes

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Geoms, Ints
    from vecillus.layers import Layering
    from vecillus.projection import Projected
    from vecillus.scene import Scene
    from vecillus.style import Material, Style

# painting order, heaviest on top; "material": edges where two parts meet, "intersection":
# where faces pass through each other
KINDS = ("crease", "material", "intersection", "boundary", "silhouette")
OWN_SLOTS = 4  # faces per segment laid out in a row by _own_face (more: a sorted lookup)
BRUTE_LIMIT = 30_000_000  # (segment, triangle) box pairs up to which _candidates tries them all
BRUTE_PAIRS = 2_000_000  # ... this many at a time (bounds the memory of the test)
CHUNK = 1_000_000
BETA = 1 / 64  # cell of line directions in which edges are sought that lie along one another
CELLS = 8192  # finest cells: a direction of 1 / CELLS, a foot of diag / CELLS (4 CELLS a side: 60 bits a key)
# page segments: (p0 (S, 2), p1 (S, 2), depth at p0 (S,), at p1 (S,), kind index (S,), and the
# (segment, face) pairs of the faces each segment belongs to, which never hide it)
Segments = tuple["Floats", "Floats", "Floats", "Floats", "Ints", "Ints", "Ints"]


def part_looks(style: Style, materials: Sequence[Material | None] | None, n_parts: int) -> Ints:
    """An id per part, equal for parts painted alike (the same shading model, colour and metal
    axis): between coplanar faces of parts that look alike no material line is drawn."""
    from vecillus.style import style_for
    ids: dict[tuple[Any, Any], int] = {}
    out = np.zeros(max(int(n_parts), 1), dtype=np.int64)
    for p in range(int(n_parts)):
        m = materials[p] if materials and p < len(materials) else None
        key = (style_for(style, m).shading, m.axis if m is not None else None)
        out[p] = ids.setdefault(key, len(ids))
    return out


def scene_tolerance(scene: Scene) -> float:
    """COINCIDE times the diagonal of the scene's bounding box (world units)."""
    used = used_vertices(scene.vertices, scene.faces)
    return COINCIDE * float(np.linalg.norm(used.max(axis=0) - used.min(axis=0))) if len(used) else 0.0


def _collinear_pairs(P: Floats, Q: Floats, tol: float, diag: float) -> tuple[Ints, Ints]:
    """Pairs (i, j) of segments P -> Q that may lie along one line and overlap. Segments are
    binned by their line: its direction (cells of BETA) and its foot point (the nearest to
    the centre, seen along a fixed axis; cells of 2 BETA of the diagonal). A segment whose
    ends are within `tol` of another's line has coordinates within a margin of that line's
    (2 tol / length in direction), and it goes in every cell its margin reaches, so the two
    share a bin; in each bin an interval sweep along the line pairs those that overlap.
    Margins are capped at half a cell: a segment shorter than 4 tol / BETA may be missed."""
    n = len(P)
    idx, U, cells, ent = _line_cells(P, Q, tol, diag)
    key = cells[:, 0]
    for c in range(1, 4):
        key = key * (4 * CELLS) + cells[:, c]
    # bins holding one segment pair nothing
    o = np.argsort(key, kind="stable")
    key, ent = key[o], ent[o]
    new = np.concatenate([[True], key[1:] != key[:-1]])
    size = np.diff(np.append(np.nonzero(new)[0], len(key)))
    shared = np.repeat(size, size) > 1
    key, ent = key[shared], ent[shared]
    seg = idx[ent]
    t0 = np.einsum("ij,ij->i", P[seg], U[ent])
    t1 = np.einsum("ij,ij->i", Q[seg], U[ent])
    lo = np.minimum(t0, t1)
    hi = np.maximum(t0, t1) + 2 * tol
    if len(key) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return _sweep(key, lo, hi, seg, n)


def _line_cells(P: Floats, Q: Floats, tol: float, diag: float) -> tuple[Ints, Floats, Ints, Ints]:
    """_collinear_pairs' binning: per entry (a segment, or a second one for a segment nearly
    across the fixed axis, binned with its direction reversed too), the segment `idx`, its unit
    direction U (E, 3), and every cell (C, 4) its margin reaches with the entry `ent` (C,) it
    holds; coordinates are offset by CELLS + 1 so that they are non-negative."""
    n = len(P)
    d = Q - P
    length = np.maximum(rows_norm(d), TINY)
    u = d / length[:, None]
    w = np.array([0.6, 0.48, 0.64])  # a generic axis: a line's direction points along it
    e1 = unit(np.cross(w, [0.0, 0.0, 1.0]))
    e2 = np.cross(w, e1)
    uw = u @ w
    u = u * np.where(uw < 0, -1.0, 1.0)[:, None]
    turn = 2 * tol / length  # how far the direction may be off the line's
    both = np.abs(uw) <= turn + BETA  # nearly across w: binned both ways
    idx = np.concatenate([np.arange(n), np.nonzero(both)[0]])
    U = np.concatenate([u, -u[both]])
    turn = turn[idx]
    diag = max(diag, TINY)
    centre = (P.min(axis=0) + P.max(axis=0)) / 2 if n else np.zeros(3)
    A = P[idx] - centre
    foot = A - np.einsum("ij,ij->i", A, U)[:, None] * U  # seen along w: nearer lines stay nearer
    far = tol + 2 * rows_norm(A) * turn  # how far the foot may be off the line's
    # cells of BETA in direction and 2 BETA diag in foot, or 32 times the largest margin where
    # that is finer (long edges only, as in a stack of parts): no margin is then capped (they
    # are at most 1 / 32 of a cell, so most entries take one cell), the same pairs share a
    # bin, and far fewer that cannot lie along one another
    dcell = max(min(BETA, 32 * float(turn.max(initial=0.0))), 1 / CELLS)
    fcell = max(min(2 * BETA * diag, 32 * float(far.max(initial=0.0))), diag / CELLS)
    coords = np.concatenate([np.stack([U @ e1, U @ e2], axis=1) / dcell,
                             np.stack([foot @ e1, foot @ e2], axis=1) / fcell], axis=1)
    margin = np.minimum(np.stack([turn / dcell, turn / dcell, far / fcell, far / fcell], axis=1), 0.5)
    first = np.floor(coords - margin).astype(np.int64) + CELLS + 1  # |coords| <= CELLS, margin <= 1 / 2
    need = np.floor(coords + margin).astype(np.int64) + CELLS + 1 > first
    # one cell for most segments; for those near a cell's side, every combination of the two
    many = np.nonzero(need.any(axis=1))[0]
    bits = (np.arange(16)[:, None] >> np.arange(4)[None, :]) & 1
    ok = ~((bits[None, :, :] == 1) & ~need[many][:, None, :]).any(axis=2)
    extra = (first[many][:, None, :] + bits[None, :, :])[ok]
    cells = np.concatenate([first, extra])
    ent = np.concatenate([np.arange(len(idx)), np.repeat(many, ok.sum(axis=1))])
    return idx, U, cells, ent


def _sweep(key: Ints, lo: Floats, hi: Floats, seg: Ints, n: int) -> tuple[Ints, Ints]:
    """_collinear_pairs' sweep: in each bin (`key`), sorted by start, an interval [lo, hi]
    along the line meets the later ones that start before it ends. Returns the distinct
    unordered segment pairs (a, b), a < b, of the `n` segments."""
    o = np.lexsort((lo, key))
    key, lo, hi, seg = key[o], lo[o], hi[o], seg[o]
    block = np.cumsum(np.concatenate([[0], key[1:] != key[:-1]]))
    span = max(float(hi.max() - lo.min()), TINY) * (1 + SWEEP_WIDEN)
    pos = block + (lo - lo.min()) / span
    end = np.searchsorted(pos, block + np.minimum((hi - lo.min()) / span, 1 - SWEEP_END), "right")
    start = np.arange(len(pos)) + 1
    cnt = np.maximum(end - start, 0)
    i = np.repeat(np.arange(len(pos)), cnt)
    j = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
    a, b = seg[i], seg[j]
    # (distinct by a sort: np.unique's hashing is several times slower on these keys)
    pair = np.sort(np.minimum(a, b) * np.int64(n) + np.maximum(a, b))
    pair = pair[np.concatenate([[True], pair[1:] != pair[:-1]])]
    a, b = pair // n, pair % n
    keep = a != b
    return a[keep], b[keep]


def _split_along(scene: Scene, tol: float, lone: Bools, face: Ints, corner: Ints, ha: Ints, hb: Ints, va: Ints,
                 vb: Ints) -> tuple[Ints, Ints, Ints, Ints, Ints, Ints] | None:
    """Half-edges without a partner in their part, cut at every vertex of another such
    half-edge that lies on them (within `tol`, strictly between the ends): where edges overlap
    along a line (a T-junction, or two tessellations of one border), the pieces are then
    the same vertex pairs and meet as ordinary edges. Returns the half-edge arrays with the
    lone ones replaced by their pieces (a half-edge that nothing lies on is one piece), or
    None where nothing lies on any."""
    L = np.nonzero(lone)[0]
    nv = int(scene.vertex_id.max()) + 1
    rep = np.zeros(nv, dtype=np.int64)
    rep[scene.vertex_id] = np.arange(len(scene.vertex_id))
    X = scene.vertices[rep]  # one position per merged vertex
    P, Q = X[ha[L]], X[hb[L]]
    diag = tol / COINCIDE
    a, b = _collinear_pairs(P, Q, tol, diag)
    # each end of one segment of a pair that lies strictly inside the other (not one of its
    # ends): the ends E against the segments S -> T, from the pairs' points gathered once
    k = np.concatenate([a, a, b, b])
    ha_, hb_ = ha[L], hb[L]
    vj = np.concatenate([ha_[b], hb_[b], ha_[a], hb_[a]])
    Pa, Qa, Pb, Qb = P[a], Q[a], P[b], Q[b]
    E, S, T = np.concatenate([Pb, Qb, Pa, Qa]), np.concatenate([Pa, Pa, Pb, Pb]), np.concatenate([Qa, Qa, Qb, Qb])
    d = T - S
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", E - S, d) / dd
    off = E - (S + t[:, None] * d)
    on = (t > 0) & (t < 1) & (np.einsum("ij,ij->i", off, off) <= tol * tol)
    on &= (vj != ha_[k]) & (vj != hb_[k])
    k, vj, t = k[on], vj[on], t[on]
    if len(k) == 0:
        return None
    n = len(L)
    # breakpoints along each lone half-edge, from its start (t = 0) to its end (t = 1)
    bk = np.concatenate([np.arange(n), np.arange(n), k])
    bt = np.concatenate([np.zeros(n), np.ones(n), t])
    bid = np.concatenate([ha[L], hb[L], vj])
    bv = np.concatenate([va[L], vb[L], rep[vj]])
    o = np.lexsort((bid, bt, bk))
    bk, bid, bv = bk[o], bid[o], bv[o]
    nxt = (bk[1:] == bk[:-1]) & (bid[1:] != bid[:-1])
    src = L[bk[:-1][nxt]]
    keep = np.ones(len(face), dtype=bool)
    keep[L] = False
    return (np.concatenate([face[keep], face[src]]), np.concatenate([corner[keep], corner[src]]),
            np.concatenate([ha[keep], bid[:-1][nxt]]), np.concatenate([hb[keep], bid[1:][nxt]]),
            np.concatenate([va[keep], bv[:-1][nxt]]), np.concatenate([vb[keep], bv[1:][nxt]]))


def _runs(inv: Ints, part: Ints, order: Ints, first: Ints) -> Bools:
    """Per half-edge: the only one of its part on its edge (edges: `inv`, sorted by `order`,
    groups starting at `first`; half-edges of an edge come in face order, so by part)."""
    ps = part[order]
    es = inv[order]
    start = np.ones(len(ps), dtype=bool)
    start[1:] = (ps[1:] != ps[:-1]) | (es[1:] != es[:-1])
    run = np.cumsum(start) - 1
    length = np.bincount(run)
    lone = np.empty(len(ps), dtype=bool)
    lone[order] = length[run] == 1
    return lone


def feature_edges(scene: Scene, projected: Projected, crease_angle: float, looks: Ints | None = None,
                   tol: float = 0.0, unseen: bool = False) -> tuple[Ints, Ints, Ints, Ints, Bools, Ints]:
    """Edges to draw: (vertex pairs (E, 2), kind index (E,), incident (edge, face) pairs,
    unseen (E,), each edge's part (E,): the part of its first half-edge's face).

    With `unseen`, also the edges that would be drawn if every face were (a crease or
    material line between back faces of a closed part, which culling leaves out), flagged
    in `unseen` (E,): no drawn face has them, so the part's front faces cover them whole
    and they are hidden lines only. Without it, `unseen` is all False.

    Half-edges are keyed by their merged vertex pair, across parts. One with no partner in
    its part is first cut where other such half-edges lie along it (`_split_along`), so an
    edge that lies along other edges of its surface (a T-junction) is classified with the
    faces on both sides, not drawn as a boundary. Edges of one part: boundaries (one face),
    silhouettes, creases (non-manifold edges count as creases; _part_kinds). Edges of several
    parts: material lines, except where all their faces are coplanar (within `tol`): there a
    boundary if all the faces lie on one side, a material line only if the looks (`looks`, an
    id per part) differ from one side to the other (_shared_kind)."""
    F = scene.faces
    nv = int(scene.vertex_id.max()) + 1
    a = scene.vertex_id[F]
    ha, hb = a.reshape(-1), a[:, [1, 2, 0]].reshape(-1)  # merged ids of each directed edge
    va = F.reshape(-1)  # actual vertex indices of the directed edge
    vb = F[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(len(F)), 3)
    corner = np.tile(np.arange(3), len(F))  # the edge runs from this corner of its face
    looks = np.zeros(scene.n_parts, dtype=np.int64) if looks is None else np.asarray(looks)
    lo, hi, inv, counts, order, first = _group_half_edges(ha, hb, nv)
    lone = _runs(inv, scene.part[face], order, first)
    cut = _split_along(scene, tol, lone, face, corner, ha, hb, va, vb) if lone.any() and tol > 0 else None
    if cut is not None:
        face, corner, ha, hb, va, vb = cut
        lo, hi, inv, counts, order, first = _group_half_edges(ha, hb, nv)
    part = scene.part[face]
    h0 = order[first]  # first half-edge of each edge
    E = len(counts)
    pmin = np.minimum.reduceat(part[order], first) if E else np.zeros(0, dtype=np.int64)
    pmax = np.maximum.reduceat(part[order], first) if E else np.zeros(0, dtype=np.int64)
    multi = pmin != pmax
    kind = _part_kinds(projected, crease_angle, ~multi, counts, order, first, h0, face, ha == lo, projected.drawn)
    if multi.any():
        kind[multi] = _shared_kind(scene, tol, looks, multi, inv, h0, face, corner, va, vb, part, projected.drawn)
    hidden_only = np.zeros(E, dtype=bool)
    if unseen and not projected.drawn.all():
        every = np.ones(len(projected.drawn), dtype=bool)
        more = _part_kinds(projected, crease_angle, ~multi, counts, order, first, h0, face, ha == lo, every)
        if multi.any():
            more[multi] = _shared_kind(scene, tol, looks, multi, inv, h0, face, corner, va, vb, part, every)
        hidden_only = (kind < 0) & (more >= 0)
        kind = np.where(hidden_only, more, kind)
    draw = np.nonzero(kind >= 0)[0]
    draw = draw[np.lexsort((hi[h0[draw]], lo[h0[draw]], part[h0[draw]]))]  # by part, as drawn before
    seg = np.stack([va[h0[draw]], vb[h0[draw]]], axis=1)
    # (edge, face) incidences for the drawn edges, to keep a face from hiding its own edges
    remap = np.full(E, -1)
    remap[draw] = np.arange(len(draw))
    inc_e = remap[inv]
    m = inc_e >= 0
    return seg, kind[draw], inc_e[m], face[m], hidden_only[draw], part[h0[draw]]


def _group_half_edges(ha: Ints, hb: Ints, nv: int) -> tuple[Ints, Ints, Ints, Ints, Ints, Ints]:
    """Half-edges (ha -> hb, merged vertex ids below `nv`) grouped by edge: (low id, high id,
    edge of each half-edge, half-edges per edge, half-edges sorted by edge, each edge's first
    position in that order)."""
    lo, hi = np.minimum(ha, hb), np.maximum(ha, hb)
    key = edge_keys(np.zeros(len(lo), dtype=np.int64), lo, hi, nv)
    # (one stable sort of the keys: the half-edges in edge order, each edge's in their own)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    new = np.ones(len(ks), dtype=bool)
    new[1:] = ks[1:] != ks[:-1]
    first = np.flatnonzero(new)
    counts = np.diff(np.append(first, len(ks)))
    inv = np.empty(len(ks), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return lo, hi, inv, counts, order, first


def _part_kinds(projected: Projected, crease_angle: float, single: Bools, counts: Ints, order: Ints, first: Ints,
                h0: Ints, face: Ints, forward: Bools, drawn: Bools) -> Ints:
    """Kind index per edge (-1: not drawn) for the edges of one part (`single`): a boundary
    where one drawn face has it, a silhouette where a front- and a back-facing face meet, a
    crease where their normals differ by more than `crease_angle` (degrees) and either face is
    drawn, and a crease where more than two faces meet. `forward`: the half-edge runs from the
    edge's lower merged id to its higher; `drawn` (F,): the faces that count as drawn."""
    kind = np.full(len(counts), -1)
    front = projected.front
    kind[single & (counts == 1) & drawn[face[h0]]] = KINDS.index("boundary")
    two = np.nonzero(single & (counts == 2))[0]
    h1 = order[first[two] + 1]
    f0, f1 = face[h0[two]], face[h1]
    consistent = forward[h0[two]] != forward[h1]
    fr0 = front[f0]
    fr1 = front[f1] == consistent  # facing of f1 as if wound consistently with f0
    n0 = projected.normals[f0]
    n1 = projected.normals[f1] * np.where(consistent, 1.0, -1.0)[:, None]
    cosang = np.einsum("ij,ij->i", n0, n1)
    sil = fr0 != fr1
    crease = ~sil & (cosang < np.cos(np.radians(crease_angle))) & (drawn[f0] | drawn[f1])
    kind[two[crease]] = KINDS.index("crease")
    kind[two[sil]] = KINDS.index("silhouette")
    kind[single & (counts > 2)] = KINDS.index("crease")
    return kind


def _shared_kind(scene: Scene, tol: float, looks: Ints, multi: Bools, inv: Ints, h0: Ints, face: Ints,
                 corner: Ints, va: Ints, vb: Ints, part: Ints, drawn: Bools) -> Ints:
    """Kinds of the edges several parts share. Where every face on the edge lies in the plane
    of its first face (its far corner within `tol`), the edge is flat: a boundary if the faces
    all lie on one side of it, a material line if the looks on one side are not those on the
    other, else nothing (coplanar faces of parts that look alike). Any other shared edge is a
    material line (where two parts meet)."""
    V, F = scene.vertices, scene.faces
    H = np.nonzero(multi[inv])[0]
    e = inv[H]
    ref = h0[e]
    t = V[F[face[ref]]]
    n_ref = unit(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
    p, q = V[va[ref]], V[vb[ref]]
    far = V[F[face[H], (corner[H] + 2) % 3]] - p
    height = np.einsum("ij,ij->i", far, n_ref)
    side = np.sign(np.einsum("ij,ij->i", far, np.cross(q - p, n_ref))).astype(np.int64)
    E = len(multi)
    bent = np.bincount(e, weights=np.abs(height) > tol, minlength=E) > 0
    left = np.bincount(e, weights=side > 0, minlength=E) > 0
    right = np.bincount(e, weights=side < 0, minlength=E) > 0
    seen = np.bincount(e, weights=drawn[face[H]], minlength=E) > 0
    # a look found on one side only (edges with faces on both sides)
    nl = int(looks.max()) + 1
    s = side != 0
    u = distinct((e[s] * 2 + (side[s] > 0)) * nl + looks[part[H[s]]])
    ue, ul = u // (2 * nl), u % nl
    el = ue * nl + ul
    _, first, n_sides = np.unique(el, return_index=True, return_counts=True)
    differ = np.zeros(E, dtype=bool)
    differ[ue[first][n_sides == 1]] = True
    kind = np.full(E, -1)
    material = KINDS.index("material")
    kind[bent & seen] = material
    flat = ~bent & seen
    kind[flat & (left != right)] = KINDS.index("boundary")
    kind[flat & left & right & differ] = material
    return kind[multi]


def _clip_segments(c0: Floats, c1: Floats) -> tuple[Floats, Floats]:
    """Liang-Barsky in clip space against the near plane and guard band: (t0, t1) per segment."""
    d0, d1 = clip_planes(c0), clip_planes(c1)
    t0 = np.zeros(len(c0))
    t1 = np.ones(len(c0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = d0 / (d0 - d1)
    enter = (d0 < 0) & (d1 >= 0)
    leave = (d0 >= 0) & (d1 < 0)
    t0 = np.maximum(t0, np.where(enter, t, 0).max(axis=1))
    t1 = np.minimum(t1, np.where(leave, t, 1).min(axis=1))
    out = ((d0 < 0) & (d1 < 0)).any(axis=1)
    t1[out] = -1.0
    return t0, t1


def _interval(h0: Floats, h1: Floats, closed: Bools | bool = False) -> tuple[Floats, Floats]:
    """Where h0 + t (h1 - h0) > 0 for t in R: (lo, hi), possibly empty (lo >= hi). Where h is
    0 all along, the segment counts as inside where `closed` (a bool array) says so."""
    dh = h1 - h0
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = -h0 / dh
    lo = np.where(dh > 0, ts, -np.inf)
    hi = np.where(dh < 0, ts, np.inf)
    flat = dh == 0
    lo = np.where(flat & ((h0 < 0) | ((h0 == 0) & ~np.asarray(closed))), np.inf, lo)
    return lo, hi


def _inside_triangle(lines: Floats, t: Ints, q0: Floats, q1: Floats, lo: Floats, hi: Floats,
                     ties: bool = False) -> tuple[Floats, Floats]:
    """The parameter interval [lo, hi] of the segments q0 -> q1, narrowed to where they lie
    inside triangles t (whose edge lines are lines[t]). With `ties` (lines from
    shared_edge_halfplanes), a segment lying exactly on an edge line counts as inside the one
    of the edge's two triangles whose line is the canonical one."""
    x0, y0, x1, y1 = q0[:, 0], q0[:, 1], q1[:, 0], q1[:, 1]
    for e in range(3):
        # (each coefficient gathered as its own column: numpy's gathers of short rows, and its
        # arithmetic over their strided columns, cost several times as much)
        A, B, C = lines[:, e, 0].take(t), lines[:, e, 1].take(t), lines[:, e, 2].take(t)
        h0 = A * x0 + B * y0 + C
        h1 = A * x1 + B * y1 + C
        closed = ((B > 0) | ((B == 0) & (A < 0))) if ties else False
        a, b = _interval(h0, h1, closed)
        lo, hi = np.maximum(lo, a), np.minimum(hi, b)
    return lo, hi


def shared_edge_halfplanes(tri: Floats) -> Floats:
    """edge_halfplanes, with each edge's line computed from its two corners taken in one fixed
    order (the lesser point first), then signed so that inside is positive. Two triangles that
    share an edge (the same corners, bit for bit) then get lines that are exact negatives of
    each other: at any point on the page one of them is positive where the other is negative,
    so a segment behind their shared edge is inside one or the other all along its length,
    and where it lies exactly on the line the sign of the canonical line decides (_interval).
    With lines from each triangle's own corner order, the two values differ by rounding and a
    hidden edge lying along a front edge on the page showed through both."""
    p = tri
    q = np.roll(tri, -1, axis=1)
    swap = (p[..., 0] > q[..., 0]) | ((p[..., 0] == q[..., 0]) & (p[..., 1] > q[..., 1]))
    a = np.where(swap[..., None], q, p)
    b = np.where(swap[..., None], p, q)
    A = -(b[..., 1] - a[..., 1])
    B = b[..., 0] - a[..., 0]
    C = -(A * a[..., 0] + B * a[..., 1])
    s = np.sign(polygon_area(tri, np.full(len(tri), 3)))
    sign = np.where(swap, -1.0, 1.0) * s[:, None]
    out: Floats = np.stack([A, B, C], axis=-1) * sign[..., None]
    return out


def _edge_segments(scene: Scene, projected: Projected, crease_angle: float, looks: Ints | None = None,
                   tol: float = 0.0, unseen: bool = False) -> tuple[Segments | None, Segments | None]:
    """Feature edges as page segments: (p0, p1, z0, z1, kind, own (segment, face) pairs),
    for the edges a drawn face has, and (with `unseen`) for those none has (feature_edges),
    which are hidden whole."""
    seg, kind, inc_e, inc_f, only, part = feature_edges(scene, projected, crease_angle, looks, tol, unseen)
    if not only.any():
        return _page_segments(projected, seg, kind, inc_e, inc_f), None
    keep = np.nonzero(~only)[0]
    remap = np.full(len(seg), -1)
    remap[keep] = np.arange(len(keep))
    m = remap[inc_e] >= 0
    none = np.zeros(0, dtype=np.int64)
    # the unseen edges' labels are (kind, part) rows, carried through the clipping alike
    hidden = _page_segments(projected, seg[only], np.stack([kind[only], part[only]], axis=1), none, none)
    return _page_segments(projected, seg[keep], kind[keep], remap[inc_e][m], inc_f[m]), hidden


def _page_segments(projected: Projected, seg: Ints, kind: Ints, inc_e: Ints, inc_f: Ints) -> Segments | None:
    """Edges (vertex pairs) as page segments, clipped in clip space: (p0, p1, z0, z1, kind,
    own (segment, face) pairs), or None if there are none. `kind` is any label per edge (a
    kind index, a part, or rows of several), kept for the edges that survive the clipping."""
    if len(seg) == 0:
        return None
    c0, c1 = projected.clip[seg[:, 0]], projected.clip[seg[:, 1]]
    t0, t1 = _clip_segments(c0, c1)
    ok = t1 > t0
    kind, c0, c1, t0, t1 = kind[ok], c0[ok], c1[ok], t0[ok], t1[ok]
    remap = np.full(len(ok), -1)
    remap[np.nonzero(ok)[0]] = np.arange(ok.sum())
    inc_e = remap[inc_e]
    m = inc_e >= 0
    a = c0 + t0[:, None] * (c1 - c0)
    b = c0 + t1[:, None] * (c1 - c0)
    W, H = projected.width, projected.height
    return (page_xy(a[:, [0, 1, 3]], W, H), page_xy(b[:, [0, 1, 3]], W, H),
            depth_of(a, projected.perspective, projected.near), depth_of(b, projected.perspective, projected.near),
            kind, inc_e[m], inc_f[m])


def _intersection_segments(scene: Scene, projected: Projected, planes: Floats, eps: float,
                           pairs: tuple[Ints, Ints] | None = None,
                           tol: float = 0.0) -> tuple[Floats, Floats, Floats, Floats, Ints, Ints, Ints] | None:
    """Where faces pass through each other: for every overlapping pair of render triangles
    that share no vertex and are not coplanar, the line where their depth planes agree,
    clipped to both triangles on the page (six half-planes, Liang-Barsky, all pairs at once).
    Coplanar: one face's corners lie within `tol` of the other's plane (world space), so the
    two agree within `tol` wherever they overlap and do not cross along any line."""
    from vecillus.visibility import overlapping_pairs
    tri, dep = projected.tri, projected.depth
    good = np.logical_and.reduce(np.isfinite(planes), axis=1)
    i, j = pairs if pairs is not None else overlapping_pairs(tri, edge_halfplanes(tri))
    k = good[i] & good[j]
    i, j = i[k], j[k]
    # overlapping depth ranges both ways, and no shared vertex (neighbours meet on an edge)
    k = (rows_min(dep)[i] < rows_max(dep)[j]) & (rows_min(dep)[j] < rows_max(dep)[i])
    i, j = i[k], j[k]
    fi, fj = projected.tri_face[i], projected.tri_face[j]
    vi, vj = scene.vertex_id[scene.faces[fi]], scene.vertex_id[scene.faces[fj]]
    share = (vi[:, :, None] == vj[:, None, :]).any(axis=(1, 2)) | (fi == fj)
    i, j = i[~share], j[~share]
    if len(i) and tol > 0:
        flat = _coplanar(scene, fi[~share], fj[~share], tol)
        i, j = i[~flat], j[~flat]
    if len(i) == 0:
        return None
    D = planes[i] - planes[j]  # depth_i - depth_j = D0 x + D1 y + D2: zero on the line
    n2 = D[:, 0] ** 2 + D[:, 1] ** 2
    ok = n2 > 0
    i, j, D, n2 = i[ok], j[ok], D[ok], n2[ok]
    p = -D[:, 2:3] * D[:, :2] / n2[:, None]  # the point of the line nearest the origin
    d = np.stack([-D[:, 1], D[:, 0]], axis=1) / np.sqrt(n2)[:, None]
    # parametrise by t over a span that covers both triangles, then clip to [0, 1]
    centre = tri[i].mean(axis=1)
    t_c = np.einsum("ij,ij->i", centre - p, d)
    span = np.linalg.norm(tri[i] - centre[:, None], axis=2).max(axis=1) * 2 + 1.0
    q0 = p + (t_c - span)[:, None] * d
    q1 = p + (t_c + span)[:, None] * d
    lo, hi = np.zeros(len(i)), np.ones(len(i))
    used, at = _rows_used(len(tri), i, j)  # (edge lines of these only)
    lines = edge_halfplanes(tri[used])
    for t in (at[i], at[j]):
        lo, hi = _inside_triangle(lines, t, q0, q1, lo, hi)
    hit = (hi - lo) * 2 * span > MIN_LINE_PX
    i, j, q0, q1, lo, hi = i[hit], j[hit], q0[hit], q1[hit], lo[hit], hi[hit]
    a = q0 + lo[:, None] * (q1 - q0)
    b = q0 + hi[:, None] * (q1 - q0)
    P = planes[i]
    za = P[:, 0] * a[:, 0] + P[:, 1] * a[:, 1] + P[:, 2]
    zb = P[:, 0] * b[:, 0] + P[:, 1] * b[:, 1] + P[:, 2]
    n = len(i)
    own_seg = np.concatenate([np.arange(n), np.arange(n)])
    own_face = np.concatenate([projected.tri_face[i], projected.tri_face[j]])
    return a, b, za, zb, np.full(n, KINDS.index("intersection")), own_seg, own_face


def _coplanar(scene: Scene, fi: Ints, fj: Ints, tol: float) -> Bools:
    """Per face pair: do the corners of one lie within `tol` of the other's plane?"""
    ti, tj = scene.vertices[scene.faces[fi]], scene.vertices[scene.faces[fj]]
    ni = unit(np.cross(ti[:, 1] - ti[:, 0], ti[:, 2] - ti[:, 0]))
    nj = unit(np.cross(tj[:, 1] - tj[:, 0], tj[:, 2] - tj[:, 0]))
    dj = np.abs(np.einsum("ikj,ij->ik", tj - ti[:, :1], ni)).max(axis=1)
    di = np.abs(np.einsum("ikj,ij->ik", ti - tj[:, :1], nj)).max(axis=1)
    flat: Bools = np.minimum(di, dj) <= tol
    return flat


def feature_lines(scene: Scene, projected: Projected, crease_angle: float, intersections: bool = True,
                  pairs: tuple[Ints, Ints] | None = None, layering: Layering | None = None,
                  looks: Ints | None = None,
                  hidden: bool = False,
                  line_parts: dict[str, list[int]] | None = None,
                  visible: tuple[Geoms, Ints, Bools] | None = None) -> tuple[dict[str, list[Any]], dict[str, list[Any]]]:
    """(visible, hidden) feature lines per kind, each a dict kind -> list of LineStrings
    (page units). `pairs`: the overlapping render-triangle pairs visibility found, if it ran;
    `layering`: the depth layers it resolved the scene in, if it did (layers.py); `visible`:
    its fragments (polygons, the scene face of each) and which render triangles are untied
    (visibility.Fragments.untied), if it ran: the lines of untied faces are read from their
    fragments (_along_fragments); `looks`: an
    id per part, equal for parts painted alike (part_looks; None: all alike). The hidden lines are found only with
    `hidden` (else they are empty, at no cost): per segment, the complement of its drawn
    visible pieces (_complement), so the hidden and visible pieces of a segment tile it,
    meeting where the cover begins; plus, whole, the edges that only faces culled as back
    faces have (creases and material lines on the far side of a closed part,
    feature_edges). Every kind gets hidden lines, intersection lines too (where parts pass
    through each other behind a nearer face). Each page line is then drawn once
    (_single_lines, snap-rounded to GRID). Pieces no longer than MIN_LINE_PX are dropped.
    Given `line_parts` (a dict, filled in: kind -> the part of each visible line), the
    visible lines are chained per part (a segment's part: the first part among the faces it
    belongs to), so that each line belongs to one part, and the hidden lines are drawn once
    part by part (_single_lines_by_part; their parts under "hidden-<kind>")."""
    out: dict[str, list[Any]] = {k: [] for k in KINDS}
    behind: dict[str, list[Any]] = {k: [] for k in KINDS}
    tri, dep = projected.tri, projected.depth
    planes = depth_planes(tri, dep)
    eps = depth_eps(dep)
    tol = scene_tolerance(scene)
    edges, unseen = _edge_segments(scene, projected, crease_angle, looks, tol, hidden)
    hid: list[tuple[Ints, Floats, Floats, Ints]] = []  # hidden pieces: (kind, start, end, part)
    if unseen is not None:
        hid.append((unseen[4][:, 0], unseen[0], unseen[1], unseen[4][:, 1]))
    groups = [edges]
    if intersections and len(tri):
        groups.append(_intersection_segments(scene, projected, planes, eps, pairs, tol))
    found = [g for g in groups if g is not None]
    if found:
        offset, parts = 0, []
        for p0, p1, z0, z1, kind, own_s, own_f in found:
            parts.append((p0, p1, z0, z1, kind, own_s + offset, own_f))
            offset += len(p0)
        p0, p1, z0, z1, kind, inc_e, inc_f = (np.concatenate(x) for x in zip(*parts))
        seg_part = None
        if line_parts is not None:
            seg_part = np.full(len(p0), np.iinfo(np.int64).max)
            np.minimum.at(seg_part, inc_e, scene.part[inc_f])
            seg_part[seg_part == np.iinfo(np.int64).max] = 0
        if len(tri) == 0:  # nothing hides anything
            _chain(out, kind, np.arange(len(p0)), p0, p1, seg_part, line_parts)
        else:
            vis_seg, vis_lo, vis_hi = _visible_pieces(scene, projected, planes, eps, p0, p1, z0, z1, inc_e, inc_f,
                                                      layering, visible)
            q0, q1 = _piece_ends(p0, p1, vis_seg, vis_lo, vis_hi)
            long = rows_norm(q1 - q0) > MIN_LINE_PX
            _chain(out, kind[vis_seg[long]], np.arange(long.sum()), q0[long], q1[long],
                   None if seg_part is None else seg_part[vis_seg[long]], line_parts)
            if hidden:
                h_seg, h_lo, h_hi = _complement(len(p0), vis_seg[long], vis_lo[long], vis_hi[long])
                h_part = np.zeros(len(h_seg), dtype=np.int64) if seg_part is None else seg_part[h_seg]
                hid.append((kind[h_seg], *_piece_ends(p0, p1, h_seg, h_lo, h_hi), h_part))
    if hid:
        h_kind, h0, h1, h_part = (np.concatenate(x) for x in zip(*hid))
        hlong = rows_norm(h1 - h0) > MIN_LINE_PX
        if line_parts is None:
            _chain(behind, h_kind[hlong], np.arange(hlong.sum()), h0[hlong], h1[hlong])
            behind = _single_lines(behind)
        else:  # part by part, each line's part recorded under "hidden-<kind>"
            behind = _single_lines_by_part(h_kind[hlong], h0[hlong], h1[hlong], h_part[hlong], line_parts)
    return out, behind


def _single_lines_by_part(kind: Ints, q0: Floats, q1: Floats, part: Ints,
                          owners: dict[str, list[int]]) -> dict[str, list[Any]]:
    """_single_lines for a scene of several parts: the hidden segments q0 -> q1 of each part
    (parts in order), chained and drawn once as _single_lines does, a page line that an earlier part (or
    kind) draws already left out; each line's part recorded in owners["hidden-<kind>"]. A
    Python loop over the parts."""
    out: dict[str, list[Any]] = {k: [] for k in KINDS}
    taken = None
    for p in distinct(part).tolist():
        mine: dict[str, list[Any]] = {k: [] for k in KINDS}
        m = np.nonzero(part == p)[0]
        _chain(mine, kind[m], np.arange(len(m)), q0[m], q1[m])
        lines, taken = _drawn_once(mine, taken)
        for k in KINDS:
            out[k] += lines[k]
            owners.setdefault(f"hidden-{k}", []).extend([int(p)] * len(lines[k]))
    return out


def visible_segments(scene: Scene, projected: Projected, mvp: Floats, a: Floats,
                     b: Floats) -> tuple[Ints, Floats, Floats]:
    """The visible pieces of 3D segments a[k] -> b[k] ((S, 3), the scene's coordinates, as
    the camera `mvp` sees them): (segment k of each piece, its page start, its page end),
    pieces no longer than MIN_LINE_PX dropped, in segment order and along each segment.

    The segments go through the feature lines' machinery: clipped in clip space (near plane,
    guard band), projected with depth affine along each page segment, and hidden wherever a
    drawn face lies in front (_hidden_line_removal). A segment belongs to no face, so every
    face may hide it, the faces of a part it runs through included: a segment that starts
    inside a closed part is hidden until it leaves the part's outline."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    empty = np.zeros((0, 2))
    if len(a) == 0:
        return np.zeros(0, dtype=np.int64), empty, empty
    ones = np.ones((len(a), 1))
    c0 = np.concatenate([a, ones], axis=1) @ np.asarray(mvp, dtype=np.float64).T
    c1 = np.concatenate([b, ones], axis=1) @ np.asarray(mvp, dtype=np.float64).T
    t0, t1 = _clip_segments(c0, c1)
    src = np.nonzero(t1 > t0)[0]
    c0, c1, t0, t1 = c0[src], c1[src], t0[src], t1[src]
    ca = c0 + t0[:, None] * (c1 - c0)
    cb = c0 + t1[:, None] * (c1 - c0)
    W, H = projected.width, projected.height
    p0, p1 = page_xy(ca[:, [0, 1, 3]], W, H), page_xy(cb[:, [0, 1, 3]], W, H)
    z0 = depth_of(ca, projected.perspective, projected.near)
    z1 = depth_of(cb, projected.perspective, projected.near)
    none = np.zeros(0, dtype=np.int64)
    if len(src) == 0:
        return none, empty, empty
    if len(projected.tri) == 0:
        seg, lo, hi = np.arange(len(src)), np.zeros(len(src)), np.ones(len(src))
    else:
        planes = depth_planes(projected.tri, projected.depth)
        seg, lo, hi = _hidden_line_removal(scene, projected, planes, depth_eps(projected.depth), p0, p1, z0, z1,
                                           none, none)
    q0, q1 = _piece_ends(p0, p1, seg, lo, hi)
    long = rows_norm(q1 - q0) > MIN_LINE_PX
    return src[seg[long]], q0[long], q1[long]


def _single_lines(hidden: dict[str, list[Any]]) -> dict[str, list[Any]]:
    """The hidden lines, each page line drawn once: where several lie on one line (the two
    long edges of a face seen edge-on, in a front or top view of a CAD part) their dashes
    would fall out of step and look solid. On the GRID (snap-rounded overlays, which also
    dissolve lines a rounding apart) each kind keeps what no kind before it (silhouettes
    first, KINDS reversed) already draws, merged into polylines. (A hidden line under a
    visible one is left to the visible stroke painted over it: subtracting every visible
    line cost seconds on large parts.)"""
    return _drawn_once(hidden, None)[0]


def _drawn_once(hidden: dict[str, list[Any]], taken: Any) -> tuple[dict[str, list[Any]], Any]:
    """_single_lines' work: each kind (silhouettes first) less what `taken` (a geometry or
    None) and the kinds before it draw, merged into polylines; returns (the lines by kind,
    taken with them)."""
    out: dict[str, list[Any]] = {k: [] for k in KINDS}
    for kind in reversed(KINDS):
        if not hidden[kind]:
            continue
        mine = shapely.union_all(np.asarray(hidden[kind], dtype=object), grid_size=GRID)
        if taken is not None:
            mine = shapely.difference(mine, taken, grid_size=GRID)
        parts = shapely.get_parts(mine)
        parts = parts[(shapely.get_type_id(parts) == 1) & (shapely.length(parts) > MIN_LINE_PX)]
        if len(parts) == 0:
            continue
        merged = shapely.line_merge(shapely.multilinestrings(parts))
        out[kind] = list(shapely.get_parts(merged))
        taken = merged if taken is None else shapely.union(taken, merged, grid_size=GRID)
    return out, taken


def _visible_pieces(scene: Scene, projected: Projected, planes: Floats, eps: float, p0: Floats, p1: Floats,
                    z0: Floats, z1: Floats, inc_e: Ints, inc_f: Ints, layering: Layering | None,
                    visible: tuple[Geoms, Ints, Bools] | None = None) -> tuple[Ints, Floats, Floats]:
    """The visible parameter intervals (segment, t0, t1) of the page segments, sorted, with
    the depth layers' covers taken away (layers.py) where the scene was resolved in layers.
    Given the fragments (`visible`), the segments whose drawn faces are all untied are read
    from those faces' fragments (_along_fragments), and only the others are tested against
    the triangles (and covers)."""
    if visible is not None:
        alone = _untied_segments(projected, visible[2], len(p0), inc_e, inc_f, len(scene.faces))
        if alone.any():
            rest = np.flatnonzero(~alone)
            a_seg, a_lo, a_hi = _along_fragments(visible[0], visible[1], p0, p1, np.flatnonzero(alone), inc_e, inc_f)
            r_seg, r_lo, r_hi = np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
            if len(rest):
                m = ~alone[inc_e]
                local = np.full(len(p0), -1, dtype=np.int64)
                local[rest] = np.arange(len(rest))
                r_seg, r_lo, r_hi = _visible_pieces(scene, projected, planes, eps, p0[rest], p1[rest], z0[rest],
                                                    z1[rest], local[inc_e[m]], inc_f[m], layering)
                r_seg = rest[r_seg]
            seg = np.concatenate([a_seg, r_seg])
            lo, hi = np.concatenate([a_lo, r_lo]), np.concatenate([a_hi, r_hi])
            o = np.lexsort((lo, seg))
            return seg[o], lo[o], hi[o]
    seg_layer = None
    if layering is not None:
        # a segment lies in the layer of the faces it belongs to (faces that share a point
        # cannot be a layer apart); those of no layer are tried against every triangle
        face_layer = np.full(len(scene.faces), np.iinfo(np.int64).max)
        ok = layering.layer >= 0
        np.minimum.at(face_layer, projected.tri_face[ok], layering.layer[ok])
        seg_layer = np.full(len(p0), np.iinfo(np.int64).max)
        np.minimum.at(seg_layer, inc_e, face_layer[inc_f])
        seg_layer[seg_layer == np.iinfo(np.int64).max] = -1
    vis_seg, vis_lo, vis_hi = _hidden_line_removal(scene, projected, planes, eps, p0, p1, z0, z1, inc_e, inc_f,
                                                   layering, seg_layer)
    if layering is not None and seg_layer is not None:  # (both or neither)
        # a segment on a face of its own layer whose triangles are all buried (each inside a
        # block of layers in front) lies inside those blocks: all of it would be cut away
        tri_ok = layering.layer >= 0
        f = projected.tri_face
        face_buried = np.zeros(len(scene.faces), dtype=bool)
        face_buried[f[tri_ok]] = True
        np.logical_and.at(face_buried, f, layering.buried & (layering.layer == face_layer[f]))
        buried = np.zeros(len(p0), dtype=bool)
        buried[inc_e[face_buried[inc_f] & (face_layer[inc_f] == seg_layer[inc_e])]] = True
        keep = ~buried[vis_seg]
        vis_seg, vis_lo, vis_hi = _behind_layers(layering, seg_layer, p0, p1, vis_seg[keep], vis_lo[keep], vis_hi[keep])
    return vis_seg, vis_lo, vis_hi


def _untied_segments(projected: Projected, untied: Bools, n_seg: int, inc_e: Ints, inc_f: Ints,
                     n_faces: int) -> Bools:
    """Per segment: every face of its own that has render triangles has them all untied
    (visibility.Fragments.untied: no occluder within a depth tie of them), and it has at
    least one. Faces culled as back faces have none; a triangle that visibility never met
    (off the page, or too small to show) or culled before the exact stage is not untied, and
    its segments are not read from fragments."""
    face_ok = np.ones(n_faces, dtype=bool)
    np.logical_and.at(face_ok, projected.tri_face, untied)
    drawn = np.zeros(n_faces, dtype=bool)
    drawn[projected.tri_face] = True
    d = drawn[inc_f]
    out = np.zeros(n_seg, dtype=bool)
    out[inc_e[d]] = True
    np.logical_and.at(out, inc_e[d], face_ok[inc_f[d]])
    return out


def _along_fragments(geoms: Geoms, owner: Ints, p0: Floats, p1: Floats, segs: Ints, inc_e: Ints,
                     inc_f: Ints) -> tuple[Ints, Floats, Floats]:
    """The visible intervals (segment, t0, t1) of segments `segs`, read from the visible
    fragments `geoms` of their own faces (`owner`: each fragment's face): a point of a face's
    edge shows exactly where the face shows beside it (what covers the point covers the face
    around it), so the visible part of a segment is where its faces' fragments have an edge
    along it (within ON_EDGE_PX of its line). Those edges' spans are merged per segment, gaps
    no longer than ON_EDGE_PX closed and ends that near a segment's end moved onto it, so
    chains join exactly (as _piece_ends does)."""
    want = np.zeros(len(p0), dtype=bool)
    want[segs] = True
    m = want[inc_e]
    order = np.argsort(inc_f[m], kind="stable")
    f_sorted, e_sorted = inc_f[m][order], inc_e[m][order]
    mine = np.flatnonzero(is_in(owner, f_sorted))  # (the fragments of the faces asked for)
    geoms, owner = geoms[mine], owner[mine]
    rings, ring_of = shapely.get_rings(geoms, return_index=True)
    xy, at = shapely.get_coordinates(rings, return_index=True)
    k = np.flatnonzero(at[:-1] == at[1:])
    face = owner[ring_of[at[k]]]
    # every fragment edge against every segment of its face
    first = np.searchsorted(f_sorted, face, "left")
    n = np.searchsorted(f_sorted, face, "right") - first
    ei = np.repeat(k, n)
    si = e_sorted[np.repeat(first, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))]
    d = (p1 - p0)[si]
    L2 = np.einsum("ij,ij->i", d, d)
    L = np.sqrt(L2)
    wa, wb = xy[ei] - p0[si], xy[ei + 1] - p0[si]
    near = (np.abs(d[:, 0] * wa[:, 1] - d[:, 1] * wa[:, 0]) <= ON_EDGE_PX * L) & \
           (np.abs(d[:, 0] * wb[:, 1] - d[:, 1] * wb[:, 0]) <= ON_EDGE_PX * L) & (L > 0)
    si, d, L2, L, wa, wb = si[near], d[near], L2[near], L[near], wa[near], wb[near]
    ta, tb = np.einsum("ij,ij->i", wa, d) / L2, np.einsum("ij,ij->i", wb, d) / L2
    lo, hi = np.clip(np.minimum(ta, tb), 0.0, 1.0), np.clip(np.maximum(ta, tb), 0.0, 1.0)
    span = (hi - lo) * L > ON_EDGE_PX
    si, lo, hi = si[span], lo[span], hi[span]
    # the union of the spans, per segment: the complement of their complement, less its
    # gaps no longer than ON_EDGE_PX (and those before the start or after the end)
    local = np.full(len(p0), -1, dtype=np.int64)
    local[segs] = np.arange(len(segs))
    g_seg, g_lo, g_hi = _visible_intervals(len(segs), local[si], lo, hi)
    Ls = rows_norm(p1[segs] - p0[segs])
    wide = (g_hi - g_lo) * Ls[g_seg] > ON_EDGE_PX
    v_seg, v_lo, v_hi = _visible_intervals(len(segs), g_seg[wide], g_lo[wide], g_hi[wide])
    return segs[v_seg], v_lo, v_hi


def _piece_ends(p0: Floats, p1: Floats, seg: Ints, lo: Floats, hi: Floats) -> tuple[Floats, Floats]:
    """The page ends of the pieces [lo, hi] of segments `seg`: exact endpoints where a piece
    reaches an uncut vertex, so chains join bit-exactly (and a hidden piece meets the visible
    one beside it at the same point, both computed from the same t)."""
    q0 = p0[seg] + lo[:, None] * (p1 - p0)[seg]
    q1 = p0[seg] + hi[:, None] * (p1 - p0)[seg]
    q0 = np.where((lo == 0)[:, None], p0[seg], q0)
    q1 = np.where((hi == 1)[:, None], p1[seg], q1)
    return q0, q1


def _chain(out: dict[str, list[Any]], kind: Ints, idx: Ints, q0: Floats, q1: Floats, part: Ints | None = None,
           owners: dict[str, list[int]] | None = None) -> dict[str, list[Any]]:
    """`out` (kind -> lines) with the segments q0[k] -> q1[k] (page units) of each kind,
    kind[idx], chained into LineStrings by shapely.line_merge (in KINDS order). Given each
    segment's part (and `owners`), chained per part, parts in order, and each line's part
    recorded in owners[kind]. Returns `out`."""
    for ki, name in enumerate(KINDS):
        m = kind[idx] == ki
        if not m.any():
            continue
        if part is None or owners is None:
            coords = np.stack([q0[m], q1[m]], axis=1)
            merged = shapely.line_merge(shapely.multilinestrings(shapely.linestrings(coords)))
            out[name] = list(shapely.get_parts(merged))
            continue
        sel = np.nonzero(m)[0]
        out[name], owners[name] = chain_by_part(q0[sel], q1[sel], part[sel])
    return out


def chain_by_part(q0: Floats, q1: Floats, part: Ints) -> tuple[list[Any], list[int]]:
    """The segments q0[k] -> q1[k] chained into LineStrings by shapely.line_merge, part by part
    (parts in order, each part's segments in their order), and each line's part. One stable
    sort by part, then a slice per part (a loop over parts, not over segments)."""
    order = np.argsort(part, kind="stable")
    parts, start = np.unique(part[order], return_index=True)
    end = np.append(start[1:], len(order))
    lines: list[Any] = []
    owners: list[int] = []
    for p, s, e in zip(parts.tolist(), start.tolist(), end.tolist()):
        k = order[s:e]
        got = list(shapely.get_parts(shapely.line_merge(shapely.multilinestrings(
            shapely.linestrings(np.stack([q0[k], q1[k]], axis=1))))))
        lines += got
        owners += [int(p)] * len(got)
    return lines, owners


def _candidates(tri: Floats, p0: Floats, p1: Floats, layering: Layering | None,
                seg_layer: Ints | None) -> tuple[Ints, Ints]:
    """(segment, triangle) pairs to test: boxes that overlap (an STRtree; for a few
    segments, every box against every box in numpy, BRUTE_PAIRS at a time: building the
    tree of every triangle's box costs more). With layers, a
    segment of a layer meets only its own layer's triangles here (those in front of its layer
    are taken away afterwards, _behind_layers), and the triangles of no layer as before."""
    lo_t, hi_t = rows_min(tri), rows_max(tri)
    slo, shi = np.minimum(p0, p1), np.maximum(p0, p1)
    if (layering is None or seg_layer is None) and len(p0) * len(tri) <= BRUTE_LIMIT:
        out_s, out_t = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        step = max(1, BRUTE_PAIRS // max(len(tri), 1))
        for first in range(0, len(p0), step):
            b = slice(first, first + step)
            meet = ((lo_t[None, :, 0] <= shi[b, None, 0]) & (hi_t[None, :, 0] >= slo[b, None, 0])
                    & (lo_t[None, :, 1] <= shi[b, None, 1]) & (hi_t[None, :, 1] >= slo[b, None, 1]))
            hit_s, hit_t = np.nonzero(meet)
            out_s.append(hit_s + first)
            out_t.append(hit_t)
        return np.concatenate(out_s), np.concatenate(out_t)
    boxes = shapely.box(slo[:, 0], slo[:, 1], shi[:, 0], shi[:, 1])
    if layering is None or seg_layer is None:  # (both or neither)
        s_all, t_all = threads.query(shapely.STRtree(shapely.box(lo_t[:, 0], lo_t[:, 1], hi_t[:, 0], hi_t[:, 1])), boxes)
        return s_all, t_all
    layer = layering.layer
    out_s, out_t = [], []
    for among, segs in ((layer < 0, np.arange(len(p0))), (layer >= 0, np.nonzero(seg_layer < 0)[0])):
        sub = np.nonzero(among)[0]
        if len(sub) and len(segs):
            s, t = threads.query(shapely.STRtree(shapely.box(lo_t[sub, 0], lo_t[sub, 1], hi_t[sub, 0], hi_t[sub, 1])), boxes[segs])
            out_s.append(segs[s])
            out_t.append(sub[t])
    # a layer's own triangles, for each of its segments (layers are small)
    order = np.argsort(layer, kind="stable")
    ls = layer[order]
    segs = np.nonzero(seg_layer >= 0)[0]
    a = np.searchsorted(ls, seg_layer[segs], "left")
    n = np.searchsorted(ls, seg_layer[segs], "right") - a
    s = np.repeat(segs, n)
    t = order[np.repeat(a, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))]
    out_s.append(s)
    out_t.append(t)
    return np.concatenate(out_s), np.concatenate(out_t)


def _behind_layers(layering: Layering, seg_layer: Ints, p0: Floats, p1: Floats, seg: Ints, lo: Floats,
                   hi: Floats) -> tuple[Ints, Floats, Floats]:
    """The visible intervals of segments in layers, less what the layers in front cover: each
    of the covers their layer takes away (Layering.fronts): the largest first (the union of
    the chunks in front: it leaves the least to cut), then the others in one pass (each piece
    against each of them; a piece keeps what none holds); the segments of no layer as they
    are."""
    cols = np.full((len(seg), layering.fronts.shape[1]), -1, dtype=np.int64)
    mine = seg_layer[seg] >= 0
    cols[mine] = layering.fronts[seg_layer[seg][mine]]
    K = cols.shape[1] - 1
    for c0, c1 in ((K, K + 1), (0, K)):  # the largest cover, then the others
        r, k = np.nonzero(cols[:, c0:c1] >= 0)
        k = k + c0
        if len(r) == 0:
            continue
        s = seg[r]
        a = p0[s] + lo[r, None] * (p1 - p0)[s]
        b = p0[s] + hi[r, None] * (p1 - p0)[s]
        src, u0, u1 = _outside_covers(layering.covers, cols[r, k], a, b)
        # what each cover holds of its piece (the rest of [0, 1]), then what none holds
        held, h0, h1 = _visible_intervals(len(r), src, u0, u1)
        piece, v0, v1 = _visible_intervals(len(seg), r[held], h0, h1)
        # pieces no cover touched keep their exact ends
        span = (hi - lo)[piece]
        t_lo = np.where(v0 == 0.0, lo[piece], lo[piece] + v0 * span)
        t_hi = np.where(v1 == 1.0, hi[piece], lo[piece] + v1 * span)
        seg, lo, hi, cols = seg[piece], np.clip(t_lo, 0.0, 1.0), np.clip(t_hi, 0.0, 1.0), cols[piece]
    o = np.lexsort((lo, seg))
    return seg[o], lo[o], hi[o]


def _outside_covers(covers: Geoms, which: Ints, a: Floats, b: Floats) -> tuple[Ints, Floats, Floats]:
    """The pieces of page segments a -> b outside polygons covers[which] (closed: what runs
    along a cover's edge is inside), as (segment, u0, u1) with u along a -> b, in order. The
    segment's crossings with its cover's edges cut it (the (segment, edge) pairs by an STRtree
    over boxes, every cover moved apart from the others along x, so a segment meets only its
    own cover's edges), and each piece between cuts is kept if its midpoint lies outside."""
    used, local = np.unique(which, return_inverse=True)
    polys = covers[used]
    shapely.prepare(polys)
    parts, part_of = shapely.get_parts(polys, return_index=True)
    rings, ring_of = shapely.get_rings(parts, return_index=True)
    xy, at = shapely.get_coordinates(rings, return_index=True)
    edge = np.nonzero(at[:-1] == at[1:])[0]
    e0, e1, e_cov = xy[edge], xy[edge + 1], part_of[ring_of[at[edge]]]
    # boxes of edges and segments, cover c moved by c * shift along x
    lo = np.minimum(np.minimum(a, b).min(axis=0, initial=np.inf), xy.min(axis=0, initial=np.inf))
    hi = np.maximum(np.maximum(a, b).max(axis=0, initial=-np.inf), xy.max(axis=0, initial=-np.inf))
    pad = COVER_PAD_PX
    shift = float(hi[0] - lo[0]) + 4.0 * pad + 1.0
    ex = np.minimum(e0[:, 0], e1[:, 0]) + e_cov * shift
    sx = np.minimum(a[:, 0], b[:, 0]) + local * shift
    tree = shapely.STRtree(shapely.box(ex - pad, np.minimum(e0[:, 1], e1[:, 1]) - pad,
                                       ex + np.abs(e1[:, 0] - e0[:, 0]) + pad, np.maximum(e0[:, 1], e1[:, 1]) + pad))
    s, e = threads.query(tree, shapely.box(sx - pad, np.minimum(a[:, 1], b[:, 1]) - pad,
                                           sx + np.abs(b[:, 0] - a[:, 0]) + pad, np.maximum(a[:, 1], b[:, 1]) + pad))
    # where segment s crosses edge e: a + t (b - a) = e0 + v (e1 - e0)
    d, f, w = (b - a)[s], (e1 - e0)[e], (e0[e] - a[s])
    den = d[:, 0] * f[:, 1] - d[:, 1] * f[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * f[:, 1] - w[:, 1] * f[:, 0]) / den
        v = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / den
    cross = np.isfinite(t) & (v >= -CUT_SLACK) & (v <= 1.0 + CUT_SLACK) & (t > 0.0) & (t < 1.0)
    # (an edge along the segment: its ends cut it; extra cuts only split a piece in two)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), TINY)
    t0 = np.einsum("ij,ij->i", w, d) / dd
    t1 = np.einsum("ij,ij->i", e1[e] - a[s], d) / dd
    along = ~cross & (np.abs(den) <= ALONG_SINE * np.sqrt(dd * np.maximum(np.einsum("ij,ij->i", f, f), TINY)))
    n = len(a)
    cut_s = np.concatenate([np.arange(n), np.arange(n), s[cross], s[along], s[along]])
    cut_t = np.clip(np.concatenate([np.zeros(n), np.ones(n), t[cross], t0[along], t1[along]]), 0.0, 1.0)
    o = np.lexsort((cut_t, cut_s))
    cut_s, cut_t = cut_s[o], cut_t[o]
    piece = np.nonzero((cut_s[1:] == cut_s[:-1]) & (cut_t[1:] > cut_t[:-1]))[0]
    ps, u0, u1 = cut_s[piece], cut_t[piece], cut_t[piece + 1]
    mid = a[ps] + (0.5 * (u0 + u1))[:, None] * (b - a)[ps]
    out = ~shapely.intersects_xy(polys[local[ps]], mid[:, 0], mid[:, 1])
    ps, u0, u1 = ps[out], u0[out], u1[out]
    if len(ps) == 0:  # every piece inside its cover
        return ps, u0, u1
    # pieces that meet end to end (cut where the cover only touched) joined again
    start = np.concatenate([[True], (ps[1:] != ps[:-1]) | (u0[1:] != u1[:-1])])
    first = np.nonzero(start)[0]
    last = np.append(first[1:], len(ps)) - 1
    return ps[first], u0[first], u1[last]


def _hidden_line_removal(scene: Scene, projected: Projected, planes: Floats, eps: float, p0: Floats,
                         p1: Floats, z0: Floats, z1: Floats, inc_e: Ints, inc_f: Ints,
                         layering: Layering | None = None,
                         seg_layer: Ints | None = None) -> tuple[Ints, Floats, Floats]:
    """Visible parameter intervals (segment, t0, t1) of page segments with affine depth.
    The triangles' edge lines (shared_edge_halfplanes) are made for the candidate triangles
    only: where few segments are left to this pass, they meet few triangles."""
    tri, dep = projected.tri, projected.depth
    good = np.logical_and.reduce(np.isfinite(planes), axis=1)
    si, tj = _candidates(tri, p0, p1, layering, seg_layer)
    k = good[tj] & (rows_min(dep)[tj] < np.maximum(z0, z1)[si] - eps)
    si, tj = si[k], tj[k]
    # a face never hides its own edges (nor the intersection lines it makes)
    k = ~_own_face(len(p0), inc_e, inc_f, si, projected.tri_face[tj], len(scene.faces))
    si, tj = si[k], tj[k]
    used, at = _rows_used(len(tri), tj)
    lines, planes, tj = shared_edge_halfplanes(tri[used]), planes[used], at[tj]
    H_lo, H_hi, H_seg = [np.zeros(0)], [np.zeros(0)], [np.zeros(0, dtype=np.int64)]
    for s in range(0, len(si), CHUNK):
        ii, jj = si[s:s + CHUNK], tj[s:s + CHUNK]
        q0, q1 = p0.take(ii, axis=0), p1.take(ii, axis=0)
        lo, hi = _inside_triangle(lines, jj, q0, q1, np.zeros(len(ii)), np.ones(len(ii)), ties=True)
        P = planes.take(jj, axis=0)
        g0 = z0[ii] - (P[:, 0] * q0[:, 0] + P[:, 1] * q0[:, 1] + P[:, 2]) - eps
        g1 = z1[ii] - (P[:, 0] * q1[:, 0] + P[:, 1] * q1[:, 1] + P[:, 2]) - eps
        a_, b_ = _interval(g0, g1)
        lo, hi = np.maximum(lo, a_), np.minimum(hi, b_)
        length = rows_norm(q1 - q0)
        with np.errstate(invalid="ignore"):  # empty intervals can be (inf, 1) on 0-length ends
            hit = (hi > lo) & ((hi - lo) * length > MIN_HIDDEN_PX)
        H_lo.append(lo[hit])
        H_hi.append(hi[hit])
        H_seg.append(ii[hit])
    return _visible_intervals(len(p0), np.concatenate(H_seg), np.concatenate(H_lo), np.concatenate(H_hi))


def _rows_used(n: int, *idx: Ints) -> tuple[Ints, Ints]:
    """The distinct rows below n that the index arrays name, in order, and each row's place
    among them (by a mask: no sort)."""
    mask = np.zeros(n, dtype=bool)
    for k in idx:
        mask[k] = True
    return np.flatnonzero(mask), np.cumsum(mask) - 1


def _own_face(n_seg: int, inc_e: Ints, inc_f: Ints, seg: Ints, face: Ints, n_faces: int) -> Bools:
    """Per (segment, face) pair: the face is one the segment's edge belongs to (incidences
    (inc_e, inc_f)). A segment has one or two such faces, a few at a non-manifold edge: they
    are laid out in a row per segment and compared, with no set operation over the pairs;
    past OWN_SLOTS of them, a sorted lookup."""
    count = np.bincount(inc_e, minlength=n_seg)
    width = int(count.max()) if len(count) else 0
    if width > OWN_SLOTS:
        key = distinct(inc_e.astype(np.int64) * (n_faces + 1) + inc_f)
        mine: Bools = is_in(seg.astype(np.int64) * (n_faces + 1) + face, key)
        return mine
    order = np.argsort(inc_e, kind="stable")
    e, f = inc_e[order], inc_f[order]
    col = np.arange(len(e)) - np.searchsorted(e, e)
    table = np.full((n_seg, max(width, 1)), -1, dtype=np.int64)
    table[e, col] = f
    rows = table[seg]
    mine = rows[:, 0] == face
    for c in range(1, width):
        mine |= rows[:, c] == face
    return mine


def _complement(n_seg: int, seg: Ints, lo: Floats, hi: Floats) -> tuple[Ints, Floats, Floats]:
    """Complement in [0, 1] of disjoint intervals (seg, lo, hi), per segment of `n_seg`: the
    gaps before, between and after each segment's intervals, the whole of segments that have
    none. Every end is a copy of an interval's end (no arithmetic), so a piece of the
    complement meets its neighbours exactly."""
    o = np.lexsort((lo, seg))
    seg, lo, hi = seg[o], lo[o], hi[o]
    first = np.concatenate([[True], seg[1:] != seg[:-1]]) if len(seg) else np.zeros(0, bool)
    last = np.concatenate([seg[1:] != seg[:-1], [True]]) if len(seg) else np.zeros(0, bool)
    head = first & (lo > 0)
    between = ~first[1:] & (lo[1:] > hi[:-1])
    tail = last & (hi < 1)
    untouched = _not_in(n_seg, seg)
    out_seg = np.concatenate([seg[head], seg[1:][between], seg[tail], untouched])
    out_lo = np.concatenate([np.zeros(head.sum()), hi[:-1][between], hi[tail], np.zeros(len(untouched))])
    out_hi = np.concatenate([lo[head], lo[1:][between], np.ones(tail.sum()), np.ones(len(untouched))])
    o = np.lexsort((out_lo, out_seg))
    return out_seg[o], out_lo[o], out_hi[o]


def _not_in(n: int, idx: Ints) -> Ints:
    """np.setdiff1d(np.arange(n), idx), by a mask: the indices below n that idx lacks."""
    m = np.ones(n, dtype=bool)
    m[idx] = False
    return np.flatnonzero(m)


def _visible_intervals(n_seg: int, seg: Ints, lo: Floats, hi: Floats) -> tuple[Ints, Floats, Floats]:
    """Complement in [0, 1] of the union of hidden intervals, per segment (vectorised)."""
    order = np.lexsort((lo, seg))
    seg, lo, hi = seg[order], lo[order], hi[order]
    # running max of hi within each segment, exactly: a scan in doubling steps (after the step
    # of width w, each interval holds the max over the w before it and itself, within its
    # segment), as many as the most intervals a segment has take
    reach = hi.copy()
    w = 1
    while w < len(seg):
        same_w = seg[w:] == seg[:-w]
        if not same_w.any():
            break
        reach[w:] = np.where(same_w, np.maximum(reach[w:], reach[:-w]), reach[w:])
        w *= 2
    prev = np.concatenate([[-1.0], reach[:-1]])
    same = np.concatenate([[False], seg[1:] == seg[:-1]])
    prev = np.where(same, prev, 0.0)
    # gap before interval k: from prev to lo[k]
    gap = lo > prev
    g_seg, g_lo, g_hi = seg[gap], prev[gap], lo[gap]
    # tail after each segment's last interval
    last = np.concatenate([seg[1:] != seg[:-1], [True]]) if len(seg) else np.zeros(0, bool)
    t_seg, t_lo = seg[last], reach[last]
    tail = t_lo < 1.0
    untouched = _not_in(n_seg, seg)
    all_seg = np.concatenate([g_seg, t_seg[tail], untouched])
    all_lo = np.concatenate([g_lo, t_lo[tail], np.zeros(len(untouched))])
    all_hi = np.concatenate([g_hi, np.ones(tail.sum()), np.ones(len(untouched))])
    o = np.lexsort((all_lo, all_seg))
    return all_seg[o], all_lo[o], all_hi[o]
