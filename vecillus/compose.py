"""Compose: turn a render's fragments, paint and lines into the Drawing (vecillus.drawing).

This stage owns every decision about what the page shows, so a writer only formats it:

- Flat fragments of one colour merge into one fill region (fewer, larger paths and no
  seams inside them); regions are painted far to near, by their members' mean depth.
- A smooth face whose colour visibly changes is its own region with an exact linear
  gradient: its shading scalar s is affine on the page, and the ramp is piecewise linear
  in s, so a stop at every knot of the ramp inside the face's range of s is exact. A
  smooth face whose colour changes by at most 2 x page.gradient_tolerance (in 1/255) is
  drawn flat at its middle colour, and merges with its neighbours of that colour.
- A smooth face whose blended highlight shows is cut into pieces (midpoint subdivision,
  at most twice) until one linear gradient per piece is within that tolerance.
- Crisp highlight shapes (highlight.mode: shape) are one region, clipped to what shows.
- In a scene of several parts, regions merge within a part only (a region never spans two
  parts), and fills and lines are painted part by part: the fills with parts in order of
  their farthest region, each part's far to near; then the hidden lines and the visible
  lines, parts in order, each part's kind by kind. Part layers (page.layers parts) are then
  plain groups around the same painting order, and the image is the same with them as
  without, pixel for pixel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import shapely

from vecillus.camera import Page
from vecillus.drawing import (WHITE, Canvas, Drawing, Fills, Gradients, LineLayer, Pieces, place_in_fill,
                              no_gradients, no_pieces, rgb24)
from vecillus.geom import distinct, grouped_union, polygonal, rows_max, rows_min, take_rows, triangle_polygons
from vecillus.records import frozen
from vecillus.tolerances import (DIFF_STEP, FLAT_SPAN, GRID, INVISIBLE_INTENSITY, MIN_PIECE_PX2, SOLVE_DET,
                                 STOP_TOLERANCE, TINY, WEAK_GRADIENT)
from vecillus.lines import KINDS

if TYPE_CHECKING:
    from vecillus.visibility import Fragments
    from vecillus.models import Ramp
    from vecillus.paint import Paint
    from vecillus.style import Highlight, Style

Arr = npt.NDArray[Any]

HIGHLIGHT_SAMPLES = 12  # evenly spaced stops of a highlight piece's gradient, before thinning
PIECE_DEPTH = 2  # a highlighted face is subdivided at most this many times


@np.errstate(all="ignore")  # as `vecillus.render`: no numpy warning reaches stderr
def compose(fragments: Fragments, lines: dict[str, Any], page: Page, style: Style, paint: Paint | None,
            face_page: Arr | None, face_whole: Arr | None, face_ids: bool = False,
            hidden_lines: dict[str, Any] | None = None, face_part: Arr | None = None,
            part_names: tuple[str, ...] = (), line_parts: dict[str, list[int]] | None = None,
            trail_lines: tuple[Any, ...] | None = None) -> Drawing:
    """The Drawing of a render: fills, gradients, highlights and lines, in painting order.

    fragments: the visible fragments (visibility.Fragments, with face and colour); lines: {kind: [LineString]};
    hidden_lines: their hidden pieces, likewise (drawn when the style's lines.hidden is not none);
    face_page (F, 3, 2), face_whole (F,): each face's page corners and whether it is whole
    (not cut by the near plane or guard band), by face ordinal. The face-id variant needs
    only the fragments and the page; the shaded one also the paint and the faces.
    face_part (F,), part_names: each face's part (by face ordinal) and the parts' names, for
    page.layers parts (fills then merge by colour within a part only); line_parts: kind ->
    the part of each visible line (lines.feature_lines), for the same. trail_lines: the
    visible pieces of an exploded view's trail lines (LineStrings, px), or None without any."""
    canvas = Canvas(size=page, precision=precision_of(style.page.precision, page),
                    background=None if face_ids or style.page.background is None else int(rgb24(style.page.background)),
                    seam_width=0.0 if face_ids else float(style.page.seam_width))
    if fragments.face is None or fragments.color is None:
        raise ValueError("a drawing needs the fragments' input face indices and colours (as render sets them)")
    if face_ids:
        keys, geoms = grouped_union(fragments.geometry, fragments.face + 1, coverage=True)
        fills = Fills(geometry=geoms, color=np.asarray(keys, dtype=np.int64),
                      gradient=np.full(len(keys), -1, dtype=np.int64))
        return Drawing(canvas=canvas, face_ids=True, fills=fills, gradients=no_gradients(),
                       pieces=no_pieces(), highlight_shapes=None, highlight_color=WHITE, lines=(),
                       line_color=0, layers=("fills", "highlights"))
    if paint is None or face_page is None or face_whole is None:
        raise ValueError("a shaded drawing needs the paint and the faces' page corners")
    per_part = style.page.layers == "parts" and face_part is not None and len(part_names) > 0
    # regions never span parts (where the parts are known), with or without part layers
    known = face_part is not None and (per_part or len(part_names) > 1)
    frag_part = np.asarray(face_part)[fragments.ordinal] if known else None
    fills, gradients, pieces, fill_part = shaded_fills(fragments, fragments.ordinal, fragments.color, paint,
                                                       face_page, face_whole, style, frag_part)
    shapes = highlight_shapes(paint, fragments.ordinal, fragments.geometry, face_page, face_whole)
    layers: tuple[LineLayer, ...] = ()
    behind: tuple[LineLayer, ...] = ()
    sequence = hidden_sequence = None
    st = style.lines
    if st.enabled:
        owners = line_parts if known and line_parts is not None else {}
        layers = tuple(LineLayer(kind=kind, width=getattr(st, f"{kind}_width"), geometry=tuple(lines.get(kind, ())),
                                 part=tuple(owners.get(kind, ()))) for kind in KINDS)
        if any(lines.get(k) for k in lines if k not in KINDS):
            # a section's hatching and cap outline (vecillus.section), over the feature lines
            from vecillus.section import LINE_KINDS as SECTION_KINDS, line_width as section_width
            layers += tuple(LineLayer(kind=kind, width=section_width(style, kind), geometry=tuple(lines[kind]),
                                      part=tuple(owners.get(kind, ()))) for kind in SECTION_KINDS if lines.get(kind))
        if known:
            sequence = line_order(layers)
        if st.hidden != "none":
            dash = tuple(st.hidden_dash) if st.hidden == "dashed" else ()
            behind = tuple(LineLayer(kind=kind, width=st.hidden_width, geometry=tuple((hidden_lines or {}).get(kind, ())),
                                     hidden=True, dash=dash, part=tuple(owners.get(f"hidden-{kind}", ())))
                           for kind in KINDS)
            if known:
                hidden_sequence = line_order(behind)
    trails = trail_layers(style, trail_lines)
    order = ("background",) * (canvas.background is not None) + ("fills", "highlights")
    hidden_color = st.color if st.hidden_color is None else st.hidden_color
    return Drawing(canvas=canvas, face_ids=False, fills=fills, gradients=gradients, pieces=pieces,
                   highlight_shapes=shapes, highlight_color=WHITE, lines=layers,
                   line_color=int(rgb24(st.color)),
                   layers=order + tuple(f"lines-hidden-{layer.kind}" for layer in behind)
                   + ("lines-trail",) * len(trails) + tuple(f"lines-{layer.kind}" for layer in layers),
                   hidden_lines=behind, hidden_color=int(rgb24(hidden_color)),
                   part_names=tuple(part_names) if per_part else (), fill_part=fill_part,
                   line_sequence=sequence, hidden_sequence=hidden_sequence, trails=trails)


def trail_layers(style: Style, trail_lines: tuple[Any, ...] | None) -> tuple[LineLayer, ...]:
    """The trail lines' layer (lines.trail_width, dashed lines.trail_dash), when the render
    has trail lines and draws lines; () otherwise."""
    if trail_lines is None or not style.lines.enabled:
        return ()
    st = style.lines
    return (LineLayer(kind="trail", width=st.trail_width, geometry=tuple(trail_lines), dash=tuple(st.trail_dash)),)


def precision_of(setting: int | str, page: Page) -> int:
    """Decimals of the coordinates: 'auto' keeps rounding within 1e-5 of the page diagonal."""
    if setting != "auto":
        return int(setting)
    diag = float(np.hypot(page.width, page.height))
    return int(min(6, max(0, np.ceil(-np.log10(2e-5 * diag)))))


# ------------------------------------------------------------------ fills


def shaded_fills(fragments: Fragments, f: Arr, color: Arr, paint: Paint, face_page: Arr, face_whole: Arr,
                 style: Style, part: Arr | None = None) -> tuple[Fills, Gradients, Pieces, Arr | None]:
    """The fill regions (merged by colour, far to near) with their gradients and highlight
    pieces, and (given each fragment's part) each region's part, the regions then painted
    part by part. Phases: which faces get a gradient; which show a soft highlight; merging
    the rest by colour (within a part, given parts); the highlight pieces; numbering every
    gradient in painting order.
    f: each fragment's face ordinal."""
    tol = 2 * style.page.gradient_tolerance / 255
    face = _FaceGradients(paint, f, face_page[f], face_whole[f], color, tol)
    soft, w, exps, strength = soft_highlights(paint, f, face_whole)
    # faces with a gradient or a highlight are painted alone; the rest merge by colour
    alone = face.grad | soft
    keys = np.where(alone, (1 << 24) + f, rgb24(face.flat_color))
    if part is not None:  # a flat key above every face key: colour + (part + 1) * 2^40
        keys = np.where(alone, keys, keys + (np.asarray(part, dtype=np.int64) + 1) * (1 << 40))
    face_of_key = dict(zip(keys[alone].tolist(), np.nonzero(alone)[0].tolist()))
    ukeys, geoms = merged_fills(fragments, keys)
    member = _alone_member(ukeys, face_of_key)  # the fragment painted alone as fill n, or -1
    fill_part = None
    if part is not None:  # a flat region's part from its key, a lone face's from its fragment
        fill_part = (ukeys >> 40) - 1
        fill_part[member >= 0] = np.asarray(part, dtype=np.int64)[member[member >= 0]]
        # painted part by part (parts in order of their farthest fill), each far to near, so
        # that part layers are plain groups around the same painting order
        parts, first = np.unique(fill_part, return_index=True)
        order = np.argsort(first[np.searchsorted(parts, fill_part)], kind="stable")
        ukeys, geoms, member, fill_part = ukeys[order], geoms[order], member[order], fill_part[order]
    hi_n = [n for n, i in enumerate(member.tolist()) if i >= 0 and soft[i]]
    pieces = _pieces_by_fill(paint, face_page, f, hi_n, member, geoms, w, exps, strength, tol)
    N = len(ukeys)
    alone_n = member >= 0
    grad_n = np.zeros(N, dtype=bool)
    grad_n[alone_n] = face.grad[member[alone_n]]
    grad_n[pieces.fill] = False
    color = ukeys & 0xFFFFFF if part is not None else ukeys.copy()
    color[alone_n] = rgb24(face.flat_color[member[alone_n]])
    gn = np.nonzero(grad_n)[0]
    two_stop, many_stop = face.fill_gradients(gn, member[gn])
    gradients, rank = _numbered([two_stop, many_stop, _piece_gradients(pieces)])
    gradient = np.full(N, -1, dtype=np.int64)
    gradient[two_stop[0]] = rank[:len(two_stop[0])]
    gradient[many_stop[0]] = rank[len(two_stop[0]):len(gn)]
    piece_set = Pieces(fill=pieces.fill, geometry=pieces.geometry, gradient=np.asarray(rank[len(gn):], dtype=np.int64))
    return Fills(geometry=geoms, color=color, gradient=gradient), gradients, piece_set, fill_part


def line_order(layers: tuple[LineLayer, ...]) -> Arr | None:
    """In a scene of several parts: the painting order of the lines of `layers` (the visible
    ones, or the hidden ones), part by part (parts in order), each part's kind by kind, as (L, 2) rows (layer, line) into `layers`; None where
    the lines' parts are not known."""
    if not layers or any(len(ly.part) != len(ly.geometry) for ly in layers):
        return None
    rows = np.concatenate([np.stack([np.full(len(ly.geometry), k), np.arange(len(ly.geometry))], axis=1)
                           for k, ly in enumerate(layers)]).astype(np.int64)
    part = np.concatenate([np.asarray(ly.part, dtype=np.int64) for ly in layers])
    out: Arr = rows[np.argsort(part, kind="stable")]
    return out


def merged_fills(fragments: Fragments, keys: Arr) -> tuple[Arr, Arr]:
    """Union fragments by key; returns (keys, geometries) painted far to near."""
    if len(fragments.geometry) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=object)
    uniq, geoms = grouped_union(fragments.geometry, keys, coverage=True)
    # painting order: mean depth of the members, farthest (largest depth) first
    _, inv = np.unique(keys, return_inverse=True)
    depth = np.bincount(inv, weights=fragments.depth) / np.bincount(inv)
    order = np.lexsort((uniq, -depth))
    return uniq[order], geoms[order]


