"""Occlusion layers (layers.py): a deep scene with no depth-range cut, ordered pair by pair.

The order is checked directly, not through a render: for every overlapping pair in different
layers, points sampled inside the two triangles' overlap on the page must lie nearer on the
earlier layer's triangle. Pairs that cross in depth must share a layer, and a cycle of
overlaps (three triangles each over the next) has no order at all. The renders that take
this path are compared with the reference z-buffer in test_accuracy.py
("stacked_triangles_slant"); here, a slanted stack with a cycle in it is, too.
"""

import dataclasses

import numpy as np
import pytest
import shapely

import vecillus
from benchmarks import models as M
from tests.support import compare
from tests.support import reference as R
from vecillus import visibility
from vecillus.clip import edge_halfplanes
from vecillus.geom import rows_max, rows_min
from vecillus import layers as L
from vecillus.layers import layers_of, occlusion_layers
from vecillus import lines as LN
from vecillus.lines import _outside_covers
from vecillus.visibility import depth_eps, depth_planes


def _layers(tris, depths):
    tri = np.asarray(tris, dtype=float)
    depth = np.asarray(depths, dtype=float)
    planes, lines = depth_planes(tri, depth), edge_halfplanes(tri)
    got = occlusion_layers(tri, planes, lines, depth_eps(depth))
    return tri, planes, got


def _slanted_stack(n=40, seed=3):
    """A stack of tilted open triangles seen from the side at a slant: each one's depth range
    overlaps many others', so no depth-range cut exists."""
    rng = np.random.default_rng(seed)
    base = np.array([[0.0, 0.0], [10.0, 1.0], [3.0, 9.0]])
    tri = base[None] + rng.uniform(-0.5, 0.5, (n, 3, 2)) + np.arange(n)[:, None, None] * np.array([0.15, 0.1])
    # depth: all tilted alike (so no two cross), the stack's spacing far less than the tilt
    tilt = np.array([0.15, -0.1]) + rng.uniform(-0.002, 0.002, (n, 2))
    depth = np.arange(n)[:, None] * 0.05 + (tri * tilt[:, None, :]).sum(axis=2)
    return tri, depth


def test_slanted_stack_layers_put_every_front_triangle_first():
    tri, depth = _slanted_stack()
    assert layers_of(rows_min(depth), rows_max(depth), depth_eps(depth)) is None  # (no cut)
    tri, planes, got = _layers(tri, depth)
    assert got is not None
    layer = got[0]
    polys = shapely.polygons(tri)
    a, b = np.triu_indices(len(tri), 1)
    apart = layer[a] != layer[b]
    a, b = a[apart], b[apart]
    overlap = shapely.intersection(polys[a], polys[b])
    big = shapely.area(overlap) > 1e-6
    assert big.sum() > 100  # (the stack is deep)
    rng = np.random.default_rng(0)
    for i, j, o in zip(a[big], b[big], overlap[big]):
        first, second = (i, j) if layer[i] < layer[j] else (j, i)
        x0, y0, x1, y1 = o.bounds
        pts = rng.uniform((x0, y0), (x1, y1), (64, 2))
        inside = shapely.contains_xy(o, pts[:, 0], pts[:, 1])
        p = pts[inside]
        z1 = planes[first, 0] * p[:, 0] + planes[first, 1] * p[:, 1] + planes[first, 2]
        z2 = planes[second, 0] * p[:, 0] + planes[second, 1] * p[:, 1] + planes[second, 2]
        assert (z1 < z2).all(), f"triangle {first} is in an earlier layer than {second} but not in front"


