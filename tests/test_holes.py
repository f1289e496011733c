"""Triangles seen through a flat panel's convex holes (panels.seen_through_holes), against
shapely's exact intersection and difference."""

import numpy as np
import shapely

from vecillus.panels import _clip_by_holes, _ring_vertices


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
