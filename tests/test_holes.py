"""Triangles seen through a flat panel's convex holes (panels.seen_through_holes), the
pieces a convex tile cuts from a triangle (panels.clip_by_rings) and the (triangle, tile)
pairs whose interiors meet (panels.tile_pairs), against shapely's exact intersection,
difference and predicates."""

import numpy as np
import pytest
import shapely

import vecillus
from benchmarks import models as M
from vecillus import panels, visibility
from vecillus.clip import edge_halfplanes
from vecillus.geom import polygons_from_padded
from vecillus.panels import _clip_by_holes, _inset, _ring_vertices, clip_by_rings, convex_tiles
from vecillus.tolerances import SEPARATION_PX


def _round_hole(cx, cy, r, sides):
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    return shapely.Polygon(np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1))


def test_triangles_clipped_by_only_the_edges_they_meet_match_shapely():
    # thin "wall" triangles and random ones against a 336-sided hole (a drilled plate's) and
    # a square one: only the few edges that meet a triangle clip it
    rng = np.random.default_rng(3)
    holes = [_round_hole(100.0, 80.0, 30.0, 336), shapely.box(200.0, 40.0, 240.0, 90.0).reverse()]
    rings = shapely.get_exterior_ring(np.array(holes, dtype=object))
    V, n, convex = _ring_vertices(rings)
    assert convex.all()
    tri, h = [], []
    for k in range(400):
        which = k % 2
        c = np.array([100.0, 80.0]) if which == 0 else np.array([220.0, 65.0])
        p = c + rng.normal(scale=25.0, size=(3, 2))
        if k % 4 == 0:  # a long sliver from the rim down into the hole
            ang = rng.uniform(0, 2 * np.pi)
            rim = c + 30.0 * np.array([np.cos(ang), np.sin(ang)])
            p = np.stack([rim, rim + [0.3, 0.0], c + rng.normal(scale=5.0, size=2)])
        tri.append(p)
        h.append(which)
    tri, h = np.array(tri), np.array(h)
    polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
    meet = shapely.intersects(polys, np.array(holes, dtype=object)[h])  # (as the pairs come)
    tri, h, polys = tri[meet], h[meet], polys[meet]
    o = np.arange(len(tri))
    got, geom = _clip_by_holes(tri, V, n, h, o)
    area = np.zeros(len(tri))
    area[got] = shapely.area(geom)
    want = shapely.area(shapely.intersection(polys, np.array(holes, dtype=object)[h]))
    assert np.abs(area - want).max() < 1e-9 * want.max()
    assert (want > 0).sum() > 300 and (want < shapely.area(polys) - 1e-6).sum() > 100


def test_a_ring_that_turns_both_ways_is_not_convex():
    star = shapely.Polygon([(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)])
    _, _, convex = _ring_vertices(shapely.get_exterior_ring(np.array([star, shapely.box(0, 0, 1, 1)], dtype=object)))
    assert list(convex) == [False, True]


def test_tiles_that_are_convex_are_told_apart():
    ring = shapely.box(0, 0, 10, 10).difference(shapely.box(4, 4, 6, 6))
    notch = shapely.Polygon([(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)])
    both = shapely.union(shapely.box(0, 0, 1, 1), shapely.box(2, 2, 3, 3))
    straight = shapely.Polygon([(0, 0), (1, 0), (2, 0), (2, 2), (0, 2), (0, 1)])  # corners on edges
    tiles = np.array([shapely.box(0, 0, 1, 1), ring, notch, both, straight, _round_hole(0, 0, 5, 40).reverse()],
                     dtype=object)
    _, _, convex = convex_tiles(tiles)
    assert list(convex) == [True, False, False, False, True, True]


def test_triangles_clipped_by_convex_tiles_match_shapely():
    # tiles of either orientation, with corners on their edges and repeated corners, against
    # random triangles, slivers, triangles wholly inside or outside, and ones sharing an edge
    rng = np.random.default_rng(11)
    tiles = [shapely.box(0, 0, 32, 32), shapely.box(32, 0, 64, 32).reverse(), _round_hole(100, 16, 16, 29),
             shapely.Polygon([(0, 40), (16, 40), (32, 40), (32, 40), (32, 72), (0, 72)])]
    tiles = np.array(tiles, dtype=object)
    V, n, convex = convex_tiles(tiles)
    assert convex.all()
    tri, h = [], []
    for k in range(600):
        t = k % len(tiles)
        x0, y0, x1, y1 = shapely.bounds(tiles[t])
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        if k % 5 == 0:  # a sliver across the tile
            a = c + rng.normal(scale=30, size=2)
            p = np.stack([a, 2 * c - a, 2 * c - a + rng.normal(scale=0.05, size=2)])
        elif k % 5 == 1:  # along the tile's first edge
            q = shapely.get_coordinates(tiles[t])[:2]
            p = np.stack([q[0], q[1], (q[0] + q[1]) / 2 + rng.normal(scale=10, size=2)])
        else:
            p = c + rng.normal(scale=20, size=(3, 2))
        tri.append(p)
        h.append(t)
    tri, h = np.array(tri), np.array(h)
    W, c = clip_by_rings(tri, np.full(len(tri), 3), V, n, h)
    mine = np.full(len(tri), shapely.Polygon(), dtype=object)
    mine[c >= 3] = polygons_from_padded(W[c >= 3], c[c >= 3])
    polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
    want = shapely.intersection(polys, tiles[h])
    big = shapely.area(want).max()
    assert np.abs(shapely.area(mine) - shapely.area(want)).max() < 1e-9 * big
    # the same region, not only the same area
    assert shapely.area(shapely.symmetric_difference(mine, want)).max() < 1e-9 * big
    want = shapely.area(want)
    assert (want == 0).sum() > 10 and ((want > 0) & (want < shapely.area(polys) - 1e-6)).sum() > 300


