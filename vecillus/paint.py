"""Paint: what fills each face, as a scalar per corner and a colour ramp per part.

Every shading model of the paper is a piecewise-linear colour function of one scalar s:
  gooch (Equations 2-3):  s = t = (1 + l.n)/2, colour t k_warm + (1 - t) k_cool
  phong (Equation 1):     s = (1 + l.n)/2, colour k_d k_a + k_d max(0, 2s - 1)
  two-light (Section 4.4) s = (1 + l.n)/2, ambient +- (k_warm - k_cool)/2 max(0, +-(2s - 1))
  metal (Section 4.3):    s = (1 + n.b)/2 with b across the streak axis; stripes of random
                          intensity at centres (k + 1/2)/N, the one nearest the light white,
                          linearly interpolated between centres
  constant:               k_d
each clamped to [0, 1], which only adds knots. A `Ramp` holds the knots. With flat shading
s is one value per face; with smooth shading the corners carry the s of their vertex normals
and, since s is affine in the (unnormalised) interpolated normal, affine across the face
on the page, so one SVG linear gradient with a stop at every knot is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vecillus.shading import cool_warm, unit
from vecillus.style import Highlight, style_for


@dataclass(frozen=True)
class Ramp:
    knots: np.ndarray  # (K,) increasing, in [0, 1]
    colors: np.ndarray  # (K, 3)

    def __call__(self, s):
        s = np.asarray(s, dtype=np.float64)
        return np.stack([np.interp(s, self.knots, self.colors[:, c]) for c in range(3)], axis=-1)


def _clamped_ramp(knots, colors):
    """Insert the knots where a channel leaves [0, 1], then clamp: still exact."""
    knots = list(knots)
    colors = np.asarray(colors, dtype=np.float64)
    extra = []
    for k in range(len(knots) - 1):
        for ch in range(3):
            a, b = colors[k, ch], colors[k + 1, ch]
            for level in (0.0, 1.0):
                if (a - level) * (b - level) < 0:
                    extra.append(knots[k] + (level - a) / (b - a) * (knots[k + 1] - knots[k]))
    allk = np.unique(np.concatenate([knots, extra]))
    cols = np.stack([np.interp(allk, knots, colors[:, c]) for c in range(3)], axis=-1)
    return Ramp(allk, np.clip(cols, 0.0, 1.0))


def tone_ramp(s):
    """Ramp of s = (1 + l.n)/2 for the matte models."""
    kd = np.asarray(s.color, dtype=np.float64)
    k_cool, k_warm = cool_warm(s)
    if s.model == "gooch":
        return _clamped_ramp([0.0, 1.0], [k_cool, k_warm])
    if s.model == "phong":
        return _clamped_ramp([0.0, 0.5, 1.0], [kd * s.ambient, kd * s.ambient, kd * (s.ambient + 1)])
    if s.model == "two-light":
        amb = (k_cool + k_warm) / 2
        return _clamped_ramp([0.0, 0.5, 1.0], [amb + (k_cool - k_warm) / 2, amb, amb + (k_warm - k_cool) / 2])
    return Ramp(np.array([0.0, 1.0]), np.clip(np.stack([kd, kd]), 0, 1))


def stripe_intensities(m):
    """Section 4.3: N random intensities in [lo, hi] from a seeded generator."""
    rng = np.random.default_rng(m.seed)
    return rng.uniform(m.low, m.high, m.stripes)


def metal_ramp(style, s_light):
    """Stripes at centres (k + 1/2)/N; the stripe nearest the light's own s is white."""
    m = style.metal
    sh = style.shading
    N = m.stripes
    centres = (np.arange(N) + 0.5) / N
    I = stripe_intensities(m)
    grey = np.repeat(I[:, None], 3, axis=1)
    if m.warm > 0:
        k_cool, k_warm = cool_warm(sh)
        t = I / m.high if m.high > 0 else I  # the stripe intensity, scaled to [0, 1], as tone
        tone = k_cool + t[:, None] * (k_warm - k_cool)
        grey = (1 - m.warm) * grey + m.warm * tone
    grey[int(np.argmin(np.abs(centres - s_light)))] = 1.0
    return Ramp(centres, np.clip(grey, 0.0, 1.0))


