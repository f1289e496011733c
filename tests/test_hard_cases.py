"""Hard cases for exact visibility: every test asserts a property, not just "no crash".

Common checks (``check``):
  overlap      fragments of different faces overlap by < 1e-9 of the page (shapely STRtree
               over ``ill.fragments.geometry``; helper from tests/support/compare.py)
  determinism  two renders give the same ``ill.to_svg()`` bytes
  face ids     where a reference makes sense: the face-id SVG (``face_ids=True``, the same
               writer as ``--face-ids``) rasterised by cairosvg against tests/support/reference.py's
               z-buffer from ``ill.mvp``; a pixel is wrong only if its id is none of the
               reference ids in its 3x3 neighbourhood; wrong < 0.5 % of covered pixels, and
               no face lost: every face the reference shows on >= 30 interior pixels is shown
               on at least half of them (a small face lost whole stays under 0.5 %)
  (no reference where the z-buffer has no answer: exact depth ties, decided by vecillus's
  documented rule -- lower face index in front -- and tested as such)

Then the property each case is about (z-fighting rule, edge-on faces, scale invariance, ...),
and property-based tests (hypothesis) on random triangle soups and random cameras.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import HealthCheck, given, settings, target
from hypothesis import strategies as st

import vecillus
from tests.support import compare
from tests.support import reference as R

W, H = 300, 300
SIZE = f"{W}x{H}"
PAGE = W * H
FACE_ID_MAX_WRONG = 0.005
OVERLAP_MAX = 1e-9  # of the page area


# ----------------------------------------------------------------------------- helpers

def vf(mesh):
    """(vertices float64, faces int64) of a trimesh or a (v, f) pair."""
    if isinstance(mesh, trimesh.Trimesh):
        return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    v, f = mesh
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def render(mesh, **kw):
    kw.setdefault("size", SIZE)
    return vecillus.render(mesh, **kw)


def face_area(ill):
    """Visible area per face index: dict face -> px^2."""
    out = {}
    for g, f in zip(ill.fragments.geometry, np.asarray(ill.fragments.face)):
        out[int(f)] = out.get(int(f), 0.0) + float(g.area)
    return out


def union_of(ill, faces=None):
    geoms = np.asarray(ill.fragments.geometry, dtype=object)
    if faces is not None:
        geoms = geoms[np.isin(np.asarray(ill.fragments.face), list(faces))]
    if len(geoms) == 0:
        return shapely.Polygon()
    return shapely.union_all(geoms)


def page_points(points, mvp):
    """World points -> page (SVG user units) through the mvp (contract formula)."""
    clip = R.to_clip(np.asarray(points, np.float64).reshape(-1, 3), mvp)
    return R.ndc_to_page(clip[:, :2] / clip[:, 3:4], W, H)


def page_triangle(v, face, mvp):
    return shapely.Polygon(page_points(v[face], mvp))


def assert_no_overlap(ill, what=""):
    geoms = np.asarray(ill.fragments.geometry, dtype=object)
    area, n_invalid, n_pairs = compare.fragment_overlap_area(geoms, np.asarray(ill.fragments.face))
    assert area < OVERLAP_MAX * PAGE, (
        f"{what}: fragments of different faces overlap by {area:.3g} px^2 "
        f"({area / PAGE:.3g} of the page; {n_pairs} candidate pairs, {n_invalid} invalid)")


def assert_deterministic(mesh, ill, what="", **kw):
    again = render(mesh, **kw)
    assert again.to_svg() == ill.to_svg(), f"{what}: two renders of the same input differ"


def face_id_check(mesh, ref_v, ref_f, what="", limit=FACE_ID_MAX_WRONG, two_sided=None, **kw):
    """Render face ids and compare with the reference; returns (fraction, ours, ref, ill)."""
    ill = render(mesh, face_ids=True, **kw)
    ours = compare.decode_face_ids(compare.svg_to_rgba(ill.to_svg(), W, H))
    ref, _ = R.zbuffer(ref_v, ref_f, ill.mvp, W, H, two_sided=two_sided)
    frac, n_wrong, n_cov, _ = compare.id_disagreement(ours, ref)
    assert ours.max() < len(ref_f), f"{what}: decoded face id {ours.max()} >= {len(ref_f)} faces"
    if limit is not None:
        assert n_cov > 0, f"{what}: nothing covered"
        assert_no_face_lost(ours, ref, what)
        assert frac < limit, (
            f"{what}: {n_wrong} of {n_cov} covered px ({100 * frac:.3f} %) disagree with the "
            f"reference z-buffer (limit {100 * limit:.2f} %); ours covers {int((ours >= 0).sum())} px, "
            f"the reference {int((ref >= 0).sum())} px")
    return frac, ours, ref, ill


def assert_no_face_lost(ours, ref, what, min_px=30):
    """Every face the reference shows on >= min_px interior pixels (3x3 all that face) is
    shown by us on at least half of them: a small face lost whole is a visibility bug even
    when it is under the global error limit."""
    nb = R.neighbourhood_ids(ref.astype(np.int64), 1, fill=-1)
    interior = (nb == ref[..., None]).all(axis=-1) & (ref >= 0)
    ids, counts = np.unique(ref[interior], return_counts=True)
    lost = []
    for k, c in zip(ids[counts >= min_px], counts[counts >= min_px]):
        m = interior & (ref == k)
        shown = float((ours[m] == k).mean())
        if shown < 0.5:
            lost.append((int(k), int(c), round(shown, 3)))
    assert not lost, (f"{what}: faces the reference shows but we (mostly) do not, as (face, "
                      f"reference interior px, fraction we show): {lost[:8]}")


def check(mesh, what="", reference=True, ref_mesh=None, **kw):
    """No crash, no overlap, deterministic, (optionally) face ids match the reference."""
    ill = render(mesh, **kw)
    assert_no_overlap(ill, what)
    assert_deterministic(mesh, ill, what, **kw)
    if reference:
        v, f = vf(ref_mesh if ref_mesh is not None else mesh)
        face_id_check(mesh, v, f, what, **kw)
    return ill


def box(lo, hi):
    return trimesh.creation.box(bounds=np.array([lo, hi], dtype=np.float64))


def concat(*meshes):
    vs, fs, off = [], [], 0
    for m in meshes:
        v, f = vf(m)
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def square(z=0.0, lo=(0.0, 0.0), hi=(1.0, 1.0), n=1):
    """An n x n grid of the rectangle [lo, hi] at height z, 2 n^2 triangles, normal +z."""
    xs = np.linspace(lo[0], hi[0], n + 1)
    ys = np.linspace(lo[1], hi[1], n + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, float(z))], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f


VIEWS = {
    "iso": dict(view="iso"),
    "az200_el-35": dict(azimuth=200, elevation=-35),
    "persp40": dict(azimuth=30, elevation=25, perspective=40),
}


# ----------------------------------------------------------------------------- degenerate

def _degenerate_and_slivers():
    """An icosphere, then appended: 3 degenerate faces and 40 slivers (some in front of it)."""
    s = trimesh.creation.icosphere(subdivisions=2)
    v = [np.asarray(s.vertices)]
    f = [np.asarray(s.faces)]
    n = len(v[0])
    extra_v = np.array([
        [2.0, 0.0, 0.0], [2.5, 0.0, 0.0], [3.0, 0.0, 0.0],  # collinear
        [1.5, 1.5, 1.5],  # all three corners the same point
    ])
    v.append(extra_v)
    degenerate = [[0, 0, 1], [n, n + 1, n + 2], [n + 3, n + 3, n + 3]]
    base = n + 4
    # a fan of 20 needles through the sphere (width 1e-7 .. 1e-3) and 20 slivers of a flat strip
    rng = np.random.default_rng(7)
    sv, sf = [], []
    for k in range(20):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        w = 10.0 ** rng.uniform(-7, -3)
        p = np.cross(d, [0.3, 0.5, 0.8])
        p /= np.linalg.norm(p)
        sv += [-1.6 * d, 1.6 * d, 0.2 * d + w * p]
        sf.append([base + 3 * k, base + 3 * k + 1, base + 3 * k + 2])
    b2 = base + 60
    xs = np.linspace(-1.5, 1.5, 21)
    for k in range(20):
        sv += [[xs[k], -1.3, -1.2], [xs[k + 1], -1.3, -1.2], [xs[k], -1.3 + 1e-6 * (k + 1), -1.2]]
        sf.append([b2 + 3 * k, b2 + 3 * k + 1, b2 + 3 * k + 2])
    v.append(np.array(sv))
    faces = np.concatenate([f[0], np.array(degenerate), np.array(sf)])
    return np.concatenate(v), faces, list(range(len(f[0]), len(f[0]) + 3))


@pytest.mark.parametrize("view", list(VIEWS))
def test_degenerate_and_sliver_triangles(view):
    v, f, degenerate = _degenerate_and_slivers()
    ill = check((v, f), f"slivers/{view}", **VIEWS[view])
    assert any("degenerate" in w for w in ill.warnings), f"no warning about dropped faces: {ill.warnings}"
    shown = set(np.asarray(ill.fragments.face).tolist())
    assert not shown & set(degenerate), f"degenerate faces {sorted(shown & set(degenerate))} drawn"
    assert max(shown) < len(f), "fragment face index beyond the input faces"


# ----------------------------------------------------------------------------- z-fighting

COPLANAR_VIEWS = {
    "top": dict(view="top"),
    "bottom": dict(view="bottom"),
    "iso": dict(view="iso"),
    "from_below": dict(azimuth=30, elevation=-40),
    "persp_top": dict(view="top", perspective=45),
}


def assert_lower_index_in_front(ill, v, f, what):
    """Coplanar faces: a fragment of face k meets no face j < k, and the fragments cover the
    union of the projected faces."""
    tris = [page_triangle(v, t, ill.mvp) for t in f]
    for g, k in zip(ill.fragments.geometry, np.asarray(ill.fragments.face)):
        for j in range(int(k)):
            a = g.intersection(tris[j]).area
            assert a < 1e-6 * max(tris[j].area, 1e-12) + 1e-9, (
                f"{what}: face {k} shows {a:.3g} px^2 where the coplanar face {j} (lower index) "
                f"should be in front")
    want = shapely.union_all(tris).area
    got = union_of(ill).area
    assert abs(got - want) < 1e-6 * want, f"{what}: fragments cover {got:.6f} px^2, faces {want:.6f}"


@pytest.mark.parametrize("view", list(COPLANAR_VIEWS))
@pytest.mark.parametrize("order", ["A_first", "B_first"])
def test_coplanar_overlap_lower_index_in_front(view, order):
    a = square(0.0, (0.0, 0.0), (2.0, 2.0))
    b = square(0.0, (1.0, 1.0), (3.0, 3.0))
    v, f = concat(a, b) if order == "A_first" else concat(b, a)
    what = f"coplanar/{order}/{view}"
    ill = render((v, f), **COPLANAR_VIEWS[view])
    assert_no_overlap(ill, what)
    assert_deterministic((v, f), ill, what, **COPLANAR_VIEWS[view])
    assert_lower_index_in_front(ill, v, f, what)


@pytest.mark.parametrize("view", ["iso", "from_below", "persp_top"])
def test_three_coplanar_triangles_stack_by_index(view):
    v = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0],
                  [3, 3, 0], [0.2, 1.0, 0], [1.0, 0.2, 0],
                  [-0.5, 1.5, 0], [2.5, 2.0, 0], [1.5, -0.5, 0]], dtype=np.float64)
    f = np.array([[3, 4, 5], [0, 1, 2], [6, 7, 8]])
    what = f"three_coplanar/{view}"
    ill = render((v, f), **COPLANAR_VIEWS[view])
    assert_no_overlap(ill, what)
    assert_lower_index_in_front(ill, v, f, what)
    assert_deterministic((v, f), ill, what, **COPLANAR_VIEWS[view])


@pytest.mark.parametrize("view", ["iso", "from_below"])
def test_near_coplanar_within_tolerance_lower_index_in_front(view):
    """The higher-index square 1e-12 (of a size of 3) nearer the camera still loses: its depth
    agrees with the lower one's within any sensible tolerance, so the rule decides."""
    cam = COPLANAR_VIEWS[view]
    toward = 1e-12 if view == "iso" else -1e-12  # toward the camera (iso is above, the other below)
    a = square(0.0, (0.0, 0.0), (2.0, 2.0))
    b = square(toward, (1.0, 1.0), (3.0, 3.0))
    v, f = concat(a, b)
    ill = render((v, f), **cam)
    assert_no_overlap(ill, f"near_coplanar/{view}")
    assert_deterministic((v, f), ill, f"near_coplanar/{view}", **cam)
    assert_lower_index_in_front(ill, v, f, f"near_coplanar/{view}")


