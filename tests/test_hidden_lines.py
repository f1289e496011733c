"""Hidden lines (`lines.hidden: dashed | thin`): the hidden pieces of the feature lines.

Checked against the independent reference (tests/support/reference.py): its edge samples that
its z-buffer hides are the hidden-line samples, the complement of its visible ones. Our hidden
lines must lie on hidden samples (precision) and reach every one (recall), >= 99 % each, within
the 1.5 px of the visible-line acceptance test, on a box, a drilled plate and CAD parts. Then
the pieces themselves: hidden and visible pieces tile each feature edge (their lengths add up
to the edges' page lengths, and they overlap nowhere), they meet where the cover begins, and with
`lines.hidden: none` (the default) nothing about hidden lines reaches the Drawing or the SVG.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import shapely
import trimesh

import vecillus
from tests.support import bench
from tests.support import reference as R
from tests.support.compare import line_metrics
from vecillus.errors import VecillusError
from vecillus.tolerances import GRID

M = bench.load("models")

SIZE = 400
MIN_PRECISION = 0.99
MIN_RECALL = 0.99
DASHED = {"lines.hidden": "dashed"}


def drilled_plate(holes=((-1.2, -0.5), (0.0, -0.5), (1.2, -0.5), (-1.2, 0.5), (0.0, 0.5), (1.2, 0.5)),
                  radius=0.35, height=0.6):
    """A 4 x 2.4 plate, `height` thick, drilled through at `holes`: a closed, consistently wound
    mesh (constrained Delaunay top and bottom, one wall quad per outline and hole segment)."""
    outline = shapely.box(-2.0, -1.2, 2.0, 1.2)
    bores = shapely.union_all([shapely.Point(x, y).buffer(radius, quad_segs=12) for x, y in holes])
    poly = shapely.orient_polygons(outline.difference(bores))  # exterior ccw, holes cw
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    xy = shapely.get_coordinates(tris).reshape(len(tris), 4, 2)[:, :3]
    pts, idx = np.unique(xy.reshape(-1, 2), axis=0, return_inverse=True)
    idx = idx.reshape(-1, 3)
    a, b, c = (pts[idx[:, k]] for k in range(3))
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    idx[cw] = idx[cw][:, ::-1]
    n = len(pts)
    key = {p: i for i, p in enumerate(map(tuple, pts.tolist()))}
    walls = []
    for ring in (poly.exterior, *poly.interiors):  # the solid on each ring's left
        r = [key[p] for p in map(tuple, np.asarray(ring.coords).tolist())]
        for i, j in zip(r[:-1], r[1:]):
            walls += [[i + n, j + n, j], [i + n, j, i]]
    V = np.concatenate([np.c_[pts, np.full(n, height)], np.c_[pts, np.zeros(n)]])
    F = np.concatenate([idx, idx[:, ::-1] + n, np.asarray(walls)])
    return V, F


def _box():
    b = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    return np.asarray(b.vertices), np.asarray(b.faces)


MESHES = {"box": _box, "plate": drilled_plate,
          "angle_block": lambda: M.load_cad("angle_block"), "idler_riser": lambda: M.load_cad("idler_riser")}
CASES = {
    "box_iso": ("box", dict(view="iso")),
    "box_persp": ("box", dict(azimuth=20, elevation=30, perspective=50)),
    "plate_iso": ("plate", dict(view="iso")),
    "plate_az30": ("plate", dict(azimuth=30, elevation=25)),
    "plate_persp": ("plate", dict(azimuth=30, elevation=25, perspective=40)),
    "angle_block_cad": ("angle_block", dict(azimuth=30, elevation=25)),
    "idler_riser_cad": ("idler_riser", dict(azimuth=30, elevation=25)),
}


def _render(V, F, overrides=DASHED, **cam):
    return vecillus.render((V, F), size=f"{SIZE}x{SIZE}", overrides=overrides, **cam)


def _all(lines):
    return [g for kind in lines for g in lines[kind]]


def _length(lines):
    return float(sum(g.length for g in _all(lines)))


@pytest.fixture(scope="module")
def meshes():
    made = {}

    def get(name):
        if name not in made:
            made[name] = MESHES[name]()
        return made[name]
    return get


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_hidden_lines_match_reference(meshes, name):
    mesh, cam = CASES[name]
    V, F = meshes(mesh)
    ill = _render(V, F, **cam)
    samples = R.visible_edge_samples(V, F, ill.mvp, SIZE, SIZE)
    hidden_pts = samples.points(visible=False)
    assert len(hidden_pts) > 500, f"{name}: only {len(hidden_pts)} hidden reference samples"
    precision, recall, length = line_metrics(ill.hidden_lines, hidden_pts, SIZE, SIZE)
    print(f"METRIC {name} hidden_precision {precision:.4f} hidden_recall {recall:.4f} length {length:.0f}")
    assert precision >= MIN_PRECISION, f"{name}: hidden-line precision {precision:.4f} (recall {recall:.4f})"
    assert recall >= MIN_RECALL, f"{name}: hidden-line recall {recall:.4f} (precision {precision:.4f})"


@pytest.mark.parametrize("cam", [dict(view="iso"), dict(azimuth=30, elevation=25, perspective=40)])
def test_hidden_and_visible_pieces_tile_the_feature_edges(cam):
    V, F = drilled_plate(holes=((-1.0, 0.0), (1.0, 0.0)))
    ill = _render(V, F, **cam)
    # the page length of every feature edge (the reference's: it classifies them alike)
    fe = R.feature_edges(V, F, ill.mvp)
    clip_a, clip_b = R.to_clip(fe.a[fe.any], ill.mvp), R.to_clip(fe.b[fe.any], ill.mvp)
    pa = R.ndc_to_page(clip_a[:, :2] / clip_a[:, 3:4], SIZE, SIZE)
    pb = R.ndc_to_page(clip_b[:, :2] / clip_b[:, 3:4], SIZE, SIZE)
    whole = float(np.linalg.norm(pb - pa, axis=1).sum())
    visible, hidden = _length(ill.lines), _length(ill.hidden_lines)
    assert visible > 0.2 * whole and hidden > 0.2 * whole
    assert visible + hidden == pytest.approx(whole, rel=1e-9)
    overlap = shapely.intersection(shapely.union_all(_all(ill.lines)), shapely.union_all(_all(ill.hidden_lines)))
    assert overlap.length == 0.0


def test_a_partly_covered_edge_is_cut_where_the_cover_begins():
    # an open triangle's long edge (a boundary, y = 0 from x = -2 to 2) runs under a square
    # lying over its middle third; seen from the top, the square hides exactly that third
    V = np.array([[-2, 0, 0], [2, 0, 0], [0, 2, 0],
                  [-0.5, -1, 1], [0.5, -1, 1], [0.5, 1, 1], [-0.5, 1, 1]], float)
    F = np.array([[0, 1, 2], [3, 4, 5], [3, 5, 6]])
    ill = _render(V, F, view="top")
    clip = R.to_clip(V[[0, 1]], ill.mvp)
    edge = shapely.LineString(R.ndc_to_page(clip[:, :2] / clip[:, 3:4], SIZE, SIZE))
    near = edge.buffer(1e-6)
    hid = [g for g in _all(ill.hidden_lines)]
    assert len(hid) == 1 and near.contains(hid[0]) and ill.hidden_lines["boundary"] == hid
    assert hid[0].length == pytest.approx(edge.length / 4, rel=1e-9)  # x from -0.5 to 0.5 of 4
    # the visible pieces (chained with the triangle's other edges) cover the rest of the edge
    vis = sum(shapely.intersection(g, near).length for g in ill.lines["boundary"])
    assert vis + hid[0].length == pytest.approx(edge.length, abs=1e-4)  # (the buffer takes ~1e-6 of the
    # neighbouring edges at the corners)
    # and meet the hidden piece where it ends, up to the snap-rounding grid of its overlay
    corners = np.array([c for g in ill.lines["boundary"] for c in g.coords])
    for end in (hid[0].coords[0], hid[0].coords[-1]):
        assert np.abs(corners - end).max(axis=1).min() <= GRID


def test_none_draws_and_computes_no_hidden_lines():
    V, F = _box()
    ill = _render(V, F, overrides=None, view="iso")
    assert not any(ill.hidden_lines.values())
    dr = ill.the_drawing()
    assert dr.hidden_lines == () and not any(name.startswith("lines-hidden") for name in dr.layers)
    svg = ill.to_svg()
    assert "hidden" not in svg and "dasharray" not in svg


def test_hidden_lines_add_only_their_layers():
    V, F = drilled_plate(holes=((0.0, 0.0),))
    plain = _render(V, F, overrides=None, view="iso").to_svg()
    for mode in ("dashed", "thin"):
        svg = _render(V, F, overrides={"lines.hidden": mode}, view="iso").to_svg()
        groups = re.findall(r'<g [^>]*id="lines-hidden-[a-z]+"[^>]*>.*?</g>', svg)
        assert len(groups) == 5
        # everything else, visible lines included, is byte for byte the render without them
        assert "".join(svg.split("".join(groups))) == plain


def test_svg_layers_dashes_and_widths():
    V, F = _box()
    dashed = _render(V, F, overrides={"lines.hidden": "dashed", "lines.hidden_width": 0.5,
                                      "lines.hidden_dash": [5, 1.5], "lines.hidden_color": "#808080"},
                     view="iso").to_svg()
    ids = re.findall(r'<g [^>]*id="(lines-[a-z-]+)"', dashed)
    kinds = ["crease", "material", "intersection", "boundary", "silhouette"]
    assert ids == [f"lines-hidden-{k}" for k in kinds] + [f"lines-{k}" for k in kinds]
    g = re.search(r'<g ([^>]*id="lines-hidden-crease"[^>]*)>', dashed).group(1)
    for attr in ('class="lines hidden crease"', 'stroke-dasharray="5,1.5"', 'stroke-linecap="butt"',
                 'stroke-width="0.5"', 'stroke="#808080"'):
        assert attr in g
    # the box's three far edges, each its own path
    assert len(re.findall(r'<path class="line hidden crease" d="[^"]+" id="hidden-crease-\d" />', dashed)) == 3
    assert 'stroke="#000000"' in re.search(r'<g ([^>]*id="lines-crease"[^>]*)>', dashed).group(1)
    thin = _render(V, F, overrides={"lines.hidden": "thin"}, view="iso").to_svg()
    g = re.search(r'<g ([^>]*id="lines-hidden-crease"[^>]*)>', thin).group(1)
    assert "dasharray" not in g and 'stroke-linecap="round"' in g and 'stroke-width="0.75"' in g


@pytest.mark.parametrize("key,value", [
    ("lines.hidden", "dotted"), ("lines.hidden_dash", []), ("lines.hidden_dash", [0, 0]),
    ("lines.hidden_dash", [4, -1]), ("lines.hidden_dash", "4 two"), ("lines.hidden_dash", [1] * 9),
    ("lines.hidden_dash", [4, float("nan")]), ("lines.hidden_width", -1), ("lines.hidden_color", "nope")])
def test_bad_hidden_settings_are_refused(key, value):
    from vecillus.style import apply_overrides
    with pytest.raises(VecillusError, match=re.escape(key)):
        apply_overrides(vecillus.load_style("gooch"), {key: value})


def test_overrides_parse_a_dash_pattern():
    from vecillus.style import apply_overrides
    st = apply_overrides(vecillus.load_style("gooch"), ["lines.hidden=dashed", "lines.hidden_dash=[3, 1, 0.5, 1]"])
    assert st.lines.hidden == "dashed" and st.lines.hidden_dash == (3.0, 1.0, 0.5, 1.0)


def test_the_hidden_lines_style():
    st = vecillus.load_style("hidden-lines")
    assert st.shading.model == "constant" and st.shading.color == (1.0, 1.0, 1.0)
    assert not st.highlight.enabled
    assert st.lines.enabled and st.lines.hidden == "dashed" and st.lines.hidden_width < st.lines.silhouette_width
    V, F = drilled_plate(holes=((0.0, 0.0),))
    ill = vecillus.render((V, F), style="hidden-lines", size="200x150")
    dr = ill.the_drawing()
    assert set(dr.fills.color.tolist()) == {0xFFFFFF} and dr.highlight_shapes is None and len(dr.pieces) == 0
    assert all(layer.dash == st.lines.hidden_dash for layer in dr.hidden_lines)
    assert _length(ill.hidden_lines) > 0


def _overlap(hidden):
    """The length the hidden lines overlap one another, px."""
    pieces = _all(hidden)
    return sum(g.length for g in pieces) - shapely.union_all(pieces, grid_size=GRID).length


def test_hidden_lines_on_one_page_line_are_drawn_once(monkeypatch):
    # in a front view the plate's top and bottom faces are seen edge-on: their far edges and the
    # bore's rims lie on one line, and dashes drawn over one another would look solid
    V, F = drilled_plate(holes=((0.0, 0.0),))
    import vecillus.lines as L
    with monkeypatch.context() as m:
        m.setattr(L, "_single_lines", lambda hidden: hidden)
        raw = _render(V, F, view="front")
    assert _overlap(raw.hidden_lines) > 10  # the case has what it is meant to
    ill = _render(V, F, view="front")
    assert _overlap(ill.hidden_lines) < 1e-6
    assert _length(ill.hidden_lines) == pytest.approx(_length(raw.hidden_lines) - _overlap(raw.hidden_lines), rel=1e-9)
    # off the visible outline, what is left is the bore's two sides, each the plate's height
    clip = R.to_clip(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.6]]), ill.mvp)
    height = np.linalg.norm(np.diff(R.ndc_to_page(clip[:, :2] / clip[:, 3:4], SIZE, SIZE), axis=0))
    outline = shapely.union_all(_all(ill.lines)).buffer(1e-6)
    off = shapely.difference(shapely.union_all(_all(ill.hidden_lines)), outline)
    assert off.length == pytest.approx(2 * height, rel=1e-6)


def test_a_faces_own_edges_are_found_by_the_row_and_by_the_sorted_lookup(monkeypatch):
    """lines._own_face against a plain set lookup: segments with one to six faces (six: a
    non-manifold edge, past the row's slots), pairs drawn at random."""
    import numpy as np

    from vecillus import lines as L

    rng = np.random.default_rng(2)
    n_seg, n_faces = 500, 300
    count = rng.integers(1, 7, n_seg)
    inc_e = np.repeat(np.arange(n_seg), count)
    inc_f = rng.integers(0, n_faces, len(inc_e))
    pick = rng.integers(0, len(inc_e), 20000)
    mine = rng.random(20000) < 0.5  # half of them an incidence, half at random
    seg = np.where(mine, inc_e[pick], rng.integers(0, n_seg, 20000))
    face = np.where(mine, inc_f[pick], rng.integers(0, n_faces, 20000))
    own = set(zip(inc_e.tolist(), inc_f.tolist()))
    want = np.array([(s, f) in own for s, f in zip(seg.tolist(), face.tolist())])
    assert want.sum() > 1000
    assert (L._own_face(n_seg, inc_e, inc_f, seg, face, n_faces) == want).all()  # sorted lookup
    monkeypatch.setattr(L, "OWN_SLOTS", 8)
    assert (L._own_face(n_seg, inc_e, inc_f, seg, face, n_faces) == want).all()  # the row


def test_visible_intervals_do_not_depend_on_the_segments_index():
    """The complement of a segment's hidden intervals is the same bits whichever index the
    segment has (an offset by the index, added and taken off again, rounded the ends of a
    segment numbered in the thousands to a few 1e-13)."""
    from vecillus.lines import _visible_intervals
    rng = np.random.default_rng(8)
    lo = rng.random(40)
    hi = np.minimum(lo + rng.random(40) * 0.2, 1.0)
    base = _visible_intervals(1, np.zeros(40, dtype=np.int64), lo, hi)
    assert len(base[0]) > 1
    for at in (7, 12_345, 3_000_000):
        seg, a, b = _visible_intervals(at + 1, np.full(40, at, dtype=np.int64), lo, hi)
        mine = seg == at
        assert np.array_equal(a[mine], base[1]) and np.array_equal(b[mine], base[2])
        assert (~mine).sum() == at  # every other segment whole


def test_candidate_pairs_of_a_few_segments_are_the_trees(monkeypatch):
    """_candidates tries every (segment, triangle) box pair in numpy where there are few
    segments, and asks an STRtree where there are many: the same pairs, boxes that only touch
    (on a side or at a corner) and degenerate boxes (a horizontal segment) included."""
    from vecillus import lines as LN
    rng = np.random.default_rng(3)
    lo = rng.integers(0, 50, (3000, 1, 2)).astype(float)
    tri = lo + rng.integers(0, 6, (3000, 3, 2))
    p0 = rng.integers(0, 55, (40, 2)).astype(float)
    p1 = p0 + rng.integers(-8, 9, (40, 2))
    p1[:5, 1] = p0[:5, 1]  # (flat boxes)
    got = LN._candidates(tri, p0, p1, None, None)
    monkeypatch.setattr(LN, "BRUTE_LIMIT", 0)
    want = LN._candidates(tri, p0, p1, None, None)
    pairs = set(zip(*(x.tolist() for x in got)))
    assert pairs == set(zip(*(x.tolist() for x in want))) and len(pairs) == len(got[0]) > 1000
    monkeypatch.setattr(LN, "BRUTE_LIMIT", 10**12)
    monkeypatch.setattr(LN, "BRUTE_PAIRS", 7000)  # (several passes)
    again = LN._candidates(tri, p0, p1, None, None)
    assert set(zip(*(x.tolist() for x in again))) == pairs
