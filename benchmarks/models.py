"""The benchmark's meshes: seeded generators and the CAD files, each returning (vertices, faces).

Every generator is deterministic (numpy/trimesh only, no triangulation engine): the same
arguments give the same arrays, bit for bit. vertices are float64 (V, 3), faces int64 (F, 3).
benchmarks/speed_vs_error.py renders them; tests/test_cad_models.py checks them.

Smooth set (about n faces each): `sphere`, `torus`, `two_tori`, `blob`.

CAD set:
  `load_cad(name)`           the STL files in ../shared/models/cad/ (relative to the repository
                             root): angle_block, busted, counter.unitsmm, featuretype,
                             idler_riser, plate_holes, copied unchanged from the models/ folder of
                             the public trimesh repository (github.com/mikedh/trimesh, MIT).
  `plate_with_holes(n)`      a drilled plate, closed: long slivers seen through holes.
  `capped_cylinder(sides)`   closed; the side is `sides` long thin quads (two triangles each),
                             each cap a fan of `sides` slivers from its centre.
  `stacked_triangles(count)` `count` open triangles over one spot at increasing heights, small
                             seeded jitter in position and in-plane rotation (seen from the top).
  `stacked_plates(count)`    `count` thin closed boxes (12 faces each) stacked with gaps, jittered
                             the same way (seen from the top).
  `scan_shell(n)`            an open, scan-like bowl of about n faces: a noisy, bumpy lower part
                             of a sphere with a ragged rim and a few drop-out holes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CAD_DIR = REPO.parent / "shared" / "models" / "cad"
CAD_FILES = ("angle_block", "busted", "counter.unitsmm", "featuretype", "idler_riser", "plate_holes")


# ============================================================================ helpers

def _merge(v, f, digits=9):
    """Merge coincident vertices (rounded to `digits` decimals); unused vertices dropped."""
    key = np.round(v, digits)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return v[first], inv.reshape(-1)[f]


def _orient_outward(v, f):
    """Flip all faces if the signed volume is negative (closed meshes built here)."""
    t = v[f]
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()
    return f if vol >= 0 else f[:, ::-1].copy()


def _compact(v, f):
    """Drop vertices no face uses, renumbering the faces."""
    used, inv = np.unique(f.reshape(-1), return_inverse=True)
    return v[used], inv.reshape(f.shape).astype(np.int64)


def _cube_sphere(k):
    """A cube's surface, k x k quads per side (two triangles each), on the unit sphere."""
    s = np.linspace(-1, 1, k + 1)
    gu, gv = np.meshgrid(s, s, indexing="ij")
    gu, gv = gu.ravel(), gv.ravel()
    one = np.ones_like(gu)
    faces_pts = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.empty((len(gu), 3))
            p[:, axis] = sign
            p[:, (axis + 1) % 3] = gu * (one if sign > 0 else -one)
            p[:, (axis + 2) % 3] = gv
            faces_pts.append(p)
    idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    quad_f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    v = np.concatenate(faces_pts)
    f = np.concatenate([quad_f + i * len(gu) for i in range(6)])
    v, f = _merge(v, f)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ============================================================================ smooth set

def sphere(n):
    import trimesh
    best = None
    k = max(3, int(round(math.sqrt(n / 7.5))))
    for a in range(max(3, k - 3), k + 4):
        m = trimesh.creation.uv_sphere(radius=1.0, count=[a, 2 * a])
        if best is None or abs(len(m.faces) - n) < abs(len(best.faces) - n):
            best = m
    return np.asarray(best.vertices, np.float64), np.asarray(best.faces, np.int64)


def _torus(n, minor):
    import trimesh
    a = max(3, int(round(math.sqrt(n / 2 * 3))))
    b = max(3, int(round(n / 2 / a)))
    m = trimesh.creation.torus(1.0, minor, major_sections=a, minor_sections=b)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def torus(n):
    return _torus(n, 0.35)


