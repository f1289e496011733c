"""Independent reference renderer for the acceptance tests (numpy only; never imports vecillus).

Two things, both written from the contract (tests/CONTRACT.md) and the conventions of
docs/architecture.md alone:

(a) ``zbuffer``: a point-sampled z-buffer.  Triangles are mapped with the camera's ``mvp`` to
    OpenGL clip space, clipped against the near plane (clip z >= -w) *before* the divide, then
    rasterised at pixel centres: page_x = (x+1)/2*W, page_y = (1-y)/2*H, pixel (r, c) has its
    centre at (c+0.5, r+0.5).  The depth test is on NDC z, nearer = smaller.  Back faces are
    culled only for closed parts (watertight and consistently wound once vertices are merged);
    open meshes are two-sided.  A face is front-facing when its projection winds
    counter-clockwise in NDC (the OpenGL convention); the test is the homogeneous determinant
    det[(x, y, w)_i], which is right even for faces that cross the near plane.

(b) ``feature_edges`` and ``visible_edge_samples``: silhouettes (an edge between a front- and a
    back-facing face), boundaries (an edge with one face) and creases (dihedral angle between
    face normals above 30 deg) on the vertex-merged mesh, sampled every 0.25 px along each
    projected edge (near-clipped in clip space, clipped to the page).  Visibility of a sample is
    decided from the z-buffer: a sample is hidden when a face other than the edge's own faces,
    found among the triangles the z-buffer shows in the 5x5 pixels around the sample, contains
    the sample (exact point-in-triangle test in page space) and lies in front of the edge there
    (its plane depth evaluated at the exact sample point is smaller than the edge's depth by
    more than a small tolerance scaled to the depth range).  Checking that the occluder really
    contains the sample, rather than trusting the one pixel holding it, keeps edges from
    being hidden by a neighbouring face's extended plane near corners and silhouettes.  The
    depth compared is linear in view depth: NDC z for an orthographic camera, clip w for a
    perspective one (1/w is affine in page space), so the tolerance means the same thing
    near and far.

Everything is vectorised over triangles / samples except the near-plane clip of the few
triangles that cross it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "to_clip",
    "is_closed",
    "merge_vertices",
    "homogeneous_facing",
    "cull_mask",
    "RasterTriangles",
    "Raster",
    "raster_triangles",
    "rasterize",
    "zbuffer",
    "FeatureEdges",
    "feature_edges",
    "EdgeSamples",
    "visible_edge_samples",
    "neighbourhood_ids",
    "is_perspective",
]


# ----------------------------------------------------------------------------- basics

def to_clip(vertices, mvp):
    """(V,3) model coordinates -> (V,4) clip coordinates (clip = mvp @ [x, y, z, 1])."""
    v = np.asarray(vertices, dtype=np.float64)
    m = np.asarray(mvp, dtype=np.float64).reshape(4, 4)
    vh = np.concatenate([v, np.ones((len(v), 1))], axis=1)
    return vh @ m.T


def is_perspective(mvp):
    m = np.asarray(mvp, dtype=np.float64).reshape(4, 4)
    return bool(np.abs(m[3, :3]).max() > 1e-12 * max(1.0, np.abs(m[3, 3])))


def ndc_to_page(ndc_xy, width, height):
    ndc_xy = np.asarray(ndc_xy, dtype=np.float64)
    out = np.empty_like(ndc_xy)
    out[..., 0] = (ndc_xy[..., 0] + 1.0) * 0.5 * width
    out[..., 1] = (1.0 - ndc_xy[..., 1]) * 0.5 * height
    return out


def merge_vertices(vertices, faces, digits=8):
    """Merge coincident vertices (relative rounding).  Returns (merged_vertices, merged_faces)
    with the face order unchanged."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(v) == 0:
        return v, f
    lo = v.min(axis=0)
    scale = float(np.ptp(v, axis=0).max()) or 1.0
    key = np.round((v - lo) / scale * 10.0 ** digits).astype(np.int64)
    uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    return v[first], inverse[f]


def is_closed(vertices, faces):
    """Watertight and consistently wound, after merging vertices (trimesh's own checks)."""
    import trimesh

    mv, mf = merge_vertices(vertices, faces)
    mesh = trimesh.Trimesh(mv, mf, process=False)
    mesh.merge_vertices()
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


def homogeneous_facing(clip, faces):
    """det[(x, y, w)_0; (x, y, w)_1; (x, y, w)_2] per face: > 0 front-facing (CCW in NDC)."""
    c = clip[np.asarray(faces, dtype=np.int64)]  # (F,3,4)
    m = c[:, :, [0, 1, 3]]
    return np.linalg.det(m)