# ----------------------------------------------------------------------------- edge-on

def test_box_front_view_side_faces_edge_on():
    m = box((-1.0, -0.5, -0.75), (1.0, 0.5, 0.75))
    ill = check(m, "box_front", view="front")
    front = set(np.flatnonzero(m.face_normals[:, 1] < -0.5).tolist())
    areas = face_area(ill)
    for k, a in areas.items():
        if k not in front:
            assert a < 1e-9 * PAGE, f"edge-on or back face {k} has {a:.3g} px^2 of fragments"
    rect = shapely.MultiPoint(page_points(m.vertices, ill.mvp)).envelope
    got = union_of(ill, front).area
    assert abs(got - rect.area) < 1e-6 * rect.area, f"front face covers {got}, rectangle {rect.area}"
    # the outline is drawn, and nothing off the outline
    pts = np.concatenate([np.asarray(g.coords) for k in ill.lines for g in ill.lines[k]])
    d = shapely.distance(shapely.points(pts), rect.exterior)
    assert d.max() < 0.5, f"a line is drawn {d.max():.2f} px off the box outline"
    length = sum(g.length for k in ill.lines for g in ill.lines[k])
    assert length > 0.99 * rect.exterior.length, f"outline {length:.1f} px of {rect.exterior.length:.1f}"


