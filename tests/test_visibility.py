"""The shortcuts in visibility.visible_fragments, each against shapely's plain answer.

Most triangles take a fast path: occluders wholly in front that overlap no other occluder are
a coverage, unioned as one, or prove a triangle hidden by area alone. These tests build the
cases where that reasoning would go wrong if a guard were missing (occluders that overlap
each other, duplicate occluders whose shared edges a coverage union would cancel, a
T-junction in the occluder sheet, an occluder that crosses the triangle in depth) and compare
the visible region with triangle minus the union of what is in front, computed directly.
"""

import numpy as np
import pytest
import shapely

from vecillus.visibility import clashing_owners, visible_fragments

BACK = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)]


def _run(tris, depths):
    tri = np.asarray(tris, dtype=float)
    depth = np.asarray(depths, dtype=float)
    if depth.ndim == 1:
        depth = np.repeat(depth[:, None], 3, axis=1)
    parts, idx, _, _ = visible_fragments(tri, depth, 1e-9, np.arange(len(tri)))
    out = {}
    for p, t in zip(parts, idx):
        out[int(t)] = shapely.union_all([out[int(t)], p]) if int(t) in out else p
    return out


def _expected_back(occluders):
    return shapely.Polygon(BACK).difference(shapely.union_all([shapely.Polygon(t) for t in occluders]))


def _same(a, b, tol=1e-5):
    # the fragments are snap-rounded to geom.GRID (6e-8): on these 10-unit triangles that
    # moves boundaries by up to ~1e-7, areas by ~perimeter x 1e-7 (a few 1e-6)
    a = a if a is not None else shapely.Polygon()
    return shapely.symmetric_difference(a, b).area <= tol


def test_two_disjoint_occluders_that_cover_hide_the_triangle():
    front = [[(0, 0), (10, 0), (5, 5)], [(0, 0), (5, 5), (0, 10)]]  # BACK, split in two
    out = _run([BACK] + front, [1.0, 0.0, 0.0])
    assert 0 not in out
    assert _same(out[1], shapely.Polygon(front[0])) and _same(out[2], shapely.Polygon(front[1]))


def test_overlapping_occluders_with_enough_area_do_not_hide_a_gap():
    # two occluders overlap each other; their areas add up to more than the back triangle's
    # but a strip of it (near the hypotenuse) stays uncovered: area reasoning must not apply
    front = [[(-1, -1), (9, -1), (-1, 9)], [(-1, -1), (8, -1), (-1, 8)]]
    a = sum(shapely.Polygon(t).area for t in front)
    assert a > shapely.Polygon(BACK).area
    out = _run([BACK] + front, [1.0, 0.0, 0.5])
    want = _expected_back(front)
    assert want.area > 1.0
    assert _same(out.get(0), want)


def test_overlapping_occluders_crossing_in_depth_do_not_hide_a_gap():
    # the same two occluders, at a depth the back triangle crosses (its depth is 1 + x/10,
    # theirs 1.02): they take the exact path, where a triangle is proved hidden by adding up
    # the areas of its hidden pieces, which is only sound when the occluders do not overlap
    front = [[(-1, -1), (9, -1), (-1, 9)], [(-1, -1), (8, -1), (-1, 8)]]
    out = _run([BACK] + front, [[1.0, 2.0, 1.0], [1.02] * 3, [1.02] * 3])
    hides = shapely.union_all([shapely.Polygon(t) for t in front]).intersection(shapely.box(0.2, -100, 100, 100))
    want = shapely.Polygon(BACK).difference(hides)
    assert want.area > 1.0
    assert _same(out.get(0), want)


def test_duplicate_occluders_still_hide():
    # a coverage union would cancel the shared edges of two identical triangles
    front = [[(2, 2), (6, 2), (2, 6)]] * 2
    out = _run([BACK] + front, [1.0, 0.0, 0.0])
    assert _same(out.get(0), _expected_back(front[:1]))
    assert abs(out[0].area - (50 - 8)) < 1e-9