def corner_normals(scene, face_normals, angle_deg):
    """Vertex normals per face corner, averaged (weighted by corner angle) only over faces
    within `angle_deg` of the corner's own face, so no smoothing across creases.

    Where every face at a vertex lies within angle/2 of their mean, every pair lies within
    the angle and the corner normal is that mean (one bincount for all such vertices); only
    the vertices on creases take the pairwise path. Both are vectorised over all corners."""
    F = scene.faces
    nf = len(F)
    n = face_normals
    vid = scene.vertex_id[F].reshape(-1)
    key = scene.part[np.repeat(np.arange(nf), 3)].astype(np.int64) * (int(vid.max()) + 1) + vid
    _, inv = np.unique(key, return_inverse=True)
    inv = inv.reshape(-1)
    tri = scene.vertices[F]
    e1 = unit(np.roll(tri, -1, axis=1) - tri)
    e2 = unit(np.roll(tri, 1, axis=1) - tri)
    ang = np.arccos(np.clip(np.einsum("ijk,ijk->ij", e1, e2), -1, 1)).reshape(-1)
    nc = np.repeat(n, 3, axis=0)  # the face normal at each corner
    mean = unit(np.stack([np.bincount(inv, weights=ang * nc[:, ax]) for ax in range(3)], axis=1))
    dev = np.einsum("ij,ij->i", nc, mean[inv])
    worst = np.ones(inv.max() + 1)
    np.minimum.at(worst, inv, dev)
    out = mean[inv].copy()
    crease = worst[inv] < np.cos(np.radians(angle_deg) / 2)
    if crease.any():
        cidx = np.nonzero(crease)[0]
        ckey = inv[cidx]
        order = np.argsort(ckey, kind="stable")
        k = ckey[order]
        starts = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
        counts = np.diff(np.concatenate([starts, [len(k)]]))
        # all ordered pairs (c, d) of corners at the same crease vertex
        gsize = np.repeat(counts, counts)
        gstart = np.repeat(starts, counts)
        c = np.repeat(np.arange(len(k)), gsize)
        d = np.repeat(gstart, gsize) + (np.arange(len(c)) - np.repeat(np.cumsum(gsize) - gsize, gsize))
        cc, dd = cidx[order[c]], cidx[order[d]]
        ok = np.einsum("ij,ij->i", nc[cc], nc[dd]) >= np.cos(np.radians(angle_deg)) - 1e-12
        w = ang[dd] * ok
        sel = np.stack([np.bincount(order[c], weights=w * nc[dd, ax], minlength=len(cidx))
                        for ax in range(3)], axis=1)
        out[cidx] = unit(sel)
    bad = np.linalg.norm(out, axis=1) < 0.5
    out[bad] = nc[bad]
    return out.reshape(nf, 3, 3)


def metal_axis(normals, areas, given=None, bins=36):
    """Streak axis of a part: the direction its normals are most nearly perpendicular to.

    Candidates are the eigenvectors of sum(area n n^T). For each, the faces whose normals
    are within 10 deg of perpendicular to it are binned by their angle around it; the
    candidate around which those normals turn furthest (most occupied bins, then most
    area) wins. A cylinder's side turns all the way round its axis while its end caps are
    two directions only, so squat capped cylinders are read right too. The winner is then
    refined as the least eigenvector over its perpendicular faces (a cylinder's axis exactly).
    """
    if given is not None:
        return unit(np.asarray(given, dtype=np.float64))
    M = np.einsum("i,ij,ik->jk", areas, normals, normals)
    _, vecs = np.linalg.eigh(M)
    best, score = vecs[:, 0], (-1, -1.0)
    for a in vecs.T:
        perp = np.abs(normals @ a) < np.sin(np.radians(10))
        u = unit(np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0]))
        v = np.cross(a, u)
        theta = np.arctan2(normals[perp] @ v, normals[perp] @ u)
        occupied = len(np.unique(np.floor((theta + np.pi) / (2 * np.pi) * bins)))
        sc = (occupied, round(float(areas[perp].sum()) / max(float(areas.sum()), 1e-300), 9))
        if sc > score:
            best, score = a, sc
    perp = np.abs(normals @ best) < np.sin(np.radians(20))
    if perp.sum() >= 3:
        M = np.einsum("i,ij,ik->jk", areas[perp], normals[perp], normals[perp])
        best = np.linalg.eigh(M)[1][:, 0]
    # a stable sign, so the same mesh gives the same picture
    i = int(np.argmax(np.abs(best)))
    return best * np.sign(best[i])


def axis_fit(normals, areas, axis):
    """Fraction of the area whose normals are within 10 deg of perpendicular to `axis`, or
    parallel to it (end caps, flanges): how well one streak axis describes the part."""
    c = np.abs(normals @ axis)
    ok = (c < np.sin(np.radians(10))) | (c > np.cos(np.radians(10)))
    return float(areas[ok].sum() / max(float(areas.sum()), 1e-300))


