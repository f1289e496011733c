"""Occlusion culling (cull.py) and flat panels (panels.py) against answers computed directly.

The culling may only drop a triangle that is hidden at every point, and the panels may only
change how the exact stage gets its answer, not the answer. Each scene is built in page
coordinates (px, depth per corner) and checked against shapely's plain difference of a face
and the union of what lies in front of it, or, for culling, against a brute-force point test
over every other triangle.
"""

import numpy as np
import shapely

from vecillus.cull import depth_complexity, hidden_by_cells
from vecillus.clip import edge_halfplanes
from vecillus.visibility import DEPTH_EPS, depth_planes, visible_fragments

PAGE = (100.0, 100.0)
BACK = [(20.0, 20.0), (80.0, 20.0), (50.0, 75.0)]


def _fragments(tri, depth, page=PAGE):
    parts, idx, _, _ = visible_fragments(tri, depth, 1e-9, np.arange(len(tri)), page=page)
    out = {}
    for p, t in zip(parts, idx):
        out[int(t)] = shapely.union_all([out[int(t)], p]) if int(t) in out else p
    return out


def _culled(tri, depth):
    planes = depth_planes(tri, depth)
    drange = float(depth.max() - depth.min())
    eps = DEPTH_EPS * max(drange, float(np.abs(depth).max()))
    return hidden_by_cells(tri, planes, edge_halfplanes(tri), eps, PAGE[0], PAGE[1], drange)


def _fan(n, centre=(50.0, 45.0), radius=45.0):
    """n slivers from a centre, counter-clockwise, covering a disc of the radius."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    ring = np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], axis=1)
    ring[-1] = ring[0]  # the last sliver closes on the first one's corner, bit for bit
    c = np.broadcast_to(np.asarray(centre, float), (n, 2))
    return np.stack([c, ring[:-1], ring[1:]], axis=1)


def _scene(front, front_depth, back=BACK, back_depth=1.0):
    tri = np.concatenate([np.asarray([back], float), np.asarray(front, float)])
    depth = np.concatenate([np.full((1, 3), back_depth), np.asarray(front_depth, float)])
    return tri, depth


def _same(a, b, tol=1e-5):
    a = a if a is not None else shapely.Polygon()
    return shapely.symmetric_difference(a, b).area <= tol


def test_a_coplanar_fan_of_slivers_is_one_panel_and_culls_what_it_covers():
    fan = _fan(400)  # slivers far thinner than a pixel near the centre
    tri, depth = _scene(fan, np.zeros((len(fan), 3)))
    culled = _culled(tri, depth)
    assert culled[0], "the face behind a coplanar fan that covers it is proved hidden"
    assert not culled[1:].any()
    out = _fragments(tri, depth)
    assert 0 not in out
    assert _same(shapely.union_all(list(out.values())), shapely.union_all(shapely.polygons(fan)))


def test_a_face_hidden_only_by_slivers_of_no_common_panel_is_left_to_the_exact_stage():
    # every sliver in its own depth plane (each wholly in front of the face): no panel holds a
    # whole pixel, so the proof has nothing to stand on; the exact stage still hides the face
    fan = _fan(400)
    d = np.linspace(0.0, 0.5, len(fan))
    front_depth = np.stack([d, d + 0.01, d + 0.02], axis=1)
    tri, depth = _scene(fan, front_depth)
    assert not _culled(tri, depth)[0]
    out = _fragments(tri, depth)
    assert 0 not in out or out[0].area < 1e-6


def test_a_face_seen_through_a_sub_pixel_gap_keeps_exactly_that_strip():
    # two coplanar plates (two triangles each) with a slit 0.2 px wide between them
    g = 0.2
    left = [[(0, 0), (50 - g / 2, 0), (50 - g / 2, 100)], [(0, 0), (50 - g / 2, 100), (0, 100)]]
    right = [[(50 + g / 2, 0), (100, 0), (100, 100)], [(50 + g / 2, 0), (100, 100), (50 + g / 2, 100)]]
    front = left + right
    tri, depth = _scene(front, np.zeros((4, 3)))
    assert not _culled(tri, depth)[0]
    out = _fragments(tri, depth)
    want = shapely.Polygon(BACK).difference(shapely.union_all(shapely.polygons(np.asarray(front, float))))
    assert want.area > 0.5 * g * 50
    assert _same(out.get(0), want)


def test_a_panel_behind_another_face_is_cut_exactly_where_the_face_crosses_it_in_depth():
    # a tilted face passes through a flat panel of slivers: the panel's tiles stand in for its
    # triangles as occluders, and the half of the face behind the panel must go, exactly
    fan = _fan(300)
    tri = np.concatenate([np.asarray([BACK], float), fan])
    depth = np.concatenate([[[-1.0, 1.0, 0.0]], np.zeros((len(fan), 3))])
    out = _fragments(tri, depth)
    # the face's depth is 0 where x = 50 (it runs from -1 at x = 20 to +1 at x = 80, y-free)
    nearer = shapely.Polygon(BACK).intersection(shapely.box(0, 0, 50, 100))
    want = shapely.Polygon(BACK).difference(shapely.union_all(shapely.polygons(fan))).union(nearer)
    assert _same(out.get(0), want, tol=1e-4)


def _inside(tri, p):
    """Point p (2,) inside each closed triangle (T, 3, 2)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]

    def cross(u, v, w):
        return (v[:, 0] - u[:, 0]) * (w[1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (w[0] - u[:, 0])

    s1, s2, s3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    return ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))