def _alone_member(ukeys: Arr, face_of_key: dict[int, int]) -> Arr:
    """Per merged fill, the fragment painted alone as it (its key in face_of_key), or -1."""
    member = np.full(len(ukeys), -1, dtype=np.int64)
    if face_of_key:
        ak = np.array(sorted(face_of_key))
        pos = np.minimum(np.searchsorted(ak, ukeys), len(ak) - 1)
        hit = ak[pos] == ukeys
        member[hit] = np.array([face_of_key[k] for k in ak.tolist()])[pos[hit]]
    return member


class _FaceGradients:
    """Per fragment (by face ordinal f): the affine shading scalar on the page (end points
    A at s = smin and B at s = smax), whether the face is painted with a gradient (smooth,
    whole, s varies measurably, and its colour visibly changes), and its flat colour (the
    middle colour of its range where its gradient would not show)."""

    def __init__(self, paint: Paint, f: Arr, tri: Arr, whole: Arr, color: Arr, tol: float) -> None:
        self.paint, self.f = paint, f
        ok, self.A, self.B, self.smin, self.smax = affine_on_page(tri, paint.scalar[f])
        self.grad = paint.smooth[f] & whole & ok
        self.flat_color = color
        if self.grad.any():
            g = np.nonzero(self.grad)[0]
            lo, hi, mid = ramp_span(paint, f[g], self.smin[g], self.smax[g])
            unseen = ~(np.abs(hi - lo).max(axis=1) > tol)
            self.flat_color = color.copy()
            self.flat_color[g[unseen]] = mid[unseen]
            self.grad[g[unseen]] = False

    def fill_gradients(self, fills: Arr, member: Arr) -> tuple[_Rows, _Rows]:
        """Gradient rows for fills painted with their member fragment's gradient: those whose
        span holds no knot of their ramp (two stops, the common case, all at once), then the
        rest (a stop at every knot inside)."""
        two = self._two_stop(member)
        lo, hi = rgb24(self.paint_at(member[two], self.smin)), rgb24(self.paint_at(member[two], self.smax))
        i2 = member[two]
        m = len(i2)
        rows2 = (fills[two], np.zeros(m, dtype=np.int64), self.A[i2], self.B[i2], np.full(m, 2),
                 np.tile([0.0, 1.0], m), np.stack([lo, hi], axis=1).reshape(-1))
        offs, cols = [], []
        im = member[~two]
        for i in im.tolist():
            o, c = gradient_stops(self.paint.ramps[self.paint.ramp[self.f[i]]], self.smin[i], self.smax[i])
            offs.append(o)
            cols.append(rgb24(c))
        rowsm = (fills[~two], np.zeros(len(im), dtype=np.int64), self.A[im], self.B[im],
                 np.array([len(o) for o in offs], dtype=np.int64), _cat(offs, np.float64), _cat(cols, np.int64))
        return rows2, rowsm

    def _two_stop(self, member: Arr) -> Arr:
        """Which of these fragments' spans [smin, smax] hold no knot of their ramp inside."""
        rid = self.paint.ramp[self.f[member]]
        out = np.zeros(len(member), dtype=bool)
        for r in distinct(rid):  # a loop over ramps (parts)
            knots = self.paint.ramps[r].knots
            sel = np.nonzero(rid == r)[0]
            i = member[sel]
            inner = (knots[None, :] > self.smin[i, None]) & (knots[None, :] < self.smax[i, None])
            out[sel] = ~inner.any(axis=1)
        return out

    def paint_at(self, member: Arr, s: Arr) -> Arr:
        """Each fragment's ramp at its s (one of smin, smax): (n, 3) RGB."""
        out = np.empty((len(member), 3))
        rid = self.paint.ramp[self.f[member]]
        for r in distinct(rid):
            sel = rid == r
            out[sel] = self.paint.ramps[r](s[member[sel]])
        return out


