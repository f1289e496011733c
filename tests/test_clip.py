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


def test_clip_lines_through_a_shared_corner_keep_every_vertex():
    # Two triangles of a scanned surface (found on the benchmark's scan shell) sharing a
    # corner: clipping the first by the second's edge lines passes two lines through that
    # corner, and rounding makes crossings within 1e-13 of it. Those repeats once filled the
    # slots and cut off a real vertex: the piece came out 0.013 px² where the overlap is
    # 0.080 px², and a hidden speck of the face behind showed.
    from vecillus.clip import edge_halfplanes
    from vecillus.visibility import overlap_pieces
    a = [[205.6264100074768, 499.4825878739357], [202.9234862923622, 497.61036068201065],
         [203.67781537771225, 497.9175591468811]]
    b = [[205.08127230405807, 498.84640967845917], [202.3483099937439, 497.06593441963196],
         [202.9234862923622, 497.61036068201065]]
    tri = np.array([a, b])
    V, n = overlap_pieces(tri, edge_halfplanes(tri), np.array([0]), np.array([1]))
    want = shapely.intersection(shapely.Polygon(a), shapely.Polygon(b)).area
    assert abs(abs(polygon_area(V, n)[0]) - want) < 1e-9
    assert abs(want - 0.0798507) < 1e-6


def test_row_gathers_match_numpy():
    # take_rows and kept_first stand in for take_along_axis and the stable argsort in the
    # clipping hot paths: the same values and the same order, down to the padding slots
    from vecillus.geom import kept_first, take_rows
    rng = np.random.default_rng(11)
    for M, K, L in ((0, 3, 6), (1, 1, 1), (500, 7, 14), (300, 5, 70)):  # (L = 70: wide keys)
        A = rng.normal(size=(M, K, 2))
        idx = rng.integers(0, K, size=(M, 9))
        assert np.array_equal(take_rows(A, idx), np.take_along_axis(A, idx[:, :, None], axis=1))
        assert np.array_equal(take_rows(A[..., 0], idx), np.take_along_axis(A[..., 0], idx, axis=1))
        keep = rng.random((M, L)) < rng.choice([0.0, 0.4, 1.0], size=(M, 1))
        assert np.array_equal(kept_first(keep), np.argsort(~keep, axis=1, kind="stable"))


def test_distinct_matches_numpy_unique():
    # distinct stands in for np.unique (without its optional outputs) everywhere in the
    # package: the same values, dtype and order, NaNs collapsed to one as np.unique does
    from vecillus.geom import distinct
    rng = np.random.default_rng(12)
    cases = [np.zeros(0, np.int64), np.array([7]), rng.integers(0, 5, 1000), rng.integers(0, 10**12, 5000),
             rng.integers(-3, 3, (40, 3)), rng.random(200) < 0.5, np.array([2.0, np.nan, -0.0, 0.0, np.nan, 1.5]),
             np.array([np.nan, np.nan]), np.round(rng.normal(size=300), 1), np.zeros(0, bool)]
    for a in cases:
        want, got = np.unique(a), distinct(a)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got, want, equal_nan=want.dtype.kind == "f")
    assert distinct([3, 1, 3]).tolist() == [1, 3]


def test_is_in_matches_numpy_isin():
    from vecillus.geom import is_in
    rng = np.random.default_rng(13)
    for a, b in ((rng.integers(0, 50, (30, 4)), rng.integers(0, 50, 20)), (rng.integers(0, 9, 100), np.zeros(0, np.int64)),
                 (np.zeros(0, np.int64), np.arange(5)), (rng.integers(-10**12, 10**12, 3000), rng.integers(-10**12, 10**12, 800)),
                 (np.arange(10, dtype=np.int32), np.array([3, 9, 11], dtype=np.int64)), (np.array([1.0, np.nan, 2.5]), [np.nan, 2.5])):
        got = is_in(a, b)
        assert got.shape == np.shape(a) and np.array_equal(got, np.isin(a, b))