def _assert_hidden_at_samples(tri, depth, culled, rng, n, edges=True):
    """Every culled triangle is hidden at n random points and its corners (and edge midpoints):
    some other triangle covers each point, nearer by more than the tie tolerance."""
    planes = depth_planes(tri, depth)
    eps = DEPTH_EPS * float(np.abs(depth).max())
    for t in np.nonzero(culled)[0]:
        w = rng.dirichlet([1, 1, 1], n)
        pts = [w @ tri[t], tri[t]] + ([0.5 * (tri[t] + np.roll(tri[t], -1, axis=0))] if edges else [])
        for p in np.concatenate(pts):
            z = planes[:, 0] * p[0] + planes[:, 1] * p[1] + planes[:, 2]
            front = _inside(tri, p) & (z < z[t] - eps)
            front[t] = False
            assert front.any(), f"culled triangle {t} shows at {p}"


def test_every_culled_triangle_of_a_jittered_stack_is_hidden_at_every_sample():
    rng = np.random.default_rng(7)
    tris, depths = [], []
    for k in range(60):  # 60 plates (two triangles each), jittered, nearer as k grows
        cx, cy = 50 + rng.uniform(-6, 6), 50 + rng.uniform(-6, 6)
        a = rng.uniform(-0.3, 0.3)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        box = np.array([(-30, -20), (30, -20), (30, 20), (-30, 20)]) @ R.T + (cx, cy)
        tris += [box[[0, 1, 2]], box[[0, 2, 3]]]
        d = 1.0 - k / 60 + rng.uniform(-0.002, 0.002, 3)  # slightly tilted, distinct planes
        depths += [d, d[[0, 2, 1]]]
    tri, depth = np.asarray(tris), np.asarray(depths)
    culled = _culled(tri, depth)
    assert culled.sum() > 20
    _assert_hidden_at_samples(tri, depth, culled, rng, 300)
    # and the whole answer is the direct one: each face less the union of the faces in front
    # (these plates lie in depth layers, so this is layers.py's answer)
    out = _fragments(tri, depth)
    order = np.argsort(depth.mean(axis=1))
    cover = shapely.Polygon()
    for t in order:  # nearest first; these plates never cross in depth
        mine = shapely.Polygon(tri[t]).difference(cover)
        assert _same(out.get(int(t)), mine, tol=1e-4), t
        cover = cover.union(shapely.Polygon(tri[t]))