def test_triangles_that_cross_in_depth_share_a_layer():
    tri, depth = _slanted_stack(20)
    # the last triangle tilted through three others: nearer than them at one end, deeper at the other
    depth = depth.copy()
    depth[-1] = [0.0, 2.0, 0.2]
    tri, planes, got = _layers(tri, depth)
    assert got is not None
    layer = got[0]
    polys = shapely.polygons(tri)
    crossing = []
    for k in range(len(tri) - 1):
        o = polys[k].intersection(polys[-1])
        if o.area < 1e-3:
            continue
        xy = np.asarray(o.exterior.coords)
        d = (planes[k, 0] - planes[-1, 0]) * xy[:, 0] + (planes[k, 1] - planes[-1, 1]) * xy[:, 1] + planes[k, 2] - planes[-1, 2]
        if d.min() < 0 < d.max():
            crossing.append(k)
    assert crossing, "the test case has no crossing pair"
    assert all(layer[k] == layer[-1] for k in crossing)


def _cycle():
    """Three sticks along an equilateral triangle's sides, each from a wide base to a tip and
    reaching past the corners: at each corner one stick's base (near) lies over the other's
    tip (deep), so each lies over the next and under the one before."""
    P = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.66]])
    tris = []
    for k in range(3):
        s, e = P[k], P[(k + 1) % 3]
        d = (e - s) / np.linalg.norm(e - s)
        n = np.array([-d[1], d[0]])
        s2, e2 = s - 1.5 * d, e + 1.5 * d
        tris.append([s2 - 0.8 * n, s2 + 0.8 * n, e2])
    return np.array(tris), np.array([[0.0, 0.0, 1.0]] * 3)


def test_a_cycle_of_overlaps_has_no_order():
    tri, depth = _cycle()
    polys = shapely.polygons(tri)
    assert all(polys[a].intersection(polys[b]).area > 0.1 for a, b in ((0, 1), (1, 2), (0, 2)))
    _, _, got = _layers(tri, depth)
    assert got is None
    # broken (the third stick lifted clear of the others), the order is back
    depth[2] += 5.0
    _, _, got = _layers(tri, depth)
    assert got is not None and len(set(got[0].tolist())) == 3


def _view_basis(az_deg, el_deg):
    """(right, up, toward the camera) of camera.py's azimuth/elevation, Z up."""
    az, el = np.radians(az_deg), np.radians(el_deg)
    d = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    r = np.array([np.cos(az), np.sin(az), 0.0])
    u = np.cross(d, r)
    return r, u / np.linalg.norm(u), d


@pytest.mark.slow
def test_slanted_stack_with_a_cycle_matches_the_reference(monkeypatch):
    # 120 stacked open triangles seen at a slant and, in front of them, the three sticks of
    # _cycle facing the camera: the occlusion layers give up (a cycle) and the general path
    # draws it; without the sticks, the layers draw it. Both against the reference z-buffer.
    import vecillus.layers as L
    used = []
    real = L.occlusion_layers
    monkeypatch.setattr(L, "occlusion_layers", lambda *a: used.append(real(*a)) or used[-1])
    v, f = M.stacked_triangles(120, seed=4)
    r, u, d = _view_basis(30, 25)
    t2, dep = _cycle()
    scale = 0.08  # (the sticks' 10-unit triangle to about the stack's size)
    front = v @ d
    pts = (t2.reshape(-1, 2) - [5.0, 2.9]) * scale
    z = front.max() + 0.05 + 0.1 * (1.0 - dep.reshape(-1))  # (nearer = larger along d)
    cyc = pts[:, :1] * r + pts[:, 1:] * u + z[:, None] * d
    for with_cycle in (False, True):
        vv = np.concatenate([v, cyc]) if with_cycle else v
        ff = np.concatenate([f, len(v) + np.arange(9).reshape(3, 3)]) if with_cycle else f
        used.clear()
        ill = vecillus.render((vv, ff), azimuth=30, elevation=25, size="300x300", face_ids=True)
        assert len(used) == 1 and ((used[0] is None) == with_cycle)
        ours = compare.decode_face_ids(compare.svg_to_rgba(ill.to_svg(), 300, 300))
        ref, _ = R.zbuffer(vv, ff, ill.mvp, 300, 300, two_sided=True)
        frac, n_wrong, n_cov, _ = compare.id_disagreement(ours, ref)
        assert n_cov > 10_000 and frac < 0.005, (with_cycle, frac, n_wrong, n_cov)
        if with_cycle:  # (the sticks show, each over the next)
            assert all((ours == len(f) + k).sum() > 50 for k in range(3))


