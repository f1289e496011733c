"""Vectorised convex clipping against shapely's exact intersection."""

import numpy as np
import shapely

from vecillus.clip import clip_halfspace, fan_triangles, polygon_area


def test_clip_and_fan_match_shapely():
    rng = np.random.default_rng(7)
    tri = rng.uniform(-1, 1, size=(500, 3, 2))
    V, n = tri, np.full(500, 3)
    lines = rng.normal(size=(4, 3))
    for a, b, c in lines:
        V, n = clip_halfspace(V, n, a * V[..., 0] + b * V[..., 1] + c * 0.3)
    got = np.abs(polygon_area(V, n))
    for k in range(500):
        poly = shapely.Polygon(tri[k])
        for a, b, c in lines:
            big = 1e3
            # half-plane a x + b y + 0.3 c >= 0 as a large polygon
            d = np.array([b, -a]) / np.hypot(a, b)
            p0 = -0.3 * c * np.array([a, b]) / (a * a + b * b)
            nrm = np.array([a, b]) / np.hypot(a, b)
            hp = shapely.Polygon([p0 - big * d, p0 + big * d, p0 + big * d + big * nrm, p0 - big * d + big * nrm])
            poly = poly.intersection(hp)
        assert abs(poly.area - got[k]) < 1e-9
    tris, src = fan_triangles(V, n)
    area = np.bincount(src, weights=np.abs(polygon_area(tris, np.full(len(tris), 3))), minlength=500)
    assert np.allclose(area, got, atol=1e-12)