def test_only_faces_wholly_behind_and_inside_one_panel_are_hidden_without_an_overlay(monkeypatch):
    # behind a flat fan panel: a face inside its disc (hidden whole, no pieces), a face that
    # reaches past the rim (its outer part shows) and one that pierces the panel in depth
    # (its nearer half shows); the shortcut may take only the first, and the answer is exact
    import vecillus.visibility as vis
    taken = []
    real = vis.hidden_under

    def spy(*args):
        out = real(*args)
        taken.append(out)
        return out

    monkeypatch.setattr(vis, "hidden_under", spy)
    fan = _fan(300)
    inside = [(40.0, 40.0), (60.0, 40.0), (50.0, 55.0)]
    rim = [(60.0, 40.0), (99.0, 45.0), (70.0, 60.0)]
    pierce = [(30.0, 30.0), (45.0, 30.0), (38.0, 60.0)]
    tri = np.concatenate([np.asarray([inside, rim, pierce], float), fan])
    depth = np.concatenate([[[1.0] * 3, [1.0] * 3, [-1.0, 1.0, -1.0 + 2 * 8 / 15]], np.zeros((len(fan), 3))])
    out = _fragments(tri, depth)
    assert taken and set(np.concatenate(taken).tolist()) == {0}
    disc = shapely.union_all(shapely.polygons(fan))
    assert 0 not in out
    assert _same(out.get(1), shapely.Polygon(rim).difference(disc))
    # the piercing face's depth runs from -1 at x = 30 to +1 at x = 45, whatever y: it is in
    # front of the panel for x < 37.5
    nearer = shapely.Polygon(pierce).intersection(shapely.box(0, 0, 37.5, 100))
    assert _same(out.get(2), nearer, tol=1e-4)


def _strip_panel(x0, x1, n=40):
    """A rectangle x0..x1 by 0..100 cut into 2n slivers (a flat panel of a CAD export)."""
    y = np.linspace(0.0, 100.0, n + 1)
    a = np.stack([np.full(n, x0), y[:-1]], axis=1)
    b = np.stack([np.full(n, x1), y[:-1]], axis=1)
    c = np.stack([np.full(n, x1), y[1:]], axis=1)
    d = np.stack([np.full(n, x0), y[1:]], axis=1)
    return np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])


def test_a_face_behind_the_seam_of_two_panels_is_hidden_by_their_union_and_a_gap_shows(monkeypatch):
    # two flat panels at different depths meet at x = 50; behind them one face straddles the
    # seam (hidden by the two together, by neither alone) and one straddles a 0.3 px gap
    # between the second panel and a third (the strip in the gap shows)
    import vecillus.visibility as vis
    taken = []
    real = vis.hidden_under
    monkeypatch.setattr(vis, "hidden_under", lambda *a: taken.append(real(*a)) or taken[-1])
    left, mid, right = _strip_panel(0.0, 50.0), _strip_panel(50.0, 70.0), _strip_panel(70.3, 100.0)
    seam = [(40.0, 20.0), (60.0, 20.0), (50.0, 40.0)]
    gap = [(65.0, 60.0), (80.0, 60.0), (72.0, 80.0)]
    tri = np.concatenate([np.asarray([seam, gap], float), left, mid, right])
    depth = np.concatenate([np.ones((2, 3)), np.zeros((len(left), 3)), np.full((len(mid), 3), 0.2),
                            np.full((len(right), 3), 0.1)])
    out = _fragments(tri, depth)
    assert taken and set(np.concatenate(taken).tolist()) == {0}
    assert 0 not in out
    want = shapely.Polygon(gap).intersection(shapely.box(70.0, 0.0, 70.3, 100.0))
    assert want.area > 0.5
    assert _same(out.get(1), want)


def _spiral(n, step_deg, radius=40.0, centre=(50.0, 50.0)):
    """A ramp around a post seen from above: n triangles of step_deg each around the centre,
    each sharing its radial edge with the next (bit for bit), climbing towards the viewer
    (depth falls by 0.1 a step), so the turn above lies in front of the one below."""
    a = np.radians(step_deg) * np.arange(n + 1)
    ring = np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], axis=1)
    c = np.broadcast_to(np.asarray(centre, float), (n, 2))
    tri = np.stack([c, ring[:-1], ring[1:]], axis=1)
    d = 1.0 - 0.1 * np.arange(n + 1)
    depth = np.stack([d[:-1] - 0.05, d[:-1], d[1:]], axis=1)
    return tri, depth


