"""Feature lines that must not be drawn (issue 10, items 16 and 17), and those that must stay.

- Coplanar faces (within the scene's tolerance) do not cross along a line: two overlapping
  triangles in one plane, in any plane and view, get no intersection line; tilt one and
  they do.
- An edge that lies along other edges of its surface is not a boundary: a T-junction on a
  flat face draws nothing inside the face; on a fold it draws the fold as a crease.
- A line between coplanar faces of parts that look alike is not a material line: two
  identical parts draw no triangle diagonals; two coplanar plates whose shared border is cut
  differently on each side draw nothing there in one colour, and a material line in two.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh
import yaml

import vecillus
from vecillus.scenefile import render_scene
from vecillus.style import Material

RED, BLUE = Material(color=(0.9, 0.1, 0.1)), Material(color=(0.1, 0.2, 0.9))


def page_of(ill, pts):
    """World points -> page (SVG user units) through the illustration's camera."""
    pts = np.asarray(pts, dtype=np.float64)
    c = np.c_[pts, np.ones(len(pts))] @ np.asarray(ill.mvp).T
    x, y = c[:, 0] / c[:, 3], c[:, 1] / c[:, 3]
    return np.c_[(x + 1) / 2 * ill.width, (1 - y) / 2 * ill.height]


def length(lines):
    return float(sum(g.length for g in lines))


def near(lines, a, b, tol=0.5):
    """Length of `lines` within tol px of the page segment a-b."""
    if not lines:
        return 0.0
    seg = shapely.LineString([a, b]).buffer(tol)
    return float(sum(shapely.intersection(g, seg).length for g in lines))


def covered(lines, a, b, tol=0.5):
    """Fraction of the page segment a-b within tol px of `lines`."""
    t = np.linspace(0, 1, 201)[:, None]
    pts = shapely.points(a + t * (np.asarray(b) - a))
    if not lines:
        return 0.0
    return float((shapely.distance(pts, shapely.MultiLineString(list(lines))) <= tol).mean())


def transformed(v, T):
    return v @ T[:3, :3].T + T[:3, 3]


TILTS = {
    "flat": np.eye(4),
    "tilted": trimesh.transformations.rotation_matrix(0.7, [1, 2, 0.5], [0.3, -0.2, 0.1]),
    "far": trimesh.transformations.translation_matrix([1e4, -3e4, 2e4])
    @ trimesh.transformations.rotation_matrix(1.9, [0.2, 1, 1]),
}

# ------------------------------------------------------------------------- item 16


