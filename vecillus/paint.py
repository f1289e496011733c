"""Paint: what fills each face, as a scalar per corner and a colour ramp per part.

Each part's shading model (`vecillus.models`, looked up by `shading.model`) turns the part's
corner normals into one scalar s per face corner and a `Ramp`, a piecewise-linear colour
function of s. With flat shading the corners of a face share the face's normal; with smooth
shading they carry vertex normals (`corner_normals`), and since s is affine in the
(unnormalised) interpolated normal, affine across the face on the page, so one SVG linear
gradient with a stop at every knot is exact. Paint also holds the flat colour of every face
(the highlight blended in) and the highlight cosine n.h at its corners.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vecillus.models import Part, Ramp, builder
from vecillus.shading import FloatArray, unit, vertex_star
from vecillus.style import style_for


def corner_normals(scene: Any, face_normals: FloatArray, angle_deg: float) -> FloatArray:
    """Vertex normals per face corner, averaged (weighted by corner angle) only over faces
    within `angle_deg` of the corner's own face, so no smoothing across creases.

    Where every face at a vertex lies within angle/2 of their mean, every pair lies within
    the angle and the corner normal is that mean (one bincount for all such vertices); only
    the vertices on creases take the pairwise path. Both are vectorised over all corners."""
    nf = len(scene.faces)
    star = vertex_star(scene, face_normals)
    inv, ang, nc, mean = star.corner_vertex.reshape(-1), star.angle, star.face_normal, star.normal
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


@dataclass(frozen=True)
class Paint:
    scalar: np.ndarray  # (F, 3) the ramp's scalar at each corner (equal when flat)
    ramp: np.ndarray  # (F,) index into ramps
    ramps: tuple
    color: np.ndarray  # (F, 3) flat colour (ramp at the face's mean scalar, highlight blended)
    smooth: np.ndarray  # (F,) bool: paint with a gradient
    spec: np.ndarray  # (F, 3) highlight cosine n.h at each corner
    highlight: tuple  # per ramp: (enabled, mode, exponent, strength, threshold)


def paint_faces(scene: Any, proj: Any, style: Any, materials: Any = None) -> Paint:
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
    ramps: list[Ramp] = []
    hl = []
    for p in range(scene.n_parts):
        m = scene.part == p
        if not m.any():
            continue
        material = materials[p] if materials and p < len(materials) else None
        st = style_for(style, material)
        sh = st.shading
        mesh = _sub(scene, m)
        if sh.smooth:
            # smoothing normals: winding normals on closed parts (all faces), viewer-facing
            # ones on two-sided parts
            base = np.where(scene.closed[scene.part][:, None], proj.normals, n_face)
            cn = corner_normals(mesh, base[m], st.lines.crease_angle)
            smooth[m] = True
        else:
            cn = np.repeat(n_face[m][:, None, :], 3, axis=1)
        s, ramp = builder(sh.model)(Part(style=st, material=material, light=light, normals=cn,
                                         mesh=mesh, view_rotation=proj.view_rotation))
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
        hl.append((hs.enabled, hs.mode, hs.exponent, hs.strength, hs.threshold))
    return Paint(scalar=scalar, ramp=ramp_of, ramps=tuple(ramps), color=color, smooth=smooth,
                 spec=spec, highlight=tuple(hl))


def _sub(scene: Any, mask: np.ndarray) -> Any:
    """The faces of one part as a scene-like view, for corner_normals and the models."""
    from types import SimpleNamespace
    return SimpleNamespace(faces=scene.faces[mask], vertex_id=scene.vertex_id, part=scene.part[mask],
                           vertices=scene.vertices)


def affine_on_page(P, S):
    """For triangles P (n, 3, 2) with corner values S (n, 3): the affine s(p) on the page as
    gradient end points A (s = min) and B (s = max); `ok` where s varies measurably."""
    A2 = P[:, 1:] - P[:, :1]
    ds = S[:, 1:] - S[:, :1]
    det = A2[:, 0, 0] * A2[:, 1, 1] - A2[:, 0, 1] * A2[:, 1, 0]
    safe = np.where(np.abs(det) > 1e-12, det, 1.0)
    # g solves A2 g = ds
    gx = (ds[:, 0] * A2[:, 1, 1] - ds[:, 1] * A2[:, 0, 1]) / safe
    gy = (A2[:, 0, 0] * ds[:, 1] - A2[:, 1, 0] * ds[:, 0]) / safe
    g = np.stack([gx, gy], axis=1)
    smin, smax = S.min(axis=1), S.max(axis=1)
    g2 = np.einsum("ij,ij->i", g, g)
    ok = (np.abs(det) > 1e-12) & (smax - smin > 1e-6) & (g2 > 0)
    g2 = np.where(ok, g2, 1.0)
    A = P[:, 0] + ((smin - S[:, 0]) / g2)[:, None] * g
    B = P[:, 0] + ((smax - S[:, 0]) / g2)[:, None] * g
    return ok, A, B, smin, smax


def ramp_span(paint, faces, smin, smax):
    """Per face: the colour range its ramp covers between smin and smax (componentwise
    min and max over the knots inside and both ends), and the colour at the middle."""
    lo = np.empty((len(faces), 3))
    hi = np.empty((len(faces), 3))
    mid = np.empty((len(faces), 3))
    rid = paint.ramp[faces]
    for r in np.unique(rid):  # a loop over ramps (parts), each over all its faces at once
        m = rid == r
        ramp = paint.ramps[r]
        ends = np.stack([ramp(smin[m]), ramp(smax[m])])
        inner = (ramp.knots[None, :] > smin[m, None]) & (ramp.knots[None, :] < smax[m, None])
        kc = ramp.colors[None, :, :]
        big, small = np.where(inner[..., None], kc, -np.inf), np.where(inner[..., None], kc, np.inf)
        lo[m] = np.minimum(ends.min(axis=0), small.min(axis=1))
        hi[m] = np.maximum(ends.max(axis=0), big.max(axis=1))
        mid[m] = (lo[m] + hi[m]) / 2
    return lo, hi, mid


def gradient_stops(ramp, smin, smax):
    """[(offset, rgb)] of the ramp between smin and smax: its knots inside, and both ends."""
    inner = ramp.knots[(ramp.knots > smin) & (ramp.knots < smax)]
    s = np.concatenate([[smin], inner, [smax]])
    return list(zip(((s - smin) / (smax - smin)).tolist(), ramp(s)))


def highlight_threshold(exponent, strength, threshold):
    """The cosine n.h above which strength * (n.h)^exponent >= threshold (None: never)."""
    if strength <= 0 or threshold > strength:
        return None
    return (threshold / strength) ** (1.0 / exponent) if threshold > 0 else 0.0


def highlight_shapes(paint, fragments, face_page, face_whole):
    """Crisp highlight regions: where the (interpolated) n.h passes each part's threshold,
    clipped to the visible fragments. n.h is affine on the page across a face, so the
    region is one half-plane per face."""
    import shapely
    from vecillus.clip import clip_halfspace
    from vecillus.geom import GRID, polygons_from_padded

    f = fragments.ordinal
    per_ramp = []
    for enabled, mode, exponent, strength, threshold in paint.highlight:
        c = highlight_threshold(exponent, strength, threshold) if enabled and mode == "shape" else None
        per_ramp.append(np.nan if c is None else c)
    cut = np.asarray(per_ramp, dtype=float)[paint.ramp[f]]
    w = paint.spec[f]
    hit = np.isfinite(cut) & (w.max(axis=1) >= cut)
    if not hit.any():
        return None
    f, w, cut, geo = f[hit], w[hit], cut[hit], fragments.geometry[hit]
    whole = face_whole[f] & paint.smooth[f]
    regions = np.empty(len(f), dtype=object)
    # flat faces (or cut ones): all or nothing at the mean cosine
    flat = ~whole
    regions[flat] = np.where(w[flat].mean(axis=1) >= cut[flat], geo[flat], None)
    if whole.any():
        V, n = clip_halfspace(face_page[f[whole]], np.full(whole.sum(), 3), w[whole] - cut[whole][:, None])
        halves = np.full(whole.sum(), None, dtype=object)
        ok = n >= 3
        halves[ok] = polygons_from_padded(V[ok], n[ok])
        regions[whole] = shapely.intersection(geo[whole], halves, grid_size=GRID)
    regions = regions[~shapely.is_missing(regions)]
    if len(regions) == 0:
        return None
    u = shapely.union_all(regions, grid_size=GRID)
    return None if u.is_empty else u