def test_a_surface_folding_over_itself_does_not_hide_its_own_triangles():
    # 8 steps of 50 degrees: the last covers the first's 0-40 degrees, in front of it; a small
    # face over that overlap makes the first triangle's occluders clash (the general way).
    # The first triangle's own surface covers it, of course: that proves nothing, and the
    # 40-50 degree strip must stay visible
    tri, depth = _spiral(8, 50.0)
    q = np.asarray([[(75.0, 55.0), (85.0, 55.0), (80.0, 62.0)]])
    tri = np.concatenate([tri, q])
    depth = np.concatenate([depth, np.full((1, 3), -5.0)])
    out = _fragments(tri, depth)
    polys = shapely.polygons(tri)
    want = polys[0].difference(shapely.union_all([polys[7], polys[8]]))
    assert want.area > 10
    assert _same(out.get(0), want)


def test_a_face_behind_overlapping_occluders_is_hidden_by_its_cells_and_one_past_them_shows(monkeypatch):
    # a fan whose slivers are all tilted differently (no panel), and a face in front of it that
    # overlaps it: the occluders of the two faces behind overlap one another, so adding up
    # their pieces would count twice. The one inside the fan's rim is hidden (the convex cells
    # of remainder.py prove it); the one reaching past the rim keeps exactly what shows
    import vecillus.visibility as vis
    taken = []
    real = vis.remainder

    def spy(tri, owners, *a):
        got = real(tri, owners, *a)
        taken.append(owners[got[0]])
        return got

    monkeypatch.setattr(vis, "remainder", spy)
    fan = _fan(12)
    k = np.arange(len(fan))
    fan_depth = np.stack([np.full(len(fan), -0.3), -0.3 + 0.05 * np.sin(k), -0.3 + 0.05 * np.sin(k + 1)], axis=1)
    inside = [(40.0, 40.0), (60.0, 40.0), (50.0, 55.0)]
    rim = [(60.0, 40.0), (99.0, 45.0), (70.0, 60.0)]
    extra = [(45.0, 42.0), (75.0, 42.0), (60.0, 50.0)]  # in front of both, overlapping the fan
    tri = np.concatenate([np.asarray([inside, rim, extra], float), fan])
    depth = np.concatenate([[[1.0] * 3, [1.0] * 3, [-1.0] * 3], fan_depth])
    out = _fragments(tri, depth)
    hidden = set(np.concatenate(taken).tolist()) if taken else set()
    assert 0 in hidden and 1 not in hidden
    assert 0 not in out
    front = shapely.union_all(shapely.polygons(np.concatenate([fan, [extra]])))
    assert _same(out.get(1), shapely.Polygon(rim).difference(front))


def test_occluders_whose_areas_add_up_past_a_face_but_leave_a_hole_do_not_hide_it():
    # two overlapping faces in front cover 75 % of the square each (their areas add up to
    # 150 %), yet leave one corner of it uncovered: adding up areas must not hide it
    square = [[(0, 0), (40, 0), (40, 40)], [(0, 0), (40, 40), (0, 40)]]
    q1 = [(-1, -1), (41, -1), (41, 30)]
    q1b = [(-1, -1), (41, 30), (-1, 30)]
    q2 = [(-1, 10), (30, 10), (30, 41)]
    q2b = [(-1, 10), (30, 41), (-1, 41)]
    tri = np.asarray(square + [q1, q1b, q2, q2b], float)
    depth = np.concatenate([np.ones((2, 3)), np.full((2, 3), -1.0), np.full((2, 3), -0.5)])
    out = _fragments(tri, depth)
    polys = shapely.polygons(tri)
    front = shapely.union_all(polys[2:])
    hole = shapely.union_all([out.get(0, shapely.Polygon()), out.get(1, shapely.Polygon())])
    want = shapely.union_all(polys[:2]).difference(front)
    assert want.area > 50
    assert _same(hole, want)


