"""Regenerate the bundled sample models (deterministic: same code, same bytes).

    python samples/make_models.py

vecillus/data/demo.ply: a flanged bushing, a surface of revolution with a bore, chamfers and
a fillet, so the demo figure shows silhouettes, creases, smooth shading and self-occlusion.

samples/models/ (the gallery of issue 3, samples/make_gallery.py; licence: LICENSE.md there):
- claw.ply: a stand-in for the paper's dinosaur claw (Figures 3-8): a three-toed clawed foot,
  a leg stub, the ball of the foot, three toes with knuckles and skin folds, a small claw on
  each, and a big sickle claw on a short raised inner toe. Every piece is a closed tube swept
  along a curved spine (a shrinking, flattened ellipse; rotation-minimising frames) or an
  ellipsoid; fine ridges and growth bands (a small sinusoidal modulation of the radius) give
  the detail that shading can show - or hide. The pieces overlap where they join.
- sphere.ply: an icosphere, for Figure 9's row of coloured spheres.
- shaft.ply: a milled stepped shaft (Figures 10-11): a surface of revolution with a collar,
  fillets in every inner corner, chamfers on every outer edge, a retaining-ring groove and
  centre-drill holes at both ends; the axis is world X.
"""

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "vecillus" / "data"
MODELS = HERE / "models"


def bushing(sections=96):
    # (radius, height) profile, counter-clockwise, closed: bore 6, shaft 10, flange 18.
    fillet = [(10 + 2 - 2 * np.cos(a), 4 + 2 - 2 * np.sin(a)) for a in np.linspace(np.pi / 2, 0, 7)[1:-1]]
    profile = [(6, 0), (17, 0), (18, 1), (18, 3), (17, 4), (12, 4), *fillet,
               (10, 6), (10, 19), (9, 20), (7, 20), (6, 19)]
    profile = np.array(profile + [profile[0]], dtype=float)
    mesh = trimesh.creation.revolve(profile, sections=sections)
    return mesh


# ---------------------------------------------------------------------------------------------
# claw.ply: closed swept tubes


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _spine(origin, forward, down, length, turn, n, power=1.6, twist=0.0):
    """Points (n, 3) of a planar-ish curve that curls more and more toward its end.

    It starts at `origin` heading along `forward` and turns toward `down` by `turn` radians
    in all, the heading angle growing as s**power (s = arc length / length), like a claw or
    a horn; `twist` bends it slightly out of its plane (radians over the whole length).
    """
    s = np.linspace(0.0, 1.0, n)
    phi = turn * s ** power
    f, d = _unit(np.asarray(forward, float)), np.asarray(down, float)
    d = _unit(d - (d @ f) * f)
    side = np.cross(f, d)
    heading = (np.cos(phi)[:, None] * f + np.sin(phi)[:, None] * d) * np.cos(twist * s)[:, None] \
        + np.sin(twist * s)[:, None] * side
    step = np.diff(s)[:, None] * length
    mid = 0.5 * (heading[1:] + heading[:-1])
    return np.vstack([np.zeros(3), np.cumsum(mid * step, axis=0)]) + np.asarray(origin, float), s


def _frames(points, up_hint):
    """Rotation-minimising frames along a polyline (double reflection, Wang et al. 2008)."""
    t = np.gradient(points, axis=0)
    t = _unit(t)
    r = np.empty_like(points)
    h = np.asarray(up_hint, float)
    r[0] = _unit(h - (h @ t[0]) * t[0])
    for i in range(len(points) - 1):
        v1 = points[i + 1] - points[i]
        c1 = v1 @ v1
        rl = r[i] - (2.0 / c1) * (v1 @ r[i]) * v1
        tl = t[i] - (2.0 / c1) * (v1 @ t[i]) * v1
        v2 = t[i + 1] - tl
        c2 = v2 @ v2
        r[i + 1] = rl - (2.0 / c2) * (v2 @ rl) * v2 if c2 > 1e-30 else rl
    return t, _unit(r), _unit(np.cross(t, r))