@pytest.mark.parametrize("cam", [dict(view="front"), dict(view="front", perspective=40)])
def test_open_square_seen_exactly_edge_on(cam):
    """A lone square in the plane x = 0 seen from the front (ortho) is a line: no fills."""
    v = np.array([[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    ill = render((v, f), **cam)
    assert sum(face_area(ill).values()) < 1e-9 * PAGE
    assert_no_overlap(ill, "edge_on_square")
    assert_deterministic((v, f), ill, "edge_on_square", **cam)


def test_face_in_the_plane_of_the_perspective_eye():
    """Perspective: a horizontal square at the eye's height is edge-on (its plane contains the
    eye) between two boxes below and above it, which must come out right around it."""
    lower = box((-1, -1, -1.0), (1, 1, -0.4))
    upper = box((-1, -1, 0.4), (1, 1, 1.0))
    v_sq, f_sq = square(0.0, (-1.5, -1.5), (1.5, 1.5), n=3)
    v, f = concat(lower, upper, (v_sq, f_sq))
    cam = dict(azimuth=25, elevation=0, perspective=50)
    ill = check((v, f), "eye_plane", **cam)
    sq = set(range(24, 24 + len(f_sq)))
    assert sum(a for k, a in face_area(ill).items() if k in sq) < 1e-6 * PAGE


# ----------------------------------------------------------------------------- near plane

def _cubes_on_ground():
    ground = square(0.0, (-2.0, -2.0), (2.0, 2.0), n=16)
    cubes = [box((x - 0.3, y - 0.3, 0.0), (x + 0.3, y + 0.3, 0.6))
             for x in (-1.2, 0.0, 1.2) for y in (-1.2, 0.0, 1.2)]
    return concat(ground, *cubes)


def test_faces_crossing_the_near_plane():
    v, f = _cubes_on_ground()
    cam = dict(azimuth=30, elevation=20, perspective=50, distance=0.8)
    ill = check((v, f), "near_plane", **cam)
    clip = R.to_clip(v, ill.mvp)
    d = (clip[:, 2] + clip[:, 3])[f]
    crossing = int(((d < 0).any(axis=1) & (d >= 0).any(axis=1)).sum())
    assert crossing > 0, "no face crosses the near plane: the case tests nothing"


def test_camera_inside_the_bounding_box():
    room = box((-2.0, -2.0, 0.0), (2.0, 2.0, 2.0))
    keep = room.face_normals[:, 2] < 0.5  # no ceiling: open, so two-sided
    room = (np.asarray(room.vertices), np.asarray(room.faces)[keep])
    pillar = box((-0.4, 0.3, 0.0), (0.2, 0.9, 1.5))
    crate = box((0.6, -1.2, 0.0), (1.2, -0.6, 0.5))
    v, f = concat(room, pillar, crate)
    cam = dict(azimuth=200, elevation=20, perspective=70, distance=0.3)
    ill = check((v, f), "inside", **cam)
    eye = np.asarray(ill.camera.eye)
    assert (eye > v.min(axis=0)).all() and (eye < v.max(axis=0)).all(), f"eye {eye} not inside"


def test_nothing_in_front_of_the_camera():
    """Camera inside the bounding sphere looking away from the only triangle (it lies behind
    the eye, outside the 10 degree field of view): an empty drawing, no crash."""
    v = np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0]], np.float64)
    f = np.array([[0, 1, 2]])
    cam = dict(view="front", perspective=10, distance=0.5)
    ill = check((v, f), "nothing_in_view", reference=False, **cam)
    ref, _ = R.zbuffer(v, f, ill.mvp, W, H)
    assert (ref < 0).all(), "the case is meant to show nothing"
    assert sum(face_area(ill).values()) == 0.0
    assert not any(ill.lines.values())