def _cat(parts: list[Arr], dtype: type) -> Arr:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)


# gradient rows before numbering: (fill n, piece k, start (m, 2), end (m, 2), stop counts (m,),
# stop offsets (S,), stop colours (S,))
_Rows = tuple[Arr, Arr, Arr, Arr, Arr, Arr, Arr]


def _numbered(groups: list[_Rows]) -> tuple[Gradients, Arr]:
    """One gradient table from row groups, in painting order (by fill, then piece); and
    each row's number in it (rows counted through the groups in order)."""
    fill, k, start, end, count, offs, cols = (np.concatenate(col) for col in zip(*groups))
    order = np.lexsort((k, fill))
    count = count.astype(np.int64)
    src = (np.cumsum(count) - count)[order]
    cnt = count[order]
    dst = np.cumsum(cnt) - cnt
    idx = np.repeat(src - dst, cnt) + np.arange(int(cnt.sum()))
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    table = Gradients(start=start[order].reshape(-1, 2).astype(np.float64),
                      end=end[order].reshape(-1, 2).astype(np.float64),
                      stop_offset=offs[idx].astype(np.float64), stop_color=cols[idx].astype(np.int64),
                      first_stop=np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64))
    return table, rank


def affine_on_page(P: Arr, S: Arr) -> tuple[Arr, Arr, Arr, Arr, Arr]:
    """For triangles P (n, 3, 2) with corner values S (n, 3): the affine s(p) on the page as
    gradient end points A (s = min) and B (s = max); `ok` where s varies measurably."""
    A2 = P[:, 1:] - P[:, :1]
    ds = S[:, 1:] - S[:, :1]
    det = A2[:, 0, 0] * A2[:, 1, 1] - A2[:, 0, 1] * A2[:, 1, 0]
    safe = np.where(np.abs(det) > SOLVE_DET, det, 1.0)
    # g solves A2 g = ds
    gx = (ds[:, 0] * A2[:, 1, 1] - ds[:, 1] * A2[:, 0, 1]) / safe
    gy = (A2[:, 0, 0] * ds[:, 1] - A2[:, 1, 0] * ds[:, 0]) / safe
    g = np.stack([gx, gy], axis=1)
    smin, smax = rows_min(S), rows_max(S)
    g2 = np.einsum("ij,ij->i", g, g)
    ok = (np.abs(det) > SOLVE_DET) & (smax - smin > FLAT_SPAN) & (g2 > 0)
    g2 = np.where(ok, g2, 1.0)
    A = P[:, 0] + ((smin - S[:, 0]) / g2)[:, None] * g
    B = P[:, 0] + ((smax - S[:, 0]) / g2)[:, None] * g
    return ok, A, B, smin, smax