def cull_mask(vertices, faces, two_sided=None, parts=None):
    """Per-face bool: True where back faces are culled.

    two_sided: None -> decide per part by `is_closed`; True -> nothing culled; False -> all
    culled; or an array of per-face bools (True = two-sided).  parts: optional per-face part id
    used when deciding automatically (each part judged on its own)."""
    faces = np.asarray(faces, dtype=np.int64)
    nf = len(faces)
    if two_sided is None:
        if parts is None:
            return np.full(nf, is_closed(vertices, faces))
        parts = np.asarray(parts)
        out = np.zeros(nf, dtype=bool)
        for p in np.unique(parts):
            sel = parts == p
            out[sel] = is_closed(vertices, faces[sel])
        return out
    if np.ndim(two_sided) == 0:
        return np.full(nf, not bool(two_sided))
    return ~np.asarray(two_sided, dtype=bool)


# ----------------------------------------------------------------------------- rasteriser

@dataclass
class RasterTriangles:
    """Screen-space triangles after near clipping (a clipped face may give two)."""

    page: np.ndarray  # (T,3,2) page coordinates
    ndc_z: np.ndarray  # (T,3)
    q: np.ndarray  # (T,3) quantity affine in page space: ndc z (ortho) or 1/w (persp)
    face: np.ndarray  # (T,) face index
    perspective: bool


@dataclass
class Raster:
    face: np.ndarray  # (H,W) int32 face index, -1 background
    depth: np.ndarray  # (H,W) float64 NDC z, +inf background
    tri: np.ndarray  # (H,W) int64 index into tris, -1 background
    tris: RasterTriangles
    width: int
    height: int


def _clip_polygon_near(poly):
    """Sutherland-Hodgman of a clip-space polygon (n,4) against z + w >= 0."""
    out = []
    n = len(poly)
    for i in range(n):
        a = poly[i]
        b = poly[(i + 1) % n]
        da = a[2] + a[3]
        db = b[2] + b[3]
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            t = da / (da - db)
            out.append(a + t * (b - a))
    return np.array(out) if out else np.zeros((0, 4))


def raster_triangles(vertices, faces, mvp, width, height, two_sided=None, parts=None):
    """Project, cull and near-clip all faces; return the screen-space triangles."""
    faces = np.asarray(faces, dtype=np.int64)
    clip = to_clip(vertices, mvp)
    persp = is_perspective(mvp)
    culled = cull_mask(vertices, faces, two_sided, parts)
    det = homogeneous_facing(clip, faces)
    keep = ~(culled & (det <= 0))
    fidx = np.nonzero(keep)[0]
    c = clip[faces[fidx]]  # (K,3,4)
    d = c[:, :, 2] + c[:, :, 3]
    inside_all = (d >= 0).all(axis=1)
    any_in = (d >= 0).any(axis=1)

    tri_clip = [c[inside_all]]
    tri_face = [fidx[inside_all]]
    extra_c, extra_f = [], []
    for k in np.nonzero(any_in & ~inside_all)[0]:
        poly = _clip_polygon_near(c[k])
        for j in range(1, len(poly) - 1):
            extra_c.append(np.stack([poly[0], poly[j], poly[j + 1]]))
            extra_f.append(fidx[k])
    if extra_c:
        tri_clip.append(np.array(extra_c))
        tri_face.append(np.array(extra_f, dtype=np.int64))
    tc = np.concatenate(tri_clip, axis=0) if tri_clip else np.zeros((0, 3, 4))
    tf = np.concatenate(tri_face) if tri_face else np.zeros(0, dtype=np.int64)
    w = tc[:, :, 3]
    w = np.where(np.abs(w) < 1e-300, 1e-300, w)
    ndc = tc[:, :, :3] / w[:, :, None]
    page = ndc_to_page(ndc[:, :, :2], width, height)
    q = 1.0 / w if persp else ndc[:, :, 2]
    return RasterTriangles(page=page, ndc_z=ndc[:, :, 2], q=q, face=tf, perspective=persp)