# ----------------------------------------------------------------------------- scale

def _scale_model():
    a = trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12)
    b = a.copy()
    b.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    b.apply_translation([1.0, 0.0, 0.0])
    c = box((-1.6, -0.4, -1.4), (2.6, 0.4, -1.1))
    return concat(a, b, c)


SCALES = {"1e-6": (1e-6, 0.0), "1e6": (1e6, 0.0), "offset_1e7": (1.0, 1e7),
          "1e-6_offset_1e7x1e-6": (1e-6, 10.0)}


@pytest.fixture(scope="module")
def unit_renders():
    v, f = _scale_model()
    return {name: render((v, f), **cam) for name, cam in
            {"ortho": dict(azimuth=20, elevation=30),
             "persp": dict(azimuth=20, elevation=30, perspective=40)}.items()}


@pytest.mark.parametrize("cam_name", ["ortho", "persp"])
@pytest.mark.parametrize("scale", list(SCALES))
def test_scale_and_offset_invariance(unit_renders, scale, cam_name):
    v, f = _scale_model()
    s, off = SCALES[scale]
    cam = dict(azimuth=20, elevation=30, **({"perspective": 40} if cam_name == "persp" else {}))
    ref = unit_renders[cam_name]
    ill = render((v * s + off, f), **cam)
    what = f"scale {scale} {cam_name}"
    assert_no_overlap(ill, what)
    assert_deterministic((v * s + off, f), ill, what, **cam)
    a0, a1 = face_area(ref), face_area(ill)
    tol = 1e-7 * PAGE
    big0 = {k for k, a in a0.items() if a > tol}
    big1 = {k for k, a in a1.items() if a > tol}
    assert big0 == big1, f"{what}: visible faces differ: {sorted(big0 ^ big1)[:10]}"
    worst = max(abs(a0.get(k, 0.0) - a1.get(k, 0.0)) for k in set(a0) | set(a1))
    assert worst < tol, f"{what}: a face's visible area differs by {worst:.3g} px^2"
    for kind in set(ref.lines) | set(ill.lines):
        l0 = sum(g.length for g in ref.lines.get(kind, []))
        l1 = sum(g.length for g in ill.lines.get(kind, []))
        assert abs(l0 - l1) < 1e-6 * max(l0, 1.0) + 1e-3, f"{what}: {kind} length {l1} vs {l0}"