def vertex_streak_axes(scene, face_normals, areas, fallback):
    """Per corner, the direction of least curvature at its vertex (parts that bend).

    The shape operator is fitted per vertex in its tangent plane: along each edge (a, b) of
    the 1-ring the normal curvature is k = (n_b - n_a).e / |e|^2, and k(theta) = L c^2 +
    2 M c s + N s^2 is solved for (L, M, N) by least squares (normal equations accumulated
    for all vertices at once); the eigenvector with the smaller |curvature| is the streak
    axis. Flat vertices take `fallback`; signs follow `fallback` and then agree along edges."""
    F = scene.faces
    nf = len(F)
    vid = scene.vertex_id[F].reshape(-1)
    key = scene.part[np.repeat(np.arange(nf), 3)].astype(np.int64) * (int(vid.max()) + 1) + vid
    _, inv = np.unique(key, return_inverse=True)
    inv = inv.reshape(nf, 3)
    K = inv.max() + 1
    pos = np.zeros((K, 3))
    pos[inv.reshape(-1)] = scene.vertices[F].reshape(-1, 3)
    tri = pos[inv]
    e1 = unit(np.roll(tri, -1, axis=1) - tri)
    e2 = unit(np.roll(tri, 1, axis=1) - tri)
    ang = np.arccos(np.clip(np.einsum("ijk,ijk->ij", e1, e2), -1, 1)).reshape(-1)
    nc = np.repeat(face_normals, 3, axis=0)
    N = unit(np.stack([np.bincount(inv.reshape(-1), weights=ang * nc[:, x], minlength=K) for x in range(3)], 1))
    # a tangent frame per vertex
    u = unit(np.cross(N, np.where(np.abs(N[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])))
    w = np.cross(N, u)
    a = inv.reshape(-1)
    b = inv[:, [1, 2, 0]].reshape(-1)
    a, b = np.concatenate([a, b]), np.concatenate([b, a])  # both directions of every edge
    e = pos[b] - pos[a]
    e2n = np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
    k = np.einsum("ij,ij->i", N[b] - N[a], e) / e2n
    c, s_ = np.einsum("ij,ij->i", e, u[a]), np.einsum("ij,ij->i", e, w[a])
    r = np.maximum(np.hypot(c, s_), 1e-300)
    c, s_ = c / r, s_ / r
    rows = np.stack([c * c, 2 * c * s_, s_ * s_], axis=1)
    AtA = np.zeros((K, 3, 3))
    Atk = np.zeros((K, 3))
    for i in range(3):
        Atk[:, i] = np.bincount(a, weights=rows[:, i] * k, minlength=K)
        for j in range(3):
            AtA[:, i, j] = np.bincount(a, weights=rows[:, i] * rows[:, j], minlength=K)
    LMN = np.linalg.solve(AtA + 1e-12 * np.eye(3), Atk[..., None])[..., 0]
    S = np.stack([np.stack([LMN[:, 0], LMN[:, 1]], 1), np.stack([LMN[:, 1], LMN[:, 2]], 1)], 1)
    vals, vecs = np.linalg.eigh(S)
    pick = np.argmin(np.abs(vals), axis=1)
    d = vecs[np.arange(K), :, pick]  # (K, 2) in the (u, w) frame
    axis = unit(d[:, :1] * u + d[:, 1:] * w)
    flat = np.abs(vals).max(axis=1) < 1e-9 * max(1.0, float(np.abs(vals).max()))
    flat |= np.abs(vals[:, 0] - vals[:, 1]) < 1e-3 * np.abs(vals).max(axis=1)  # umbilic: no direction
    axis[flat] = unit(fallback - (N[flat] @ fallback)[:, None] * N[flat])  # fallback, in the tangent plane
    axis *= _consistent_signs(inv, axis, fallback)[:, None]
    return axis[inv]


def _consistent_signs(corner_vertex, axis, fallback):
    """Signs that make neighbouring vertices' axes agree (an axis has no sign of its own, and
    a sign flip would tear the stripes): a breadth-first tree over the mesh's edges from each
    component's root (oriented along `fallback`), each vertex taking its parent's sign times
    the sign of their dot product, resolved for all vertices at once by pointer doubling."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components
    K = len(axis)
    a = corner_vertex.reshape(-1)
    b = corner_vertex[:, [1, 2, 0]].reshape(-1)
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(K, K)).tocsr()
    n_comp, label = connected_components(g, directed=False)
    sign = np.ones(K)
    for c in range(n_comp):  # a loop over connected pieces, each resolved as whole arrays
        root = int(np.argmax(label == c))
        order, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
        sign[root] = 1.0 if axis[root] @ fallback >= 0 else -1.0
        kids = order[1:]
        # s[v]: the product of the relative signs from v up to up[v]; pointer doubling takes
        # every up[v] to the root in log2(depth) passes
        s = np.ones(K)
        s[kids] = np.where(np.einsum("ij,ij->i", axis[kids], axis[pred[kids]]) < 0, -1.0, 1.0)
        up = np.arange(K)
        up[kids] = pred[kids]
        while True:
            nxt = up[up]
            s = s * s[up]
            if np.array_equal(nxt, up):
                break
            up = nxt
        sign[order] = sign[root] * s[order]
    return sign


@dataclass(frozen=True)
class Paint:
    scalar: np.ndarray  # (F, 3) the ramp's scalar at each corner (equal when flat)
    ramp: np.ndarray  # (F,) index into ramps
    ramps: tuple
    color: np.ndarray  # (F, 3) flat colour (ramp at the face's mean scalar, highlight blended)
    smooth: np.ndarray  # (F,) bool: paint with a gradient
    spec: np.ndarray  # (F, 3) highlight cosine n.h at each corner
    highlight: tuple[Highlight, ...]  # per ramp: the part's highlight settings


def paint_faces(scene, proj, style, materials=None):
    """The paint of every face: ramps per part, scalars per corner, flat colours."""
    F = len(scene.faces)
    n_face = np.where(proj.front[:, None], proj.normals, -proj.normals)  # toward the viewer
    light = unit(np.asarray(style.light.direction, dtype=np.float64))
    view = proj.view_dirs
    scalar = np.empty((F, 3))
    spec = np.empty((F, 3))
    ramp_of = np.empty(F, dtype=np.int64)
    smooth = np.zeros(F, dtype=bool)
    color = np.empty((F, 3))
    ramps, hl = [], []
    R = None  # world -> view rotation, for metal axes given in model coordinates
    for p in range(scene.n_parts):
        m = scene.part == p
        if not m.any():
            continue
        st = style_for(style, materials[p] if materials and p < len(materials) else None)
        sh = st.shading
        if sh.smooth:
            # smoothing normals: winding normals on closed parts (all faces), viewer-facing
            # ones on two-sided parts
            base = np.where(scene.closed[scene.part][:, None], proj.normals, n_face)
            cn = corner_normals(_sub(scene, m), base[m], st.lines.crease_angle)
            smooth[m] = True
        else:
            cn = np.repeat(n_face[m][:, None, :], 3, axis=1)
        if sh.model == "metal":
            if R is None:
                R = proj.view_rotation
            given = materials[p].axis if materials and p < len(materials) and materials[p] else None
            given = given if given is not None else st.metal.axis
            tri = scene.vertices[scene.faces[m]]
            wn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            area = np.linalg.norm(wn, axis=1)
            world_axis = unit(np.asarray(given, dtype=np.float64)) if given is not None else metal_axis(unit(wn), area)
            axis = unit(R @ world_axis)
            b = _across(axis, light)
            mode = st.metal.axis_mode
            if given is None and (mode == "vertex" or (mode == "auto" and axis_fit(unit(wn), area, world_axis) < 0.5)):
                # a part that bends: streaks along the local direction of least curvature
                local = vertex_streak_axes(_sub(scene, m), unit(wn), area, world_axis) @ R.T
                bc = unit(np.cross(local, [0.0, 0.0, 1.0]))
                bc = np.where(np.linalg.norm(np.cross(local, [0.0, 0.0, 1.0]), axis=-1, keepdims=True) < 1e-6, b, bc)
                s = 0.5 * (1 + np.einsum("ijk,ijk->ij", cn, bc))
            else:
                s = 0.5 * (1 + cn @ b)
            ramp = metal_ramp(st, 0.5 * (1 + light @ b))
        else:
            s = 0.5 * (1 + cn @ light)
            ramp = tone_ramp(sh)
        scalar[m] = s
        ramp_of[m] = len(ramps)
        h = unit(light[None, :] + view[m])
        spec[m] = np.einsum("ijk,ik->ij", cn, h)
        c = ramp(s.mean(axis=1))
        hs = st.highlight
        if hs.enabled and hs.mode == "blend" and hs.strength > 0 and not sh.smooth:
            sp = hs.strength * np.maximum(0, spec[m].mean(axis=1)) ** hs.exponent
            c = c + sp[:, None] * (1 - c)
        color[m] = np.clip(c, 0, 1)
        ramps.append(ramp)
        hl.append(hs)
    return Paint(scalar=scalar, ramp=ramp_of, ramps=tuple(ramps), color=color, smooth=smooth,
                 spec=spec, highlight=tuple(hl))


def _across(axis, light):
    """The view-space direction across the streak axis that the stripes are laid along."""
    b = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(b) < 1e-6:  # looking down the axis: stripes across the light
        b = np.cross(axis, light) if np.linalg.norm(np.cross(axis, light)) > 1e-6 else np.array([1.0, 0, 0])
    return unit(b)


def _sub(scene, mask):
    """The faces of one part as a scene-like view for corner_normals."""
    from types import SimpleNamespace
    return SimpleNamespace(faces=scene.faces[mask], vertex_id=scene.vertex_id, part=scene.part[mask],
                           vertices=scene.vertices)