def _cover_cases():
    """Covers with holes, several parts and shared vertices, and segments through their
    vertices, along their edges, touching them, wholly inside and wholly outside."""
    rng = np.random.default_rng(7)
    ring = shapely.Polygon([(0, 0), (10, 0), (10, 10), (0, 10)]).difference(shapely.box(3, 3, 7, 7))
    two = shapely.union(shapely.box(20, 0, 24, 4), shapely.box(24, 4, 28, 8))  # meet at a corner
    blob = shapely.union_all([shapely.Polygon(rng.uniform(30, 40, (3, 2))) for _ in range(12)])
    covers = np.array([ring, two, blob, shapely.Polygon()], dtype=object)
    segs = [((-1, 5), (11, 5), 0), ((0, -1), (0, 11), 0), ((3, 3), (7, 7), 0), ((3, 5), (7, 5), 0),
            ((-2, -2), (12, 12), 0), ((1, 1), (2, 2), 0), ((11, 0), (12, 5), 0), ((5, 0), (5, 10), 0),
            ((18, 4), (30, 4), 1), ((20, 0), (28, 8), 1), ((24, -1), (24, 9), 1), ((19, 8), (29, -2), 1),
            ((0, 0), (10, 10), 3)]
    verts = shapely.get_coordinates(blob)
    for _ in range(40):  # through the blob's vertices and at random
        p, q = verts[rng.integers(len(verts), size=2)]
        segs.append((tuple(p + 2 * (p - q)), tuple(q), 2))
        segs.append((tuple(rng.uniform(28, 42, 2)), tuple(rng.uniform(28, 42, 2)), 2))
    a = np.array([s[0] for s in segs], float)
    b = np.array([s[1] for s in segs], float)
    return covers, np.array([s[2] for s in segs]), a, b


def test_pieces_outside_a_cover_match_shapelys_difference():
    # the lines behind a layer's cover are cut in numpy (lines._outside_covers); GEOS's
    # difference of each segment with its cover is the reference
    covers, which, a, b = _cover_cases()
    seg, u0, u1 = _outside_covers(covers, which, a, b)
    assert np.all(u1 > u0) and np.all((u0 >= 0) & (u1 <= 1))
    assert np.all(np.diff(seg) >= 0)
    for s in range(len(a)):
        k = seg == s
        ends = a[s] + np.stack([u0[k], u1[k]], axis=1)[..., None] * (b[s] - a[s])
        got = shapely.union_all(shapely.linestrings(ends)) if k.any() else shapely.LineString()
        want = shapely.difference(shapely.LineString([a[s], b[s]]), covers[which[s]])
        want = shapely.union_all([g for g in shapely.get_parts(want) if g.geom_type == "LineString"])
        # the same pieces, but where the segment runs along the cover's edge (within 1e-9:
        # which side of the edge such a stretch lies on is rounding, for GEOS as for us)
        edge = covers[which[s]].boundary.buffer(1e-9) if not covers[which[s]].is_empty else shapely.Polygon()
        for x, y in ((got, want), (want, got)):
            assert shapely.difference(x, shapely.union(y.buffer(1e-9), edge)).length < 1e-9, s
        # the ends of a segment outside its cover are kept exactly
        if not covers[which[s]].intersects(shapely.Point(a[s])):
            assert u0[k][0] == 0.0, s
        if not covers[which[s]].intersects(shapely.Point(b[s])):
            assert u1[k][-1] == 1.0, s


