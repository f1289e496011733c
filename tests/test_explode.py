"""Exploded views (README "Exploded views"): the scene key `explode`, and trail lines.

- Given offsets: each part's page outline is where the independent projection (the camera's
  mvp, numpy) puts its vertices moved by its own transform and then by the offset.
- `explode: auto` on the bundled assembly: the visible fragments of different parts overlap
  nowhere on the page (pairwise intersection area ~0), in three cameras, while the same scene
  assembled overlaps a lot (so the check discriminates), and neighbours keep the gap.
- Trail lines are hidden where parts cover them: their 3D segments are sampled and each sample
  asked of the independent reference's triangles (tests/support/reference.py, culled and
  near-clipped as its z-buffer draws them) whether a surface lies in front; the drawn trail pieces must lie on the visible samples and reach every one
  (precision and recall >= 0.99 within 1.5 px, as for the feature lines).
- cairosvg and Chromium draw the exploded figure alike; errors are one line naming the key.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
import yaml

import vecillus
from tests.support import reference as R
from tests.support.compare import line_metrics
from tests.support.helpers import ASSEMBLY, cli
from vecillus import explode
from vecillus.errors import VecillusError
from vecillus.scenefile import explode_offsets, load_scene_file, render_scene
from vecillus.style import parse_length

MIN_PRECISION = 0.99
MIN_RECALL = 0.99
EXPLODED = ASSEMBLY / "exploded.yaml"


def _write_scene(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def boxes(tmp_path_factory):
    d = tmp_path_factory.mktemp("boxes")
    trimesh.creation.box(extents=(2.0, 1.0, 1.0)).export(d / "long.stl")
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(d / "cube.stl")
    return d


def _part_outlines(ill):
    """The union of each part's visible fragments on the page, by part index."""
    part = np.asarray(ill.face_part)[ill.fragments.ordinal]
    return {int(p): shapely.union_all(ill.fragments.geometry[part == p]) for p in np.unique(part)}


def _page(points, mvp, width, height):
    clip = R.to_clip(points, mvp)
    return R.ndc_to_page(clip[:, :2] / clip[:, 3:4], width, height)


# ------------------------------------------------------------------ given offsets


def test_given_offsets_move_each_part_after_its_own_transform(boxes, tmp_path):
    scene = _write_scene(tmp_path / "s.yaml", {
        "parts": [{"name": "a", "mesh": str(boxes / "cube.stl")},
                  {"name": "b", "mesh": str(boxes / "long.stl"), "translate": [4, 0, 0], "rotate": [0, 0, 90]},
                  {"name": "c", "mesh": str(boxes / "cube.stl"), "translate": [-4, 0, 0]}],
        "explode": {"b": [3, 0, 0], "a": {"axis": "z", "distance": 2.5}}})
    ill = render_scene(scene, size="600x400")
    out = _part_outlines(ill)
    cube = trimesh.load(boxes / "cube.stl", force="mesh", process=False).vertices
    long = trimesh.load(boxes / "long.stl", force="mesh", process=False).vertices
    turn = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]
    expect = {0: cube + [0, 0, 2.5],
              1: long @ turn.T + [4, 0, 0] + [3, 0, 0],  # the offset after the part's rotation
              2: cube + [-4, 0, 0]}  # not named: stays
    for k, V in expect.items():
        hull = shapely.convex_hull(shapely.multipoints(_page(V, ill.mvp, ill.width, ill.height)))
        got = out[k]
        assert got.area > 100
        assert shapely.symmetric_difference(got, hull).area < 1e-6 * hull.area, k
    # a trail per moved part, and none for the part that stays
    assert len(ill.drawing.trails) == 1 and len(ill.drawing.trails[0].geometry) == 2
    assert "lines-trail" in ill.drawing.layers


def test_main_axis_is_the_principal_axis_of_the_centres_with_repeats_counted_once():
    box = np.array(trimesh.creation.box(extents=(1, 1, 1)).vertices)
    # a stack along y (a base, a sleeve, a cap) and four pins around it, spread in x and z
    stack = [box * [10, 1, 10], box + [0, 3, 0], box + [0, 6, 0]]
    pins = [box * 0.3 + [x, 1, z] for x in (-20, 20) for z in (-9, 9)]
    meshes = ["base", "sleeve", "cap", "pin", "pin", "pin", "pin"]
    a = explode.main_axis(stack + pins, meshes)
    assert np.allclose(a, [0, 1, 0])
    # counted one by one, the pins' spread (x) would win
    b = explode.main_axis(stack + pins, [str(k) for k in range(7)])
    assert abs(b[0]) > 0.9