def test_unit_scale_model_matches_reference():
    v, f = _scale_model()
    check((v, f), "scale_model", azimuth=20, elevation=30)


# ----------------------------------------------------------------------------- topology

def _book(pages=3):
    """`pages` square pages sharing the spine (0,0,0)-(0,0,1): a non-manifold edge."""
    v = [[0, 0, 0], [0, 0, 1]]
    f = []
    for k in range(pages):
        t = 2 * np.pi * k / pages + 0.3
        d = [math.cos(t), math.sin(t), 0.0]
        v += [[d[0], d[1], 0.0], [d[0], d[1], 1.0]]
        a, b = 2 + 2 * k, 3 + 2 * k
        f += [[0, a, b], [0, b, 1]]
    return np.array(v, np.float64), np.array(f)


@pytest.mark.parametrize("view", list(VIEWS))
def test_non_manifold_edges(view):
    v, f = _book(3)
    ill = check((v, f), f"book/{view}", **VIEWS[view])
    # the spine (three faces on one edge) is a visible line
    spine = page_points(v[:2], ill.mvp)
    samples = spine[0] + np.linspace(0, 1, 50)[:, None] * (spine[1] - spine[0])
    lines = shapely.union_all([g for k in ill.lines for g in ill.lines[k]])
    d = shapely.distance(shapely.points(samples), lines)
    assert (d < 1.5).mean() > 0.99, f"the non-manifold spine is not drawn (max gap {d.max():.2f} px)"
    # and all lines agree with the reference's visible feature edges
    ref = R.visible_edge_samples(v, f, ill.mvp, W, H)
    precision, recall, _ = compare.line_metrics(ill.lines, ref.points(visible=True), W, H)
    assert precision > 0.99 and recall > 0.99, (precision, recall)