def test_a_segment_wholly_inside_its_cover_has_no_piece_outside():
    covers = np.array([shapely.box(0, 0, 10, 10)], dtype=object)
    a, b = np.array([[1.0, 1.0], [2.0, 8.0]]), np.array([[9.0, 9.0], [2.0, 2.0]])
    seg, u0, u1 = _outside_covers(covers, np.zeros(2, dtype=np.int64), a, b)
    assert len(seg) == len(u0) == len(u1) == 0


def _covers_only(monkeypatch):
    """Every segment of a layered scene cut against the triangles and covers, none read from
    the fragments of untied faces (lines._along_fragments)."""
    monkeypatch.setattr(LN, "_untied_segments", lambda projected, untied, n_seg, *a: np.zeros(n_seg, bool))


@pytest.mark.parametrize("make,least", [(lambda: M.stacked_triangles(300, seed=4), 150),
                                        (lambda: M.stacked_plates(60, seed=5), 20)])
def test_edges_of_buried_faces_are_left_out_as_the_covers_would_leave_them(make, least, monkeypatch):
    """Edges of faces found whole inside a block of layers in front are dropped before the
    lines are cut against the blocks; cutting them all the same leaves the same lines."""
    v, f = make()
    seen = []
    real = visibility.compute_fragments

    def spy(*args, **kw):
        fr = real(*args, **kw)
        seen.append(int(fr.layering.buried.sum()))
        return fr

    def unburied(*args, **kw):
        fr = real(*args, **kw)
        lay = dataclasses.replace(fr.layering, buried=np.zeros_like(fr.layering.buried))
        return dataclasses.replace(fr, layering=lay)

    _covers_only(monkeypatch)  # (the open triangles' edges would be read from their fragments)
    monkeypatch.setattr(vecillus, "compute_fragments", spy)
    got = vecillus.render((v, f), view="top")
    monkeypatch.setattr(vecillus, "compute_fragments", unburied)
    want = vecillus.render((v, f), view="top")
    assert seen[0] >= least  # (the shortcut is taken)
    assert sorted(got.lines) == sorted(want.lines)
    for kind in want.lines:
        assert [g.wkb for g in got.lines[kind]] == [g.wkb for g in want.lines[kind]], kind


@pytest.mark.parametrize("first,chunk,layers,seed", [(2, 4, 23, 0), (8, 8, 64, 1), (3, 16, 70, 3), (8, 64, 40, 2)])
def test_covers_in_front_of_each_layer_are_the_union_of_the_layers_in_front(first, chunk, layers, seed, monkeypatch):
    """front_to_back against brute force: for every layer, the union of its covers is the union
    of every triangle of the layers in front (whatever was left out of the unions as buried),
    a face found hidden lies inside that union, and a buried one lies inside it whole. The
    triangles sit near one spot (most are buried) with a few layers of two or three, chunks
    small enough that the scene spans several."""
    monkeypatch.setattr(L, "FIRST_CHUNK", first)
    monkeypatch.setattr(L, "CHUNK_LAYERS", chunk)
    rng = np.random.default_rng(seed)
    per = rng.choice([1, 1, 1, 2, 3], size=layers)
    layer = np.repeat(np.arange(layers), per)
    T = len(layer)
    a = 2 * np.pi * np.arange(3) / 3 + rng.uniform(-0.05, 0.05, (T, 1))
    r = 100 * (1 + rng.uniform(-0.1, 0.1, (T, 1)))
    tri = np.stack([400 + r * np.cos(a), 300 + r * np.sin(a)], axis=-1) + rng.uniform(-8, 8, (T, 1, 2))
    perm = rng.permutation(T)  # (triangles in no particular order)
    tri, layer = tri[perm], layer[perm]
    whole = shapely.polygons(tri)
    polys = whole.copy()
    covers, fronts, buried, starts, tops = L.front_to_back(whole, polys, layer, np.zeros(T, dtype=bool))
    line_covers, line_fronts = L.chunk_halving(covers, fronts, starts, tops)  # (what the lines may take)
    assert buried.sum() >= T // 4  # (the shortcut is taken)
    for ly in range(layers):
        want = shapely.union_all(whole[layer < ly])
        for cov, fr in ((covers, fronts), (line_covers, line_fronts)):
            ids = fr[ly][fr[ly] >= 0]
            got = shapely.union_all(cov[ids]) if len(ids) else shapely.Polygon()
            assert shapely.symmetric_difference(got, want).area <= 1e-9 * max(want.area, 1.0), ly
        mine = np.flatnonzero(layer == ly)
        for t in mine[shapely.is_empty(polys[mine])]:
            assert shapely.difference(whole[t], want).area <= 1e-9 * whole[t].area, (ly, t)
        for t in mine[buried[mine]]:
            assert shapely.is_empty(polys[t]), (ly, t)
    assert not buried[layer == 0].any()


