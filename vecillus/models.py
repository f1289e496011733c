"""Shading models: a registry from each `shading.model` name to the builder of its colour ramp.

Every shading model of the paper is a piecewise-linear colour function of one scalar s per
face corner. A builder takes one part (`Part`: its style, light, corner normals, mesh) and
returns that scalar, (F, 3), and the part's `Ramp`:

  gooch (Equations 2-3):  s = t = (1 + l.n)/2, colour t k_warm + (1 - t) k_cool
  phong (Equation 1):     s = (1 + l.n)/2, colour k_d k_a + k_d max(0, 2s - 1)
  two-light (Section 4.4) s = (1 + l.n)/2, ambient +- (k_warm - k_cool)/2 max(0, +-(2s - 1))
  metal (Section 4.3):    s = (1 + n.b)/2 with b across the streak axis; stripes of random
                          intensity at centres (k + 1/2)/N, the one nearest the light white,
                          linearly interpolated between centres
  constant:               k_d

each clamped to [0, 1], which only adds knots. Equation 2 as printed swaps k_cool and k_warm;
Section 4.4's two-light form (and the paper's figures, warm where the light falls) shows warm
must face the light, so that is what is built. With smooth shading the corners carry the s
of their vertex normals and, since s is affine in the (unnormalised) interpolated normal, it
is affine across the face on the page, so one linear gradient with a stop at every knot is
exact.

To add a model, write its builder here under `@register("name")`: the style's
`shading.model` accepts exactly the registered names, in registration order, and
`paint.paint_faces` looks the builder up by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vecillus.geom import distinct
from vecillus.records import frozen
from vecillus.shading import FloatArray, IntArray, cool_warm, tangent_frame, unit, vertex_star
from vecillus.tolerances import FIT_RIDGE, FLAT_CURVATURE, PARALLEL, TINY, UMBILIC


@frozen
class Ramp:
    """A piecewise-linear colour function of s, constant beyond its outer knots."""

    knots: FloatArray  # (K,) increasing, in [0, 1]
    colors: FloatArray  # (K, 3)

    def __call__(self, s: ArrayLike) -> FloatArray:
        s = np.asarray(s, dtype=np.float64)
        return np.stack([np.interp(s, self.knots, self.colors[:, c]) for c in range(3)], axis=-1)


@frozen
class Part:
    """What a builder sees of one part. F faces; view space has x right, y up, toward the
    viewer +z."""

    style: Any  # the part's Style, its Material applied (style.style_for)
    material: Any  # the part's Material, or None
    light: FloatArray  # (3,) unit light direction, view space
    normals: FloatArray  # (F, 3, 3) the shading normal at each face corner, view space
    mesh: Any  # the part's faces, scene-like: faces (F, 3), vertex_id, part (F,), vertices (world)
    view_rotation: FloatArray  # (3, 3) world -> view


Builder = Callable[[Part], tuple[FloatArray, Ramp]]

MODELS: dict[str, Builder] = {}


def register(name: str) -> Callable[[Builder], Builder]:
    """Register the decorated function as the builder of shading model `name`."""
    def add(builder: Builder) -> Builder:
        if name in MODELS:
            raise ValueError(f"shading model {name!r} is registered twice")
        MODELS[name] = builder
        return builder
    return add


def model_names() -> tuple[str, ...]:
    """The registered model names, in registration order (the style's allowed values)."""
    return tuple(MODELS)


def builder(name: str) -> Builder:
    """The builder of model `name`. Styles are checked against `model_names()` when made, so
    an unknown name here is a programming error: a KeyError that lists the known ones."""
    if name not in MODELS:
        raise KeyError(f"unknown shading model {name!r}; registered: {', '.join(MODELS)}")
    return MODELS[name]


def clamped_ramp(knots: ArrayLike, colors: ArrayLike) -> Ramp:
    """Insert the knots where a channel leaves [0, 1], then clamp: still exact."""
    knots = list(np.asarray(knots, dtype=np.float64).tolist())
    colors = np.asarray(colors, dtype=np.float64)
    extra = []
    for k in range(len(knots) - 1):
        for ch in range(3):
            a, b = colors[k, ch], colors[k + 1, ch]
            for level in (0.0, 1.0):
                if (a - level) * (b - level) < 0:
                    extra.append(knots[k] + (level - a) / (b - a) * (knots[k + 1] - knots[k]))
    allk = distinct(np.concatenate([knots, extra]))
    cols = np.stack([np.interp(allk, knots, colors[:, c]) for c in range(3)], axis=-1)
    return Ramp(allk, np.clip(cols, 0.0, 1.0))


def _tone(part: Part) -> FloatArray:
    """s = (1 + l.n)/2 at every corner: the scalar of the matte models."""
    s: FloatArray = 0.5 * (1 + part.normals @ part.light)
    return s


@register("gooch")
def gooch(part: Part) -> tuple[FloatArray, Ramp]:
    """Equations 2-3, warm toward the light: k_cool at s = 0, k_warm at s = 1."""
    k_cool, k_warm = cool_warm(part.style.shading)
    return _tone(part), clamped_ramp([0.0, 1.0], [k_cool, k_warm])


@register("phong")
def phong(part: Part) -> tuple[FloatArray, Ramp]:
    """Equation 1, k_d k_a + k_d max(0, l.n): flat k_d k_a up to s = 1/2, then rising."""
    sh = part.style.shading
    kd = np.asarray(sh.color, dtype=np.float64)
    return _tone(part), clamped_ramp([0.0, 0.5, 1.0], [kd * sh.ambient, kd * sh.ambient, kd * (sh.ambient + 1)])


@register("two-light")
def two_light(part: Part) -> tuple[FloatArray, Ramp]:
    """Section 4.4: lights at l and -l of intensities +-(k_warm - k_cool)/2 over the ambient
    (k_cool + k_warm)/2, clamped like a frame buffer."""
    k_cool, k_warm = cool_warm(part.style.shading)
    amb = (k_cool + k_warm) / 2
    return _tone(part), clamped_ramp([0.0, 0.5, 1.0], [amb + (k_cool - k_warm) / 2, amb, amb + (k_warm - k_cool) / 2])


@register("metal")
def metal(part: Part) -> tuple[FloatArray, Ramp]:
    """Section 4.3: stripes across the streak axis (given, estimated per part, or per vertex
    on parts that bend), the stripe nearest the light white."""
    st, light, cn, R = part.style, part.light, part.normals, part.view_rotation
    given = part.material.axis if part.material else None
    given = given if given is not None else st.metal.axis
    tri = part.mesh.vertices[part.mesh.faces]
    wn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(wn, axis=1)
    world_axis = unit(np.asarray(given, dtype=np.float64)) if given is not None else metal_axis(unit(wn), area)
    axis = unit(R @ world_axis)
    b = _across(axis, light)
    mode = st.metal.axis_mode
    if given is None and (mode == "vertex" or (mode == "auto" and axis_fit(unit(wn), area, world_axis) < 0.5)):
        # a part that bends: streaks along the local direction of least curvature
        local = vertex_streak_axes(part.mesh, unit(wn), area, world_axis) @ R.T
        bc = unit(np.cross(local, [0.0, 0.0, 1.0]))
        bc = np.where(np.linalg.norm(np.cross(local, [0.0, 0.0, 1.0]), axis=-1, keepdims=True) < PARALLEL, b, bc)
        s = 0.5 * (1 + np.einsum("ijk,ijk->ij", cn, bc))
    else:
        s = 0.5 * (1 + cn @ b)
    return s, metal_ramp(st, 0.5 * (1 + light @ b))


@register("constant")
def constant(part: Part) -> tuple[FloatArray, Ramp]:
    """k_d everywhere."""
    kd = np.asarray(part.style.shading.color, dtype=np.float64)
    return _tone(part), Ramp(np.array([0.0, 1.0]), np.clip(np.stack([kd, kd]), 0, 1))


def stripe_intensities(m: Any) -> FloatArray:
    """Section 4.3: N random intensities in [lo, hi] from a seeded generator."""
    rng = np.random.default_rng(m.seed)
    out: FloatArray = rng.uniform(m.low, m.high, m.stripes)
    return out


def metal_ramp(style: Any, s_light: ArrayLike) -> Ramp:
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


def _across(axis: FloatArray, light: FloatArray) -> FloatArray:
    """The view-space direction across the streak axis that the stripes are laid along."""
    b = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(b) < PARALLEL:  # looking down the axis: stripes across the light
        b = np.cross(axis, light) if np.linalg.norm(np.cross(axis, light)) > PARALLEL else np.array([1.0, 0, 0])
    return unit(b)


def metal_axis(normals: FloatArray, areas: FloatArray, given: ArrayLike | None = None, bins: int = 36) -> FloatArray:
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
        u, v = tangent_frame(a)
        theta = np.arctan2(normals[perp] @ v, normals[perp] @ u)
        occupied = len(distinct(np.floor((theta + np.pi) / (2 * np.pi) * bins)))
        sc = (occupied, round(float(areas[perp].sum()) / max(float(areas.sum()), TINY), 9))
        if sc > score:
            best, score = a, sc
    perp = np.abs(normals @ best) < np.sin(np.radians(20))
    if perp.sum() >= 3:
        M = np.einsum("i,ij,ik->jk", areas[perp], normals[perp], normals[perp])
        best = np.linalg.eigh(M)[1][:, 0]
    # a stable sign, so the same mesh gives the same picture
    i = int(np.argmax(np.abs(best)))
    out: FloatArray = best * np.sign(best[i])
    return out


def axis_fit(normals: FloatArray, areas: FloatArray, axis: FloatArray) -> float:
    """Fraction of the area whose normals are within 10 deg of perpendicular to `axis`, or
    parallel to it (end caps, flanges): how well one streak axis describes the part."""
    c = np.abs(normals @ axis)
    ok = (c < np.sin(np.radians(10))) | (c > np.cos(np.radians(10)))
    return float(areas[ok].sum() / max(float(areas.sum()), TINY))


def vertex_streak_axes(scene: Any, face_normals: FloatArray, areas: FloatArray, fallback: FloatArray) -> FloatArray:
    """Per corner, the direction of least curvature at its vertex (parts that bend), (F, 3, 3).

    The shape operator is fitted per vertex in its tangent plane: along each edge (a, b) of
    the 1-ring the normal curvature is k = (n_b - n_a).e / |e|^2, and k(theta) = L c^2 +
    2 M c s + N s^2 is solved for (L, M, N) by least squares (normal equations accumulated
    for all vertices at once); the eigenvector with the smaller |curvature| is the streak
    axis. Flat vertices take `fallback`; signs follow `fallback` and then agree along edges."""
    star = vertex_star(scene, face_normals, merged_positions=True)
    inv, pos, N = star.corner_vertex, star.position, star.normal
    assert pos is not None
    K = len(N)
    u, w = tangent_frame(N)
    a = inv.reshape(-1)
    b = inv[:, [1, 2, 0]].reshape(-1)
    a, b = np.concatenate([a, b]), np.concatenate([b, a])  # both directions of every edge
    e = pos[b] - pos[a]
    e2n = np.maximum(np.einsum("ij,ij->i", e, e), TINY)
    k = np.einsum("ij,ij->i", N[b] - N[a], e) / e2n
    c, s_ = np.einsum("ij,ij->i", e, u[a]), np.einsum("ij,ij->i", e, w[a])
    r = np.maximum(np.hypot(c, s_), TINY)
    c, s_ = c / r, s_ / r
    rows = np.stack([c * c, 2 * c * s_, s_ * s_], axis=1)
    AtA = np.zeros((K, 3, 3))
    Atk = np.zeros((K, 3))
    for i in range(3):
        Atk[:, i] = np.bincount(a, weights=rows[:, i] * k, minlength=K)
        for j in range(3):
            AtA[:, i, j] = np.bincount(a, weights=rows[:, i] * rows[:, j], minlength=K)
    LMN = np.linalg.solve(AtA + FIT_RIDGE * np.eye(3), Atk[..., None])[..., 0]
    S = np.stack([np.stack([LMN[:, 0], LMN[:, 1]], 1), np.stack([LMN[:, 1], LMN[:, 2]], 1)], 1)
    vals, vecs = np.linalg.eigh(S)
    pick = np.argmin(np.abs(vals), axis=1)
    d = vecs[np.arange(K), :, pick]  # (K, 2) in the (u, w) frame
    axis = unit(d[:, :1] * u + d[:, 1:] * w)
    flat = np.abs(vals).max(axis=1) < FLAT_CURVATURE * max(1.0, float(np.abs(vals).max()))
    flat |= np.abs(vals[:, 0] - vals[:, 1]) < UMBILIC * np.abs(vals).max(axis=1)  # umbilic: no direction
    axis[flat] = unit(fallback - (N[flat] @ fallback)[:, None] * N[flat])  # fallback, in the tangent plane
    axis *= _consistent_signs(inv, axis, fallback)[:, None]
    out: FloatArray = axis[inv]
    return out


def _consistent_signs(corner_vertex: IntArray, axis: FloatArray, fallback: FloatArray) -> FloatArray:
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