def ramp_span(paint: Paint, faces: Arr, smin: Arr, smax: Arr) -> tuple[Arr, Arr, Arr]:
    """Per face: the colour range its ramp covers between smin and smax (componentwise
    min and max over the knots inside and both ends), and the colour at the middle."""
    lo = np.empty((len(faces), 3))
    hi = np.empty((len(faces), 3))
    mid = np.empty((len(faces), 3))
    rid = paint.ramp[faces]
    for r in distinct(rid):  # a loop over ramps (parts), each over all its faces at once
        m = rid == r
        ramp = paint.ramps[r]
        ends = np.stack([ramp(smin[m]), ramp(smax[m])])
        inner = (ramp.knots[None, :] > smin[m, None]) & (ramp.knots[None, :] < smax[m, None])
        kc = ramp.colors[None, :, :]
        big, small = np.where(inner[..., None], kc, -np.inf), np.where(inner[..., None], kc, np.inf)
        lo[m] = np.minimum(ends.min(axis=0), small.min(axis=1))
        hi[m] = np.maximum(ends.max(axis=0), big.max(axis=1))
        mid[m] = (lo[m] + hi[m]) / 2
    return lo, hi, mid


def gradient_stops(ramp: Ramp, smin: float, smax: float) -> tuple[Arr, Arr]:
    """The ramp between smin and smax as stops: offsets (k,) in [0, 1] and RGB (k, 3), at
    both ends and every knot inside."""
    inner = ramp.knots[(ramp.knots > smin) & (ramp.knots < smax)]
    s = np.concatenate([[smin], inner, [smax]])
    return (s - smin) / (smax - smin), ramp(s)