def _raster_core(tris: RasterTriangles, width, height, chunk=2_000_000):
    W, H = int(width), int(height)
    P = tris.page
    Z = tris.ndc_z
    T = len(P)
    depth = np.full(H * W, np.inf)
    tri_img = np.full(H * W, -1, dtype=np.int64)
    if T == 0:
        return depth.reshape(H, W), tri_img.reshape(H, W)
    x0, y0 = P[:, 0, 0], P[:, 0, 1]
    x1, y1 = P[:, 1, 0], P[:, 1, 1]
    x2, y2 = P[:, 2, 0], P[:, 2, 1]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    xmin = np.minimum(np.minimum(x0, x1), x2)
    xmax = np.maximum(np.maximum(x0, x1), x2)
    ymin = np.minimum(np.minimum(y0, y1), y2)
    ymax = np.maximum(np.maximum(y0, y1), y2)
    with np.errstate(invalid="ignore", over="ignore"):
        c0 = np.clip(np.ceil(xmin - 0.5), 0, W).astype(np.int64)
        c1 = np.clip(np.floor(xmax - 0.5), -1, W - 1).astype(np.int64)
        r0 = np.clip(np.ceil(ymin - 0.5), 0, H).astype(np.int64)
        r1 = np.clip(np.floor(ymax - 0.5), -1, H - 1).astype(np.int64)
    nc = np.maximum(c1 - c0 + 1, 0)
    nr = np.maximum(r1 - r0 + 1, 0)
    counts = nc * nr
    counts[~(np.abs(area) > 1e-12) | ~np.isfinite(area)] = 0
    order = np.nonzero(counts)[0]
    # chunk the triangles so that each chunk has at most ~`chunk` candidate pixels
    csum = np.cumsum(counts[order])
    start = 0
    while start < len(order):
        base = csum[start - 1] if start > 0 else 0
        stop = int(np.searchsorted(csum, base + chunk, side="right"))
        stop = max(stop, start + 1)
        ids = order[start:stop]
        start = stop
        cnt = counts[ids]
        rep = np.repeat(ids, cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ncr = nc[rep]
        rr = r0[rep] + offs // ncr
        cc = c0[rep] + offs % ncr
        px = cc + 0.5
        py = rr + 0.5
        ax, ay = x0[rep], y0[rep]
        bx, by = x1[rep], y1[rep]
        qx, qy = x2[rep], y2[rep]
        s = np.sign(area[rep])
        w0 = ((qx - bx) * (py - by) - (qy - by) * (px - bx)) * s
        w1 = ((ax - qx) * (py - qy) - (ay - qy) * (px - qx)) * s
        w2 = ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) * s
        inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
        if not inside.any():
            continue
        a = np.abs(area[rep])
        rep_i = rep[inside]
        z = (w0[inside] * Z[rep_i, 0] + w1[inside] * Z[rep_i, 1]
             + w2[inside] * Z[rep_i, 2]) / a[inside]
        pix = rr[inside] * W + cc[inside]
        srt = np.lexsort((rep_i, z, pix))
        pix_s = pix[srt]
        firsts = np.ones(len(pix_s), dtype=bool)
        firsts[1:] = pix_s[1:] != pix_s[:-1]
        sel = srt[firsts]
        p = pix[sel]
        zz = z[sel]
        better = zz < depth[p]
        depth[p[better]] = zz[better]
        tri_img[p[better]] = rep_i[sel][better]
    return depth.reshape(H, W), tri_img.reshape(H, W)


def rasterize(vertices, faces, mvp, width, height, two_sided=None, parts=None) -> Raster:
    tris = raster_triangles(vertices, faces, mvp, width, height, two_sided, parts)
    depth, tri_img = _raster_core(tris, width, height)
    face = np.full(tri_img.shape, -1, dtype=np.int32)
    hit = tri_img >= 0
    face[hit] = tris.face[tri_img[hit]]
    return Raster(face=face, depth=depth, tri=tri_img, tris=tris, width=int(width),
                  height=int(height))


def zbuffer(vertices, faces, mvp, width, height, two_sided=None, parts=None):
    """(face_id image int32 with -1 for background, NDC depth image with +inf background)."""
    r = rasterize(vertices, faces, mvp, width, height, two_sided, parts)
    return r.face, r.depth


def neighbourhood_ids(img, radius=1, fill=-1):
    """(H,W,(2r+1)^2) stack of the values in each pixel's (2r+1)x(2r+1) neighbourhood."""
    H, W = img.shape
    pad = np.full((H + 2 * radius, W + 2 * radius), fill, dtype=img.dtype)
    pad[radius:radius + H, radius:radius + W] = img
    out = [pad[radius + dr:radius + dr + H, radius + dc:radius + dc + W]
           for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1)]
    return np.stack(out, axis=-1)


# ----------------------------------------------------------------------------- feature edges