def _flipped_cube(flip=(1, 4, 7, 10)):
    m = box((-1, -1, -1), (1, 1, 1))
    f = np.asarray(m.faces).copy()
    f[list(flip)] = f[list(flip)][:, ::-1]
    return np.asarray(m.vertices), f, np.asarray(m.faces)


@pytest.mark.parametrize("view", list(VIEWS))
def test_inconsistent_winding_is_two_sided(view):
    v, f, f_ok = _flipped_cube()
    ill = check((v, f), f"flipped/{view}", **VIEWS[view])
    good = render((v, f_ok), **VIEWS[view])
    a, b = face_area(ill), face_area(good)
    worst = max(abs(a.get(k, 0.0) - b.get(k, 0.0)) for k in set(a) | set(b))
    assert worst < 1e-7 * PAGE, f"flipped/{view}: visible areas differ by {worst:.3g} px^2: {a} vs {b}"
    # two-sided shading: a flipped face is shaded like the same face wound the right way
    col = {int(k): c for k, c in zip(ill.fragments.face, ill.fragments.color)}
    col_ok = {int(k): c for k, c in zip(good.fragments.face, good.fragments.color)}
    for k in col:
        if a[k] < 1e-7 * PAGE:
            continue
        assert np.allclose(col[k], col_ok[k], atol=1e-9), f"face {k}: {col[k]} vs {col_ok[k]}"


def test_inconsistent_winding_torus_matches_reference():
    m = trimesh.creation.torus(1.0, 0.35, major_sections=32, minor_sections=16)
    f = np.asarray(m.faces).copy()
    rng = np.random.default_rng(3)
    flip = rng.random(len(f)) < 0.3
    f[flip] = f[flip][:, ::-1]
    check((np.asarray(m.vertices), f), "flipped_torus", azimuth=20, elevation=30)


def test_duplicate_faces():
    m = box((-1, -1, -1), (1, 1, 1))
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    n = len(f)
    # exact duplicates (same indices) of faces 0..3, and copies on coincident new vertices of 4..7
    dup_same = f[:4]
    v_copy = v[f[4:8].ravel()]
    dup_copy = len(v) + np.arange(12).reshape(4, 3)
    v2 = np.concatenate([v, v_copy])
    f2 = np.concatenate([f, dup_same, dup_copy])
    for view in VIEWS:
        ill = check((v2, f2), f"duplicates/{view}", **VIEWS[view])
        areas = face_area(ill)
        for k in range(n, len(f2)):
            assert areas.get(k, 0.0) < 1e-9 * PAGE, (
                f"duplicates/{view}: duplicate face {k} shows {areas[k]:.3g} px^2; the lower-index "
                f"original must be in front")


