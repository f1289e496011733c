"""Shapely helpers that work on whole arrays: padded polygons to geometries, grouped unions.

Every overlay snap-rounds to tolerances.GRID (page units, 1/2^24 px): overlays with a fixed
precision model are robust, and the grid is far below what any output can show.
The array types the core's signatures use (Floats, Ints, Bools, Geoms) are named here too.
"""

from __future__ import annotations

from typing import Any, Iterator, Literal, TypeAlias

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from vecillus import threads
from vecillus.tolerances import GRID

# The array types the geometry modules annotate with (shapes are given where they are used):
Floats: TypeAlias = NDArray[np.float64]  # coordinates, depths, areas, plane coefficients
Ints: TypeAlias = NDArray[np.int64]  # indices (of triangles, faces, vertices, cells), counts, ids
Bools: TypeAlias = NDArray[np.bool_]  # masks
Geoms: TypeAlias = NDArray[np.object_]  # shapely geometries (Polygons, ..., or None)

UNION_BATCH = 1_000_000  # geometries unioned per GEOS call in grouped_union
BIG_GROUP = 20_000  # members from which one group's coverage union is a union of its strips' unions


def rows_max(a: NDArray[Any], axis: int = 1) -> NDArray[Any]:
    """a.max(axis) for an array whose `axis` is short (a triangle's 3 corners): numpy's
    reduction along a short axis costs some 25 times an elementwise maximum of its slices,
    and the result is the same (max is exact; a NaN spreads alike)."""
    at = (slice(None),) * axis  # (slices of `a` are views: nothing is copied)
    out = a[at + (0,)]
    for k in range(1, a.shape[axis]):
        out = np.maximum(out, a[at + (k,)])
    return out


def rows_min(a: NDArray[Any], axis: int = 1) -> NDArray[Any]:
    """a.min(axis) for an array whose `axis` is short; see rows_max."""
    at = (slice(None),) * axis
    out = a[at + (0,)]
    for k in range(1, a.shape[axis]):
        out = np.minimum(out, a[at + (k,)])
    return out


def take_rows(a: NDArray[Any], idx: Ints) -> NDArray[Any]:
    """np.take_along_axis(a, idx, axis=1) for `a` (M, K, ...) and `idx` (M, J) in [0, K): the
    same values, gathered as one flat take over a's rows (numpy's take_along_axis broadcasts a
    full index per element of the trailing axes, some eight times slower on (M, K, 2))."""
    M, K = a.shape[:2]
    flat = (idx + (np.arange(M) * K)[:, None]).reshape(-1)
    out: NDArray[Any] = a.reshape((M * K,) + a.shape[2:]).take(flat, axis=0)
    return out.reshape(idx.shape + a.shape[2:])


def as_points(a: Floats) -> NDArray[np.complex128]:
    """Page points (..., 2) as one complex number each (x + iy), a view where `a` is
    contiguous: numpy gathers, scatters and selects 16-byte scalars along one axis several
    times faster than rows of two floats. Only moves the bits (from_points undoes it)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    z: NDArray[np.complex128] = a.view(np.complex128)[..., 0]
    return z


def from_points(z: NDArray[np.complex128]) -> Floats:
    """as_points undone: (...) complex to (..., 2) floats, the same bits."""
    z = np.ascontiguousarray(z)
    out: Floats = z.view(np.float64).reshape(z.shape + (2,))
    return out


def kept_first(keep: Bools) -> Ints:
    """np.argsort(~keep, axis=1, kind="stable") for a mask (M, L): per row the kept columns in
    order, then the others in order. Each column gets a key unique in its row (the others
    after all kept ones), so a plain sort of the small keys gives the order, in about half the
    time of the stable argsort."""
    L = keep.shape[1]
    dt = np.dtype(np.int8) if 2 * L <= 127 else np.dtype(np.int32)
    key: NDArray[Any] = (~keep).astype(dt) * np.asarray(L, dtype=dt) + np.arange(L, dtype=dt)
    key.sort(axis=1)
    order: Ints = (key % np.asarray(L, dtype=dt)).astype(np.int64)
    return order


def distinct(a: ArrayLike) -> NDArray[Any]:
    """np.unique(a): the sorted distinct values of `a`, flattened (NaNs, if any, as one, last).
    numpy 2's np.unique without its optional outputs goes through a hash table, some 10 to 30
    times slower than this sort on a million integers, and on its first call imports numpy.ma
    (to ask whether `a` is masked), some 25 ms of a small render's start-up here."""
    s = np.sort(np.asarray(a).ravel())
    if s.size == 0:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    if s.dtype.kind in "fc" and np.isnan(s[-1]):
        keep[np.flatnonzero(np.isnan(s))[1:]] = False
    out: NDArray[Any] = s[keep]
    return out


