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

from typing import Any, Iterator

import numpy as np

from vecillus.geom import distinct, rows_norm
from vecillus.models import Part, Ramp, builder
from vecillus.records import frozen
from vecillus.shading import FloatArray, IntArray, unit, vertex_star
from vecillus.style import Highlight, style_for
from vecillus.tolerances import COS_SLACK, NORMAL_CLASS


def corner_normals(scene: Any, face_normals: FloatArray, angle_deg: float) -> FloatArray:
    """Vertex normals per face corner, averaged (weighted by corner angle) only over faces
    within `angle_deg` of the corner's own face, so no smoothing across creases.

    Where every face at a vertex lies within angle/2 of their mean, every pair lies within
    the angle and the corner normal is that mean (one bincount for all such vertices); only
    the vertices on creases take the pairwise path. Both are vectorised over all corners."""
    nf = len(scene.faces)
    star = vertex_star(scene, face_normals)
    inv, ang, nc, mean = star.corner_vertex.reshape(-1), star.angle, star.face_normal, star.normal
    out = mean[inv]  # (a new array: the corners' normals start as their vertex's mean)
    dev = np.einsum("ij,ij->i", nc, out)
    worst = np.ones(inv.max() + 1)
    np.minimum.at(worst, inv, dev)
    crease = worst[inv] < np.cos(np.radians(angle_deg) / 2)
    if crease.any():
        cidx = np.nonzero(crease)[0]
        # corners at one vertex whose faces' normals agree to NORMAL_CLASS are one class (a
        # flat CAD face cut into a fan of hundreds): the pairs below are pairs of classes, not
        # of corners, which such a fan would square. A class adds up its corners' own
        # angle-weighted normals; only the crease test uses its first normal
        vert, n3 = inv[cidx], nc[cidx]
        q = np.round(n3 / NORMAL_CLASS).astype(np.int64)
        order = _by_vertex_then_normal(vert, q)
        vs, qs = vert[order], q[order]
        first = np.concatenate([[True], (vs[1:] != vs[:-1]) | (qs[1:] != qs[:-1]).any(axis=1)])
        cls = np.empty(len(order), dtype=np.int64)
        cls[order] = np.cumsum(first) - 1
        k, cn = vs[first], n3[order[first]]  # (k sorted: each vertex's classes in one run)
        cs = np.stack([np.bincount(cls, weights=ang[cidx] * n3[:, ax], minlength=len(k)) for ax in range(3)],
                      axis=1)
        # each class c adds up the classes d at its vertex within the angle of it, d in order:
        # the vertices with m classes at a time, as (vertices, m, m) blocks (a fine noisy mesh
        # has half its corners on "creases", each its own class: millions of pairs)
        cos_max = np.cos(np.radians(angle_deg)) - COS_SLACK
        sel = np.empty((len(k), 3))
        for m, cl in _runs_by_length(k):  # cl: (vertices, m) their classes
            c = cn[cl]
            near = (c[:, :, None, 0] * c[:, None, :, 0] + c[:, :, None, 1] * c[:, None, :, 1]
                    + c[:, :, None, 2] * c[:, None, :, 2]) >= cos_max
            cs_v = cs[cl]
            acc = np.zeros(cs_v.shape)
            for d in range(m):
                acc += near[:, :, d, None] * cs_v[:, None, d]
            sel[cl] = acc
        out[cidx] = unit(sel)[cls]
    bad = rows_norm(out) < 0.5
    out[bad] = nc[bad]
    return out.reshape(nf, 3, 3)


def _by_vertex_then_normal(vert: IntArray, q: IntArray) -> IntArray:
    """The order np.lexsort((q[:, 2], q[:, 1], q[:, 0], vert)) gives (stable: ties keep their
    order), as a sort by vertex, then each vertex's few rows sorted by q among themselves (the
    vertices with m rows at a time): a four-key sort of millions of rows costs several times
    as much."""
    by_v = np.argsort(vert, kind="stable")
    order = np.empty_like(by_v)
    for _, at in _runs_by_length(vert[by_v]):  # at: (vertices, m) positions in by_v
        rows = by_v[at]
        qq = q[rows]
        order[at] = np.take_along_axis(rows, np.lexsort((qq[..., 2], qq[..., 1], qq[..., 0]), axis=-1), axis=1)
    return order


def _runs_by_length(keys: IntArray) -> Iterator[tuple[int, IntArray]]:
    """The runs of equal values in sorted `keys`, those of one length m at a time: (m, the
    runs' positions as a (runs, m) array)."""
    starts = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]])) if len(keys) else np.zeros(0, np.int64)
    counts = np.diff(np.concatenate([starts, [len(keys)]]))
    for m in distinct(counts).tolist():
        yield m, starts[counts == m][:, None] + np.arange(m)


@frozen
class Paint:
    """The paint of every face, by face ordinal: its ramp and the ramp's scalar at each corner,
    its flat colour, whether it is painted as a gradient, and its highlight cosines."""
    scalar: np.ndarray  # (F, 3) the ramp's scalar at each corner (equal when flat)
    ramp: np.ndarray  # (F,) index into ramps
    ramps: tuple
    color: np.ndarray  # (F, 3) flat colour (ramp at the face's mean scalar, highlight blended)
    smooth: np.ndarray  # (F,) bool: paint with a gradient
    spec: np.ndarray  # (F, 3) highlight cosine n.h at each corner
    highlight: tuple[Highlight, ...]  # per ramp: the part's highlight settings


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
        hl.append(hs)
    return Paint(scalar=scalar, ramp=ramp_of, ramps=tuple(ramps), color=color, smooth=smooth,
                 spec=spec, highlight=tuple(hl))


def _sub(scene: Any, mask: np.ndarray) -> Any:
    """The faces of one part as a scene-like view, for corner_normals and the models."""
    from types import SimpleNamespace
    return SimpleNamespace(faces=scene.faces[mask], vertex_id=scene.vertex_id, part=scene.part[mask],
                           vertices=scene.vertices)

