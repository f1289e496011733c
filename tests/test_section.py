"""Sections (vecillus.section): caps are exactly the cut polygons, the hatching stays inside
the caps' visible region, caps' visibility matches the reference z-buffer, the outline goes
through hidden-line removal, an open part shows its inside, and the figure looks the same
in Chromium as in cairosvg."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh

import vecillus
from tests.support import compare
from tests.support import reference as R
from vecillus.errors import VecillusError
from vecillus.scene import MeshParts, load_scene
from vecillus.scenefile import _load_part, load_scene_file, render_scene
from vecillus.section import Plane, cut, parse_plane

ROOT = Path(__file__).resolve().parents[1]
SECTION = ROOT / "samples" / "assembly" / "section.yaml"
W, H = 400, 300


def _assembly():
    sf = load_scene_file(SECTION)
    meshes = MeshParts(meshes=tuple(_load_part(p, sf.path, f"parts[{i}]") for i, p in enumerate(sf.parts)),
                       source=str(sf.path), labels=tuple(p.name for p in sf.parts),
                       names=tuple(p.name for p in sf.parts))
    return load_scene(meshes, [p.matrix for p in sf.parts])


def _origin(plane: Plane) -> np.ndarray:
    """A point of the plane: a x + b y + c z + d = 0 at -d / |(a, b, c)| along the unit normal."""
    return -plane.d / np.linalg.norm([plane.a, plane.b, plane.c]) * plane.normal


def _trimesh_cut_area(V, F, plane: Plane) -> float:
    """The area trimesh's own plane section of (V, F) encloses: trimesh.intersections.mesh_plane's
    segments, their arrangement's faces (shapely.polygonize), combined by symmetric difference
    (the even-odd rule)."""
    mesh = trimesh.Trimesh(V, F, process=True)
    segs = trimesh.intersections.mesh_plane(mesh, plane.normal, _origin(plane))
    if len(segs) == 0:
        return 0.0
    n = plane.normal
    e1 = np.cross(np.eye(3)[int(np.argmin(np.abs(n)))], n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    # trimesh computes each triangle's segment on its own: its Path2D joins ends a rounding
    # apart into closed curves; their polygons combined by the even-odd rule
    path = trimesh.load_path(np.stack([segs @ e1, segs @ e2], axis=-1))
    acc = shapely.Polygon()
    for poly in path.polygons_closed:
        if poly is not None:
            acc = acc.symmetric_difference(shapely.Polygon(poly.exterior))
    return float(acc.area)


PLANES = {"x=0": [1, 0, 0, 0], "y=0 back": [0, -1, 0, 0], "oblique": [0.3, -0.5, 0.2, -4.0],
          "through the bolts": [0, 1, 0, -20.0], "across the axis (rings)": [0, 0, -1, 12.0]}


@pytest.fixture(scope="module")
def assembly():
    return _assembly()


@pytest.mark.parametrize("name", list(PLANES))
def test_caps_are_the_cut_polygons(assembly, name):
    plane = parse_plane(PLANES[name], "test")
    cs, c = cut(assembly, plane)
    used = assembly.vertices[assembly.faces.reshape(-1)]
    scale2 = float(np.sum(np.ptp(used, axis=0) ** 2))
    tol = 1e-9 * scale2
    capped = 0
    for k in range(assembly.n_parts):
        # a part of several shells (a bolt's head, washer and shank) is capped shell by shell
        shells = trimesh.Trimesh(assembly.vertices, assembly.faces[assembly.part == k]).split(only_watertight=False)
        want = sum(_trimesh_cut_area(b.vertices, b.faces, plane) for b in shells)
        got = c.cap_area.get(k, 0.0)
        assert got == pytest.approx(want, abs=tol), (name, k)
        # the cap's triangles tile exactly that area
        tri = cs.vertices[cs.faces[c.cap_faces[c.cap_part == k]]]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        assert area == pytest.approx(want, abs=tol)
        # ... in the plane
        if len(tri):
            assert np.abs(plane.distance(tri.reshape(-1, 3))).max() < 1e-9 * np.sqrt(scale2)
            capped += 1
        # the kept faces are the part's on the kept side, and the capped part is closed again
        mesh = trimesh.Trimesh(cs.vertices, cs.faces[cs.part == k], process=True)
        if len(shells) == 1:
            assert mesh.is_watertight and mesh.is_winding_consistent, (name, k)
        else:  # closed shells, some touching: every edge has an even number of faces
            assert (np.unique(mesh.edges_sorted, axis=0, return_counts=True)[1] % 2 == 0).all(), (name, k)
        assert (plane.distance(cs.vertices[np.unique(cs.faces[cs.part == k])]) <= 1e-9 * np.sqrt(scale2)).all()
        orig = trimesh.Trimesh(assembly.vertices, assembly.faces[assembly.part == k], process=True)
        kept = trimesh.intersections.slice_mesh_plane(orig, -plane.normal, _origin(plane))
        if len(tri):  # the kept side's surface plus the cap
            assert mesh.area == pytest.approx(kept.area + want, abs=tol)
            assert mesh.volume > 0
        elif len(kept.faces):
            assert mesh.area == pytest.approx(kept.area, abs=tol)
    assert capped >= 1
    assert cs.closed.all()


def test_plane_is_checked():
    for bad in ([0, 0, 0, 1], [1, 0, 0], [1, 0, "a", 0], [1, 0, 0, float("nan")], "x=0", [True, 0, 0, 0]):
        with pytest.raises(VecillusError) as e:
            parse_plane(bad, "scene.yaml")
        assert "'section.plane' must be [a, b, c, d]" in e.value.problem
    with pytest.raises(VecillusError) as e:
        vecillus.render(trimesh.creation.box(), section=[1, 0, 0, 5])
    assert "keeps nothing" in e.value.problem


def test_scene_file_errors_are_one_line(tmp_path):
    scene = SECTION.read_text().replace("section: {plane: [1, 0, 0, 0]}", "section: {plane: [1, 0, 0], cap: 1}")
    (tmp_path / "s.yaml").write_text(scene.replace("mesh: ", f"mesh: {SECTION.parent}/"))
    r = subprocess.run([sys.executable, "-m", "vecillus", "render", str(tmp_path / "s.yaml"), "-o",
                        str(tmp_path / "s.svg")], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "'section.cap'" in r.stderr and "section.plane" in r.stderr


@pytest.fixture(scope="module")
def section_ill():
    return render_scene(SECTION, size=f"{W}x{H}", overrides={"page.layers": "parts"})


def test_hatch_lies_inside_the_caps_visible_region(section_ill, assembly):
    ill = section_ill
    caps = ill.fragments.face >= assembly.n_loaded  # cap faces are numbered after the file's faces
    region = shapely.union_all(np.asarray(ill.fragments.geometry, dtype=object)[caps])
    hatch = ill.lines["hatch"]
    assert len(hatch) > 50
    outside = sum(g.difference(region.buffer(1e-6)).length for g in hatch)
    assert outside < 1e-6 * sum(g.length for g in hatch)
    # every visible cap is hatched, and hatching covers it (lines across its whole width)
    owners = np.asarray(ill.line_parts["hatch"])
    assert set(owners.tolist()) == {0, 1, 2, 3}  # plate, bushing, shaft, pulley
    # neighbouring caps (the bushing on the plate, the shaft in the bushing) differ in
    # direction or spacing
    def pattern(p):
        lines = [g for g, o in zip(hatch, owners) if o == p]
        d = np.diff(np.asarray(lines[0].coords)[[0, -1]], axis=0)[0]
        mids = np.array([g.interpolate(0.5, normalized=True).coords[0] for g in lines])
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        across = np.sort(np.round(mids @ n, 6))
        return round(float(np.degrees(np.arctan2(-d[1], d[0])) % 180), 3), float(np.min(np.diff(np.unique(across))))
    looks = {p: pattern(p) for p in (0, 1, 2)}
    assert looks[0] != looks[1] and looks[1] != looks[2] and looks[0] != looks[2]
    for angle, spacing in looks.values():
        assert angle in (45.0, 135.0)
        assert spacing == pytest.approx(8.0, rel=1e-6) or spacing == pytest.approx(4.0, rel=1e-6)


def test_section_layers_and_widths(section_ill):
    svg = section_ill.to_svg()
    assert 'id="lines-section-0"' in svg and 'class="lines hatch"' in svg
    dr = section_ill.drawing
    widths = {ly.kind: ly.width for ly in dr.lines}
    assert widths["section"] == 3.0 and widths["hatch"] == 0.75
    assert [ly.kind for ly in dr.lines][-2:] == ["hatch", "section"]


def test_caps_visibility_matches_reference(assembly):
    plane = parse_plane([1, 0, 0, 0], "test")
    ill = render_scene(SECTION, size=f"{W}x{H}", face_ids=True)
    cs, c = cut(assembly, plane)
    ours = compare.decode_face_ids(compare.svg_to_rgba(ill.to_svg(), W, H))
    ref, _ = R.zbuffer(cs.vertices, cs.faces, ill.mvp, W, H)
    ref_index = np.where(ref >= 0, cs.face_index[np.maximum(ref, 0)], -1)
    frac, n_wrong, n_cov, _ = compare.id_disagreement(ours, ref_index)
    assert n_cov > 0.2 * W * H and frac < 0.005, f"{n_wrong} of {n_cov} px disagree"
    cap_ours = ours >= assembly.n_loaded
    cap_ref = ref_index >= assembly.n_loaded
    assert cap_ref.sum() > 0.03 * W * H
    assert (cap_ours != cap_ref).sum() < 0.02 * cap_ref.sum()


def test_outline_is_hidden_where_covered():
    # the cube [-1, 1]^3 cut by x = 0, seen from the kept side (camera at -x, -y, +z): its cap
    # faces away; of the cap's four edges, the two on the faces toward the camera (y = -1 and
    # z = 1) show, the two behind the body (y = 1 and z = -1) are hidden
    ill = vecillus.render(trimesh.creation.box((2, 2, 2)), section=[1, 0, 0, 0], azimuth=-45, elevation=30,
                          size="300x300")
    outline = shapely.union_all(ill.lines["section"])
    assert "hatch" not in ill.lines or not ill.lines["hatch"]

    def page(p):
        c = ill.mvp @ np.array([*p, 1.0])
        return ((c[0] / c[3] + 1) / 2 * 300, (1 - c[1] / c[3]) / 2 * 300)

    def edge(a, b):
        return shapely.LineString([page(a), page(b)])
    shown = [edge((0, -1, -1), (0, -1, 1)), edge((0, -1, 1), (0, 1, 1))]
    hidden = [edge((0, 1, -1), (0, 1, 1)), edge((0, -1, -1), (0, 1, -1))]
    assert outline.length == pytest.approx(sum(e.length for e in shown), rel=1e-6)
    for e in shown:
        assert e.difference(outline.buffer(1e-6)).length < 1e-6
    for e in hidden:  # away from their ends (shared with the shown edges), nowhere near a drawn line
        inner = shapely.LineString([e.interpolate(0.02, normalized=True), e.interpolate(0.98, normalized=True)])
        assert inner.distance(outline) > 0.5


def test_open_part_shows_its_inside():
    box = trimesh.creation.box((2, 2, 2))
    open_box = trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5])  # no lid
    scene = load_scene(open_box)
    assert not scene.closed.any()
    cs, c = cut(scene, parse_plane([1, 0, 0, 0], "t"))
    assert len(c.cap_faces) == 0 and not cs.closed.any()
    ill = vecillus.render(open_box, section=[1, 0, 0, 0], view="iso", size="300x300")
    assert "hatch" not in ill.lines or not ill.lines["hatch"]
    assert "section" not in ill.lines or not ill.lines["section"]
    # the inner faces show: the wall at x = -1 is seen from inside (its outward normal -x
    # faces away from the iso camera, at +x)
    ids = vecillus.render(open_box, section=[1, 0, 0, 0], view="iso", size="300x300", face_ids=True)
    faces = set(ids.fragments.face.tolist())
    inner = {int(k) for k in np.nonzero(open_box.face_normals[:, 0] < -0.5)[0]}
    assert inner & faces


def test_no_section_changes_nothing_and_same_bytes():
    box = trimesh.creation.box((2, 2, 2))
    a = vecillus.render(box, size="200x150").to_svg()
    assert "hatch" not in a and "lines-section" not in a
    one = vecillus.render(box, size="200x150", section=[1, 1, 0, 0]).to_svg()
    two = vecillus.render(box, size="200x150", section=[1, 1, 0, 0]).to_svg()
    assert one == two and "lines-section" in one and one != a


def _blocks(img: np.ndarray, k: int = 2) -> np.ndarray:
    """The image averaged over k x k blocks of pixels."""
    h, w = img.shape[0] // k * k, img.shape[1] // k * k
    return img[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3))


@pytest.mark.slow
def test_chromium_draws_the_section_as_cairosvg(tmp_path, section_ill):
    """As tests/test_browser.py compares figures, with one difference: the share of pixels
    within 24/255 is taken over 2 x 2 blocks. Hatching is hundreds of 0.75 px lines, and the
    two rasterisers spread a thin line's coverage over neighbouring pixels differently (1 %
    of single pixels differ past 24/255, the mean stays under 1/255); over blocks the ink is
    the same. A figure hatched 1 px wider apart, or shifted by 2 px, fails the same test."""
    from tests.test_browser import MEAN_TOL, PIXEL_TOL, SHARE_WITHIN, _need_chromium, cairo_png, difference, screenshot
    _need_chromium()
    browser = screenshot(section_ill.to_svg(), W, H, tmp_path / "chromium")
    cairo = cairo_png(section_ill, tmp_path / "section.png")
    assert (browser.min(axis=2) < 235).mean() > 0.1

    def same(a, b):
        mean = difference(a, b)[0]
        within = difference(_blocks(a), _blocks(b))[1]
        return mean < MEAN_TOL and within >= SHARE_WITHIN, f"mean |diff| {mean * 255:.2f}/255, {within:.4%} within {PIXEL_TOL}/255"

    ok, how = same(browser, cairo)
    assert ok, how
    wider = render_scene(SECTION, size=f"{W}x{H}", overrides={"page.layers": "parts", "section.hatch_spacing": 9})
    assert not same(browser, cairo_png(wider, tmp_path / "wider.png"))[0]
    shifted = np.full_like(cairo, 255)
    shifted[:, 2:] = cairo[:, :-2]
    assert not same(browser, shifted)[0]


def test_a_ring_cap_has_its_hole(assembly):
    # z = 12 cuts the bushing across its bore: its cap is a ring around the shaft's disc
    cs, c = cut(assembly, parse_plane([0, 0, -1, 12.0], "t"))
    tri = cs.vertices[cs.faces[c.cap_faces[c.cap_part == 1]]]
    centroids = tri.mean(axis=1)
    r = np.hypot(centroids[:, 0], centroids[:, 1])
    shaft = cs.vertices[np.unique(cs.faces[cs.part == 2])]
    bore = float(np.hypot(shaft[:, 0], shaft[:, 1]).max())
    assert len(tri) and r.min() > 0.9 * bore  # no cap triangle inside the bore