# ------------------------------------------------------------------ soft highlights


def blends(h: Highlight) -> bool:
    """Whether a part's highlight is blended into its fill (and can show at all)."""
    return bool(h.enabled and h.mode == "blend" and h.strength > 0)


def soft_highlights(paint: Paint, f: Arr, face_whole: Arr) -> tuple[Arr, Arr, Arr, Arr]:
    """For fragments of faces f: which are smooth faces in blend mode whose highlight shows
    (peak above half a level), and the highlight's n.h at their corners (clamped at 0),
    exponent and strength."""
    on = np.array([blends(h) for h in paint.highlight] or [False])
    use = paint.smooth[f] & face_whole[f] & on[paint.ramp[f]]
    exps = np.array([h.exponent for h in paint.highlight] or [1.0])[paint.ramp[f]]
    strength = np.array([h.strength for h in paint.highlight] or [0.0])[paint.ramp[f]]
    w = np.maximum(paint.spec[f], 0)
    use &= strength * rows_max(w) ** exps > INVISIBLE_INTENSITY
    return use, w, exps, strength


@frozen
class _HighlightPieces:
    """The highlight pieces of the highlighted fills, fill by fill (each fill's in order):
    fill n, geometry, gradient end points a and b, and the evenly spaced stops (m, samples, 3)."""
    fill: Arr
    geometry: Arr
    a: Arr
    b: Arr
    stops: Arr


