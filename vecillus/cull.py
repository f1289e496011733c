"""Conservative occlusion culling: render triangles proved hidden before the exact stage.

A z-pyramid after Greene, Kass & Miller's hierarchical z-buffer (SIGGRAPH 1993), built so
that its proof is sound rather than sampled. Level 0 cuts the page into square cells (1 px on
an ordinary page); each level above has cells twice the size.

Covering. A *panel* is a set of render triangles whose depth planes agree to PLANE_TOL (a
planar CAD face cut into slivers and fans is one panel; on a smooth mesh each triangle is its
own). A cell counts as covered by a panel only where the panel covers all of it:
    the cell's centre lies inside one of the panel's triangles, and no boundary edge of the
    panel (an edge without a panel triangle on its other side) meets the closed cell.
A cell is connected, so an interior point and no boundary inside mean it lies wholly in the
panel's union. Over the cell the panel's depth is at most its reference plane's largest value
at the cell's corners plus the panel's slack (how far its triangles' planes stray from the
reference over the page). A cell's *far depth* is the least such bound over the panels that
cover it, or over those that cover a cell above it; a cell whose four children all have a far
depth has the largest of theirs.

Sheets. On a fine smooth mesh every triangle is its own panel and smaller than a cell, so no
panel covers anything; there (an open scan, whose far side lies behind its near side) cells of
level 0 are covered by *sheets* as well: small triangles joined across the edges they share as
faces of one consistently oriented surface (a piece of surface, which may fold over on the
page). A sheet covers a cell where its winding number (the members over a point, each counted
by its orientation on the page) is not zero at the cell's centre and no boundary edge of the
sheet meets the cell, and over it the sheet lies no deeper than the greatest depth over the
cell of any member that meets it (_sheet_far says why). Only the triangles with an occluder
wholly in front are tested then, and only those occluders form sheets.

Testing. A triangle is hidden whole if every cell its closed footprint meets has, at some
level, a far depth that its own least depth over that cell (its plane's least value there, or
its nearest corner's depth where that is deeper) exceeds by more than 2 eps. It is tested from
the level where it spans a few cells, and only cells that fail are split.

Why this is exact, not an approximation: every point of such a triangle has a panel triangle
in front of it by more than 2 eps, so the exact stage would find it hidden too (it hides at a
margin of eps). Culled triangles can also be dropped as occluders: whatever a culled triangle c
hides at a point, the panel triangle in front of c there hides too (by 2 eps - eps >= eps, the
most any tie rule asks); if that one is culled as well, the one in front of it does, and so on
toward the viewer, each step nearer by 2 eps, until a kept triangle. A face hidden only by
slivers that belong to no common panel, or seen through a gap narrower than a cell, meets cells
the proof cannot use, and is left to the exact stage.

Cost: every triangle starts at its own level, and splitting follows the panels' boundaries
and the outlines of what is partly hidden, so the work grows with the triangles and the drawn
outlines, not with the area the triangles cover (a stack of 1,000 page-sized plates costs no
more than its outlines).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from vecillus.geom import distinct, is_in, rows_max, rows_min
from vecillus.tolerances import CELL_DELTA, HUGE, PLANE_TOL, SHEET_SINE

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Ints

MAX_CELLS = 2_000_000  # cells of level 0: one px each, coarser on very large pages
SHEET_LEVEL = 2  # triangles in sheets start at most here (span at most 8 cells of level 0)
START_SPAN = 2.0  # a triangle or edge starts at the finest level where it spans <= 2 cells


class _Grid:
    """Cell geometry of every level: cell side, columns and rows."""

    def __init__(self, width: float, height: float) -> None:
        """The levels of a page `width` x `height` (px): level 0 has cells of side
        `s` >= 1 px, at most MAX_CELLS of them; each level above halves the columns and rows,
        up to a top level of at most 2 x 2 cells."""
        self.s = max(1.0, float(np.sqrt(width * height / MAX_CELLS)))
        nx, ny = int(np.ceil(width / self.s)), int(np.ceil(height / self.s))
        self.nx, self.ny, self.side = [nx], [ny], [self.s]
        while self.nx[-1] > 2 or self.ny[-1] > 2:
            self.nx.append((self.nx[-1] + 1) // 2)
            self.ny.append((self.ny[-1] + 1) // 2)
            self.side.append(self.side[-1] * 2)
        self.top = len(self.nx) - 1

    def size(self, l: int) -> int:
        """The number of cells of level l."""
        return self.nx[l] * self.ny[l]

    def box(self, l: int, cell: Ints) -> tuple[Floats, Floats, Floats, Floats]:
        """Corners (x0, y0, x1, y1) of cells, page units."""
        S = self.side[l]
        x0 = (cell % self.nx[l]).astype(float) * S
        y0 = (cell // self.nx[l]).astype(float) * S
        return x0, y0, x0 + S, y0 + S

    def start_level(self, extent: Floats) -> Ints:
        """The finest level where an extent (page units) spans at most START_SPAN cells."""
        ratio = np.maximum(extent / (self.s * START_SPAN), 1.0)
        return np.minimum(np.ceil(np.log2(ratio)).astype(np.int64), self.top)

    def children(self, l: int, cell: Ints) -> tuple[Ints, Ints]:
        """(index into `cell`, child cell at level l - 1) for every child inside the grid."""
        nx, cx, cy = self.nx[l], self.nx[l - 1], self.ny[l - 1]
        r, c = cell // nx, cell % nx
        k = np.repeat(np.arange(len(cell)), 4)
        rr = 2 * r[k] + np.tile([0, 0, 1, 1], len(cell))
        cc = 2 * c[k] + np.tile([0, 1, 0, 1], len(cell))
        ok = (rr < cy) & (cc < cx)
        return k[ok], rr[ok] * cx + cc[ok]

    def pool(self, l: int, values: Floats, pick: np.ufunc, pad: float) -> Floats:
        """Per cell of level l + 1, `pick` (np.maximum or np.minimum) over its four children's
        values at level l (cells beyond the grid's edge count as `pad`): elementwise over the
        four children's slices, where a reduction over the two short axes cost several times
        as much."""
        nx, ny = self.nx[l], self.ny[l]
        a = np.full((2 * self.ny[l + 1], 2 * self.nx[l + 1]), pad)
        a[:ny, :nx] = values.reshape(ny, nx)
        out: Floats = pick(pick(a[0::2, 0::2], a[0::2, 1::2]), pick(a[1::2, 0::2], a[1::2, 1::2]))
        return out.reshape(-1)

    def spread(self, l: int, values: Floats) -> Floats:
        """Per cell of level l - 1, the value of its parent at level l."""
        a = values.reshape(self.ny[l], self.nx[l])
        a = np.repeat(np.repeat(a, 2, axis=0), 2, axis=1)
        return a[:self.ny[l - 1], :self.nx[l - 1]].reshape(-1)

    def bbox_cells(self, l: int, lo: Floats, hi: Floats) -> tuple[Ints, Ints]:
        """(item, cell) for the cells at level l of each item's box [lo, hi] (a few each)."""
        S = self.side[l]
        c0 = np.clip(np.floor((lo[:, 0] - CELL_DELTA) / S), 0, self.nx[l] - 1).astype(np.int64)
        c1 = np.clip(np.floor((hi[:, 0] + CELL_DELTA) / S), 0, self.nx[l] - 1).astype(np.int64)
        r0 = np.clip(np.floor((lo[:, 1] - CELL_DELTA) / S), 0, self.ny[l] - 1).astype(np.int64)
        r1 = np.clip(np.floor((hi[:, 1] + CELL_DELTA) / S), 0, self.ny[l] - 1).astype(np.int64)
        w, h = c1 - c0 + 1, r1 - r0 + 1
        n = w * h
        item = np.repeat(np.arange(len(lo)), n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        col = c0[item] + k % w[item]
        row = r0[item] + k // w[item]
        return item, row * self.nx[l] + col


class _Rows:
    """What the pyramid reads of each triangle, one contiguous row per quantity and a column per
    triangle (box, edge lines, the lines' touch tolerance, depth plane): a (triangle, cell)
    pair gathers each by `take`, and the arithmetic runs over long rows (numpy's loops over
    the short axes of (T, 3, 3) arrays, and its gathers of their rows, cost several times as
    much). The values are those of the (T, ...) arrays, so every test is the same."""

    def __init__(self, tri: Floats, lines: Floats, planes: Floats) -> None:
        lo, hi = rows_min(tri), rows_max(tri)
        self.box = np.ascontiguousarray(np.stack([lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]]))
        self.A = np.ascontiguousarray(lines[:, :, 0].T)  # (3, T): line k's A per triangle
        self.B = np.ascontiguousarray(lines[:, :, 1].T)
        self.C = np.ascontiguousarray(lines[:, :, 2].T)
        self.tol = -CELL_DELTA * np.hypot(self.A, self.B)
        self.plane = np.ascontiguousarray(planes.T)  # (3, T)

    def lines(self, t: Ints) -> tuple[Floats, Floats, Floats]:
        """A, B, C (3, M) of the triangles t's edge lines."""
        return self.A.take(t, axis=1), self.B.take(t, axis=1), self.C.take(t, axis=1)

    def lo_hi(self, t: Ints) -> tuple[Floats, Floats]:
        """The boxes of triangles t: lo (M, 2), hi (M, 2)."""
        b = self.box.take(t, axis=1)
        return b[:2].T, b[2:].T


def _tri_touches(R: _Rows, t: Ints, x0: Floats, y0: Floats, x1: Floats, y1: Floats) -> Bools:
    """Closed triangle t meets closed box (within CELL_DELTA): no separating axis among the
    box's two and the triangle's three edge normals."""
    b = R.box.take(t, axis=1)
    ok: Bools = ((b[0] <= x1 + CELL_DELTA) & (b[2] >= x0 - CELL_DELTA)
                 & (b[1] <= y1 + CELL_DELTA) & (b[3] >= y0 - CELL_DELTA))
    A, B, C = R.lines(t)
    tol = R.tol.take(t, axis=1)
    for k in range(3):
        best = A[k] * np.where(A[k] > 0, x1, x0) + B[k] * np.where(B[k] > 0, y1, y0) + C[k]
        ok &= best >= tol[k]
    return ok


def _seg_touches(p0: Floats, p1: Floats, x0: Floats, y0: Floats, x1: Floats, y1: Floats) -> Bools:
    """Closed segment meets closed box (within CELL_DELTA): boxes overlap and the box's corners do
    not all lie strictly on one side of the segment's line."""
    lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
    ok = (lo[:, 0] <= x1 + CELL_DELTA) & (hi[:, 0] >= x0 - CELL_DELTA) & (lo[:, 1] <= y1 + CELL_DELTA) & (hi[:, 1] >= y0 - CELL_DELTA)
    d = p1 - p0
    A, B = -d[:, 1], d[:, 0]
    C = -(A * p0[:, 0] + B * p0[:, 1])
    fmax = A * np.where(A > 0, x1, x0) + B * np.where(B > 0, y1, y0) + C
    fmin = A * np.where(A > 0, x0, x1) + B * np.where(B > 0, y0, y1) + C
    tol = CELL_DELTA * np.hypot(A, B)
    return ok & (fmax >= -tol) & (fmin <= tol)


def _plane_range(planes: Floats, x0: Floats, y0: Floats, x1: Floats, y1: Floats) -> tuple[Floats, Floats]:
    """Least and greatest value of each plane over its box (the corners its slopes pick);
    `planes` (3, M): a row per coefficient."""
    a, b, c = planes
    lo = a * np.where(a > 0, x0, x1) + b * np.where(b > 0, y0, y1) + c
    hi = a * np.where(a > 0, x1, x0) + b * np.where(b > 0, y1, y0) + c
    return lo, hi


def edge_pairs(tri: Floats) -> tuple[Ints, Ints, Bools, Bools]:
    """Edges that two triangles share on the page: pairs (h0, h1) of half-edge indices
    (triangle * 3 + corner; the edge runs from that corner to the next), where exactly two
    half-edges of two triangles have the same corners bit for bit, and neither triangle's third
    corner lies on the edge's line; with, per pair, `across` (the third corners lie on either
    side: the surface goes on across the edge; else it folds over there) and `consistent` (the
    two run the edge in opposite directions, as the faces of one consistently oriented
    surface do)."""
    third = np.roll(tri, -2, axis=1).reshape(-1, 2)
    swap, a, b = _half_edges(tri)
    key = np.stack([a[:, 0], a[:, 1], b[:, 0], b[:, 1]], axis=1)
    order = np.lexsort(key.T[::-1])
    ks = key[order]
    same = (ks[1:] == ks[:-1]).all(axis=1) if len(ks) > 1 else np.zeros(0, bool)
    # exactly two half-edges in a run
    prev_same = np.concatenate([[False], same[:-1]])
    next_same = np.concatenate([same[1:], [False]])
    pair = same & ~prev_same & ~next_same
    h0, h1 = order[:-1][pair], order[1:][pair]
    d = b[h0] - a[h0]

    def side(v: Floats) -> Floats:
        """Which side (-1, 0, +1) of each shared edge's line the points `v` (E, 2) lie on."""
        s: Floats = np.sign(d[:, 0] * (v[:, 1] - a[h0, 1]) - d[:, 1] * (v[:, 0] - a[h0, 0]))
        return s

    sides = side(third[h0]) * side(third[h1])
    keep = (sides != 0) & ((h0 // 3) != (h1 // 3))
    return h0[keep], h1[keep], sides[keep] < 0, (swap[h0] != swap[h1])[keep]


def _half_edges(tri: Floats) -> tuple[Bools, Floats, Floats]:
    """Every half-edge's corners (triangle * 3 + corner: from that corner to the next), the
    lesser first (by x, then y): (swap: the half-edge runs from the greater, lo, hi). Both
    triangles sharing an edge get the same two floats in the same order."""
    p = tri.reshape(-1, 2)
    q = np.roll(tri, -1, axis=1).reshape(-1, 2)
    swap = (p[:, 0] > q[:, 0]) | ((p[:, 0] == q[:, 0]) & (p[:, 1] > q[:, 1]))
    return swap, np.where(swap[:, None], q, p), np.where(swap[:, None], p, q)


def shared_edges(tri: Floats) -> tuple[Ints, Ints]:
    """Edges that two triangles share from opposite sides on the page (edge_pairs, across):
    pairs (h0, h1) of half-edge indices."""
    h0, h1, across, _ = edge_pairs(tri)
    return h0[across], h1[across]


def components(n: int, a: Ints, b: Ints) -> Ints:
    """Connected components of n nodes joined by edges (a, b): the least node of each node's
    component (hooking of roots and pointer jumping, all edges at once)."""
    p = np.arange(n)
    while len(a):
        pa, pb = p[a], p[b]
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        moved = lo != hi
        if not moved.any():
            break
        np.minimum.at(p, hi[moved], lo[moved])
        while True:
            q = p[p]
            if (q == p).all():
                break
            p = q
    return p


def panels(tri: Floats, planes: Floats, width: float, height: float, drange: float,
           shared: tuple[Ints, Ints] | None = None) -> tuple[Ints, Floats, Floats]:
    """Panel id per triangle (-1 for edge-on triangles, whose planes are not finite), each
    panel's reference plane (its first triangle's) and slack (how far its triangles' planes
    stray from the reference anywhere on the page). A panel is a set of triangles joined
    across shared edges (shared_edges) where the two planes agree to PLANE_TOL of the depth
    range over the page: a planar CAD face cut into slivers and fans is one panel."""
    T = len(planes)
    h0, h1 = shared_edges(tri) if shared is None else shared
    with np.errstate(over="ignore", invalid="ignore"):  # edge-on planes: inf
        good = np.logical_and.reduce(np.isfinite(planes) & (np.abs(planes) < HUGE), axis=1)
        t0, t1 = h0 // 3, h1 // 3
        d = planes[t0] - planes[t1]
        gap = np.abs(d[:, 0]) * width + np.abs(d[:, 1]) * height + np.abs(d[:, 2])
        join = good[t0] & good[t1] & (gap <= PLANE_TOL * drange)
    root = components(T, t0[join], t1[join])
    pid = np.full(T, -1, dtype=np.int64)
    _, pid_good = np.unique(root[good], return_inverse=True)
    pid[good] = pid_good.reshape(-1)
    n = int(pid.max()) + 1
    first = np.full(n, T)
    np.minimum.at(first, pid[good], np.nonzero(good)[0])
    ref = planes[first] if n else np.zeros((0, 3))
    dd = planes[good] - ref[pid[good]]
    stray = np.abs(dd[:, 2]) + np.abs(dd[:, 0]) * width + np.abs(dd[:, 1]) * height
    slack = np.zeros(n)
    np.maximum.at(slack, pid[good], stray)
    return pid, ref, slack


def boundary_edges(pid: Ints, shared: tuple[Ints, Ints]) -> Bools:
    """Per half-edge (T*3,): True unless it is shared (shared_edges) with a triangle of the same
    panel."""
    h0, h1 = shared
    out = np.ones(len(pid) * 3, dtype=bool)
    inner = (pid[h0 // 3] == pid[h1 // 3]) & (pid[h0 // 3] >= 0)
    out[h0[inner]] = False
    out[h1[inner]] = False
    return out


def hidden_by_cells(tri: Floats, planes: Floats, lines: Floats, eps: float, width: float, height: float,
                    drange: float, shared: tuple[Ints, Ints] | None = None,
                    sheets: tuple[Bools, Bools] | None = None,
                    joined: tuple[Ints, Ints] | None = None) -> Bools:
    """Boolean per render triangle: proved hidden by the z-pyramid (module docstring). `tri`
    (T, 3, 2) page corners, `planes` (T, 3) depth planes, `lines` (T, 3, 3) inside-positive edge
    lines, `eps` the depth tolerance, `drange` the depth range (for the panel key); `shared`,
    the triangles' shared_edges if the caller has them; `sheets`, (the triangles that may be
    hidden, those that may cover them) where sheets of small triangles are to cover cells as
    well (_sheet_far): only the first are tested; `joined`, the edges sheets join across
    (edge_pairs, consistent), if the caller has them."""
    T = len(tri)
    if T < 2:
        return np.zeros(T, dtype=bool)
    g = _Grid(width, height)
    R = _Rows(tri, lines, planes)
    t_level = g.start_level(np.maximum(R.box[2] - R.box[0], R.box[3] - R.box[1]))
    sheet_far = None
    if sheets is not None:
        if joined is None:  # (one pass for both kinds of edges)
            h0, h1, across, consistent = edge_pairs(tri)
            joined = (h0[consistent], h1[consistent])
            shared = (h0[across], h1[across]) if shared is None else shared
        sheet_far = _sheet_far(g, tri, R, t_level, joined, sheets[1])
    shared = shared_edges(tri) if shared is None else shared
    pid, ref, slack = panels(tri, planes, width, height, drange, shared)
    good = pid >= 0
    if sheets is not None:
        # a panel of one small triangle covers no more than its sheet does, or (if it covers
        # nothing wholly in front) than what matters: leaving it out proves less, never wrong
        alone = np.bincount(pid[good], minlength=len(ref))[np.maximum(pid, 0)] == 1
        pid = np.where(alone & good & (t_level <= SHEET_LEVEL), -1, pid)
    far, least = _build(g, tri, R, pid, ref, slack, t_level, eps, shared, sheet_far)
    hidden = _test(g, tri, R, t_level, far, least, eps, width, height,
                   None if sheets is None else sheets[0])
    return hidden & good


def fine_for_sheets(tri: Floats, width: float, height: float) -> bool:
    """Whether most triangles are small enough to form sheets (they start at most at
    SHEET_LEVEL): where they are larger, sheets are few and costly, and culling there is left
    to the panels."""
    if len(tri) == 0:
        return False
    g = _Grid(width, height)
    extent = (rows_max(tri) - rows_min(tri)).max(axis=1)
    return bool(np.median(g.start_level(extent)) <= SHEET_LEVEL - 1)


def _sheet_far(g: _Grid, tri: Floats, R: _Rows, t_level: Ints, joined: tuple[Ints, Ints],
               cover: Bools) -> Floats:
    """The far depths of the cells of level 0 that *sheets* cover (inf elsewhere). A sheet is
    a set of small triangles (starting at most at SHEET_LEVEL, among `cover`, those that may
    cover something, and not so thin that the sign of their area is in doubt) joined across
    the edges `joined` (edge_pairs, consistent): a piece of one consistently oriented
    surface, which may fold over on the page. Its *winding number* at a point is the sum, over the members that
    hold the point, of each one's orientation on the page (+1 or -1). Across an edge two
    members share it does not change: where the surface goes on across the edge, the point
    leaves one member and enters the other, of the same orientation; where it folds over, it
    leaves or enters both, of opposite orientations. So over a cell that no boundary edge of
    the sheet (an edge without a joined member on its other side) meets, the winding number is
    one value almost everywhere, its value at the cell's centre; where that is not zero, a
    member holds almost every point of the cell, hence (the members are closed) every point.
    Which members hold the centre is decided so that two sharing an edge agree about its
    side (_holds_centre), and a centre within CELL_DELTA of two edges proves nothing. Over the
    cell the sheet then lies no deeper than the greatest depth, over the cell, of any member
    that meets it; and no member lies deeper than its own deepest corner. Panels prove nothing
    on a fine mesh, where each triangle is its own panel and smaller than a cell; sheets do,
    and since folds do not cut them, also along the wrinkles a scan's noise folds into its
    surface near the outline."""
    T = len(tri)
    finite = np.logical_and.reduce(np.isfinite(R.plane), axis=0)
    lev = 0  # (the cells of level 0: one px each on an ordinary page)
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    sure = np.abs(cross) > SHEET_SINE * np.hypot(d1[:, 0], d1[:, 1]) * np.hypot(d2[:, 0], d2[:, 1])
    small = (t_level <= SHEET_LEVEL) & finite & cover & sure
    h0, h1 = joined
    inner = small[h0 // 3] & small[h1 // 3]
    h0, h1 = h0[inner], h1[inner]
    sheet = components(T, h0 // 3, h1 // 3)
    bnd = np.repeat(small, 3)
    bnd[h0] = False
    bnd[h1] = False
    p = tri.reshape(-1, 2)[bnd]
    q = np.roll(tri, -1, axis=1).reshape(-1, 2)[bnd]
    n = g.size(lev)
    ei, ec = _segment_cells(g, lev, p, q, np.minimum(p, q), np.maximum(p, q))
    crossed = distinct(sheet[np.nonzero(bnd)[0] // 3][ei] * n + ec)
    members = np.nonzero(small)[0]
    it, c = g.bbox_cells(lev, *R.lo_hi(members))
    t = members[it]
    S = g.side[lev]
    x0 = (c % g.nx[lev]).astype(float) * S
    y0 = (c // g.nx[lev]).astype(float) * S
    # touch (no separating axis among the triangle's edge normals: the boxes meet already),
    # and the centre inside, from each edge line's value there: decided where it is CELL_DELTA
    # clear of every line, else by _holds_centre
    A, B, C0 = R.lines(t)
    tol = R.tol.take(t, axis=1)  # (-CELL_DELTA times each line's scale)
    xc, yc = x0 + 0.5 * S, y0 + 0.5 * S
    touch = np.ones(len(t), dtype=bool)
    inside = np.ones(len(t), dtype=bool)
    unsure = np.zeros(len(t), dtype=bool)
    for k in range(3):
        at_centre = A[k] * xc + B[k] * yc + C0[k]
        touch &= at_centre + 0.5 * S * (np.abs(A[k]) + np.abs(B[k])) >= tol[k]
        inside &= at_centre > -tol[k]
        unsure |= np.abs(at_centre) <= -tol[k]
    t, c, x0, y0, inside, unsure = t[touch], c[touch], x0[touch], y0[touch], inside[touch], unsure[touch]
    u = np.flatnonzero(unsure)
    inside[u], (near_at, near_edge) = _holds_centre(tri, np.sign(cross), t[u], x0[u] + 0.5 * S, y0[u] + 0.5 * S,
                                                    h0, h1)
    _, top = _plane_range(R.plane.take(t, axis=1), x0, y0, x0 + S, y0 + S)
    top = np.minimum(top, _corner_depths(R, tri, t)[1])
    key = sheet[t] * n + c
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    ukey = ks[start]
    turn = np.where(inside, np.sign(cross[t]), 0.0)[order]
    winding: Floats = np.add.reduceat(turn, start) if len(start) else np.zeros(0)
    bound: Floats = np.maximum.reduceat(top[order], start) if len(start) else np.zeros(0)
    # a centre near two edges' lines (a corner, or two members crossing) proves nothing
    ek = np.unique(np.stack([key[u[near_at]], near_edge], axis=1), axis=0)
    kk, per = np.unique(ek[:, 0], return_counts=True)
    doubt = np.isin(ukey, kk[per > 1], assume_unique=True)
    cov = (winding != 0) & ~doubt & ~np.isin(ukey, crossed, assume_unique=True)
    far = np.full(n, np.inf)
    np.minimum.at(far, ukey[cov] % n, bound[cov])
    return far


def _corner_depths(R: _Rows, tri: Floats, t: Ints) -> tuple[Floats, Floats]:
    """The least and greatest depth of triangles t over themselves: their planes at their
    corners."""
    a, b, c = R.plane.take(t, axis=1)
    z = a[:, None] * tri[t, :, 0] + b[:, None] * tri[t, :, 1] + c[:, None]
    return z.min(axis=1), z.max(axis=1)


def _holds_centre(tri: Floats, orient: Floats, t: Ints, xc: Floats, yc: Floats, h0: Ints,
                  h1: Ints) -> tuple[Bools, tuple[Ints, Ints]]:
    """Per (member t, cell centre (xc, yc)): whether the member holds the centre, decided for
    the sheets' winding count so that two members sharing an edge never disagree about which
    side of it the centre lies on. Each edge's side test runs on the edge's corners in one
    order (the lesser corner first), the same floats for both members, and a centre exactly on
    the line goes to the side the edge's left normal points to; so across a shared edge the
    centre is in exactly one of two members the surface goes on into, and in both or neither
    of two it folds over at. With `orient` each triangle's orientation on the page, and
    (h0, h1) the joined half-edges. Also (entry, edge) for every edge that passes within
    CELL_DELTA of the centre: where there are two such edges, rounding could put the centre on
    sides of them that no one point has. (Near an edge's line but beyond its ends, the centre
    is clear of the member by another of its edges, or near that one too.)"""
    swap, lo, hi = _half_edges(tri[t])  # (the entries' members only: row 3 * entry + corner)
    d = hi - lo
    edge = np.arange(3 * len(tri))
    edge[np.maximum(h0, h1)] = np.minimum(h0, h1)  # (one id per joined edge)
    inside = np.ones(len(t), dtype=bool)
    near_at, near_id = [], []
    for k in range(3):
        h = 3 * t + k  # the half-edge (its id), and its row:
        m = 3 * np.arange(len(t)) + k
        dx, dy = d[m, 0], d[m, 1]
        side = dx * (yc - lo[m, 1]) - dy * (xc - lo[m, 0])  # > 0: left of the lesser -> greater corner
        inner = orient[t] * np.where(swap[m], -1.0, 1.0)  # +1: the member lies to that edge's left
        inside &= (inner * side > 0) | ((side == 0) & (inner > 0))
        size = np.hypot(dx, dy)
        along = dx * (xc - lo[m, 0]) + dy * (yc - lo[m, 1])  # the centre's place along the edge, times size
        close = ((np.abs(side) <= CELL_DELTA * size) & (along >= -CELL_DELTA * size)
                 & (along <= size * (size + CELL_DELTA)))
        near_at.append(np.flatnonzero(close))
        near_id.append(edge[h[close]])
    return inside, (np.concatenate(near_at), np.concatenate(near_id))


def _build(g: _Grid, tri: Floats, R: _Rows, pid: Ints, ref: Floats, slack: Floats,
           t_level: Ints, eps: float, shared: tuple[Ints, Ints],
           sheet_far: Floats | None) -> tuple[list[Floats], list[Floats]]:
    """The far depth of every cell of every level (inf where nothing is proved), top-down:
    at each level the panel triangles that start there or were split from above are paired
    with the cells they touch, the cells they cover take the panel's bound (_cover_cells), and
    what is not covered is split to the level below. Returns (far, least) (_far_and_least)."""
    members, edges = _thick_panels(g, tri, pid, ref, t_level, shared)
    anc = [np.full(g.size(l), np.inf) for l in range(g.top + 1)]
    if sheet_far is not None:
        anc[0] = sheet_far
    carry_t = np.zeros(0, np.int64)
    carry_c = np.zeros(0, np.int64)
    for l in range(g.top, -1, -1):
        if l < g.top:
            anc[l] = np.minimum(anc[l], g.spread(l + 1, anc[l + 1]))
        # member pairs at this level: the triangles that start here, and those split from above
        new = members[t_level[members] == l]
        it, ic = g.bbox_cells(l, *R.lo_hi(new))
        t = np.concatenate([new[it], carry_t])
        c = np.concatenate([ic, carry_c])
        x0, y0, x1, y1 = g.box(l, c)
        keep = _tri_touches(R, t, x0, y0, x1, y1)
        t, c, x0, y0, x1, y1 = t[keep], c[keep], x0[keep], y0[keep], x1[keep], y1[keep]
        if len(t) == 0:
            carry_t, carry_c = t, c
            continue
        covered = _cover_cells(g, l, t, c, x0, y0, x1, y1, R, pid, ref, slack, edges, anc[l])
        if l == 0:
            break
        # split what is not covered, unless it is already deeper than a proved far depth
        zlo, _ = _plane_range(R.plane.take(t, axis=1), x0, y0, x1, y1)
        split = ~covered & ~(zlo > anc[l][c] + 2.0 * eps)
        k, child = g.children(l, c[split])
        carry_t, carry_c = t[split][k], child
    return _far_and_least(g, anc)


def _thick_panels(g: _Grid, tri: Floats, pid: Ints, ref: Floats, t_level: Ints,
                  shared: tuple[Ints, Ints]) -> tuple[Ints, tuple[Floats, Floats, Floats, Floats, Ints, Ints]]:
    """The triangles of panels thick enough to hold a whole cell, and those panels' boundary
    edges as (p, q, lo, hi, panel, top level): rasterised at every level from 0 up to where
    they are needed, their triangle's own level for a panel of one triangle, the top for larger
    panels (a key at any level must see every boundary edge of its panel that meets the cell).

    A panel too thin to hold a whole cell covers none: a triangle that holds a square of side
    s has an inscribed radius r >= s/2, and 2 area / perimeter = 2r; a strip that does is s
    wide, and 2 area / perimeter is about its width. The test only saves work, it is no part
    of the proof (leaving a panel out proves less), so it is applied to every panel: slivers,
    strips and most triangles of a fine mesh drop out."""
    T = len(tri)
    npanel = np.bincount(pid[pid >= 0], minlength=len(ref))
    bnd = boundary_edges(pid, shared)
    e_all = np.repeat(np.arange(T), 3)
    e_keep = bnd & (pid[e_all] >= 0)
    e_own = e_all[e_keep]
    bnd_p = tri.reshape(-1, 2)[e_keep]
    bnd_q = np.roll(tri, -1, axis=1).reshape(-1, 2)[e_keep]
    e_pid = pid[e_own]
    e_len = np.hypot(*(bnd_q - bnd_p).T)
    perim = np.bincount(e_pid, weights=e_len, minlength=len(ref))
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    t_area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    p_area = np.bincount(pid[pid >= 0], weights=t_area[pid >= 0], minlength=len(ref))
    thick = 2.0 * p_area >= g.s * perim
    wide = thick[e_pid]
    e_own, bnd_p, bnd_q, e_pid = e_own[wide], bnd_p[wide], bnd_q[wide], e_pid[wide]
    e_top = np.where(npanel[e_pid] > 1, g.top, t_level[e_own])
    e_lo, e_hi = np.minimum(bnd_p, bnd_q), np.maximum(bnd_p, bnd_q)
    members = np.nonzero(pid >= 0)[0]
    members = members[thick[pid[members]]]
    return members, (bnd_p, bnd_q, e_lo, e_hi, e_pid, e_top)


def _cover_cells(g: _Grid, l: int, t: Ints, c: Ints, x0: Floats, y0: Floats, x1: Floats, y1: Floats, R: _Rows,
                 pid: Ints, ref: Floats, slack: Floats, edges: tuple[Floats, Floats, Floats, Floats, Ints, Ints],
                 anc_l: Floats) -> Bools:
    """For the (triangle t, cell c) pairs of level l: which pairs' (panel, cell) keys cover
    their cell (a triangle of the panel holds its centre and no boundary edge of the panel
    meets it); each covered cell's `anc_l` lowered, in place, to the panel's bound over it.
    Returns the covered flag per pair."""
    bnd_p, bnd_q, e_lo, e_hi, e_pid, e_top = edges
    n = g.size(l)
    key = pid[t] * n + c
    # the panel's boundary edges at this level, where they reach a cell of a live key
    sel = np.nonzero((e_top >= l))[0]
    sel = sel[is_in(e_pid[sel], distinct(pid[t]))]
    crossed = np.zeros(0, np.int64)
    if len(sel):
        ei, ec = _segment_cells(g, l, bnd_p[sel], bnd_q[sel], e_lo[sel], e_hi[sel])
        crossed = distinct(e_pid[sel][ei] * n + ec)
    cxm, cym = (x0 + x1) * 0.5, (y0 + y1) * 0.5
    A, B, C = R.lines(t)
    centre_in = np.ones(len(t), dtype=bool)
    for k in range(3):
        centre_in &= A[k] * cxm + B[k] * cym + C[k] > 0
    ukey, inv = np.unique(key, return_inverse=True)
    inv = inv.reshape(-1)
    has_centre = np.zeros(len(ukey), dtype=bool)
    has_centre[inv[centre_in]] = True
    if len(crossed):
        pos = np.minimum(np.searchsorted(crossed, ukey), len(crossed) - 1)
        hit = crossed[pos] == ukey
    else:
        hit = np.zeros(len(ukey), dtype=bool)
    cov = has_centre & ~hit
    upid, ucell = ukey // n, ukey % n
    bx0, by0, bx1, by1 = g.box(l, ucell)
    _, top = _plane_range(ref.take(upid, axis=0).T, bx0, by0, bx1, by1)
    bound = top + slack[upid]
    np.minimum.at(anc_l, ucell[cov], bound[cov])
    covered: Bools = cov[inv]
    return covered


def _far_and_least(g: _Grid, anc: list[Floats]) -> tuple[list[Floats], list[Floats]]:
    """Bottom-up from the top-down bounds `anc`: a cell whose children all have a far depth
    has the largest of theirs (a child off the grid is off the page, where nothing is covered:
    it counts as inf); and the least far depth anywhere inside each cell, since a triangle
    that is not behind it even at its deepest point over the cell cannot pass any cell below.
    Returns (far, least), one array per level."""
    far = [anc[0]]
    for l in range(1, g.top + 1):
        far.append(np.minimum(anc[l], g.pool(l - 1, far[l - 1], np.maximum, np.inf)))
    least = [far[0]]
    for l in range(1, g.top + 1):
        least.append(np.minimum(far[l], g.pool(l - 1, least[l - 1], np.minimum, np.inf)))
    return far, least


def _segment_cells(g: _Grid, l: int, p0: Floats, p1: Floats, lo: Floats, hi: Floats) -> tuple[Ints, Ints]:
    """(segment, cell) at level l for every cell each closed segment meets: its box's cells,
    kept where the segment's line passes through them. Long segments are cut into pieces of
    at most START_SPAN cells first, so the boxes stay small."""
    S = g.side[l]
    length = (hi - lo).max(axis=1)
    parts = np.maximum(np.ceil(length / (S * START_SPAN)), 1).astype(np.int64)
    seg = np.repeat(np.arange(len(p0)), parts)
    k = np.arange(parts.sum()) - np.repeat(np.cumsum(parts) - parts, parts)
    t0 = k / parts[seg]
    t1 = (k + 1) / parts[seg]
    a = p0[seg] + t0[:, None] * (p1 - p0)[seg]
    b = p0[seg] + t1[:, None] * (p1 - p0)[seg]
    # the pieces' ends are rounded: each piece's box is widened a little; the touch test is
    # against the whole segment, and exact (separating axes of a box and a segment)
    it, ic = g.bbox_cells(l, np.minimum(a, b) - CELL_DELTA, np.maximum(a, b) + CELL_DELTA)
    x0, y0, x1, y1 = g.box(l, ic)
    ok = _seg_touches(p0[seg[it]], p1[seg[it]], x0, y0, x1, y1)
    return seg[it][ok], ic[ok]


def _test(g: _Grid, tri: Floats, R: _Rows, t_level: Ints, far: list[Floats],
          least: list[Floats], eps: float, width: float, height: float, among: Bools | None = None) -> Bools:
    """Per triangle (`among` these, if given): every cell its footprint meets is, at some
    level, behind a far depth."""
    inside_page = ((tri[:, :, 0] >= 0).all(axis=1) & (tri[:, :, 0] <= width).all(axis=1)
                   & (tri[:, :, 1] >= 0).all(axis=1) & (tri[:, :, 1] <= height).all(axis=1))
    alive: Bools = inside_page & np.logical_and.reduce(np.isfinite(R.plane), axis=0)
    if among is not None:
        alive &= among
    least_t = _corner_depths(R, tri, np.arange(len(tri)))[0]
    carry_t = np.zeros(0, np.int64)
    carry_c = np.zeros(0, np.int64)
    for l in range(g.top, -1, -1):
        new = np.nonzero(alive & (t_level == l))[0]
        it, ic = g.bbox_cells(l, *R.lo_hi(new))
        t = np.concatenate([new[it], carry_t])
        c = np.concatenate([ic, carry_c])
        keep = alive[t]
        t, c = t[keep], c[keep]
        x0, y0, x1, y1 = g.box(l, c)
        touch = _tri_touches(R, t, x0, y0, x1, y1)
        t, c, x0, y0, x1, y1 = t[touch], c[touch], x0[touch], y0[touch], x1[touch], y1[touch]
        zlo, zhi = _plane_range(R.plane.take(t, axis=1), x0, y0, x1, y1)
        zlo = np.maximum(zlo, least_t[t])  # (no point of the triangle is nearer than its nearest corner)
        fail = ~(zlo > far[l][c] + 2.0 * eps)
        # hopeless: not behind even the least far depth inside the cell
        alive[t[fail & ~(zhi > least[l][c] + 2.0 * eps)]] = False
        if l == 0:
            alive[t[fail]] = False
            break
        fail &= alive[t]
        k, child = g.children(l, c[fail])
        carry_t, carry_c = t[fail][k], child
    return alive


def depth_complexity(tri: Floats, width: float, height: float, area: Floats, enough: float | None = None) -> float:
    """How many triangles lie over a point of the drawing, on average: their total area over
    the area they cover, this counted in cells of a coarse grid (about 50 across the page): a
    cell counts if a triangle contains its centre or has a corner in it. Cheap (a few cells
    per triangle), and enough to tell a scene of one layer from a deep one. With `enough`,
    where the cells of the triangles' bounding box (which hold every cell counted) prove the
    mean at least `enough`, that lower bound is returned at once (a stack of parts, whose
    triangles span many rows of cells each)."""
    step = max(width, height) / 50.0
    nx, ny = int(np.ceil(width / step)), int(np.ceil(height / step))
    if enough is not None and len(tri):
        cx = np.clip(np.floor(np.array([tri[:, :, 0].min(), tri[:, :, 0].max()]) / step), 0, nx - 1)
        cy = np.clip(np.floor(np.array([tri[:, :, 1].min(), tri[:, :, 1].max()]) / step), 0, ny - 1)
        bound = float(np.sum(area) / ((cx[1] - cx[0] + 1) * (cy[1] - cy[0] + 1) * step * step))
        if bound >= enough:
            return bound
    x = tri[:, :, 0] / step - 0.5
    y = tri[:, :, 1] / step - 0.5
    r0 = np.clip(np.ceil(rows_min(y)), 0, ny).astype(np.int64)
    r1 = np.clip(np.floor(rows_max(y)), -1, ny - 1).astype(np.int64)
    n = np.maximum(r1 - r0 + 1, 0)
    t = np.repeat(np.arange(len(tri)), n)
    row = np.repeat(r0, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    # the triangle's x-extent on the sample row: where its edges cross it
    xa, ya = x[t], y[t]
    xb, yb = np.roll(xa, -1, axis=1), np.roll(ya, -1, axis=1)
    yr = row[:, None].astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (yr - ya) / (yb - ya)
    on = (s >= 0) & (s <= 1) & (ya != yb)
    xs = np.where(on, xa + s * (xb - xa), 0.0)
    lo = np.where(on, xs, np.inf).min(axis=1)
    hi = np.where(on, xs, -np.inf).max(axis=1)
    c0 = np.clip(np.ceil(lo), 0, nx).astype(np.int64)
    c1 = np.clip(np.floor(hi), -1, nx - 1).astype(np.int64)
    # the cells c0 .. c1 of each row span, marked by a count that steps up at c0 and down
    # after c1 (each row has a spare column for the step down)
    span = c1 >= c0
    start = np.bincount(row[span] * (nx + 1) + c0[span], minlength=ny * (nx + 1))
    stop = np.bincount(row[span] * (nx + 1) + c1[span] + 1, minlength=ny * (nx + 1))
    seen = (np.cumsum((start - stop).reshape(ny, nx + 1), axis=1)[:, :nx] > 0).reshape(-1)
    cx = np.clip(np.floor(tri[:, :, 0] / step), 0, nx - 1).astype(np.int64)
    cy = np.clip(np.floor(tri[:, :, 1] / step), 0, ny - 1).astype(np.int64)
    seen[(cy * nx + cx).reshape(-1)] = True
    return float(np.sum(area) / (seen.sum() * step * step))
