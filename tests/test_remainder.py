"""Triangles proved hidden whole by taking their convex pieces away in cells (remainder.py),
against shapely's exact union and difference."""

import numpy as np
import shapely

from vecillus.remainder import cell_union, remainder, shapely_rings, split
from vecillus.tolerances import GRID

EPS = 1e-9  # px^2: the smallest area shown, as the render gives it for a small page


def _cells(poly, lines):
    """`poly` cut by every line of `lines` ((a, b, c): a x + b y = c), as shapely polygons."""
    cells = [poly]
    for a, b, c in lines:
        big = 1e4
        if abs(b) > abs(a):
            half = shapely.Polygon([(-big, (c + big * a) / b), (big, (c - big * a) / b), (big, big * np.sign(b) * 3),
                                    (-big, big * np.sign(b) * 3)])
        else:
            half = shapely.Polygon([((c + big * b) / a, -big), ((c - big * b) / a, big), (big * np.sign(a) * 3, big),
                                    (big * np.sign(a) * 3, -big)])
        nxt = []
        for cell in cells:
            for part in (shapely.intersection(cell, half), shapely.difference(cell, half)):
                nxt += [g for g in shapely.get_parts(part) if g.geom_type == "Polygon" and g.area > 0]
        cells = nxt
    return cells


def _triangle(rng):
    while True:
        t = rng.uniform(0, 100, size=(3, 2))
        u, v = t[1] - t[0], t[2] - t[0]
        if abs(u[0] * v[1] - u[1] * v[0]) > 400:
            return t


def _case(rng, lines=4):
    t = _triangle(rng)
    poly = shapely.Polygon(t)
    ls = []
    for _ in range(lines):
        p = rng.uniform(0, 100, size=2)
        d = rng.normal(size=2)
        a, b = -d[1], d[0]
        ls.append((a, b, a * p[0] + b * p[1]))
    return t, poly, _cells(poly, ls)


def _take_away(cases):
    tri = np.array([t for t, _ in cases])
    pieces, owner = [], []
    for o, (_, ps) in enumerate(cases):
        pieces += ps
        owner += [o] * len(ps)
    return remainder(tri, np.arange(len(tri)), shapely_rings(np.array(pieces, dtype=object)), np.array(owner), EPS)


def _run(cases):
    return _take_away(cases)[0]


def test_pieces_that_tile_the_triangle_hide_it_and_a_missing_one_shows():
    rng = np.random.default_rng(5)
    whole, short = [], []
    gap = []
    for _ in range(60):
        t, poly, cells = _case(rng, lines=int(rng.integers(1, 7)))
        rng.shuffle(cells)
        whole.append((t, cells))
        if len(cells) > 1:
            short.append((t, cells[1:]))  # one cell left out
            gap.append(shapely.area(cells[0]))
    assert _run(whole).all()
    assert not _run(short).any()
    assert min(gap) > EPS


def test_many_small_pieces_past_the_look_ahead_window():
    # a 9 x 9 grid of squares over the triangle (up to 81 pieces, most of them missing it):
    # the cells meet only a few of them each
    t = np.array([[5.0, 5.0], [95.0, 12.0], [40.0, 90.0]])
    poly = shapely.Polygon(t)
    grid = [shapely.intersection(poly, shapely.box(x, y, x + 11.2, y + 11.2)) for x in np.arange(0, 100, 11.2)
            for y in np.arange(0, 100, 11.2)]
    grid = [g for g in grid if g.geom_type == "Polygon" and g.area > 0]
    assert len(grid) > 40
    order = np.random.default_rng(1).permutation(len(grid))
    cover = [grid[k] for k in order]
    assert _run([(t, cover)]).all()
    # and a hair-thin slit left open between two columns of squares
    slit = [shapely.difference(g, shapely.box(49.0, -1, 49.0 + 1e-5, 101)) for g in cover]
    slit = [p for g in slit for p in shapely.get_parts(g) if p.area > 0]
    assert shapely.area(shapely.difference(poly, shapely.union_all(slit))) > EPS
    assert not _run([(t, slit)]).any()