def _pieces_by_fill(paint: Paint, face_page: Arr, f: Arr, hi_n: list[int], member: Arr, geoms: Arr,
                    w: Arr, exps: Arr, strength: Arr, tol: float) -> _HighlightPieces:
    """The highlight pieces of the highlighted fills hi_n, made per ramp, then ordered by fill
    (each fill's in the order they were made)."""
    got = [_empty_piece_arrays()]
    hi = np.asarray(hi_n, dtype=np.int64)
    idx = member[hi]
    rid = paint.ramp[f[idx]]
    for r in distinct(rid):
        sel = np.nonzero(rid == r)[0]
        ii = idx[sel]
        k, g, a, b, stops = highlighted_pieces(paint.ramps[r], face_page[f[ii]], paint.scalar[f[ii]], w[ii],
                                               geoms[hi[sel]], exps[ii], strength[ii], tol)
        got.append((hi[sel[k]], g, a, b, stops))
    fill, g, a, b, stops = (np.concatenate(x) for x in zip(*got))
    order = np.argsort(fill, kind="stable")
    fill = fill[order]
    return _HighlightPieces(fill=fill, geometry=g[order], a=a[order], b=b[order], stops=stops[order])


def _empty_piece_arrays() -> tuple[Arr, Arr, Arr, Arr, Arr]:
    """No highlight pieces, as the arrays (owner, geometry, a, b, stops) that hold them."""
    return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=object), np.zeros((0, 2)), np.zeros((0, 2)),
            np.zeros((0, HIGHLIGHT_SAMPLES, 3)))


def _piece_gradients(pieces: _HighlightPieces) -> _Rows:
    """Gradient rows of the highlight pieces: their evenly spaced stops, thinned by
    thin_stops."""
    m = len(pieces.fill)
    if m == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z, np.zeros((0, 2)), np.zeros((0, 2)), z, np.zeros(0), z
    st = pieces.stops  # (m, samples, 3)
    keep = thin_stops(st, STOP_TOLERANCE)
    rows, cols = np.nonzero(keep)  # per piece, in offset order
    offsets = np.linspace(0, 1, st.shape[1])[cols]
    return (pieces.fill, place_in_fill(pieces.fill), pieces.a.astype(float), pieces.b.astype(float), keep.sum(axis=1), offsets,
            rgb24(st[rows, cols]))


def _affine_grads(tri: Arr, values: Arr) -> tuple[Arr, Arr]:
    """Gradients on the page (n, 2) and centroid values (n,) of affine corner values."""
    T = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=1)  # rows: edges
    rhs = values[:, 1:] - values[:, :1]
    det = T[:, 0, 0] * T[:, 1, 1] - T[:, 0, 1] * T[:, 1, 0]
    det = np.where(np.abs(det) > SOLVE_DET, det, 1.0)
    gx = (rhs[:, 0] * T[:, 1, 1] - rhs[:, 1] * T[:, 0, 1]) / det
    gy = (T[:, 0, 0] * rhs[:, 1] - T[:, 1, 0] * rhs[:, 0]) / det
    return np.stack([gx, gy], axis=1), values.mean(axis=1)


class _Blended:
    """A ramp's tone with the blended highlight, I + s (1 - I), s = strength max(0, w)^exponent,
    for n triangles whose tone scalar t and highlight cosine w are affine on the page."""

    def __init__(self, ramp: Ramp, tri: Arr, S: Arr, W: Arr, exponent: Arr, strength: Arr) -> None:
        self.ramp, self.tri = ramp, tri
        self.gt, self.tc = _affine_grads(tri, S)
        self.gw, self.wc = _affine_grads(tri, W)
        self.ex, self.st = exponent[:, None], strength[:, None]
        self.centre = tri.mean(axis=1)

    def colour(self, t: Arr, w: Arr) -> Arr:
        """RGB (n, k, 3) at tone scalars t and cosines w (n, k)."""
        tone = self.ramp(t)
        sp = self.st * np.maximum(0.0, w) ** self.ex
        out: Arr = np.clip(tone + sp[..., None] * (1 - tone), 0, 1)
        return out

    def at(self, pts: Arr) -> Arr:
        """RGB (n, k, 3) at page points (n, k, 2) of each triangle's plane."""
        rel = pts - self.centre[:, None]
        return self.colour(self.tc[:, None] + np.einsum("nkj,nj->nk", rel, self.gt),
                           self.wc[:, None] + np.einsum("nkj,nj->nk", rel, self.gw))

    def steepest(self) -> Arr:
        """Unit directions (n, 2) in which the colour's luminance changes fastest at the
        centroid (the tone's, then the highlight's, then x where it does not change)."""
        lum = np.array([0.2126, 0.7152, 0.0722])
        h = DIFF_STEP
        T, Wv = self.tc[:, None], self.wc[:, None]
        dLdt = ((self.colour(T + h, Wv) - self.colour(T - h, Wv)) @ lum)[:, 0] / (2 * h)
        dLdw = ((self.colour(T, Wv + h) - self.colour(T, Wv - h)) @ lum)[:, 0] / (2 * h)
        d = dLdt[:, None] * self.gt + dLdw[:, None] * self.gw
        weak = np.linalg.norm(d, axis=1) < WEAK_GRADIENT
        d[weak] = self.gw[weak]
        d[np.linalg.norm(d, axis=1) < WEAK_GRADIENT] = [1.0, 0.0]
        out: Arr = d / np.linalg.norm(d, axis=1, keepdims=True)
        return out