def test_t_junction_in_the_occluder_sheet():
    # (1,1)-(7,1) is one triangle's edge and two triangles' edges split at (4,1)
    front = [[(1, 1), (7, 1), (4, -3)], [(1, 1), (4, 1), (1, 5)], [(4, 1), (7, 1), (4, 4)],
             [(4, 1), (4, 4), (1, 5)]]
    out = _run([BACK] + front, [1.0, 0.0, 0.0, 0.0, 0.0])
    assert _same(out.get(0), _expected_back(front))


def test_occluder_crossing_in_depth_takes_the_exact_path():
    # the occluder passes through the back triangle's plane along x = 5: only its x < 5 side
    # is in front
    front = [(2, 1), (8, 1), (2, 7)]
    dep_back = [1.0, 1.0, 1.0]
    dep_front = [0.0, 2.0, 0.0]  # depth = x/3 - 2/3: 1.0 at x = 5
    out = _run([BACK, front], [dep_back, dep_front])
    hidden = shapely.Polygon(front).intersection(shapely.box(-100, -100, 5, 100))
    assert _same(out.get(0), shapely.Polygon(BACK).difference(hidden))


def test_clashing_owners_is_per_owner():
    # owner 0 has occluders 2 and 3 which overlap each other; owner 1 has only 4
    i = np.array([0, 0, 1])
    j = np.array([2, 3, 4])
    ui, uj = np.array([0, 0, 1, 2]), np.array([2, 3, 4, 3])
    clash = clashing_owners(i, j, ui, uj, 5)
    assert clash.tolist() == [True, False, False, False, False]


@pytest.mark.parametrize("seed", range(12))
def test_clashing_owners_matches_every_pair_of_occluders(seed):
    # against the definition, owner by owner: two of its occluders form an overlapping pair.
    # Crowded owners (a clash in the first rounds), sparse ones (found after the rounds, or
    # none) and occluders with many fellows all occur
    rng = np.random.default_rng(seed)
    T = int(rng.integers(5, 80))
    cand = rng.integers(0, T, size=(int(rng.integers(0, 4 * T * (1 + seed % 3))), 2))
    cand = np.unique(np.sort(cand[cand[:, 0] != cand[:, 1]], axis=1), axis=0)
    ui, uj = cand[:, 0], cand[:, 1]
    side = rng.integers(0, 3, len(ui))  # j hides i, i hides j, or both may
    i = np.concatenate([ui[side != 1], uj[side != 0]])
    j = np.concatenate([uj[side != 1], ui[side != 0]])
    over = set(zip(ui.tolist(), uj.tolist())) | set(zip(uj.tolist(), ui.tolist()))
    occluders = {t: set() for t in range(T)}
    for o, c in zip(i.tolist(), j.tolist()):
        occluders[o].add(c)
    want = [any((p, q) in over for p in occ for q in occ if p < q) for occ in occluders.values()]
    assert clashing_owners(i, j, ui, uj, T).tolist() == want


@pytest.mark.parametrize("seed", range(20))
def test_random_stacks_match_shapely(seed):
    # random triangles at distinct constant depths: visible(k) = tri_k - union(nearer ones)
    rng = np.random.default_rng(seed)
    n = 12
    tris = rng.uniform(0, 10, size=(n, 3, 2))
    # a shared-edge fan among the nearest few: coverages with matching edges
    tris[1, 0], tris[1, 1] = tris[0, 0], tris[0, 1]
    depth = rng.permutation(n).astype(float)
    out = _run(tris, depth)
    polys = [shapely.Polygon(t) for t in tris]
    for k in range(n):
        nearer = [polys[m] for m in range(n) if depth[m] < depth[k]]
        want = polys[k].difference(shapely.union_all(nearer)) if nearer else polys[k]
        assert _same(out.get(k), want), k