def test_overlapping_random_pieces_agree_with_shapely_where_they_prove_anything():
    # pieces: the triangle's cells, each grown a little (they overlap) or shrunk (they leave
    # slivers); hidden only where shapely's difference leaves no more than EPS
    rng = np.random.default_rng(11)
    cases, truth = [], []
    for k in range(150):
        t, poly, cells = _case(rng, lines=int(rng.integers(1, 6)))
        grow = rng.choice([1e-3, 0.0, -1e-3, -1e-7]) if k % 3 else 0.0
        ps = []
        for c in cells:
            g = shapely.intersection(_scale(c, 1 + grow), poly)
            ps += [p for p in shapely.get_parts(g) if p.geom_type == "Polygon" and p.area > 0]
        cases.append((t, ps))
        truth.append(shapely.area(shapely.difference(poly, shapely.union_all(ps))))
    got = _run(cases)
    truth = np.array(truth)
    assert (truth[got] <= EPS).all()
    assert got[truth == 0].mean() > 0.9  # (and it proves most of those it should)
    assert (truth > EPS).sum() > 20


def _scale(poly, f):
    c = np.asarray(poly.centroid.coords[0])
    xy = np.asarray(poly.exterior.coords)
    return shapely.Polygon(c + f * (xy - c))


def test_a_piece_that_is_not_convex_or_has_a_hole_never_proves_too_much():
    t = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    # an L covering all of the triangle but its corner in the notch, and that corner
    ell = shapely.Polygon([(-1, -1), (11, -1), (11, 3), (3, 3), (3, 11), (-1, 11)])
    notch = shapely.Polygon([(3, 3), (7, 3), (3, 7)])
    assert shapely.difference(shapely.Polygon(t), shapely.union_all([ell, notch])).area == 0
    assert not _run([(t, [ell])]).any()
    square_with_hole = shapely.Polygon([(-1, -1), (12, -1), (12, 12), (-1, 12)], [[(1, 1), (1, 2), (2, 2), (2, 1)]])
    assert not _run([(t, [square_with_hole])]).any()


def test_split_keeps_both_sides_and_the_corners_on_the_line():
    V = np.array([[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]], [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 0.0]]])
    n = np.array([4, 3])
    f = V[..., 0] - 2.0  # the line x = 2: the second square has an edge on it
    inside, ni, outside, no = split(V, n, f)
    area = lambda W, m: [shapely.Polygon(W[r, :m[r]]).area if m[r] >= 3 else 0.0 for r in range(len(m))]
    assert area(inside, ni) == [8.0, 0.0]
    assert area(outside, no) == [8.0, 2.0]


def test_the_cells_left_are_what_shows():
    # pieces taken from random triangles: some leave one convex cell (a triangle cut along
    # one line, or corners bitten off), some several; each triangle's cells are disjoint and
    # make up shapely's difference, and cell_union joins those of a triangle into it
    rng = np.random.default_rng(23)
    cases, want = [], []
    for k in range(200):
        t = _triangle(rng)
        poly = shapely.Polygon(t)
        ps = []
        for _ in range(int(rng.integers(1, 5))):
            q = shapely.Polygon(rng.uniform(-20, 120, size=(3, 2)))
            g = shapely.intersection(q if q.is_valid else q.buffer(0), poly)
            ps += [p for p in shapely.get_parts(g) if p.geom_type == "Polygon" and p.area > 1e-6]
        if not ps:
            continue
        cases.append((t, ps))
        want.append(shapely.difference(poly, shapely.union_all(ps)))
    hidden, shown, V, n = _take_away(cases)
    cells = np.array([shapely.Polygon(W[:m]) for W, m in zip(V, n)], dtype=object)
    count = np.bincount(shown, minlength=len(cases))
    assert (count == 1).sum() > 40 and (count > 1).sum() > 10
    for o in np.flatnonzero(count):
        mine = cells[shown == o]
        tol = 1e-9 * max(want[o].area, 1.0)
        assert abs(shapely.area(mine).sum() - want[o].area) <= tol  # (disjoint: the areas add up)
        assert shapely.symmetric_difference(shapely.union_all(mine), want[o]).area <= tol
    # the triangles split in two or more parts are shown in cells too, not only in one
    split_up = [o for o in range(len(cases)) if sum(p.area > EPS for p in shapely.get_parts(want[o])) > 1]
    assert len(split_up) > 10 and all(count[o] > 1 for o in split_up if count[o])
    assert sum(count[o] > 0 for o in split_up) > 5
    assert all(want[o].area <= EPS for o in np.flatnonzero(hidden))
    several = count[shown] > 1
    done, joined = cell_union(V[several], n[several], shown[several])
    assert len(done) == (count > 1).sum()
    for o, g in zip(done, joined):
        assert shapely.is_valid(g)
        assert shapely.symmetric_difference(g, want[o]).area <= 1e-6 * max(want[o].area, 1.0)
        # the cells' shared edges dissolved, not left as slits (which add length): the outline
        # is no longer than that of shapely's snap-rounded union of the same cells (which can
        # keep a slit where a cell's corner lies on its neighbour's edge)
        outline = shapely.length(shapely.union_all(cells[shown == o], grid_size=GRID))
        assert shapely.length(g) <= outline * (1 + 1e-9)