def test_duplicate_face_reversed_winding():
    """A triangle and its reverse alone form a closed (zero-volume) shell: each side shows the
    face wound toward the camera, as in the reference. Inside an open sheet the pair is two-sided
    and the lower index is in front from both sides."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float64)
    f = np.array([[0, 1, 2], [0, 2, 1]])
    for view, shown in (("top", 0), ("bottom", 1)):
        ill = check((v, f), f"reversed_pair/{view}", view=view)
        a = face_area(ill)
        assert a.get(1 - shown, 0.0) < 1e-9 * PAGE and a.get(shown, 0.0) > 0, f"{view}: {a}"
    sv, sf = square(0.0, (-1.0, -1.0), (2.0, 2.0), n=3)
    k = 8  # a triangle of the sheet, appended again reversed
    f2 = np.concatenate([sf, sf[k:k + 1, ::-1]])
    for view in ("top", "bottom", "iso", "az200_el-35"):
        # no reference here: a z-buffer has no tie rule (its two depths differ in the last bit)
        ill = check((sv, f2), f"reversed_dup_in_sheet/{view}", reference=False,
                    **COPLANAR_VIEWS.get(view, VIEWS.get(view)))
        a = face_area(ill)
        assert a.get(len(sf), 0.0) < 1e-9 * PAGE and a.get(k, 0.0) > 0, f"{view}: {a}"


def test_t_junctions():
    # a square: one big triangle on the left, two on the right meeting at a T-vertex (1, 1)
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 1, 0]], np.float64)
    f = np.array([[0, 2, 3], [0, 1, 4], [1, 2, 4]])
    for view, cam in {"top": dict(view="top"), "iso": dict(view="iso"),
                      "persp": dict(azimuth=10, elevation=50, perspective=60)}.items():
        ill = check((v, f), f"tjunction/{view}", **cam)
        want = shapely.MultiPoint(page_points(v[:4], ill.mvp)).convex_hull.area
        got = union_of(ill).area
        assert abs(got - want) < 1e-6 * want, f"{view}: crack or overlap at the T-junction"
    # and on a closed box with a split face (now open: two-sided)
    m = box((-1, -1, -1), (1, 1, 1))
    bv, bf = np.asarray(m.vertices), np.asarray(m.faces)
    top = np.flatnonzero(m.face_normals[:, 2] > 0.5)
    c = len(bv)
    t = bf[top[0]]  # split this top triangle at the midpoint of its first edge
    mid = (bv[t[0]] + bv[t[1]]) / 2
    new = np.array([[t[0], c, t[2]], [c, t[1], t[2]]])
    bf2 = np.concatenate([np.delete(bf, top[0], axis=0), new])
    check((np.concatenate([bv, [mid]]), bf2), "tjunction_box", view="iso")


# ----------------------------------------------------------------------------- interpenetration

def _cube_and_bar():
    return box((-1, -1, -1), (1, 1, 1)), box((-0.5, -0.5, -2), (0.5, 0.5, 2))


def test_interpenetrating_boxes_one_part():
    a, b = _cube_and_bar()
    for view in VIEWS:
        check(concat(a, b), f"interpenetrating/{view}", **VIEWS[view])


@pytest.fixture(scope="module")
def two_part_glb(tmp_path_factory):
    a, b = _cube_and_bar()
    sc = trimesh.Scene()
    sc.add_geometry(a, geom_name="cube", node_name="cube")
    sc.add_geometry(b, geom_name="bar", node_name="bar")
    p = tmp_path_factory.mktemp("glb") / "cube_bar.glb"
    sc.export(p)
    return p


def test_interpenetrating_boxes_two_parts(two_part_glb):
    m = trimesh.load(two_part_glb, force="mesh", process=False)
    for view in VIEWS:
        check(str(two_part_glb), f"interpenetrating_glb/{view}", ref_mesh=m, **VIEWS[view])


def test_interpenetrating_boxes_intersection_lines(two_part_glb):
    """From iso the bar leaves the cube's top face along a square; its two near sides
    (x = 0.5 and y = -0.5 at z = 1) are visible, the far two hidden by the bar itself."""
    ill = render(str(two_part_glb), view="iso")
    lines = ill.lines.get("intersection", [])
    assert lines, "no 'intersection' lines"
    seg = np.array([[[0.5, -0.5, 1], [0.5, 0.5, 1]], [[-0.5, -0.5, 1], [0.5, -0.5, 1]]], np.float64)
    t = np.linspace(0, 1, 200)[:, None]
    want = np.concatenate([page_points(s[0] + t * (s[1] - s[0]), ill.mvp) for s in seg])
    ours = shapely.union_all(lines)
    recall = float((shapely.distance(shapely.points(want), ours) < 1.5).mean())
    expected = shapely.union_all([shapely.LineString(page_points(s, ill.mvp)) for s in seg])
    mids, lens, _ = compare.resample_lines(lines)
    precision = float(lens[shapely.distance(shapely.points(mids), expected) < 1.5].sum() / lens.sum())
    assert recall > 0.99 and precision > 0.99, (recall, precision)


# ----------------------------------------------------------------------------- thin shells

def _thin_shell(gap=1e-9):
    """Two unit squares `gap` apart (z = 0: faces 0, 1; z = gap: faces 2, 3), open."""
    return concat(square(0.0), square(gap))


@pytest.mark.parametrize("cam", [dict(view="top"), dict(view="bottom"),
                                 dict(view="top", perspective=40),
                                 dict(view="bottom", perspective=40)],
                         ids=["top", "bottom", "top_persp", "bottom_persp"])
def test_paper_thin_shell_face_on_nearer_sheet_wins(cam):
    v, f = _thin_shell()
    what = f"thin/{cam}"
    ill = check((v, f), what, **cam)
    a = face_area(ill)
    near = {2, 3} if cam["view"] == "top" else {0, 1}
    far = {0, 1, 2, 3} - near
    total = sum(a.values())
    assert total > 0
    assert sum(a.get(k, 0.0) for k in far) < 1e-9 * PAGE, (
        f"{what}: the far sheet (faces {sorted(far)}) shows through the near one 1e-9 in front: {a}")


@pytest.mark.parametrize("view", ["iso", "az200_el-35"])
def test_paper_thin_shell_oblique_no_stripes(view):
    """Seen obliquely the 1e-9 gap is within the depth tolerance (or not), but either way one
    sheet shows everywhere: parallel planes in orthographic projection have a constant depth
    difference, so a mix of both sheets would be z-fighting stripes."""
    v, f = _thin_shell()
    cam = VIEWS[view]
    ill = render((v, f), **cam)
    assert_no_overlap(ill, f"thin/{view}")
    assert_deterministic((v, f), ill, f"thin/{view}", **cam)
    a = face_area(ill)
    lower, upper = a.get(0, 0) + a.get(1, 0), a.get(2, 0) + a.get(3, 0)
    assert min(lower, upper) < 1e-9 * PAGE, f"thin/{view}: both sheets show ({lower}, {upper} px^2)"
    want = shapely.MultiPoint(page_points(v, ill.mvp)).convex_hull.area
    assert abs(lower + upper - want) < 1e-6 * want


# ----------------------------------------------------------------------------- one triangle

@pytest.mark.parametrize("view", list(VIEWS) + ["front"])
def test_one_triangle(view):
    v = np.array([[0, 0, 0], [1, 0, 0.2], [0.3, 1, 0.5]], np.float64)
    f = np.array([[0, 1, 2]])
    cam = VIEWS.get(view, dict(view=view))
    ill = check((v, f), f"one_triangle/{view}", **cam)
    tri = page_triangle(v, f[0], ill.mvp)
    assert len(ill.fragments.geometry) == 1
    assert abs(ill.fragments.geometry[0].area - tri.area) < 1e-6 * tri.area
    length = sum(g.length for k in ill.lines for g in ill.lines[k])
    assert abs(length - tri.exterior.length) < 1e-3 * tri.exterior.length, (length, tri.exterior.length)
    assert not ill.lines.get("silhouette") and not ill.lines.get("crease")


# ----------------------------------------------------------------------------- property based

SOUP_SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                         suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
SOUP_MAX_WRONG = 0.01

coord = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def soups(draw):
    n = draw(st.integers(2, 30))
    v = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=3 * n, max_size=3 * n)),
                 dtype=np.float64).reshape(-1, 3)
    f = np.arange(3 * n).reshape(n, 3)
    return v, f


@st.composite
def cameras(draw):
    cam = dict(azimuth=draw(st.floats(-180, 180)), elevation=draw(st.floats(-90, 90)))
    if draw(st.booleans()):
        cam["perspective"] = draw(st.floats(10, 120))
        if draw(st.booleans()):
            cam["distance"] = draw(st.floats(0.3, 4.0))
    return cam


def _nondegenerate(v, f):
    t = v[f]
    area2 = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    diag = np.linalg.norm(v.max(0) - v.min(0))
    return bool((area2 > 1e-6 * max(diag, 1e-300) ** 2).any())


WORST = {"fraction": 0.0, "example": None}


@pytest.fixture(scope="module", autouse=True)
def _report_worst_soup():
    yield
    if WORST["example"] is not None:
        print(f"\nrandom soups: worst face-id mismatch {100 * WORST['fraction']:.4f} % of covered px "
              f"(limit {100 * SOUP_MAX_WRONG:g} %), camera {WORST['example'][1]}")


@pytest.mark.slow
@SOUP_SETTINGS
@given(soup=soups(), cam=cameras())
def test_random_soups_match_reference(soup, cam):
    v, f = soup
    try:
        ill = render((v, f), **cam)
    except vecillus.VecillusError as e:  # allowed only when nothing has real area
        assert not _nondegenerate(v, f), f"error on a soup with real triangles: {e}"
        return
    assert_no_overlap(ill, f"soup {cam}")
    assert render((v, f), **cam).to_svg() == ill.to_svg(), "not deterministic"
    frac, ours, ref, _ = face_id_check((v, f), v, f, f"soup {cam}", limit=None, **cam)
    n_cov = int(((ours >= 0) | (ref >= 0)).sum())
    if n_cov >= 200:  # below that a pixel or two is a large fraction: no limit applies
        target(float(frac), label="face-id mismatch")  # steer the search toward the worst case
        if frac > WORST["fraction"]:
            WORST.update(fraction=frac, example=(v.tolist(), cam))
    assert_no_face_lost(ours, ref, f"soup cam={cam} v={v.tolist()}")
    assert frac < SOUP_MAX_WRONG or n_cov < 200, (
        f"{100 * frac:.2f} % of {n_cov} covered px disagree with the reference\n"
        f"cam={cam}\nv={v.tolist()}")