def _sheet(n, depth_at, hole=None, box=(10.0, 10.0, 90.0, 90.0)):
    """A fine grid of 2 n² triangles over `box`, depth `depth_at(x, y)` at each corner (bumpy:
    every triangle in its own plane), less the two triangles of grid square `hole` (i, j)."""
    x0, y0, x1, y1 = box
    xs, ys = np.linspace(x0, x1, n + 1), np.linspace(y0, y1, n + 1)
    tris, deps = [], []
    for i in range(n):
        for j in range(n):
            if hole is not None and (i, j) == hole:
                continue
            a, b = (xs[i], ys[j]), (xs[i + 1], ys[j])
            c, d = (xs[i + 1], ys[j + 1]), (xs[i], ys[j + 1])
            for t in ((a, b, c), (a, c, d)):
                tris.append(t)
                deps.append([depth_at(*p) for p in t])
    return np.asarray(tris, float), np.asarray(deps, float)


def _bumps(x, y):
    return 0.3 + 0.02 * np.sin(0.7 * x) * np.cos(0.9 * y)


def _culled_by_sheets(tri, depth):
    planes = depth_planes(tri, depth)
    drange = float(depth.max() - depth.min())
    eps = DEPTH_EPS * max(drange, float(np.abs(depth).max()))
    every = np.ones(len(tri), dtype=bool)
    return hidden_by_cells(tri, planes, edge_halfplanes(tri), eps, PAGE[0], PAGE[1], drange,
                           sheets=(every, every))


def test_a_fine_bumpy_sheet_culls_what_it_covers_and_a_hole_in_it_does_not():
    # triangles of about 2 px, each in its own plane: no panel covers a whole pixel, but the
    # sheet they form does, wherever no edge of its outline (or of a hole) meets the pixel
    front, fd = _sheet(40, _bumps)
    tri, depth = _scene(front, fd)
    assert not _culled(tri, depth)[0], "no panel of this mesh holds a pixel"
    assert _culled_by_sheets(tri, depth)[0]
    front, fd = _sheet(40, _bumps, hole=(20, 12), box=(10.37, 10.61, 89.53, 90.17))
    tri, depth = _scene(front, fd)
    assert not _culled_by_sheets(tri, depth)[0]
    out = _fragments(tri, depth)
    want = shapely.Polygon(BACK).difference(shapely.union_all(shapely.polygons(front)))
    assert want.area > 1.0
    assert _same(out.get(0), want, tol=1e-6)


def test_every_triangle_sheets_cull_in_an_open_scan_is_hidden_at_every_sample():
    # bumpy sheets off the pixel grid: a far one seen past the near one's edge and through
    # its holes, a steep one that crosses the near one in depth, and one that folds over
    # itself (its triangles overlap one another on the page)
    rng = np.random.default_rng(11)
    near, nd = _sheet(30, _bumps, hole=(7, 9), box=(5.29, 5.71, 70.13, 80.47))
    far, fdp = _sheet(36, lambda x, y: 0.8 + 0.03 * np.sin(x) * np.sin(y), hole=(30, 3),
                      box=(10.37, 10.61, 89.53, 90.17))
    steep, sd = _sheet(20, lambda x, y: 0.2 + 0.25 * (x - 30.0) / 40.0 + 0.004 * np.sin(3 * y),
                       box=(30.41, 20.33, 70.77, 60.29))
    fold, fod = _sheet(12, lambda x, y: 0.5 + 0.01 * x, box=(40.13, 40.27, 60.13, 60.27))
    fold[:, :, 0] = 40.13 + np.abs(fold[:, :, 0] - 50.13) * 2.0  # folded over x = 50.13
    tri = np.concatenate([near, far, steep, fold])
    depth = np.concatenate([nd, fdp, sd, fod])
    culled = _culled_by_sheets(tri, depth)
    assert culled.sum() > 500
    _assert_hidden_at_samples(tri, depth, culled, rng, 12)