def test_a_triangle_with_a_piece_not_convex_is_not_given_as_one_cell():
    # the piece's notch lies off the triangle, but one of the notch's edges, taken as a
    # half-plane, misses the triangle whole: as the intersection of its half-planes the piece
    # takes nothing away, and the triangle left whole would be one cell, and wrong
    t = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    notched = shapely.Polygon([(-1, -1), (20, -1), (20, 2), (15, 1), (14, 2), (-1, 2)])
    want = shapely.difference(shapely.Polygon(t), notched)
    assert abs(want.area - 32.0) < 1e-9
    hidden, alone, _, _ = _take_away([(t, [notched])])
    assert not hidden.any() and len(alone) == 0
    # and with two convex pieces in its place, one cell is left, exactly
    a, b = shapely.box(-1, -1, 14.5, 2), shapely.Polygon([(14.5, -1), (20, -1), (20, 2), (15, 1)])
    hidden, alone, V, n = _take_away([(t, [a, b])])
    assert list(alone) == [0]
    assert abs(shapely.Polygon(V[0, :n[0]]).area - 32.0) < 1e-9


def test_padded_pieces_with_repeated_corners_and_a_bow_tie():
    # the clips repeat a corner where a line passes through it (to rounding): a piece with a
    # corner repeated exactly and one within 1e-12 px takes away what the clean piece does;
    # a piece folded into a bow-tie is not convex, and its triangle is not given as a cell
    from vecillus.remainder import join_rings, padded_rings

    t = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    clean = np.array([[[-1.0, -1.0], [12.0, -1.0], [12.0, 2.0], [-1.0, 2.0], [0, 0], [0, 0], [0, 0]]])
    dup = np.array([[[-1.0, -1.0], [12.0, -1.0], [12.0, -1.0], [12.0, 2.0], [12.0, 2.0 + 1e-12], [-1.0, 2.0],
                     [0, 0]]])
    bow = np.array([[[-1.0, -1.0], [12.0, 2.0], [12.0, -1.0], [-1.0, 2.0], [0, 0], [0, 0], [0, 0]]])
    tri = np.stack([t, t, t])
    rings = join_rings(padded_rings(clean, np.array([4]), np.array([39.0])),
                       padded_rings(dup, np.array([6]), np.array([39.0])),
                       padded_rings(bow, np.array([4]), np.array([0.0])))
    hidden, alone, V, n = remainder(tri, np.arange(3), rings, np.array([0, 1, 2]), EPS)
    assert list(alone) == [0, 1] and not hidden.any()
    want = shapely.difference(shapely.Polygon(t), shapely.box(-1, -1, 12, 2))
    for W, m in zip(V, n):
        assert shapely.symmetric_difference(shapely.Polygon(W[:m]), want).area < 1e-9


def test_blocks_of_triangles_give_the_same_answer(monkeypatch):
    # the triangles taken a few pieces at a time (the memory bound at a million faces) get
    # the same answers as all at once
    import vecillus.remainder as R

    rng = np.random.default_rng(31)
    cases = [(t, cells[1:] if k % 3 == 0 else cells) for k, (t, _, cells) in
             enumerate(_case(rng, lines=int(rng.integers(1, 5))) for _ in range(40))]
    whole = _take_away(cases)
    monkeypatch.setattr(R, "PIECES_AT_ONCE", 7)
    blocks = _take_away(cases)
    assert (whole[0] == blocks[0]).all() and whole[0].sum() > 10
    one, other = np.argsort(whole[1]), np.argsort(blocks[1])  # (the cells come in another order)
    assert list(whole[1][one]) == list(blocks[1][other]) and len(one) > 5
    for a, b, m in zip(whole[2][one], blocks[2][other], whole[3][one]):
        assert np.array_equal(a[:m], b[:m])