# ------------------------------------------------------------------ automatic


AUTO_CAMERAS = {"iso": {}, "front": {"view": "front"}, "persp": {"perspective": 35, "azimuth": 30, "elevation": 20}}


def _assembly(path, offsets):
    """The scene's parts as trimesh reads them, moved by their matrices and then `offsets`:
    [(vertices, faces)] per part."""
    out = []
    for p, o in zip(load_scene_file(path).parts, offsets):
        m = trimesh.load(p.mesh, force="mesh", process=False)
        out.append((np.asarray(m.vertices) @ p.matrix[:3, :3].T + p.matrix[:3, 3] + o, np.asarray(m.faces)))
    return out


def _silhouette(V, F, ill):
    """The page outline of a part (every face, front or back), projected independently."""
    tri = _page(V, ill.mvp, ill.width, ill.height)[F]
    return shapely.union_all(shapely.polygons(tri))


@pytest.mark.slow
@pytest.mark.parametrize("cam", list(AUTO_CAMERAS))
def test_auto_explode_separates_the_parts_on_the_page(cam):
    ill = render_scene(EXPLODED, size="400x300", **AUTO_CAMERAS[cam])
    offsets = explode_offsets(EXPLODED, size="400x300", **AUTO_CAMERAS[cam])
    sil = [_silhouette(V, F, ill) for V, F in _assembly(EXPLODED, offsets)]
    n = len(sil)
    # a group (parts of one mesh at one level: the four bolts) moves as one, and its members
    # may stand behind one another (in the front view); every other pair must be apart
    meshes = [p.mesh for p in load_scene_file(EXPLODED).parts]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
             if meshes[i] != meshes[j] or not np.allclose(offsets[i], offsets[j])]
    assert len(pairs) == n * (n - 1) // 2 - 6
    overlap = sum(shapely.intersection(sil[i], sil[j]).area for i, j in pairs)
    assert overlap < 1e-6, f"{cam}: the parts' silhouettes overlap by {overlap:.3g} px^2"
    # the drawn parts are where the silhouettes say: each part's visible fragments fill its
    # silhouette, where no other group covers it
    out = _part_outlines(ill)
    for k in range(n):
        if all(meshes[k] != meshes[j] for j in range(n) if j != k):
            assert out[k].area == pytest.approx(sil[k].area, rel=1e-6), k
    if cam == "iso":  # the check discriminates: assembled, the parts' silhouettes overlap a lot
        plain = [_silhouette(V, F, ill) for V, F in _assembly(EXPLODED, np.zeros((n, 3)))]
        assert sum(shapely.intersection(plain[i], plain[j]).area for i, j in pairs) > 100
    if cam != "persp":  # orthographic: the groups keep the gap (5 mm) apart
        gap = parse_length("5mm")
        near = min(shapely.distance(sil[i], sil[j]) for i, j in pairs)
        assert near >= 0.98 * gap, f"{cam}: silhouettes only {near:.2f} px apart (gap {gap:.2f} px)"


def test_auto_explode_keeps_the_largest_part_or_the_fixed_one(tmp_path):
    data = yaml.safe_load(EXPLODED.read_text())
    for p in data["parts"]:
        p["mesh"] = str(ASSEMBLY / p["mesh"])
    data["explode"] = {"auto": True, "fixed": "pulley", "gap": "3mm"}
    fixed = render_scene(_write_scene(tmp_path / "f.yaml", data), size="400x300")
    ill = render_scene(EXPLODED, size="400x300")
    parts = load_scene_file(EXPLODED).parts

    def stays(x, k):
        """Is part k's outline where its assembled vertices project (it did not move)?"""
        m = trimesh.load(parts[k].mesh, force="mesh", process=False)
        v = np.asarray(m.vertices) @ parts[k].matrix[:3, :3].T + parts[k].matrix[:3, 3]
        hull = shapely.convex_hull(shapely.multipoints(_page(v, x.mvp, x.width, x.height)))
        got = shapely.convex_hull(_part_outlines(x)[k])
        return shapely.symmetric_difference(got, hull).area < 1e-3 * hull.area
    plate, pulley = 0, 3
    assert stays(ill, plate) and not stays(ill, pulley)  # by default the largest part stays
    assert stays(fixed, pulley) and not stays(fixed, plate)