def test_a_sheet_wrinkled_into_a_narrow_z_fold_still_culls_what_lies_behind_it():
    # one column of squares runs backwards on the page, 0.3 px wide: the surface goes forward
    # to x = 50.7, back to 50.4, forward again. Both fold lines cross the pixels of column
    # 50, so no piece of surface that does not fold covers those pixels whole; the winding
    # number is 1 there (forward, back, forward), so the sheet does, the face behind is culled,
    # and the exact stage agrees it is hidden
    front, fd = _sheet(40, _bumps, box=(10.7, 10.0, 90.7, 90.0))  # columns 2 px apart, one at 50.7
    x = front[:, :, 0]
    front[:, :, 0] = np.where(x <= 50.7, x, x - 2.3)
    d1, d2 = front[:, 1] - front[:, 0], front[:, 2] - front[:, 0]
    assert (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0).sum() == 2 * 40, "one column runs backwards"
    tri, depth = _scene(front, fd)
    culled = _culled_by_sheets(tri, depth)
    assert culled[0]
    assert not _fragments(tri, depth).get(0)
    _assert_hidden_at_samples(tri, depth, culled, np.random.default_rng(5), 12)


def test_a_sheet_folded_back_over_itself_proves_nothing_where_it_ends():
    # folded over once and ending inside the page: beyond the fold's reach the face behind
    # shows, and nothing culled shows anywhere
    front, fd = _sheet(30, _bumps, box=(10.0, 10.0, 70.0, 90.0))
    x = front[:, :, 0]
    front[:, :, 0] = np.where(x < 50.0, x, 50.0 - (x - 50.0))  # back over [30, 50], to x = 30
    tri, depth = _scene(front, fd)
    culled = _culled_by_sheets(tri, depth)
    assert not culled[0]
    _assert_hidden_at_samples(tri, depth, culled, np.random.default_rng(6), 12)
    want = shapely.Polygon(BACK).difference(shapely.union_all(shapely.polygons(front)))
    assert want.area > 100.0
    assert _same(_fragments(tri, depth).get(0), want, tol=1e-6)


def test_a_face_seen_through_a_sub_pixel_slit_between_two_sheets_is_not_culled():
    # two bumpy sheets 0.2 px apart (their facing edges are outline): every pixel along the
    # slit has its centre in one of them, but an edge of an outline meets it, so it proves
    # nothing, and the strip of the face behind shows exactly
    left, ld = _sheet(25, _bumps, box=(10.37, 10.61, 50.21, 90.17))
    right, rd = _sheet(25, _bumps, box=(50.41, 10.61, 89.53, 90.17))
    front = np.concatenate([left, right])
    tri, depth = _scene(front, np.concatenate([ld, rd]))
    assert not _culled_by_sheets(tri, depth)[0]
    out = _fragments(tri, depth)
    want = shapely.Polygon(BACK).difference(shapely.union_all(shapely.polygons(front)))
    assert want.area > 0.5 * 0.2 * 50
    assert _same(out.get(0), want)


def test_faces_just_behind_a_rippled_sheet_are_culled_only_where_it_hides_them_whole():
    # a sheet whose depth ripples by a tenth over a few pixels, and small faces lying just
    # behind it at their corners (they may come in front of it between them): every face the
    # sheets cull is hidden at every sample
    ripple = lambda x, y: 0.5 + 0.05 * np.sin(2.9 * x + 1.7 * y)  # noqa: E731
    sheet, sd = _sheet(40, ripple, box=(10.37, 10.61, 89.53, 90.17))
    rng = np.random.default_rng(5)
    small = rng.uniform(20, 80, size=(300, 1, 2)) + rng.normal(scale=0.8, size=(300, 3, 2))
    tri = np.concatenate([sheet, small])
    depth = np.concatenate([sd, ripple(small[..., 0], small[..., 1]) + 0.02])
    culled = _culled_by_sheets(tri, depth)
    assert culled[len(sheet):].sum() >= 5
    _assert_hidden_at_samples(tri, depth, culled, rng, 200, edges=False)