@dataclass
class FeatureEdges:
    a: np.ndarray  # (E,3) model-space endpoints
    b: np.ndarray  # (E,3)
    faces: np.ndarray  # (E,k) own faces, -1 padded
    silhouette: np.ndarray  # (E,) bool
    boundary: np.ndarray
    crease: np.ndarray

    def kind_mask(self, kind):
        return getattr(self, kind)

    @property
    def any(self):
        return self.silhouette | self.boundary | self.crease


def feature_edges(vertices, faces, mvp, crease_deg=30.0) -> FeatureEdges:
    v = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    mv, mf = merge_vertices(v, faces)
    nf = len(mf)
    e = np.sort(mf[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    ef = np.repeat(np.arange(nf), 3)
    good = e[:, 0] != e[:, 1]  # drop edges collapsed by merging
    e, ef = e[good], ef[good]
    uniq, inv, cnt = np.unique(e, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    E = len(uniq)
    order = np.argsort(inv, kind="stable")
    k = int(cnt.max()) if E else 1
    own = np.full((E, k), -1, dtype=np.int64)
    pos = np.arange(len(inv)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    own[inv[order], pos] = ef[order]

    tri = mv[mf]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nl = np.linalg.norm(n, axis=1)
    degenerate = nl <= 1e-14 * max(1.0, float(np.abs(mv).max())) ** 2
    n = n / np.where(nl > 0, nl, 1.0)[:, None]
    clip = to_clip(mv, mvp)
    det = homogeneous_facing(clip, mf)
    front = det > 0

    valid = own >= 0
    ownc = np.maximum(own, 0)
    fr = np.where(valid, front[ownc], False)
    bk = np.where(valid, ~front[ownc], False)
    boundary = cnt == 1
    silhouette = fr.any(axis=1) & bk.any(axis=1)
    cos_t = np.cos(np.radians(crease_deg))
    crease = np.zeros(E, dtype=bool)
    for i in range(k):
        for j in range(i + 1, k):
            ok = valid[:, i] & valid[:, j]
            ok &= ~degenerate[ownc[:, i]] & ~degenerate[ownc[:, j]]
            dot = np.einsum("ij,ij->i", n[ownc[:, i]], n[ownc[:, j]])
            crease |= ok & (dot < cos_t)
    return FeatureEdges(a=mv[uniq[:, 0]], b=mv[uniq[:, 1]], faces=own,
                        silhouette=silhouette, boundary=boundary, crease=crease)


@dataclass
class EdgeSamples:
    xy: np.ndarray  # (N,2) page coordinates
    edge: np.ndarray  # (N,) index into the FeatureEdges
    visible: np.ndarray  # (N,) bool
    edges: FeatureEdges

    def points(self, kinds=("silhouette", "boundary", "crease"), visible=True):
        m = np.zeros(len(self.edges.a), dtype=bool)
        for kind in kinds:
            m |= self.edges.kind_mask(kind)
        sel = m[self.edge]
        if visible is not None:
            sel &= self.visible == visible
        return self.xy[sel]


def _clip_segments_to_box(p, q, W, H):
    """Liang-Barsky: parameters t0 <= t1 of the part of p->q inside [0,W]x[0,H]."""
    d = q - p
    t0 = np.zeros(len(p))
    t1 = np.ones(len(p))
    ok = np.ones(len(p), dtype=bool)
    for pk, qk in ((-d[:, 0], p[:, 0]), (d[:, 0], W - p[:, 0]),
                   (-d[:, 1], p[:, 1]), (d[:, 1], H - p[:, 1])):
        zero = pk == 0
        ok &= ~(zero & (qk < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = qk / pk
        t0 = np.where(~zero & (pk < 0), np.maximum(t0, r), t0)
        t1 = np.where(~zero & (pk > 0), np.minimum(t1, r), t1)
    ok &= t0 <= t1
    return t0, t1, ok


def visible_edge_samples(vertices, faces, mvp, width, height, raster: Raster | None = None,
                         two_sided=None, parts=None, step=0.25, crease_deg=30.0,
                         rel_tol=1e-4, radius=2) -> EdgeSamples:
    W, H = int(width), int(height)
    if raster is None:
        raster = rasterize(vertices, faces, mvp, W, H, two_sided, parts)
    fe = feature_edges(vertices, faces, mvp, crease_deg)
    sel = np.nonzero(fe.any)[0]
    persp = is_perspective(mvp)

    A = to_clip(fe.a[sel], mvp)
    B = to_clip(fe.b[sel], mvp)
    da = A[:, 2] + A[:, 3]
    db = B[:, 2] + B[:, 3]
    keep = (da >= 0) | (db >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(da != db, da / np.where(da != db, da - db, 1.0), 0.0)
    A2 = np.where((da < 0)[:, None], A + t[:, None] * (B - A), A)
    B2 = np.where((db < 0)[:, None], A + t[:, None] * (B - A), B)
    A2, B2, sel = A2[keep], B2[keep], sel[keep]
    ndcA = A2[:, :3] / A2[:, 3:4]
    ndcB = B2[:, :3] / B2[:, 3:4]
    pA = ndc_to_page(ndcA[:, :2], W, H)
    pB = ndc_to_page(ndcB[:, :2], W, H)
    qA = 1.0 / A2[:, 3] if persp else ndcA[:, 2]
    qB = 1.0 / B2[:, 3] if persp else ndcB[:, 2]
    t0, t1, ok = _clip_segments_to_box(pA, pB, W, H)
    pA, pB, qA, qB, sel, t0, t1 = pA[ok], pB[ok], qA[ok], qB[ok], sel[ok], t0[ok], t1[ok]
    L = np.linalg.norm(pB - pA, axis=1) * (t1 - t0)
    ns = np.maximum(np.ceil(L / step).astype(np.int64) + 1, 2)
    rep = np.repeat(np.arange(len(sel)), ns)
    j = np.arange(ns.sum()) - np.repeat(np.cumsum(ns) - ns, ns)
    tt = t0[rep] + (t1[rep] - t0[rep]) * j / (ns[rep] - 1)
    xy = pA[rep] + tt[:, None] * (pB[rep] - pA[rep])
    qe = qA[rep] + tt * (qB[rep] - qA[rep])
    edge_idx = sel[rep]

    # depth in a measure linear in view depth
    tris = raster.tris
    lin = (lambda qq: 1.0 / qq) if persp else (lambda qq: qq)
    if len(tris.q):
        lv = lin(tris.q[np.isfinite(tris.q) & (tris.q != 0)]) if persp else tris.q
        rng = float(np.ptp(lv)) if lv.size else 1.0
    else:
        rng = 1.0
    tol = rel_tol * max(rng, 1e-12)
    de = lin(qe)

    visible = np.ones(len(xy), dtype=bool)
    if len(xy):
        c = np.clip(np.floor(xy[:, 0]).astype(np.int64), 0, W - 1)
        r = np.clip(np.floor(xy[:, 1]).astype(np.int64), 0, H - 1)
        own = fe.faces[edge_idx]  # (N,k)
        P = tris.page
        for dr in range(-radius, radius + 1):
            for dc in range(-radius, radius + 1):
                rr = r + dr
                cc = c + dc
                inb = (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
                ti = np.full(len(xy), -1, dtype=np.int64)
                ti[inb] = raster.tri[rr[inb], cc[inb]]
                cand = ti >= 0
                tic = np.maximum(ti, 0)
                fid = tris.face[tic]
                cand &= ~(own == fid[:, None]).any(axis=1)
                if not cand.any():
                    continue
                idx = np.nonzero(cand)[0]
                tp = P[tic[idx]]  # (n,3,2)
                px, py = xy[idx, 0], xy[idx, 1]
                x0, y0 = tp[:, 0, 0], tp[:, 0, 1]
                x1, y1 = tp[:, 1, 0], tp[:, 1, 1]
                x2, y2 = tp[:, 2, 0], tp[:, 2, 1]
                area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                s = np.sign(area)
                w0 = ((x2 - x1) * (py - y1) - (y2 - y1) * (px - x1)) * s
                w1 = ((x0 - x2) * (py - y2) - (y0 - y2) * (px - x2)) * s
                w2 = ((x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)) * s
                # inside or on the boundary, to 1e-6 px (edge function / edge length =
                # distance): an edge seen exactly along an occluder's internal edge is hidden
                l0 = np.hypot(x2 - x1, y2 - y1)
                l1 = np.hypot(x0 - x2, y0 - y2)
                l2 = np.hypot(x1 - x0, y1 - y0)
                eps = 1e-6
                ins = (w0 >= -eps * l0) & (w1 >= -eps * l1) & (w2 >= -eps * l2)
                a = np.abs(area)
                qv = tris.q[tic[idx]]
                qf = (w0 * qv[:, 0] + w1 * qv[:, 1] + w2 * qv[:, 2]) / np.where(a > 0, a, 1)
                with np.errstate(divide="ignore", invalid="ignore"):
                    df = lin(qf)
                hid = ins & (df < de[idx] - tol)
                visible[idx[hid]] = False
    return EdgeSamples(xy=xy, edge=edge_idx, visible=visible, edges=fe)