def highlighted_gradients(ramp: Ramp, tri: Arr, S: Arr, Wc: Arr, exponent: Arr, strength: Arr,
                          samples: int = HIGHLIGHT_SAMPLES) -> tuple[Arr, Arr, Arr, Arr]:
    """Triangles' tone with the blended highlight as one linear gradient each.

    Tone and highlight vary along different directions, so no single linear gradient is
    exact: each runs along the direction in which the colour's luminance changes fastest at
    the centroid (the linearisation of the colour), with tone and highlight both evaluated
    at every sample. Returns end points a, b (n, 2), stops (n, samples, 3) and the largest
    colour error at the corners, edge midpoints and centroid (n,), all vectorised."""
    bl = _Blended(ramp, tri, S, Wc, exponent, strength)
    d, centre = bl.steepest(), bl.centre
    u = np.einsum("nkj,nj->nk", tri - centre[:, None], d)
    a = centre + rows_min(u)[:, None] * d
    b = centre + rows_max(u)[:, None] * d
    k = np.linspace(0.0, 1.0, samples)
    stops = bl.at(a[:, None] + k[None, :, None] * (b - a)[:, None])
    probe = np.concatenate([tri, (tri + np.roll(tri, -1, axis=1)) / 2, centre[:, None]], axis=1)
    exact = bl.at(probe)
    ab = b - a
    off = np.clip(np.einsum("nkj,nj->nk", probe - a[:, None], ab) / np.maximum(np.einsum("nj,nj->n", ab, ab), TINY)[:, None], 0, 1)
    # piecewise-linear interpolation of the stops at the probes' offsets
    pos = off * (samples - 1)
    lo = np.minimum(pos.astype(int), samples - 2)
    fr = (pos - lo)[..., None]
    s0 = take_rows(stops, lo)
    s1 = take_rows(stops, lo + 1)
    err = np.abs(exact - (s0 + fr * (s1 - s0))).max(axis=(1, 2))
    return a, b, stops, err


def thin_stops(stops: Arr, tol: float) -> Arr:
    """Which of the evenly spaced stops (m, n, 3) to keep: greedily drop an interior stop
    while linear interpolation from the last kept stop to the next one reproduces every
    stop in between within `tol` (both ends kept). Most highlight gradients need only a
    few. Vectorised over the m gradients; the loop runs over the n stops, and step k looks
    only at stops 1..k (those that may lie between)."""
    m, n, _ = stops.shape
    offs = np.linspace(0.0, 1.0, n)
    keep = np.zeros((m, n), dtype=bool)
    keep[:, 0] = keep[:, -1] = True
    last = np.zeros(m, dtype=np.int64)
    rows = np.arange(m)
    j = np.arange(n)
    for k in range(1, n - 1):
        # can the span from the last kept stop to k + 1 skip every stop in between?
        base = stops[rows, last]
        u = (offs[None, 1:k + 1] - offs[last][:, None]) / (offs[k + 1] - offs[last])[:, None]
        interp = base[:, None, :] + u[..., None] * (stops[:, k + 1] - base)[:, None, :]
        between = j[None, 1:k + 1] > last[:, None]
        err = np.where(between[..., None], np.abs(interp - stops[:, 1:k + 1]), 0.0).max(axis=(1, 2))
        need = err > tol
        keep[need, k] = True
        last[need] = k
    return keep