def test_faces_culled_behind_a_sheet_still_give_their_pairs_to_the_lines():
    # two small faces that cross each other behind a fine sheet of 10k triangles (with another
    # sheet behind them all, so that culling pays): both are culled, but their pair still reaches hidden-line removal, which draws the line
    # where they cross as a hidden line
    front, fd = _sheet(72, _bumps, box=(10.37, 10.61, 89.53, 90.17))
    back, bd = _sheet(72, lambda x, y: 0.8 + 0.01 * np.sin(x), box=(12.29, 12.43, 87.71, 88.59))
    a = [(40.0, 40.0), (60.0, 42.0), (50.0, 60.0)]
    b = [(40.0, 55.0), (60.0, 50.0), (48.0, 38.0)]
    tri = np.concatenate([np.asarray([a, b], float), front, back])
    depth = np.concatenate([[[0.7, 0.75, 0.7], [0.75, 0.7, 0.72]], fd, bd])
    parts, idx, _, (pi, pj) = visible_fragments(tri, depth, 1e-9, np.arange(len(tri)), page=PAGE)
    assert not np.isin([0, 1], idx).any(), "both faces are hidden"
    pair = {(int(x), int(y)) for x, y in zip(pi, pj)}
    assert (0, 1) in pair or (1, 0) in pair


def test_depth_complexity_counts_the_cells_a_direct_point_test_finds_covered():
    """The deep-scene test's mean depth: the triangles' total area over the area of the coarse
    cells that they cover (a cell whose centre lies in a triangle, or that holds a corner),
    those cells found here by shapely's point test at every cell centre."""
    rng = np.random.default_rng(5)
    for W, H, spread in [(800.0, 600.0, 200.0), (640.0, 640.0, 30.0), (300.0, 900.0, 5.0)]:
        T = 300
        tri = rng.uniform(-0.1, 1.1, (T, 1, 2)) * [W, H] + rng.normal(0.0, spread, (T, 3, 2))
        area = np.abs(np.cross(np.c_[tri[:, 1] - tri[:, 0], np.zeros(T)],
                               np.c_[tri[:, 2] - tri[:, 0], np.zeros(T)])[:, 2]) / 2
        step = max(W, H) / 50.0
        nx, ny = int(np.ceil(W / step)), int(np.ceil(H / step))
        cx, cy = np.meshgrid((np.arange(nx) + 0.5) * step, (np.arange(ny) + 0.5) * step)
        cover = shapely.union_all(shapely.polygons(tri))
        seen = shapely.intersects_xy(cover, cx.ravel(), cy.ravel())
        corner = (np.clip(np.floor(tri[..., 1] / step), 0, ny - 1) * nx
                  + np.clip(np.floor(tri[..., 0] / step), 0, nx - 1)).astype(int)
        seen[corner.ravel()] = True
        want = area.sum() / (seen.sum() * step * step)
        assert abs(depth_complexity(tri, W, H, area) - want) <= 1e-12 * want


def test_depth_complexity_bound_decides_as_the_count_does():
    """With `enough`, the bounding-box bound may answer at once, but only where the count
    itself reaches `enough` (it is a lower bound of it): the deep-scene test decides alike."""
    rng = np.random.default_rng(6)
    W, H = 800.0, 600.0
    early = 0
    for spread, centre_spread, T in [(150.0, 5.0, 250), (40.0, 300.0, 300), (300.0, 1.0, 20), (5.0, 2.0, 400)]:
        c = rng.normal([W / 2, H / 2], centre_spread, (T, 1, 2))
        tri = c + rng.normal(0.0, spread, (T, 3, 2))
        area = np.abs(np.cross(np.c_[tri[:, 1] - tri[:, 0], np.zeros(T)],
                               np.c_[tri[:, 2] - tri[:, 0], np.zeros(T)])[:, 2]) / 2
        full = depth_complexity(tri, W, H, area)
        for enough in (0.5, 2.0, 10.0, 100.0):
            got = depth_complexity(tri, W, H, area, enough=enough)
            assert (got >= enough) == (full >= enough) and got <= full * (1 + 1e-12)
            early += got < full
    assert early >= 4  # (the bound did answer)
