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
"""

from __future__ import annotations

import numpy as np
import shapely

from vecillus.scene import edge_keys
from vecillus.projection import clip_planes, depth_of, page_xy
from vecillus.visibility import depth_planes, edge_halfplanes

KINDS = ("crease", "boundary", "silhouette")  # painting order: heaviest on top
CHUNK = 1_000_000


def feature_edges(scene, projected, crease_angle):
    """Edges to draw: (vertex pairs (E, 2), kind index (E,), incident (edge, face) pairs)."""
    F = scene.faces
    vid = scene.vertex_id
    a = vid[F]
    b = a[:, [1, 2, 0]]
    lo, hi = np.minimum(a, b).reshape(-1), np.maximum(a, b).reshape(-1)
    face = np.repeat(np.arange(len(F)), 3)
    part = scene.part[face]
    forward = (a.reshape(-1) == lo)  # this face traverses the edge low -> high
    corner = np.tile(np.arange(3), len(F))
    va = F.reshape(-1)  # actual vertex indices of the directed edge
    vb = F[:, [1, 2, 0]].reshape(-1)
    key = edge_keys(part, lo, hi, int(vid.max()) + 1)
    _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    order = np.argsort(inv, kind="stable")
    first = np.zeros(len(counts), dtype=np.int64)
    first[1:] = np.cumsum(counts)[:-1]
    h0 = order[first]  # first half-edge of each edge
    E = len(counts)
    kind = np.full(E, -1)
    front = projected.front
    drawn = projected.drawn
    kind[(counts == 1) & drawn[face[h0]]] = KINDS.index("boundary")
    two = np.nonzero(counts == 2)[0]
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
    many = counts > 2
    kind[many] = KINDS.index("crease")
    draw = np.nonzero(kind >= 0)[0]
    seg = np.stack([va[h0[draw]], vb[h0[draw]]], axis=1)
    # (edge, face) incidences for the drawn edges, to keep a face from hiding its own edges
    remap = np.full(E, -1)
    remap[draw] = np.arange(len(draw))
    inc_e = remap[inv]
    m = inc_e >= 0
    return seg, kind[draw], inc_e[m], face[m]


def _clip_segments(c0, c1):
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


def _interval(h0, h1):
    """Where h0 + t (h1 - h0) > 0 for t in R: (lo, hi), possibly empty (lo >= hi)."""
    dh = h1 - h0
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = -h0 / dh
    lo = np.where(dh > 0, ts, -np.inf)
    hi = np.where(dh < 0, ts, np.inf)
    flat = dh == 0
    lo = np.where(flat & (h0 <= 0), np.inf, lo)
    return lo, hi


def visible_lines(scene, projected, crease_angle):
    """Visible feature lines per kind: dict kind -> list of shapely LineStrings (page units)."""
    seg, kind, inc_e, inc_f = feature_edges(scene, projected, crease_angle)
    out = {k: [] for k in KINDS}
    if len(seg) == 0:
        return out
    c0, c1 = projected.clip[seg[:, 0]], projected.clip[seg[:, 1]]
    t0, t1 = _clip_segments(c0, c1)
    ok = t1 > t0
    seg, kind, c0, c1, t0, t1 = seg[ok], kind[ok], c0[ok], c1[ok], t0[ok], t1[ok]
    remap = np.full(len(ok), -1)
    remap[np.nonzero(ok)[0]] = np.arange(ok.sum())
    inc_e = remap[inc_e]
    m = inc_e >= 0
    inc_e, inc_f = inc_e[m], inc_f[m]
    a = c0 + t0[:, None] * (c1 - c0)
    b = c0 + t1[:, None] * (c1 - c0)
    W, H = projected.width, projected.height
    p0 = page_xy(a[:, [0, 1, 3]], W, H)
    p1 = page_xy(b[:, [0, 1, 3]], W, H)
    z0 = depth_of(a, projected.perspective, projected.near)
    z1 = depth_of(b, projected.perspective, projected.near)
    # the segments' ends that were not cut keep their exact vertex positions for chaining
    tri, dep = projected.tri, projected.depth
    planes = depth_planes(tri, dep)
    lines = edge_halfplanes(tri)
    good = np.isfinite(planes).all(axis=1)
    drange = max(float(dep.max() - dep.min()), 1e-300)
    eps = 1e-9 * max(drange, float(np.abs(dep).max()))
    lo_t, hi_t = tri.min(axis=1), tri.max(axis=1)
    tree = shapely.STRtree(shapely.box(lo_t[:, 0], lo_t[:, 1], hi_t[:, 0], hi_t[:, 1]))
    slo, shi = np.minimum(p0, p1), np.maximum(p0, p1)
    si, tj = tree.query(shapely.box(slo[:, 0], slo[:, 1], shi[:, 0], shi[:, 1]))
    k = good[tj] & (dep.min(axis=1)[tj] < np.maximum(z0, z1)[si] - eps)
    si, tj = si[k], tj[k]
    # drop (edge, own face) pairs
    own = np.unique(inc_e.astype(np.int64) * (len(scene.faces) + 1) + inc_f)
    key = si.astype(np.int64) * (len(scene.faces) + 1) + projected.tri_face[tj]
    k = ~np.isin(key, own)
    si, tj = si[k], tj[k]
    H_lo, H_hi, H_seg = [], [], []
    for s in range(0, len(si), CHUNK):
        ii, jj = si[s:s + CHUNK], tj[s:s + CHUNK]
        lo = np.zeros(len(ii))
        hi = np.ones(len(ii))
        q0, q1 = p0[ii], p1[ii]
        for e in range(3):
            L = lines[jj, e]
            h0 = L[:, 0] * q0[:, 0] + L[:, 1] * q0[:, 1] + L[:, 2]
            h1 = L[:, 0] * q1[:, 0] + L[:, 1] * q1[:, 1] + L[:, 2]
            a_, b_ = _interval(h0, h1)
            lo, hi = np.maximum(lo, a_), np.minimum(hi, b_)
        P = planes[jj]
        g0 = z0[ii] - (P[:, 0] * q0[:, 0] + P[:, 1] * q0[:, 1] + P[:, 2]) - eps
        g1 = z1[ii] - (P[:, 0] * q1[:, 0] + P[:, 1] * q1[:, 1] + P[:, 2]) - eps
        a_, b_ = _interval(g0, g1)
        lo, hi = np.maximum(lo, a_), np.minimum(hi, b_)
        length = np.linalg.norm(q1 - q0, axis=1)
        hit = (hi - lo) * length > 1e-9
        H_lo.append(lo[hit])
        H_hi.append(hi[hit])
        H_seg.append(ii[hit])
    vis_seg, vis_lo, vis_hi = _visible_intervals(len(seg), np.concatenate(H_seg),
                                                 np.concatenate(H_lo), np.concatenate(H_hi))
    q0 = p0[vis_seg] + vis_lo[:, None] * (p1 - p0)[vis_seg]
    q1 = p0[vis_seg] + vis_hi[:, None] * (p1 - p0)[vis_seg]
    # exact endpoints where a piece reaches an uncut vertex, so chains join bit-exactly
    q0 = np.where((vis_lo == 0)[:, None], p0[vis_seg], q0)
    q1 = np.where((vis_hi == 1)[:, None], p1[vis_seg], q1)
    long = np.linalg.norm(q1 - q0, axis=1) > 1e-6
    vis_seg, q0, q1 = vis_seg[long], q0[long], q1[long]
    for ki, name in enumerate(KINDS):
        m = kind[vis_seg] == ki
        if not m.any():
            continue
        coords = np.stack([q0[m], q1[m]], axis=1)
        multi = shapely.multilinestrings(shapely.linestrings(coords))
        merged = shapely.line_merge(multi)
        out[name] = list(shapely.get_parts(merged))
    return out


def _visible_intervals(n_seg, seg, lo, hi):
    """Complement in [0, 1] of the union of hidden intervals, per segment (vectorised)."""
    order = np.lexsort((lo, seg))
    seg, lo, hi = seg[order], lo[order], hi[order]
    # running max of hi within each segment: offset by segment so one accumulate serves all
    reach = np.maximum.accumulate(hi + 2.0 * seg) - 2.0 * seg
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
    untouched = np.setdiff1d(np.arange(n_seg), seg)
    all_seg = np.concatenate([g_seg, t_seg[tail], untouched])
    all_lo = np.concatenate([g_lo, t_lo[tail], np.zeros(len(untouched))])
    all_hi = np.concatenate([g_hi, np.ones(tail.sum()), np.ones(len(untouched))])
    o = np.lexsort((all_lo, all_seg))
    return all_seg[o], all_lo[o], all_hi[o]