def test_polygon_parts_match_get_parts():
    """geom.polygon_parts (Polygons passed through uncopied) gives get_parts' parts and
    indices, in its order, for Polygons, MultiPolygons, collections, empties and None."""
    from vecillus.geom import polygon_parts
    box = shapely.box
    geoms = np.array([box(0, 0, 1, 1), shapely.MultiPolygon([box(2, 2, 3, 3), box(4, 4, 5, 5)]), shapely.Polygon(),
                      shapely.GeometryCollection([box(0, 0, 2, 2), shapely.Point(1, 1)]), None, box(1, 1, 3, 3),
                      shapely.MultiPolygon()], dtype=object)
    want, want_src = shapely.get_parts(geoms, return_index=True)
    got, src = polygon_parts(geoms)
    assert src.tolist() == want_src.tolist()
    assert [g.wkt for g in got] == [g.wkt for g in want]
    plain = geoms[[0, 5]]
    got, src = polygon_parts(plain)
    assert src.tolist() == [0, 1] and got[0] is plain[0]


def test_coverage_union_keeps_invalid_rows_as_their_polygon_parts():
    """grouped_union(coverage=True): a group whose pieces are no coverage (they overlap, or
    their edges do not match) is kept as the MultiPolygon of its members' polygon parts, in
    order (lines and points of a collection dropped); the valid groups are dissolved. Checked
    against the rule applied group by group."""
    from vecillus.geom import grouped_union
    box = shapely.box
    geoms = np.array([
        box(0, 0, 1, 1), box(1, 0, 2, 1),  # group 0: a coverage, dissolved
        box(0, 0, 2, 2), box(1, 1, 3, 3),  # group 1: overlapping
        box(5, 5, 6, 6),  # group 2: alone
        shapely.GeometryCollection([box(0, 0, 1, 1), shapely.LineString([(0, 0), (4, 4)])]),
        box(0.5, 0.5, 2, 2), shapely.MultiPolygon([box(3, 3, 4, 4), box(6, 6, 7, 7)]),  # group 3
        box(0, 0, 1, 1), box(0.5, 0, 1.5, 1), box(2, 0, 3, 1),  # group 4: overlapping
    ], dtype=object)
    groups = np.array([0, 0, 1, 1, 2, 3, 3, 3, 4, 4, 4])
    ids, out = grouped_union(geoms, groups, grid_size=None, coverage=True)
    assert ids.tolist() == [0, 1, 2, 3, 4]
    assert shapely.equals(out[0], box(0, 0, 2, 1)) and shapely.is_valid(out[0])
    assert out[2] is geoms[4]
    for g in (1, 3, 4):
        parts = shapely.get_parts(geoms[groups == g])
        want = shapely.MultiPolygon(list(parts[shapely.get_type_id(parts) == 3]))
        assert out[g].wkt == want.wkt, g


def test_coverage_union_rows_beside_one_geos_rejects_are_dissolved():
    """grouped_union(coverage=True, isolate=True): a group GEOS's coverage union raises on (a
    corner of one member in the middle of the other's edge: not noded) is kept as its parts;
    the other groups of the same call are still dissolved."""
    from vecillus.geom import grouped_union
    box = shapely.box
    tee = shapely.Polygon([(1, 0), (2, 0), (1.5, 0.5), (1, 0.5)])  # its corner (1, 0.5) on the box's edge
    geoms = np.array([box(0, 0, 1, 1), box(1, 0, 2, 1), box(0, 0, 1, 1), tee, box(0, 2, 1, 3), box(1, 2, 2, 3)],
                     dtype=object)
    with pytest.raises(shapely.errors.GEOSException):
        shapely.coverage_union_all(geoms[2:4])
    ids, out = grouped_union(geoms, np.array([0, 0, 1, 1, 2, 2]), grid_size=None, coverage=True, isolate=True)
    assert shapely.equals(out[0], box(0, 0, 2, 1)) and shapely.equals(out[2], box(0, 2, 2, 3))
    assert [g.geom_type for g in out[[0, 2]]] == ["Polygon", "Polygon"] and shapely.is_valid(out[[0, 2]]).all()
    assert out[1].wkt == shapely.MultiPolygon([geoms[2], tee]).wkt