def _wide_deep_scene(n=1500):
    """n open triangles at random over a square, each its own layer: deep and wide."""
    rng = np.random.default_rng(7)
    c = rng.uniform(0, 1, (n, 1, 2))
    a = rng.uniform(0, 2 * np.pi, (n, 1)) + 2 * np.pi * np.arange(3) / 3
    xy = c + 0.06 * rng.uniform(0.5, 1.5, (n, 1))[..., None] * np.stack([np.cos(a), np.sin(a)], -1)
    z = np.repeat((np.arange(n) * 0.001)[:, None], 3, 1)[..., None]
    return np.concatenate([xy, z], -1).reshape(-1, 3), np.arange(3 * n).reshape(n, 3)


def test_lines_behind_chunks_by_halving_are_the_lines_behind_their_union(monkeypatch):
    """The lines take the chunks in front away either as one union per chunk or, where those
    would hold too many edges (a wide, deep scene), merged by halving: the same lines."""
    n = 1500
    v, f = _wide_deep_scene(n)
    _covers_only(monkeypatch)  # (the open triangles' edges would be read from their fragments)
    used = []
    real = L.chunk_halving
    monkeypatch.setattr(L, "chunk_halving", lambda *a: used.append(1) or real(*a))
    monkeypatch.setattr(L, "LINE_EDGES_MIN", 10**12)
    want = vecillus.render((v, f), view="top")
    assert not used
    monkeypatch.setattr(L, "LINE_EDGES_MIN", 0)
    monkeypatch.setattr(L, "LINE_EDGES_PER_FACE", 0)
    got = vecillus.render((v, f), view="top")
    assert used and got.stats["hidden"] > n // 4  # (layered, and deep)
    compare.same_lines(got, want)


@pytest.mark.parametrize("make", [lambda: M.stacked_triangles(300, seed=4), lambda: _wide_deep_scene(600)],
                         ids=["stacked", "wide"])
def test_lines_read_from_fragments_are_the_lines_cut_against_the_covers(make, monkeypatch):
    """A face alone in its layer shows exactly where its fragments are, so its edges' visible
    pieces are read from the fragments' edges (lines._along_fragments); cut against the
    triangles and covers in front instead, they are the same lines. One may lack a stretch of
    a fraction of a pixel where the edges of three faces run within 1e-8 px of one another:
    the strip between them is thinner than the overlays' grid and leaves no fragment, so
    the faces' fills have no edge there either."""
    v, f = make()
    read = []
    real = LN._along_fragments
    monkeypatch.setattr(LN, "_along_fragments",
                        lambda g, o, p0, p1, segs, *a: read.append(len(segs)) or real(g, o, p0, p1, segs, *a))
    got = vecillus.render((v, f), view="top")
    assert read == [3 * len(f)]  # (every edge of every face: each is alone in its layer)
    _covers_only(monkeypatch)
    want = vecillus.render((v, f), view="top")
    compare.same_lines(got, want, gap_px=0.5)