def is_in(a: ArrayLike, b: ArrayLike) -> Bools:
    """np.isin(a, b): per element of `a`, whether `b` holds it. Integers within a range not
    much wider than the arrays are long go to np.isin's table (one pass, no sort); the rest
    to a binary search in distinct(b) (np.isin would sort them with np.unique; see distinct)."""
    a, b = np.asarray(a), np.asarray(b)
    if b.size == 0:
        return np.zeros(a.shape, dtype=bool)
    if a.dtype.kind in "iu" and b.dtype.kind in "iu":
        lo, hi = int(b.min()), int(b.max())
        if hi - lo <= 4 * (a.size + b.size) + 4096:
            table: Bools = np.isin(a, b, kind="table")
            return table
    u = distinct(b)
    at = np.minimum(np.searchsorted(u, a), u.size - 1)
    out: Bools = u[at] == a
    return out


def rows_norm(a: NDArray[Any]) -> NDArray[Any]:
    """np.linalg.norm(a, axis=-1) for (..., k) vectors with k small, the same bits (the sum
    of squares in the order numpy's reduction takes for so few terms), without its slow
    reduction along a short axis (four times as fast for k = 3)."""
    sq = a[..., 0] * a[..., 0]
    for k in range(1, a.shape[-1]):
        sq = sq + a[..., k] * a[..., k]
    out: NDArray[Any] = np.sqrt(sq)
    return out


def snap(a: ArrayLike) -> Floats:
    """Round coordinates to the overlay grid."""
    out: Floats = np.round(np.asarray(a) / GRID) * GRID
    return out


def polygons_from_padded(V: Floats, n: Ints) -> Geoms:
    """Shapely polygons from padded rings V (M, K, 2) with vertex counts n (M,)."""
    M, K, _ = V.shape
    valid = np.arange(K)[None, :] < n[:, None]
    # close each ring by repeating its first vertex
    coords = np.concatenate([V, V[:, :1]], axis=1)
    mask = np.concatenate([valid, np.ones((M, 1), dtype=bool)], axis=1)
    return _polygons(coords[mask], np.asarray(n) + 1)


def triangle_polygons(tri: ArrayLike) -> Geoms:
    """Shapely polygons from triangles (M, 3, 2)."""
    tri = np.asarray(tri, dtype=float)
    coords = np.concatenate([tri, tri[:, :1]], axis=1).reshape(-1, 2)
    return _polygons(coords, np.full(len(tri), 4))


def _polygons(coords: Floats, ring_sizes: Ints) -> Geoms:
    """One single-ring polygon per closed ring, the rings' coordinates back to back; by
    from_ragged_array, some 40 % faster than linearrings then polygons."""
    if len(ring_sizes) == 0:
        return np.empty(0, dtype=object)
    ring_offsets = np.concatenate([[0], np.cumsum(ring_sizes)]).astype(np.int64)
    geom_offsets = np.arange(len(ring_sizes) + 1, dtype=np.int64)
    out: Geoms = shapely.from_ragged_array(shapely.GeometryType.POLYGON, np.ascontiguousarray(coords, dtype=float),
                                         (ring_offsets, geom_offsets))
    return out