# ------------------------------------------------------------------ trail lines vs the reference


def _reference_samples(V, F, parts, mvp, width, height, a, b, step=0.25, rel_tol=1e-4, chunk=256):
    """Sample points (xy) along the 3D segments a -> b on the page, and whether each is
    visible: hidden where one of the reference's triangles (tests/support/reference.py: its
    back-face culling and near-plane clipping) contains the sample on the page and lies in
    front of it there (its plane depth nearer by more than rel_tol of the depth range), the
    test the reference makes of feature-edge samples. Every triangle is tried (its box first),
    not only those the z-buffer shows at pixel centres nearby: a trail runs along a turned
    part's axis, and the faces that cover it next to the part are often slivers seen edge-on
    (a fluted shank's), which cover no pixel centre."""
    W, H = int(width), int(height)
    tris = R.raster_triangles(V, F, mvp, W, H, parts=parts)
    persp = R.is_perspective(mvp)
    A, B = R.to_clip(a, mvp), R.to_clip(b, mvp)
    assert (A[:, 2] >= -A[:, 3]).all() and (B[:, 2] >= -B[:, 3]).all()  # in front of the near plane
    n = np.maximum(np.ceil(np.linalg.norm(_page(a, mvp, W, H) - _page(b, mvp, W, H), axis=1) / step), 2).astype(int)
    t = np.concatenate([np.linspace(0, 1, k) for k in n])
    seg = np.repeat(np.arange(len(a)), n)
    C = A[seg] + t[:, None] * (B[seg] - A[seg])
    xy = R.ndc_to_page(C[:, :2] / C[:, 3:4], W, H)
    on = (xy[:, 0] >= 0) & (xy[:, 0] < W) & (xy[:, 1] >= 0) & (xy[:, 1] < H)
    xy, C = xy[on], C[on]
    depth = C[:, 3] if persp else C[:, 2] / C[:, 3]
    lv = 1.0 / tris.q[np.isfinite(tris.q) & (tris.q != 0)] if persp else tris.q
    tol = rel_tol * max(float(np.ptp(lv)), 1e-12)
    P = tris.page
    lo, hi = P.min(axis=1), P.max(axis=1)
    (x0, y0), (x1, y1), (x2, y2) = P[:, 0].T, P[:, 1].T, P[:, 2].T
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    sgn = np.sign(area)
    visible = np.ones(len(xy), dtype=bool)
    for s0 in range(0, len(xy), chunk):
        px, py = xy[s0:s0 + chunk, 0:1], xy[s0:s0 + chunk, 1:2]
        box = (px >= lo[:, 0]) & (px <= hi[:, 0]) & (py >= lo[:, 1]) & (py <= hi[:, 1])
        i, j = np.nonzero(box)
        qx, qy = px[i, 0], py[i, 0]
        w0 = ((x2[j] - x1[j]) * (qy - y1[j]) - (y2[j] - y1[j]) * (qx - x1[j])) * sgn[j]
        w1 = ((x0[j] - x2[j]) * (qy - y2[j]) - (y0[j] - y2[j]) * (qx - x2[j])) * sgn[j]
        w2 = ((x1[j] - x0[j]) * (qy - y0[j]) - (y1[j] - y0[j]) * (qx - x0[j])) * sgn[j]
        inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0) & (area[j] != 0)
        q = tris.q[j]
        qf = (w0 * q[:, 0] + w1 * q[:, 1] + w2 * q[:, 2]) / np.where(area[j] != 0, np.abs(area[j]), 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            df = 1.0 / qf if persp else qf
        hid = inside & (df < depth[s0 + i] - tol)
        visible[s0 + i[hid]] = False
    return xy, visible


def _check_trails(ill, V, F, parts, a, b, name):
    xy, visible = _reference_samples(V, F, parts, ill.mvp, ill.width, ill.height, a, b)
    share = visible.mean()
    assert 0.1 < share < 0.9, f"{name}: {share:.2f} of the trail samples visible: not a test of hiding"
    drawn = {"trail": list(ill.drawing.trails[0].geometry)}
    precision, recall, length = line_metrics(drawn, xy[visible], ill.width, ill.height)
    print(f"METRIC {name} trail_precision {precision:.4f} trail_recall {recall:.4f} length {length:.0f}")
    assert precision >= MIN_PRECISION and recall >= MIN_RECALL, (name, precision, recall)


def _cubes():
    """Two closed cubes and an open square sheet above them."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    Vb, Fb = np.asarray(box.vertices), np.asarray(box.faces)
    sheet_v = np.array([[-1, -4, 3], [1, -4, 3], [1, -2, 3], [-1, -2, 3]], float)
    sheet_f = np.array([[0, 1, 2], [0, 2, 3]])
    V = np.concatenate([Vb, Vb + [4, 0, 0], sheet_v])
    F = np.concatenate([Fb, Fb + 8, sheet_f + 16])
    parts = np.repeat([0, 1, 2], [len(Fb), len(Fb), 2])
    return V, F, parts, [(Vb, Fb), (Vb + [4, 0, 0], Fb), (sheet_v, sheet_f)]


# segments: through the first cube, behind both, from inside the second out, under the sheet,
# diagonally through everything
TRAIL_A = np.array([[-3, 0, 0], [-2, 3, -0.5], [4, 0, 0], [0, -3, 0], [-3, -3, -2]], float)
TRAIL_B = np.array([[3, 0, 0], [6, 3, -0.5], [4, 0, 4], [0, -3, 5], [7, 2, 4]], float)


@pytest.mark.parametrize("cam", [dict(view="iso"), dict(azimuth=30, elevation=25, perspective=40),
                                 dict(azimuth=-40, elevation=15)])
def test_trail_lines_are_hidden_where_surfaces_cover_them(cam):
    V, F, parts, meshes = _cubes()
    from vecillus.scene import MeshParts
    mp = MeshParts(meshes=tuple(meshes), source="cubes", labels=(), names=("a", "b", "sheet"))
    ill = vecillus.render(mp, size="400x400", trails=(TRAIL_A, TRAIL_B), **cam)
    _check_trails(ill, V, F, parts, TRAIL_A, TRAIL_B, f"cubes {cam}")


@pytest.mark.slow
@pytest.mark.parametrize("cam", [dict(), dict(perspective=35, azimuth=30, elevation=20)])
def test_assembly_trail_lines_match_the_reference(cam, tmp_path):
    data = yaml.safe_load(EXPLODED.read_text())
    offsets = {"pulley": [0, 0, 70], "shaft": [0, 0, 45], "bushing": [0, 0, 20],
               "bolt-1": [0, 0, 25], "bolt-2": [0, 0, 25], "bolt-3": [0, 0, 25], "bolt-4": [0, 0, 25]}
    for p in data["parts"]:
        p["mesh"] = str(ASSEMBLY / p["mesh"])
    data["explode"] = offsets
    scene = _write_scene(tmp_path / "given.yaml", data)
    ill = render_scene(scene, size="400x300", **cam)
    # the scene's geometry, built independently: trimesh's meshes, the parts' matrices, the offsets
    placed, moved, faces, part = [], [], [], []
    offset = 0
    for k, p in enumerate(load_scene_file(scene).parts):
        m = trimesh.load(p.mesh, force="mesh", process=False)
        v = np.asarray(m.vertices) @ p.matrix[:3, :3].T + p.matrix[:3, 3]
        o = np.asarray(offsets.get(p.name, [0, 0, 0]), float)
        placed.append(v)
        moved.append(o)
        faces.append(np.asarray(m.faces) + offset)
        part.append(np.full(len(m.faces), k))
        offset += len(v)
    V = np.concatenate([v + o for v, o in zip(placed, moved)])
    a, b = explode.trails(placed, np.array(moved))
    assert len(a) == 7
    _check_trails(ill, V, np.concatenate(faces), np.concatenate(part), a, b, f"assembly {cam}")


# ------------------------------------------------------------------ the page


def test_trail_style_keys_and_layers(tmp_path):
    ill = render_scene(EXPLODED, size="400x300", overrides={"lines.trail_width": "0.5mm", "lines.trail_dash": "2mm 1mm"})
    svg = ill.to_svg()
    g = re.search(r'<g[^>]*id="lines-trail"[^>]*>', svg).group(0)
    assert 'class="lines trail"' in g and 'stroke-dasharray="7.55906,3.77953"' in g
    assert 'stroke-width="1.88976' in g and 'stroke-linecap="butt"' in g
    # under the visible lines, over the hidden ones
    # (a scene of several parts writes its visible lines part by part: lines-<kind>-<part>)
    order = [m.group(1) for m in re.finditer(r'<g[^>]*id="(lines-[a-z0-9-]+)"', svg)]
    assert order.index("lines-trail") < order.index("lines-silhouette-0")
    # page.layers parts: the trail lines are a layer of their own
    layered = render_scene(EXPLODED, size="400x300", overrides={"page.layers": "parts"}).to_svg()
    assert 'inkscape:label="trail lines"' in layered and 'id="lines-trail"' in layered
    # no explode: no trail layer, nothing about trails in the SVG
    plain = render_scene(ASSEMBLY / "scene.yaml", size="400x300")
    assert plain.drawing.trails == () and "trail" not in plain.to_svg()


# ------------------------------------------------------------------ errors


ERRORS = {
    "not_a_mapping": (5, "'explode' must be auto, a mapping"),
    "unknown_part": ({"wheel": [0, 0, 1]}, "'explode.wheel': no part is called 'wheel'"),
    "bad_offset": ({"pulley": [0, 0]}, "'explode.pulley' must be an offset [x, y, z]"),
    "bad_distance": ({"pulley": {"axis": "z"}}, "'explode.pulley.distance' must be a number"),
    "bad_offset_key": ({"pulley": {"distance": 3, "speed": 1}}, "unknown key 'explode.pulley.speed'"),
    "bad_axis": ({"auto": True, "axis": "w"}, "'explode.axis' must be main, x, y, z"),
    "zero_axis": ({"auto": True, "axis": [0, 0, 0]}, "'explode.axis' must be main, x, y, z"),
    "bad_gap": ({"auto": True, "gap": -1}, "'explode.gap'"),
    "unknown_auto_key": ({"auto": True, "speed": 1}, "unknown key 'explode.speed'"),
    "auto_not_bool": ({"auto": "yes"}, "'explode.auto' must be true or false"),
    "unknown_fixed": ({"auto": True, "fixed": "wheel"}, "'explode.fixed': no part is called 'wheel'"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_explode_errors_name_the_key(case, tmp_path):
    value, message = ERRORS[case]
    data = yaml.safe_load(EXPLODED.read_text())
    for p in data["parts"]:
        p["mesh"] = str(ASSEMBLY / p["mesh"])
    data["explode"] = value
    scene = _write_scene(tmp_path / "bad.yaml", data)
    with pytest.raises(VecillusError) as e:
        load_scene_file(scene)
    assert message in e.value.problem, e.value.problem
    assert str(e.value.source) == str(scene)


@pytest.mark.cli
def test_cli_error_is_one_line_naming_the_key(tmp_path):
    data = yaml.safe_load(EXPLODED.read_text())
    for p in data["parts"]:
        p["mesh"] = str(ASSEMBLY / p["mesh"])
    data["camera"] = {"view": "top"}  # the main axis (z) points at the camera
    scene = _write_scene(tmp_path / "top.yaml", data)
    r = cli(["render", scene, "-o", tmp_path / "out.svg"], tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "'explode.axis' points at the camera" in lines[0], r.stderr
    assert not (tmp_path / "out.svg").exists()


# ------------------------------------------------------------------ browsers


@pytest.mark.slow
def test_chromium_draws_the_exploded_figure_as_cairosvg(tmp_path):
    from tests.test_browser import MEAN_TOL, PIXEL_TOL, SHARE_WITHIN, _need_chromium, cairo_png, difference, screenshot
    _need_chromium()
    ill = render_scene(EXPLODED, size="480x360", overrides={"page.background": "white"})
    w, h = int(round(ill.width)), int(round(ill.height))
    browser, cairo = screenshot(ill.to_svg(), w, h, tmp_path / "chromium"), cairo_png(ill, tmp_path / "x.png")
    assert (browser.min(axis=2) < 235).mean() > 0.03
    mean, within = difference(browser, cairo)
    assert mean < MEAN_TOL and within >= SHARE_WITHIN, (mean * 255, within, PIXEL_TOL)


def test_any_gap_above_zero_is_taken():
    """explode.gap is a length above 0, of any size (it once took the trail width's 0-100 px
    range: 30 mm was refused)."""
    from vecillus.explode import parse_explode
    from vecillus.style import parse_length
    for gap in ("30mm", 150, "0.5mm"):
        assert parse_explode({"auto": True, "gap": gap}, ["a", "b"], "s.yaml").gap == parse_length(gap)