def test_a_tile_that_is_not_one_polygon_leaves_the_next_tiles_edges_in_place():
    # a MultiPolygon tile has no outer ring (its count is -1): the tiles after it keep theirs
    multi = shapely.union(shapely.box(0, 0, 1, 1), shapely.box(2, 2, 3, 3))
    tiles = np.array([multi, shapely.box(20, 5, 30, 10), shapely.box(0, 0, 10, 10)], dtype=object)
    V, n, convex = convex_tiles(tiles)
    assert list(convex) == [False, True, True]
    tri = np.array([[[-10.0, -10.0], [40.0, -10.0], [-10.0, 40.0]]])  # holds the last tile whole
    W, c = clip_by_rings(tri, np.array([3]), V, n, np.array([2]))
    want = shapely.intersection(shapely.Polygon(tri[0]), tiles[2])
    assert shapely.area(shapely.symmetric_difference(polygons_from_padded(W, c)[0], want)) < 1e-9


def test_inset_triangles_have_every_edge_moved_in_by_the_inset():
    rng = np.random.default_rng(5)
    T = rng.uniform(0, 100, (500, 3, 2))
    T[:50, 2] = T[:50, 0] + 1e-3 * (T[:50, 1] - T[:50, 0]) + 1e-8  # (slivers: some too thin to inset)
    d = 1e-6
    got, ok = _inset(T, d)
    assert ok.sum() > 400 and (~ok).any()
    assert np.array_equal(got[~ok], T[~ok])
    L = edge_halfplanes(T)  # (inside-positive edge lines: line e runs from corner e to corner e + 1)
    scale = np.hypot(L[..., 0], L[..., 1])
    for e in range(3):
        for c in (e, (e + 1) % 3):  # the inset corners on edge e lie d inside its line
            f = L[:, e, 0] * got[:, c, 0] + L[:, e, 1] * got[:, c, 1] + L[:, e, 2]
            assert np.allclose(f[ok] / scale[ok, e], d, rtol=1e-6, atol=1e-11)


@pytest.mark.parametrize("name", ["plate", "idler_riser", "featuretype"])
def test_tile_pairs_by_inset_triangles_are_the_exact_pairs_less_the_thinnest_overlaps(name, monkeypatch):
    """tile_pairs tells whose interiors meet by a prepared test against the triangles inset by
    SEPARATION_PX; GEOS's exact tests (intersects, and not only touches) find the same pairs
    and a few more, whose overlap lies in the strip that thin along the triangle's edges (no
    more area than that strip holds; most have none), as the separating-axis test of the
    triangle pairs counts them apart too."""
    if name != "plate" and not M.CAD_DIR.is_dir():
        pytest.skip(f"no {M.CAD_DIR}")
    v, f = M.plate_with_holes(20000) if name == "plate" else M.load_cad(name)
    seen = []
    real = panels.tile_pairs

    def spy(tiles, polys, dmax, eps, tri=None):
        got = real(tiles, polys, dmax, eps, tri)
        seen.append((tiles, polys.copy(), got, real(tiles, polys, dmax, eps)))
        return got

    monkeypatch.setattr(visibility, "tile_pairs", spy)
    vecillus.render((v, f), azimuth=30, elevation=25, size="800x600")
    tiles, polys, got, want = seen[0]
    g, w = set(zip(*(x.tolist() for x in got[:2]))), set(zip(*(x.tolist() for x in want[:2])))
    assert g <= w and len(g) > 300
    lost = np.array(sorted(w - g), dtype=np.int64).reshape(-1, 2)
    overlap = shapely.area(shapely.intersection(polys[lost[:, 0]], tiles.geometry[lost[:, 1]]))
    assert np.all(overlap <= 1.01 * SEPARATION_PX * shapely.length(polys[lost[:, 0]]))
    assert all(np.array_equal(a, b) for a, b in zip(got[2], want[2]))