@pytest.mark.parametrize("tilt", list(TILTS))
@pytest.mark.parametrize("view", [dict(view="iso"), dict(view="front"), dict(perspective=40, azimuth=20, elevation=35)])
def test_coplanar_overlapping_triangles_have_no_intersection_line(tilt, view):
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [.5, .5, 0], [3, .5, 0], [.5, 3, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    ill = vecillus.render((transformed(v, TILTS[tilt]), f), **view)
    assert ill.lines["intersection"] == [], [g.wkt for g in ill.lines["intersection"]]
    assert length(ill.lines["boundary"]) > 100  # the triangles are drawn


@pytest.mark.parametrize("tilt", list(TILTS))
def test_crossing_triangles_keep_their_intersection_line(tilt):
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [.5, .5, -.2], [3, .5, .6], [.5, 3, .6]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    ill = vecillus.render((transformed(v, TILTS[tilt]), f))
    assert length(ill.lines["intersection"]) > 10


@pytest.mark.parametrize("materials", [None, [RED, BLUE]])
def test_coplanar_parts_have_no_intersection_line(materials):
    """The same with each triangle a part of its own, alike or not."""
    a = trimesh.Trimesh([[0, 0, 0], [2, 0, 0], [0, 2, 0]], [[0, 1, 2]], process=False)
    b = trimesh.Trimesh([[.5, .5, 0], [3, .5, 0], [.5, 3, 0]], [[0, 1, 2]], process=False)
    ill = vecillus.render(trimesh.Scene([a, b]), materials=materials)
    assert ill.lines["intersection"] == []


# ------------------------------------------------------------------------- item 17: T-junctions


def t_junction(fold=0.0, off=0.0):
    """A flat strip: below, one triangle p q r; above, three whose edges p-m, m-q run along
    p-q (m its midpoint, `off` out of line); `fold` bends r out of the plane."""
    v = np.array([[0, 0, 0], [2, 0, 0], [1, -1, fold], [1, off, 0], [0, 1, 0], [2, 1, 0]], float)
    f = np.array([[2, 1, 0], [4, 3, 0], [5, 1, 3], [4, 5, 3]])
    return v, f


@pytest.mark.parametrize("off", [0.0, 1e-9, 3e-7])
def test_t_junction_on_a_flat_face_is_not_a_boundary(off):
    v, f = t_junction(off=off)
    ill = vecillus.render((v, f), view="top")
    p, q = page_of(ill, [[0.02, 0, 0], [1.98, 0, 0]])
    assert near(ill.lines["boundary"], p, q) < 1.0, "boundary drawn along the T-junction"
    assert all(near(ill.lines[k], p, q) < 1.0 for k in ("crease", "silhouette", "material"))
    # the outline is all there
    outline = page_of(ill, [[0, 0, 0], [1, -1, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [0, 0, 0]])
    for a, b in zip(outline[:-1], outline[1:]):
        assert covered(ill.lines["boundary"], a, b) > 0.99


def test_t_junction_on_a_fold_is_a_crease():
    v, f = t_junction(fold=-1.0)
    ill = vecillus.render((v, f), view="top")
    p, q = page_of(ill, [[0, 0, 0], [2, 0, 0]])
    assert covered(ill.lines["crease"], p, q) > 0.99
    assert near(ill.lines["boundary"], p + (q - p) * 0.01, q - (q - p) * 0.01) < 1.0


def _along_by_brute_force(P, Q, tol):
    """Every pair (a, b), a < b, where both ends of one segment lie within tol of the other's
    line and the two overlap along it: what _collinear_pairs must find (every ordered pair
    tested, as arrays)."""
    L = np.linalg.norm(Q - P, axis=1)
    u = (Q - P) / L[:, None]
    off, t = [], []
    for X in (P, Q):  # b's ends against a's line: [a, b]
        w = X[None, :, :] - P[:, None, :]
        along = np.einsum("abk,ak->ab", w, u)
        off.append(np.linalg.norm(w - along[..., None] * u[:, None, :], axis=2))
        t.append(along)
    near = (np.maximum(off[0], off[1]) <= tol) & (np.minimum(t[0], t[1]) < L[:, None]) & (np.maximum(t[0], t[1]) > 0)
    np.fill_diagonal(near, False)
    a, b = np.nonzero(near | near.T)
    return {(int(x), int(y)) for x, y in zip(a, b) if x < y}


@pytest.mark.parametrize("short", [False, True])
def test_edges_along_one_another_are_found_among_a_stack_of_near_parallel_ones(short):
    """The binning of _collinear_pairs finds every pair of edges lying along one another (checked
    pair by pair): in a stack of long, nearly parallel edges, where its cells follow the largest
    margin and are fine, and with one short edge among them, which keeps the coarse cells."""
    from vecillus.lines import _collinear_pairs
    rng = np.random.default_rng(3)
    n, tol = 150, 1e-4
    turn = rng.uniform(-0.03, 0.03, n)
    P = np.c_[rng.uniform(-0.02, 0.02, (n, 2)), np.arange(n) * 0.02]
    Q = P + np.c_[np.cos(turn), np.sin(turn), np.zeros(n)] * 1.7
    # a hundred edges lie along others: moved along them, one end off their line by nearly tol to
    # one side and the other to the other side (turned as far as tol allows)
    m = 100
    src = rng.choice(n, m, replace=False)
    d = (Q[src] - P[src]) / 1.7
    side = np.cross(d, [0.0, 0.0, 1.0]) * rng.choice([-0.95, 0.95], (m, 1)) * tol
    P2 = P[src] + rng.uniform(0.2, 0.8, (m, 1)) * 1.7 * d + side
    Q2 = P2 - side + rng.uniform(1.0, 2.0, (m, 1)) * d - side
    P, Q = np.r_[P, P2], np.r_[Q, Q2]
    if short:
        # 1.5 times the shortest the coarse cells are sure to bin, along the first edge
        u = (Q[0] - P[0]) / 1.7
        P = np.r_[P, [P[0] + 0.5 * u]]
        Q = np.r_[Q, [P[0] + (0.5 + 6 * tol * 64) * u]]
    diag = float(np.linalg.norm(np.r_[P, Q].max(axis=0) - np.r_[P, Q].min(axis=0)))
    want = _along_by_brute_force(P, Q, tol)
    assert len(want) >= m + short
    a, b = _collinear_pairs(P, Q, tol, diag)
    assert want <= set(zip(a.tolist(), b.tolist()))


def test_t_junctions_in_a_closed_box_change_nothing():
    """A box whose top face is cut with T-junctions draws what the plain box draws."""
    plain = trimesh.creation.box(extents=[2, 1, 0.5])
    v = np.asarray(plain.vertices, float)
    f = [list(x) for x in np.asarray(plain.faces)]
    top = [i for i, x in enumerate(f) if np.allclose(v[x, 2], 0.25)]
    # replace the top with a fan around a centre point, and split one of its edges at its
    # midpoint on the top side only (the side face keeps the whole edge)
    corners = [i for i in range(len(v)) if np.isclose(v[i, 2], 0.25)]
    f = [x for i, x in enumerate(f) if i not in top]
    c = len(v)
    v = np.vstack([v, [[0, 0, 0.25]]])
    ring = sorted(corners, key=lambda i: np.arctan2(v[i, 1], v[i, 0]))
    for k in range(4):
        a, b = ring[k], ring[(k + 1) % 4]
        m = len(v)
        v = np.vstack([v, [(v[a] + v[b]) / 2]])
        f += [[a, m, c], [m, b, c]]
    cut = vecillus.render((v, np.array(f)), azimuth=30, elevation=25)
    whole = vecillus.render(plain, azimuth=30, elevation=25)
    assert length(cut.lines["boundary"]) == 0
    for k in ("silhouette", "crease"):
        assert length(cut.lines[k]) == pytest.approx(length(whole.lines[k]), rel=1e-6), k


# ------------------------------------------------------------------------- item 17: parts


@pytest.fixture(scope="module")
def box_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("two_boxes")
    box = trimesh.creation.box(extents=[2.0, 1.0, 0.5])
    (d / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(box))
    (d / "two.yaml").write_text(yaml.safe_dump({"parts": [{"mesh": "box.stl"}, {"mesh": "box.stl"}]}))
    (d / "one.yaml").write_text(yaml.safe_dump({"parts": [{"mesh": "box.stl"}]}))
    (d / "two-colours.yaml").write_text(yaml.safe_dump({"parts": [
        {"mesh": "box.stl", "material": {"type": "matte", "color": "#cc2222"}},
        {"mesh": "box.stl", "material": {"type": "matte", "color": "#2233cc"}}]}))
    return d


def _all(ill):
    return [g for k in ill.lines for g in ill.lines[k]]


@pytest.mark.parametrize("scene", ["two.yaml", "two-colours.yaml"])
def test_two_identical_parts_draw_no_diagonals(box_scene, scene):
    two = render_scene(box_scene / scene)
    one = render_scene(box_scene / "one.yaml")
    edges = shapely.MultiLineString(_all(one)).buffer(0.5)
    drawn = _all(two)
    assert length(drawn) > 0.9 * length(_all(one))
    inside = sum(shapely.difference(g, edges).length for g in drawn)
    assert inside < 1.0, f"{inside:.1f} px of lines off the box's edges (diagonals)"


def _plates(cuts_a, cuts_b):
    """Two unit plates side by side in z = 0, meeting along y = 0; the shared border is cut at
    x = cuts_a on plate A's side and at x = cuts_b on plate B's (a fan from each far corner)."""
    def plate(cuts, y):
        xs = [0.0, *cuts, 1.0]
        v = [[x, 0.0, 0.0] for x in xs] + [[0.0, y, 0.0], [1.0, y, 0.0]]
        n = len(xs)
        f = [[i, i + 1, n + 1] for i in range(n - 1)] + [[0, n + 1, n]]
        f = np.array(f) if y > 0 else np.array(f)[:, ::-1]
        return trimesh.Trimesh(np.array(v), f, process=False)
    return trimesh.Scene([plate(cuts_a, 1.0), plate(cuts_b, -1.0)])


@pytest.mark.parametrize("cuts", [([], []), ([0.5], [0.5]), ([0.3], [0.6]), ([0.2, 0.7], [0.45])])
def test_coplanar_parts_alike_draw_nothing_along_their_border(cuts):
    sc = _plates(*cuts)
    ill = vecillus.render(sc, view="top")
    p, q = page_of(ill, [[0.01, 0, 0], [0.99, 0, 0]])
    for k in ("boundary", "material", "crease", "silhouette", "intersection"):
        assert near(ill.lines[k], p, q) < 1.0, (k, cuts)
    # the outline stays
    a, b = page_of(ill, [[0, 1, 0], [0, -1, 0]])
    assert covered(ill.lines["boundary"], a, b) > 0.99


@pytest.mark.parametrize("cuts", [([], []), ([0.3], [0.6]), ([0.2, 0.7], [0.45])])
def test_coplanar_parts_of_two_colours_meet_along_a_material_line(cuts):
    sc = _plates(*cuts)
    ill = vecillus.render(sc, view="top", materials=[RED, BLUE])
    p, q = page_of(ill, [[0, 0, 0], [1, 0, 0]])
    assert covered(ill.lines["material"], p, q) > 0.99
    assert near(ill.lines["boundary"], p + (q - p) * 0.01, q - (q - p) * 0.01) < 1.0


def test_parts_meeting_at_an_angle_keep_their_material_line():
    """Two boxes stacked on one face (its vertices shared): the seam is a material line."""
    a = trimesh.creation.box(extents=[1, 1, 1])
    b = trimesh.creation.box(extents=[1, 1, 1])
    b.apply_translation([0, 0, 1])
    ill = vecillus.render(trimesh.Scene([a, b]))
    assert length(ill.lines["material"]) > 100