def two_tori(n):
    """A Hopf link: centre lines 1 apart, tubes 0.25 thick, no contact."""
    v, f = _torus(n // 2, 0.25)
    c, s = 0.0, 1.0  # rotate the second by 90 degrees about x, then shift by +x
    v2 = np.stack([v[:, 0] + 1.0, c * v[:, 1] - s * v[:, 2], s * v[:, 1] + c * v[:, 2]], axis=1)
    return np.concatenate([v, v2]), np.concatenate([f, f + len(v)])


def blob(n, seed=1998):
    """A cube-sphere displaced radially by seeded Gaussian bumps and dents."""
    k = max(2, int(round(math.sqrt(n / 12))))
    d, f = _cube_sphere(k)
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(24, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    amp = rng.uniform(-0.22, 0.35, 24)
    width = rng.uniform(0.02, 0.2, 24)
    r = 1.0 + (amp * np.exp(-(1.0 - d @ c.T) / width)).sum(axis=1)
    r += 0.04 * np.sin(9 * d[:, 0] + 2) * np.sin(7 * d[:, 1] + 1) * np.sin(8 * d[:, 2])
    v = d * r[:, None]
    return v, _orient_outward(v, f)


# ============================================================================ CAD set

def plate_with_holes(n):
    """A plate of gx x gy unit cells, each drilled with a round hole (two hole sizes).

    Each cell's top is the annulus between its square and its circle, triangulated by joining
    the circle's m points to the square's points on the same rays (m a multiple of 8, so the
    square's corners are among them); the top is copied to the bottom, and every boundary edge
    of the top (the outer rim and the holes) is extruded into a wall. Watertight.
    """
    gy = max(1, int(round(1.5 * (n / 1000) ** 0.25)))
    gx = 2 * gy
    m = max(16, int(round(n / (6 * gx * gy) / 8)) * 8)
    th = 2 * np.pi * np.arange(m) / m
    cs, sn = np.cos(th), np.sin(th)
    ring_sq = np.stack([cs, sn], 1) * (0.5 / np.maximum(np.abs(cs), np.abs(sn)))[:, None]
    pts, tris = [], []
    for i in range(gx):
        for j in range(gy):
            c = np.array([i + 0.5, j + 0.5])
            r = 0.32 if (i + j) % 2 == 0 else 0.2
            base = sum(len(p) for p in pts)
            pts.append(np.concatenate([c + ring_sq, c + r * np.stack([cs, sn], 1)]))
            k = np.arange(m)
            k1 = (k + 1) % m
            s0, s1, c0, c1 = base + k, base + k1, base + m + k, base + m + k1
            tris.append(np.concatenate([np.stack([s0, s1, c1], 1), np.stack([s0, c1, c0], 1)]))
    p2 = np.concatenate(pts)
    t2 = np.concatenate(tris)
    p2, t2 = _merge(np.concatenate([p2, np.zeros((len(p2), 1))], 1), t2)
    p2 = p2[:, :2]
    e = p2[t2]
    if ((e[:, 1, 0] - e[:, 0, 0]) * (e[:, 2, 1] - e[:, 0, 1])
            - (e[:, 2, 0] - e[:, 0, 0]) * (e[:, 1, 1] - e[:, 0, 1])).mean() < 0:
        t2 = t2[:, ::-1]  # counter-clockwise from above
    thick = 0.3
    nv = len(p2)
    v = np.concatenate([np.c_[p2, np.full(nv, thick)], np.c_[p2, np.zeros(nv)]])
    # directed boundary edges of the top: those whose reverse is not an edge
    a = t2.reshape(-1)
    b = t2[:, [1, 2, 0]].reshape(-1)
    key = a.astype(np.int64) * nv + b
    rev = b.astype(np.int64) * nv + a
    bd = ~np.isin(key, rev)
    a, b = a[bd], b[bd]
    walls = np.concatenate([np.stack([b, a, a + nv], 1), np.stack([b, a + nv, b + nv], 1)])
    f = np.concatenate([t2, t2[:, ::-1] + nv, walls])
    return v, _orient_outward(v, f)


def capped_cylinder(sides=2000, seed=None, radius=1.0, height=2.0):
    """A closed cylinder: `sides` side quads, each split into two long thin triangles, and two
    caps, each a fan of `sides` slivers from its centre. 4 * sides faces, 2 * sides + 2 vertices.
    The mesh is regular: `seed` is accepted for a uniform signature and unused."""
    sides = int(sides)
    if sides < 3:
        raise ValueError("a cylinder needs at least 3 sides")
    th = 2 * np.pi * np.arange(sides) / sides
    ring = np.c_[radius * np.cos(th), radius * np.sin(th)]
    v = np.concatenate([np.c_[ring, np.zeros(sides)], np.c_[ring, np.full(sides, height)],
                        [[0.0, 0.0, 0.0], [0.0, 0.0, height]]])
    i = np.arange(sides)
    j = (i + 1) % sides
    b0, b1, t0, t1 = i, j, sides + i, sides + j
    bc, tc = np.full(sides, 2 * sides), np.full(sides, 2 * sides + 1)
    f = np.concatenate([np.stack([b0, b1, t1], 1), np.stack([b0, t1, t0], 1),  # side, outward
                        np.stack([tc, t0, t1], 1),                               # top fan, +z
                        np.stack([bc, b1, b0], 1)]).astype(np.int64)             # bottom fan, -z
    return v, _orient_outward(v, f)


def stacked_triangles(count, seed=0, spacing=0.02, shift=0.02, turn_deg=2.0):
    """`count` open triangles stacked over one spot: triangle k is an equilateral triangle of
    circumradius 1 in the plane z = k * spacing (+- spacing / 8), moved by up to `shift` in x
    and y and turned about z by up to `turn_deg`, all seeded. No two faces share a vertex or
    touch, so the mesh is open (two-sided). 3 * count vertices, count faces."""
    count = int(count)
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * np.arange(3) / 3 + np.pi / 2
    base = np.c_[np.cos(a), np.sin(a), np.zeros(3)]
    turn = np.radians(rng.uniform(-turn_deg, turn_deg, count))
    dxy = rng.uniform(-shift, shift, (count, 2))
    dz = rng.uniform(-spacing / 8, spacing / 8, count)
    c, s = np.cos(turn), np.sin(turn)
    x = c[:, None] * base[None, :, 0] - s[:, None] * base[None, :, 1] + dxy[:, :1]
    y = s[:, None] * base[None, :, 0] + c[:, None] * base[None, :, 1] + dxy[:, 1:]
    z = np.repeat((np.arange(count) * spacing + dz)[:, None], 3, axis=1)
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    f = np.arange(3 * count, dtype=np.int64).reshape(count, 3)
    return v, f


_BOX_FACES = np.array([[0, 2, 1], [0, 3, 2],   # bottom (-z)
                       [4, 5, 6], [4, 6, 7],   # top (+z)
                       [0, 1, 5], [0, 5, 4],   # -y
                       [1, 2, 6], [1, 6, 5],   # +x
                       [2, 3, 7], [2, 7, 6],   # +y
                       [3, 0, 4], [3, 4, 7]],  # -x
                      dtype=np.int64)


def stacked_plates(count, seed=0, size=(1.6, 1.0), thickness=0.02, gap=0.02, shift=0.03,
                   turn_deg=2.0):
    """`count` thin closed boxes (12 faces, outward) stacked along z with `gap` between them,
    each moved by up to `shift` in x and y and turned about z by up to `turn_deg`, seeded.
    Closed (every box is watertight, the boxes touch nothing). 8 * count vertices, 12 * count
    faces."""
    count = int(count)
    rng = np.random.default_rng(seed)
    hx, hy = size[0] / 2, size[1] / 2
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    turn = np.radians(rng.uniform(-turn_deg, turn_deg, count))
    dxy = rng.uniform(-shift, shift, (count, 2))
    c, s = np.cos(turn), np.sin(turn)
    x = c[:, None] * corners[None, :, 0] - s[:, None] * corners[None, :, 1] + dxy[:, :1]
    y = s[:, None] * corners[None, :, 0] + c[:, None] * corners[None, :, 1] + dxy[:, 1:]
    z0 = np.arange(count) * (thickness + gap)
    xy = np.concatenate([np.stack([x, y], -1)] * 2, axis=1)  # (count, 8, 2)
    z = np.concatenate([np.repeat(z0[:, None], 4, 1), np.repeat(z0[:, None] + thickness, 4, 1)], 1)
    v = np.concatenate([xy, z[..., None]], axis=-1).reshape(-1, 3)
    f = (_BOX_FACES[None] + 8 * np.arange(count)[:, None, None]).reshape(-1, 3)
    return v, f


def _scan_shell_at(k, seed):
    d, f = _cube_sphere(k)
    rng = np.random.default_rng(seed)
    # keep the lower part: faces whose centre lies below a ragged rim around z ~ 0.15
    cen = d[f].mean(axis=1)
    ang = np.arctan2(cen[:, 1], cen[:, 0])
    ph = rng.uniform(0, 2 * np.pi, 4)
    rim = 0.15 + 0.05 * np.sin(3 * ang + ph[0]) + 0.03 * np.sin(7 * ang + ph[1]) \
        + 0.015 * np.sin(17 * ang + ph[2])
    keep = cen[:, 2] < rim
    # a few drop-outs (a scanner's missing patches)
    holes = rng.normal(size=(5, 3))
    holes[:, 2] = -np.abs(holes[:, 2]) - 0.3
    holes /= np.linalg.norm(holes, axis=1, keepdims=True)
    cn = cen / np.linalg.norm(cen, axis=1, keepdims=True)
    for h, r in zip(holes, rng.uniform(0.05, 0.12, len(holes))):
        keep &= np.linalg.norm(cn - h, axis=1) > r
    v, f = _compact(d, f[keep])
    # smooth bumps plus fine per-vertex noise along the normal
    c = rng.normal(size=(16, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    amp = rng.uniform(-0.06, 0.08, 16)
    width = rng.uniform(0.01, 0.06, 16)
    r = 1.0 + (amp * np.exp(-(1.0 - v @ c.T) / width)).sum(axis=1)
    r += rng.normal(0.0, 4e-4, len(v))
    return v * r[:, None], f


def scan_shell(n, seed=0):
    """An open, scan-like bowl of about n faces: the part of a cube-sphere below a ragged rim
    (around z = 0.15), with five drop-out holes, seeded smooth bumps and fine normal noise
    (sigma 4e-4 of the radius). Open (rim and holes are boundaries), so seen at the benchmark's
    angle both its outside and its inside show."""
    k = max(4, int(round(math.sqrt(n / (12 * 0.55)))))
    v, f = _scan_shell_at(k, seed)
    k2 = max(4, int(round(k * math.sqrt(n / len(f)))))  # one correction for the kept fraction
    return (v, f) if k2 == k else _scan_shell_at(k2, seed)


def cad_path(name):
    return CAD_DIR / f"{name}.STL"


def load_cad(name):
    """One of CAD_FILES as (vertices, faces), loaded by trimesh (coincident vertices merged)."""
    import trimesh
    m = trimesh.load(str(cad_path(name)), force="mesh")
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)