def split4(tri: Arr, S: Arr, W: Arr) -> tuple[Arr, Arr, Arr]:
    """Midpoint subdivision of triangles (n, 3, 2) and their affine corner values: 4n."""
    m = (tri + np.roll(tri, -1, axis=1)) / 2  # m0 = (0,1), m1 = (1,2), m2 = (2,0)
    idx = np.array([(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)])
    P = np.concatenate([tri, m], axis=1)[:, idx]  # (n, 4, 3, 2)
    out = []
    for v in (S, W):
        ext = np.concatenate([v, (v + np.roll(v, -1, axis=1)) / 2], axis=1)
        out.append(ext[:, idx].reshape(-1, 3))
    return P.reshape(-1, 3, 2), out[0], out[1]


def highlighted_pieces(ramp: Ramp, tri: Arr, S: Arr, W: Arr, geoms: Arr, exponent: Arr,
                       strength: Arr, tol: float, depth: int = PIECE_DEPTH) -> tuple[Arr, Arr, Arr, Arr, Arr]:
    """For n faces: pieces covering each face's geometry, its triangle split (vectorised,
    level by level) while the approximation error exceeds `tol`, at most `depth` times, as
    arrays (face k, geometry, a, b, stops), level by level."""
    owner = np.arange(len(tri))
    out: list[tuple[Arr, Arr, Arr, Arr, Arr]] = [_empty_piece_arrays()]
    for level in range(depth + 1):
        if len(tri) == 0:
            break
        a, b, stops, err = highlighted_gradients(ramp, tri, S, W, exponent, strength)
        done = (err <= tol) | (level == depth)
        out.append((owner[done], np.asarray(geoms, dtype=object)[done], a[done], b[done], stops[done]))
        split = ~done
        if not split.any():
            break
        tri, S, W = split4(tri[split], S[split], W[split])
        owner = np.repeat(owner[split], 4)
        exponent, strength = np.repeat(exponent[split], 4), np.repeat(strength[split], 4)
        parent = np.repeat(np.array([polygonal(g) for g in geoms[split]], dtype=object), 4)
        geoms = shapely.intersection(parent, triangle_polygons(tri), grid_size=GRID)
        keep = shapely.area(geoms) > MIN_PIECE_PX2
        tri, S, W, owner, exponent, strength, geoms = (x[keep] for x in (tri, S, W, owner, exponent, strength, geoms))
    k, g, a, b, stops = (np.concatenate(x) for x in zip(*out))
    return k, g, a, b, stops


# ------------------------------------------------------------------ crisp highlights


def highlight_threshold(exponent: float, strength: float, threshold: float) -> float | None:
    """The cosine n.h above which strength * (n.h)^exponent >= threshold (None: never)."""
    if strength <= 0 or threshold > strength:
        return None
    return float((threshold / strength) ** (1.0 / exponent)) if threshold > 0 else 0.0


def highlight_shapes(paint: Paint, f: Arr, geometry: Arr, face_page: Arr, face_whole: Arr) -> Any:
    """Crisp highlight regions: where the (interpolated) n.h passes each part's threshold,
    clipped to the visible fragments (their face ordinals f and geometries), as one geometry
    (None: nowhere). n.h is affine on the page across a face, so the region is one
    half-plane per face."""
    from vecillus.clip import clip_halfspace
    from vecillus.geom import polygons_from_padded

    per_ramp = []
    for h in paint.highlight:
        c = highlight_threshold(h.exponent, h.strength, h.threshold) if h.enabled and h.mode == "shape" else None
        per_ramp.append(np.nan if c is None else c)
    cut = np.asarray(per_ramp, dtype=float)[paint.ramp[f]]
    w = paint.spec[f]
    hit = np.isfinite(cut) & (rows_max(w) >= cut)
    if not hit.any():
        return None
    f, w, cut, geo = f[hit], w[hit], cut[hit], geometry[hit]
    whole = face_whole[f] & paint.smooth[f]
    regions = np.empty(len(f), dtype=object)
    # flat faces (or cut ones): all or nothing at the mean cosine
    flat = ~whole
    regions[flat] = np.where(w[flat].mean(axis=1) >= cut[flat], geo[flat], None)
    if whole.any():
        V, n = clip_halfspace(face_page[f[whole]], np.full(whole.sum(), 3), w[whole] - cut[whole][:, None])
        halves = np.full(whole.sum(), None, dtype=object)
        ok = n >= 3
        halves[ok] = polygons_from_padded(V[ok], n[ok])
        regions[whole] = shapely.intersection(geo[whole], halves, grid_size=GRID)
    regions = regions[~shapely.is_missing(regions)]
    if len(regions) == 0:
        return None
    u = shapely.union_all(regions, grid_size=GRID)
    return None if u.is_empty else u