def tube(points, s, radius, around, flat=1.0, ridges=0, ridge_depth=0.0, bands=0, band_depth=0.0,
         up_hint=(0, 0, 1), keel=0.0):
    """A closed tube swept along `points`: flat cap at the start, a single apex at the end.

    The cross-section at arc parameter s is an ellipse of semi-axes radius(s) (in the plane of
    curvature, toward `up_hint`) and flat*radius(s) (sideways), scaled by
    1 + ridge_depth sin(ridges theta) (fine ridges along the tube), 1 + band_depth sin(2 pi bands s)
    (growth bands across it) and 1 - keel cos(theta) (a sharper edge on the inner side).
    The last point of `points` is the apex.
    """
    _, nrm, bin_ = _frames(points, up_hint)
    theta = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    rings = len(points) - 1
    rr = radius(s[:rings])[:, None] * (1.0 + ridge_depth * np.sin(ridges * theta))[None, :] \
        * (1.0 + band_depth * np.sin(2 * np.pi * bands * s[:rings]))[:, None] \
        * (1.0 - keel * np.cos(theta))[None, :]
    ring = (points[:rings, None, :]
            + rr[..., None] * (np.cos(theta)[None, :, None] * nrm[:rings, None, :]
                               + flat * np.sin(theta)[None, :, None] * bin_[:rings, None, :]))
    verts = np.vstack([ring.reshape(-1, 3), points[:1], points[-1:]])
    base, apex = rings * around, rings * around + 1
    j = np.arange(around)
    jn = (j + 1) % around
    faces = []
    for i in range(rings - 1):
        a, b = i * around + j, (i + 1) * around + j
        an, bn = i * around + jn, (i + 1) * around + jn
        faces += [np.column_stack([a, an, bn]), np.column_stack([a, bn, b])]
    last = (rings - 1) * around
    faces.append(np.column_stack([last + j, last + jn, np.full(around, apex)]))
    faces.append(np.column_stack([jn, j, np.full(around, base)]))
    mesh = trimesh.Trimesh(verts, np.vstack(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _ellipsoid(center, axes, subdivisions):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.vertices = m.vertices * np.asarray(axes, float) + np.asarray(center, float)
    return m


def _dome(r0, r1, a=0.08, b=0.08, start=0.03):
    """Radius profile of a limb segment: r0 -> r1, rounded at both ends (quarter ellipses)."""
    def r(s):
        base = r0 + (r1 - r0) * s
        ends = np.sqrt(np.clip(np.minimum(s + start, a) / a * (2 - np.minimum(s + start, a) / a), 0, 1)) \
            * np.sqrt(np.clip(np.minimum(1 - s, b) / b * (2 - np.minimum(1 - s, b) / b), 0, 1))
        return base * np.maximum(ends, 0.02)
    return r


def _joints(r, where, bulge=0.12, width=0.05):
    """Radius profile r with knuckle bulges (Gaussian, relative height `bulge`) at `where`."""
    def rr(s):
        k = sum(np.exp(-0.5 * ((s - w) / width) ** 2) for w in where)
        return r(s) * (1 + bulge * k)
    return rr


def claw(detail=1.0):
    """A three-toed clawed foot, a stand-in for the paper's dinosaur claw (world Z up).

    A short leg stub (cut flat at the top), the ball of the foot, three toes with knuckles and
    skin folds, a small claw on each toe, and a big sickle claw raised on a short inner toe.
    Every piece is a closed tube (or an ellipsoid); the pieces overlap where they join.
    `detail` scales the number of rings and of points around every tube (1: the bundled model).
    """
    def n(k):
        return max(8, int(round(k * detail)))

    parts = []
    # leg stub (metatarsus), cut flat at the top, running down and forward into the ball
    pts, s = _spine((-2.6, 0.0, 5.2), (0.55, 0.0, -1.0), (1, 0, 0), 5.6, np.radians(10), n(33))
    parts.append(tube(pts, s, lambda s: 1.9 - 0.3 * s, n(32), flat=0.8, bands=14, band_depth=0.006,
                      up_hint=(1, 0, 0)))
    # ball of the foot
    parts.append(_ellipsoid((0.6, 0.0, 0.3), (2.6, 2.7, 1.6), 3 if detail >= 1 else 2))
    # three toes fanned out forward (yaw in degrees), arched down to the ground
    for yaw, length, r0 in [(-30, 7.0, 1.0), (0, 9.0, 1.1), (30, 7.5, 1.0)]:
        a = np.radians(yaw)
        fwd = (np.cos(a), np.sin(a), 0.25)
        pts, s = _spine((1.2, 0.5 * np.sin(a), 0.2), fwd, (0, 0, -1), length, np.radians(38), n(81), power=1.2)
        parts.append(tube(pts, s, _joints(_dome(r0, 0.62 * r0, a=0.1, b=0.14), [0.36, 0.64, 0.86], 0.13, 0.045),
                          n(28), flat=0.85, bands=24, band_depth=0.02, up_hint=(0, 0, 1)))
        # small claw from the toe tip, curling down
        d = _unit(pts[-1] - pts[-6])
        cpts, cs = _spine(pts[-1] - 0.12 * length * d, d + (0, 0, 0.35), (0, 0, -1), 3.2, np.radians(105),
                          n(49), power=1.3)
        parts.append(tube(cpts, cs, lambda s, r=0.55 * r0: r * (1 - s) ** 0.8 + 0.006, n(24), flat=0.62,
                          ridges=7, ridge_depth=0.02, bands=10, band_depth=0.015, up_hint=(0, 0, -1), keel=0.1))
    # the inner toe, short and raised, on the -Y side ...
    a = np.radians(-65)
    pts, s = _spine((0.6, -1.7, 0.5), (np.cos(a), np.sin(a), 0.45), (0, 0, -1), 4.4, np.radians(12), n(33))
    parts.append(tube(pts, s, _joints(_dome(1.0, 1.1, a=0.15, b=0.25), [0.55], 0.12, 0.08), n(28), flat=0.85,
                      bands=8, band_depth=0.02, up_hint=(0, 0, 1)))
    # ... with the sickle claw: rising from the toe tip, curling forward and down
    a = np.radians(-30)
    f = np.array([np.cos(a), np.sin(a), 0.0])
    h0 = np.sin(np.radians(35)) * f + np.cos(np.radians(35)) * np.array([0.0, 0.0, 1.0])
    d = _unit(pts[-1] - pts[-4])
    cpts, cs = _spine(pts[-1] - 1.0 * d, h0, f, 11.4, np.radians(150), n(111), power=1.3, twist=np.radians(-5))
    parts.append(tube(cpts, cs, lambda s: 0.85 * (1 - s) ** 0.8 + 0.008, n(40), flat=0.55,
                      ridges=9, ridge_depth=0.012, bands=22, band_depth=0.012, up_hint=f, keel=0.14))
    return trimesh.util.concatenate(parts)


# ---------------------------------------------------------------------------------------------
# shaft.ply: a stepped shaft, surface of revolution


def _fillet(cr, cz, r, a0, a1, n=7):
    """Inner points of a circular fillet arc (centre (cr, cz), radius r) from a0 to a1."""
    a = np.linspace(a0, a1, n)
    return [(cr + r * np.cos(t), cz + r * np.sin(t)) for t in a]


def shaft(sections=128):
    """A stepped shaft along world X, 100 long, with a collar, fillets, chamfers and a groove.

    Profile in (radius, height), from the tip of one centre-drill cone on the axis, up the
    outside, to the tip of the other: journal r 8, fillet 1.5, step r 11, fillet 2, collar
    r 17, fillet 2, r 11 with a retaining-ring groove, fillet 1.5, journal r 7. Every outer
    edge has a 0.6 chamfer.
    """
    c, h = 0.6, np.pi / 2
    prof = [(0.0, 4.5), (2.6, 0.0), (8.0 - c, 0.0), (8.0, c), (8.0, 21.5)]
    prof += _fillet(9.5, 21.5, 1.5, 2 * h, h)[1:-1]
    prof += [(9.5, 23.0), (11.0 - c, 23.0), (11.0, 23.0 + c), (11.0, 34.0)]
    prof += _fillet(13.0, 34.0, 2.0, 2 * h, h)[1:-1]
    prof += [(13.0, 36.0), (17.0 - c, 36.0), (17.0, 36.0 + c), (17.0, 44.0 - c), (17.0 - c, 44.0),
             (13.0, 44.0)]
    prof += _fillet(13.0, 46.0, 2.0, 3 * h, 2 * h)[1:-1]
    prof += [(11.0, 46.0), (11.0, 64.0), (10.2, 64.0), (10.2, 65.4), (11.0, 65.4),
             (11.0, 72.0 - c), (11.0 - c, 72.0), (8.5, 72.0)]
    prof += _fillet(8.5, 73.5, 1.5, 3 * h, 2 * h)[1:-1]
    prof += [(7.0, 73.5), (7.0, 100.0 - c), (7.0 - c, 100.0), (2.6, 100.0), (0.0, 95.5)]
    mesh = trimesh.creation.revolve(np.array(prof, dtype=float), sections=sections)
    if mesh.volume < 0:
        mesh.invert()
    # centre it and lay it along +X
    mesh.apply_translation((0.0, 0.0, -50.0))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    return mesh


def sphere(subdivisions=3):
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)


def _write(path, mesh):
    parts = mesh.split(only_watertight=False)
    assert mesh.is_watertight and mesh.is_winding_consistent, path
    assert all(p.is_watertight and p.volume > 0 for p in parts), path  # every piece closed, outward
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary"))
    print(f"{path.relative_to(HERE.parent)}: {len(mesh.faces)} faces, {path.stat().st_size} bytes")
    return len(mesh.faces), len(parts)


LICENSE = """# Licence of the sample models

The models in this folder are generated procedurally by `samples/make_models.py` (our own
code: nothing is downloaded, scanned or derived from anyone else's model), deterministically:
`python samples/make_models.py` rewrites them byte for byte.

They are dedicated to the public domain under CC0 1.0 Universal
(https://creativecommons.org/publicdomain/zero/1.0/): use them for anything, without asking
and without attribution.

| file | faces | pieces | what |
|---|---|---|---|
{rows}

All are binary PLY, world Z up, every piece a closed, outward-wound surface.
"""


def main():
    DATA.mkdir(parents=True, exist_ok=True)
    MODELS.mkdir(parents=True, exist_ok=True)
    _write(DATA / "demo.ply", bushing())
    what = {"claw.ply": "a three-toed clawed foot with a sickle claw, ridged and banded (Figures 3-8)",
            "sphere.ply": "an icosphere of radius 1 (Figure 9)",
            "shaft.ply": "a stepped shaft, 100 long along X, with fillets, chamfers, a collar, a groove and "
                         "centre holes (Figures 10-11)"}
    rows = []
    for name, mesh in (("claw.ply", claw()), ("sphere.ply", sphere()), ("shaft.ply", shaft())):
        faces, pieces = _write(MODELS / name, mesh)
        rows.append(f"| `{name}` | {faces} | {pieces} | {what[name]} |")
    (MODELS / "LICENSE.md").write_text(LICENSE.format(rows="\n".join(rows)), encoding="utf-8")
    print("samples/models/LICENSE.md")


if __name__ == "__main__":
    main()