def grouped_union(geoms: ArrayLike, groups: ArrayLike, grid_size: float | None = GRID, coverage: bool = False,
                  repair: Literal["collect", "union"] = "collect", isolate: bool = False) -> tuple[Ints, Geoms]:
    """Union of `geoms` per group id; returns (unique group ids, one geometry each).

    Groups of one are passed through; larger groups are unioned in buckets of similar size,
    each bucket (in batches) one vectorised `union_all(axis=1)` call over a None-padded 2D
    array.
    coverage=True is for non-overlapping pieces (visible fragments): GEOS's coverage union
    dissolves shared edges some 20x faster than a general union; where the pieces' edges do
    not match exactly (a clipped fragment beside a whole one) the result can be invalid, and
    that group is kept as the plain collection of its pieces instead, which paints the same
    (repair="collect"), or is unioned in full (repair="union", when the geometry must be true).
    Where GEOS raises on a call (edges that cross or meet mid-edge), every group of the call is
    repaired so; with isolate=True the call is split in halves until the failing groups are
    alone (for few failures among many groups: it repeats up to log2 of the call's work).
    """
    geoms = np.asarray(geoms, dtype=object)
    groups = np.asarray(groups)
    order = np.argsort(groups, kind="stable")
    g = groups[order]
    uniq, start, counts = np.unique(g, return_index=True, return_counts=True)
    out = np.empty(len(uniq), dtype=object)
    single = counts == 1
    out[single] = geoms[order[start[single]]]
    multi = np.nonzero(~single)[0]
    if len(multi):
        bucket = np.ceil(np.log2(counts[multi])).astype(int)
        for b in distinct(bucket):
            # a bucket's rows in batches of about UNION_BATCH members: GEOS copies every
            # member into a collection per row, so this bounds the memory of the copies
            members = multi[bucket == b]
            step = max(1, UNION_BATCH // int(2 ** b))
            for k in range(0, len(members), step):
                sel = members[k:k + step]
                _union_rows(geoms, order, start, counts, sel, out, grid_size, coverage, repair, isolate)
    return uniq, out


def _union_rows(geoms: Geoms, order: Ints, start: Ints, counts: Ints, sel: Ints, out: Geoms,
                grid_size: float | None, coverage: bool, repair: Literal["collect", "union"],
                isolate: bool) -> None:
    """grouped_union for the groups `sel` of one bucket: one padded 2D array, one call."""
    n = counts[sel]
    pad = np.full((len(sel), int(n.max())), None, dtype=object)
    rows = np.repeat(np.arange(len(sel)), n)
    cols = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    pad[rows, cols] = geoms[order[np.repeat(start[sel], n) + cols]]
    if coverage:
        out[sel] = _coverage_union(pad, repair, isolate)
    else:
        out[sel] = threads.rows(shapely.union_all, pad, grid_size=grid_size, axis=1)


def _coverage_rows(pad: Geoms, isolate: bool) -> Geoms:
    """Row-wise coverage_union_all of a None-padded 2D array, None in the rows of a call GEOS
    fails on (isolate: a failing call split in halves until the failing rows are alone); the
    calls are threads.blocks of rows, and a row of BIG_GROUP members or more is the union of
    its strips' unions (_big_coverage_union)."""
    if pad.shape[1] < BIG_GROUP:
        return threads.rows(_coverage_call, pad, isolate)  # type: ignore[no-any-return]
    present = ~shapely.is_missing(pad)
    big = present.sum(axis=1) >= BIG_GROUP
    out = np.empty(len(pad), dtype=object)
    out[~big] = threads.rows(_coverage_call, pad[~big], isolate)
    for r in np.flatnonzero(big):
        out[r] = _big_coverage_union(pad[r][present[r]])
    return out


def _big_coverage_union(geoms: Geoms) -> Any:
    """The coverage union of one large group: its members in strips across the page (by the
    left of their boxes), each strip's union on the threads, then the union of the strips
    (their shared edges are the members' own, corner for corner). None where GEOS raises."""
    order = np.argsort(shapely.bounds(geoms)[:, 0], kind="stable")
    cuts = np.linspace(0, len(geoms), threads.BLOCKS + 1).astype(np.int64)
    strips = [geoms[order[a:b]] for a, b in zip(cuts[:-1], cuts[1:])]
    try:
        parts = threads.run([lambda g=g: shapely.coverage_union_all(g) for g in strips])
        return shapely.coverage_union_all(np.array(parts, dtype=object))
    except shapely.errors.GEOSException:
        return None


def _coverage_call(pad: Geoms, isolate: bool) -> Geoms:
    """_coverage_rows for one call."""
    try:
        u: Geoms = shapely.coverage_union_all(pad, axis=1)
        return u
    except shapely.errors.GEOSException:
        if len(pad) == 1 or not isolate:
            return np.full(len(pad), None, dtype=object)
        half = len(pad) // 2
        return np.concatenate([_coverage_call(pad[:half], True), _coverage_call(pad[half:], True)])


def _coverage_union(pad: Geoms, repair: Literal["collect", "union"], isolate: bool) -> Geoms:
    """Row-wise coverage union of a None-padded 2D array; invalid rows kept as collections
    or unioned in full (see grouped_union)."""
    u = _coverage_rows(pad, isolate)
    bad = ~shapely.is_valid(u)
    if repair == "union":
        if bad.any():
            u[bad] = shapely.union_all(pad[bad], grid_size=None, axis=1)
        return u
    rows = np.nonzero(bad)[0]
    if len(rows):  # every invalid row's polygon parts, in order, as one MultiPolygon each
        r, c = np.nonzero(~shapely.is_missing(pad[rows]))
        parts, src = polygon_parts(pad[rows[r], c])
        poly = shapely.get_type_id(parts) == 3
        out = np.full(len(rows), shapely.MultiPolygon(), dtype=object)
        shapely.multipolygons(parts[poly], indices=r[src[poly]], out=out)
        u[rows] = out
    return u


def polygon_parts(geoms: Geoms) -> tuple[Geoms, Ints]:
    """shapely.get_parts(geoms, return_index=True), with the Polygons (most of them) passed
    through as they are: get_parts copies every geometry, a third of a second at 1M."""
    one = shapely.get_type_id(geoms) == 3
    if one.all():
        return geoms, np.arange(len(geoms))
    parts, src = shapely.get_parts(geoms[~one], return_index=True)
    src = np.concatenate([np.flatnonzero(one), np.flatnonzero(~one)[src]])
    order = np.argsort(src, kind="stable")
    out: Geoms = np.concatenate([geoms[one], parts])[order]
    return out, src[order]


def only_polygons(geoms: Geoms) -> Geoms:
    """`geoms` with each row that is not polygonal (an overlay's collection of polygons, lines
    and points) replaced by the MultiPolygon of its polygons, for an overlay that takes no
    mixed dimensions. Returns a new array where any row changes."""
    kind = shapely.get_type_id(geoms)
    rows = np.flatnonzero((kind != 3) & (kind != 6) & (kind >= 0))
    if len(rows) == 0:
        return geoms
    parts, src = shapely.get_parts(geoms[rows], return_index=True)
    poly = shapely.get_type_id(parts) == 3
    out = np.full(len(rows), shapely.MultiPolygon(), dtype=object)
    shapely.multipolygons(parts[poly], indices=src[poly], out=out)
    geoms = geoms.copy()
    geoms[rows] = out
    return geoms


def polygonal(geom: Any) -> Any:
    """Only the polygons of a geometry (overlays can leave zero-area lines and points)."""
    parts = shapely.get_parts(geom)
    parts = parts[shapely.get_type_id(parts) == 3]
    return shapely.multipolygons(parts) if len(parts) != 1 else parts[0]


def expanded_ranges(lo: Ints, count: Ints, block: int) -> Iterator[tuple[int, int, Ints]]:
    """For ranges [lo[k], lo[k] + count[k]), yield (s, e, idx): the ranges s..e-1 expanded into
    one index array, in blocks of about `block` indices (bounds the memory of the expansion)."""
    csum = np.cumsum(count)
    cuts = np.searchsorted(csum, np.arange(block, int(csum[-1]) if len(csum) else 0, block))
    bounds = distinct(np.concatenate([[0], cuts, [len(lo)]]))
    for s, e in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        c = count[s:e]
        yield s, e, np.repeat(lo[s:e], c) + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)

