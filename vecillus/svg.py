"""SVG output: one <g> per layer in painting order, stable ids and classes.

Fills: flat fragments of one colour are merged into one path (fewer, larger paths and no
seams inside them); a smooth face whose colour visibly changes is one path with its own
exact linear gradient. Paths are painted far to near. The anti-aliasing seams between
paths are closed by a stroke in each path's own paint, 1 device pixel wide
(page.seam_width): it reaches half a pixel into the neighbour, so along a shared edge the
two fills together cover every pixel and no background shows between them; because paths
are painted far to near, a stroke that spills across an occlusion boundary is covered by
the nearer fill, so no hidden colour shows through. Coordinates are rounded to
`page.precision` decimals of a px.

The whole document is written here as text, in the markup svgwrite wrote (attributes sorted
by name, `<x ... />` for empty elements): building one svgwrite element per path cost ~15 us
and dominated the run time at 100k faces, and importing svgwrite alone cost ~0.04 s of every
run's start-up (issue 9).
"""

from __future__ import annotations

import numpy as np
import shapely

from vecillus.geom import GRID, grouped_union, polygonal, triangle_polygons
from vecillus.lines import KINDS
from vecillus.paint import affine_on_page, gradient_stops, highlight_shapes, ramp_span


def hex_color(rgb):
    r, g, b = (int(round(float(c) * 255)) for c in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def hex_colors(rgb):
    q = np.clip(np.round(np.asarray(rgb) * 255), 0, 255).astype(np.int64)
    return q[:, 0] << 16 | q[:, 1] << 8 | q[:, 2]


def _rounded(xy, precision):
    return (np.round(xy, precision) + 0.0).ravel().tolist()  # + 0.0: no "-0.00"


def path_strings(geoms, precision):
    """SVG path data for an array of (Multi)Polygons: every ring 'Mx,y x,y ... Z'.

    All coordinates are formatted by one %-operation over one template. Polygons and
    MultiPolygons are read by to_ragged_array (no shapely object per part or ring);
    anything else (collections that overlays leave) by _path_strings_by_parts."""
    geoms = np.asarray(geoms, dtype=object)
    G = len(geoms)
    if G == 0:
        return []
    try:
        typ, coords, offsets = shapely.to_ragged_array(geoms)
    except ValueError:
        return _path_strings_by_parts(geoms, precision)
    if typ == shapely.GeometryType.POLYGON:
        ring_off, geom_off = offsets
        ring_geom = np.repeat(np.arange(G), np.diff(geom_off))
    elif typ == shapely.GeometryType.MULTIPOLYGON:
        ring_off, poly_off, geom_off = offsets
        ring_geom = np.repeat(np.repeat(np.arange(G), np.diff(geom_off)), np.diff(poly_off))
    else:
        return _path_strings_by_parts(geoms, precision)
    n_ring = np.diff(ring_off) - 1  # each ring's closing point is dropped
    mask = np.ones(len(coords), dtype=bool)
    mask[ring_off[1:] - 1] = False
    pair = f"%.{precision}f,%.{precision}f"
    # one template per ring, preceded by a separator for each geometry it starts
    gaps = np.diff(np.concatenate([[0], ring_geom])).tolist()
    cache, tpl = {}, []
    for k, gap in zip(n_ring.tolist(), gaps):
        t = cache.get((k, gap))
        if t is None:
            t = cache[(k, gap)] = "\x00" * gap + "M" + " ".join([pair] * k) + "Z"
        tpl.append(t)
    tail = G - 1 - (int(ring_geom[-1]) if len(ring_geom) else 0)
    text = ("".join(tpl) + "\x00" * tail) % tuple(_rounded(coords[mask], precision))
    return text.split("\x00")


def _path_strings_by_parts(geoms, precision):
    """path_strings for any geometries: their polygon parts (zero-area overlay by-products
    dropped)."""
    polys, pidx = shapely.get_parts(geoms, return_index=True)
    keep = shapely.get_type_id(polys) == 3  # polygons only: drop zero-area overlay by-products
    polys, pidx = polys[keep], pidx[keep]
    rings, ridx = shapely.get_rings(polys, return_index=True)
    xy, cidx = shapely.get_coordinates(rings, return_index=True)
    n_ring = np.bincount(cidx, minlength=len(rings)) - 1  # drop each ring's closing point
    last = np.cumsum(n_ring + 1) - 1
    mask = np.ones(len(xy), dtype=bool)
    mask[last] = False
    xy = xy[mask]
    pair = f"%.{precision}f,%.{precision}f"
    ring_tpl = ["M" + " ".join([pair] * int(k)) + "Z" for k in n_ring.tolist()]
    owner = pidx[ridx]
    per_geom = [[] for _ in range(len(geoms))]
    for g, t in zip(owner.tolist(), ring_tpl):
        per_geom[g].append(t)
    text = "\x00".join("".join(p) for p in per_geom) % tuple(_rounded(xy, precision))
    return text.split("\x00")


def line_strings(lines, precision):
    """SVG path data 'Mx,y x,y ...' for LineStrings."""
    if not lines:
        return []
    xy, idx = shapely.get_coordinates(np.asarray(lines, dtype=object), return_index=True)
    n = np.bincount(idx, minlength=len(lines))
    pair = f"%.{precision}f,%.{precision}f"
    tpl = "\x00".join("M" + " ".join([pair] * int(k)) for k in n.tolist())
    return (tpl % tuple(_rounded(xy, precision))).split("\x00")


def merged_fills(fragments, keys):
    """Union fragments by key; returns (keys, geometries) painted far to near."""
    if len(fragments.geometry) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=object)
    uniq, geoms = grouped_union(fragments.geometry, keys, coverage=True)
    # painting order: mean depth of the members, farthest (largest depth) first
    _, inv = np.unique(keys, return_inverse=True)
    depth = np.bincount(inv, weights=fragments.depth) / np.bincount(inv)
    order = np.lexsort((uniq, -depth))
    return uniq[order], geoms[order]


def _gradient(gid, a, b, stops, prec):
    """A userSpaceOnUse linearGradient; stops are (offset, "#rrggbb", opacity or None)."""
    f = f"%.{prec + 1}f"
    head = (f'<linearGradient gradientUnits="userSpaceOnUse" id="{gid}" x1="{f % a[0]}" x2="{f % b[0]}" '
            f'y1="{f % a[1]}" y2="{f % b[1]}">')
    body = "".join(f'<stop offset="{o:.5g}" stop-color="{c}" />' if op is None else
                   f'<stop offset="{o:.5g}" stop-color="{c}" stop-opacity="{op:.4f}" />'
                   for o, c, op in stops)
    return head + body + "</linearGradient>"


def _two_stop_gradients(paint, f, grad, smin, smax):
    """The gradients whose span holds no knot of their ramp (the common case: two stops, the
    ramp at both ends), computed for all of them at once: (fragment indices, start colour,
    end colour as 0xrrggbb)."""
    idx = np.nonzero(grad)[0]
    rid = paint.ramp[f[idx]]
    sel_all, lo_all, hi_all = [], [], []
    for r in np.unique(rid):  # a loop over ramps (parts)
        ramp = paint.ramps[r]
        sel = idx[rid == r]
        inner = ((ramp.knots[None, :] > smin[sel, None]) & (ramp.knots[None, :] < smax[sel, None])).any(axis=1)
        sel = sel[~inner]
        sel_all.append(sel)
        lo_all.append(hex_colors(ramp(smin[sel])))
        hi_all.append(hex_colors(ramp(smax[sel])))
    if not sel_all:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(sel_all), np.concatenate(lo_all), np.concatenate(hi_all)


def _two_stop_markup(gid, A, B, lo, hi, prec):
    """_gradient's markup for many two-stop gradients at once (one %-format over one
    template): gradient numbers gid, end points A, B (n, 2), colours lo, hi (0xrrggbb)."""
    if len(gid) == 0:
        return []
    c = f"%.{prec + 1}f"
    tpl = (f'<linearGradient gradientUnits="userSpaceOnUse" id="g%d" x1="{c}" x2="{c}" y1="{c}" '
           f'y2="{c}"><stop offset="0" stop-color="#%06x" /><stop offset="1" stop-color="#%06x" />'
           '</linearGradient>')
    cols = [np.asarray(gid).tolist(), A[:, 0].tolist(), B[:, 0].tolist(), A[:, 1].tolist(), B[:, 1].tolist(),
            np.asarray(lo).tolist(), np.asarray(hi).tolist()]
    return ("\x00".join([tpl] * len(gid)) % tuple(v for row in zip(*cols) for v in row)).split("\x00")


def _piece_markup(flat_pieces, prec, seam_on):
    """{fill n: (paths, gradient definitions)} for the highlight pieces [(n, k, (geometry,
    a, b, stops))]: piece k of fill n is path fill-n-k painted with gradient g<n>-<k> (k = 0
    without the suffix); the stops thinned by _thin_stops. Path data, gradient heads and
    stops are each formatted in one pass over all pieces."""
    if not flat_pieces:
        return {}
    d = path_strings(np.array([p[0] for _, _, p in flat_pieces], dtype=object), prec)
    st = np.stack([p[3] for _, _, p in flat_pieces])  # (m, samples, 3)
    hx = hex_colors(st.reshape(-1, 3)).reshape(st.shape[:2])
    keep = _thin_stops(st, 0.5 / 255)
    stop_tpl = [f'<stop offset="{o:.5g}" stop-color="#%06x" />' for o in np.linspace(0, 1, st.shape[1]).tolist()]
    rows, cols = np.nonzero(keep)  # per piece, in offset order
    stops = [stop_tpl[c] % h for c, h in zip(cols.tolist(), hx[rows, cols].tolist())]
    bounds = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).tolist()
    suffix = [f"{n}-{k}" if k else f"{n}" for n, k, _ in flat_pieces]
    A = np.array([p[1] for _, _, p in flat_pieces], dtype=float)
    B = np.array([p[2] for _, _, p in flat_pieces], dtype=float)
    c = f"%.{prec + 1}f"
    head = f'<linearGradient gradientUnits="userSpaceOnUse" id="g%s" x1="{c}" x2="{c}" y1="{c}" y2="{c}">'
    values = zip(suffix, A[:, 0].tolist(), B[:, 0].tolist(), A[:, 1].tolist(), B[:, 1].tolist())
    heads = ("\x00".join([head] * len(suffix)) % tuple(v for row in values for v in row)).split("\x00")
    out = {}
    for j, (n, _, _) in enumerate(flat_pieces):
        paths, gdefs = out.setdefault(n, ([], []))
        gdefs.append(heads[j] + "".join(stops[bounds[j]:bounds[j + 1]]) + "</linearGradient>")
        ref = f"url(#g{suffix[j]})"
        stroke = f' stroke="{ref}"' if seam_on else ""
        paths.append(f'<path class="fill" d="{d[j]}" fill="{ref}" id="fill-{suffix[j]}"{stroke} />')
    return {n: ("".join(p), "".join(g)) for n, (p, g) in out.items()}


def _fill_paths(ill, seam, prec, defs):
    """Fill-layer markup: flat fragments merged by colour, visible gradients one per face."""
    fr, paint = ill.fragments, ill.paint
    f = fr.ordinal
    ok, A, B, smin, smax = affine_on_page(ill.face_page[f], paint.scalar[f])
    grad = paint.smooth[f] & ill.face_whole[f] & ok
    flat_color = fr.color
    if grad.any():
        # gradients only where the colour visibly changes across the face
        lo, hi, mid = ramp_span(paint, f[grad], smin[grad], smax[grad])
        visible = np.abs(hi - lo).max(axis=1) > 2 * ill.style.page.gradient_tolerance / 255
        flat_color = flat_color.copy()
        g = np.nonzero(grad)[0]
        flat_color[g[~visible]] = mid[~visible]
        grad[g[~visible]] = False
    soft, w, exps, strength = _soft_highlights(ill)
    tol = 2 * ill.style.page.gradient_tolerance / 255
    # faces with a gradient or a highlight are painted alone; the rest merge by colour
    alone = grad | soft
    keys = np.where(alone, (1 << 24) + f, hex_colors(flat_color))
    face_of_key = dict(zip(keys[alone].tolist(), np.nonzero(alone)[0].tolist()))
    ukeys, geoms = merged_fills(fr, keys)
    # all highlighted faces' gradients at once, per ramp
    pieces = {}
    hi_n = [n for n, key in enumerate(ukeys.tolist()) if key in face_of_key and soft[face_of_key[key]]]
    if hi_n:
        idx = np.array([face_of_key[ukeys[n]] for n in hi_n])
        rid = paint.ramp[f[idx]]
        for r in np.unique(rid):
            sel = np.nonzero(rid == r)[0]
            ii = idx[sel]
            for k, g, a, b, stops in _highlighted_pieces(
                    paint.ramps[r], ill.face_page[f[ii]], paint.scalar[f[ii]], w[ii],
                    geoms[np.array(hi_n)[sel]], exps[ii], strength[ii], tol):
                pieces.setdefault(hi_n[sel[k]], []).append((g, a, b, stops))
    # one markup string per merged fill n (a highlighted face: one path per piece) and its
    # gradient definitions, in the order of n
    N = len(ukeys)
    d_all = path_strings(geoms, prec)
    face = np.full(N, -1, dtype=np.int64)  # the fragment painted alone as fill n, or -1
    if face_of_key:
        ak = np.array(sorted(face_of_key))
        pos = np.minimum(np.searchsorted(ak, ukeys), len(ak) - 1)
        hit = ak[pos] == ukeys
        face[hit] = np.array([face_of_key[k] for k in ak.tolist()])[pos[hit]]
    alone_n = face >= 0
    grad_n = np.zeros(N, dtype=bool)
    grad_n[alone_n] = grad[face[alone_n]]
    hl = np.zeros(N, dtype=bool)
    hl[list(pieces)] = True
    grad_n &= ~hl
    refs = np.empty(N, dtype=object)
    m = ~alone_n
    refs[m] = [f"#{k:06x}" for k in ukeys[m].tolist()]
    m = alone_n & ~grad_n
    refs[m] = [f"#{k:06x}" for k in hex_colors(flat_color[face[m]]).tolist()]
    gn = np.nonzero(grad_n)[0]
    refs[gn] = [f"url(#g{n})" for n in gn.tolist()]
    row_defs = [""] * N
    two_idx, two_lo, two_hi = _two_stop_gradients(paint, f, grad, smin, smax)
    is_two = np.zeros(len(f), dtype=bool)
    is_two[two_idx] = True
    gi = face[gn]
    two = is_two[gi]
    col = np.full(len(f), -1, dtype=np.int64)
    col[two_idx] = np.arange(len(two_idx))
    k2 = col[gi[two]]
    for n, mk in zip(gn[two].tolist(), _two_stop_markup(gn[two], A[gi[two]], B[gi[two]], two_lo[k2], two_hi[k2], prec)):
        row_defs[n] = mk
    for n, i in zip(gn[~two].tolist(), gi[~two].tolist()):
        stops = gradient_stops(paint.ramps[paint.ramp[f[i]]], smin[i], smax[i])
        row_defs[n] = _gradient(f"g{n}", A[i], B[i], [(o, hex_color(c), None) for o, c in stops], prec)
    seam_on = seam > 0
    out = [f'<path class="fill" d="{d}" fill="{r}" id="fill-{n}" stroke="{r}" />' if seam_on else
           f'<path class="fill" d="{d}" fill="{r}" id="fill-{n}" />' for n, (d, r) in enumerate(zip(d_all, refs.tolist()))]
    flat_pieces = [(n, k, p) for n in sorted(pieces) for k, p in enumerate(pieces[n])]
    for n, (markup, gdefs) in _piece_markup(flat_pieces, prec, seam_on).items():
        out[n], row_defs[n] = markup, gdefs
    defs.extend(x for x in row_defs if x)
    return out


def _soft_highlights(ill):
    """Smooth faces in blend mode whose highlight shows (peak above half a level), and the
    highlight's n.h at their corners with exponent and strength per fragment."""
    fr, paint = ill.fragments, ill.paint
    f = fr.ordinal
    on = np.array([h[0] and h[1] == "blend" and h[3] > 0 for h in paint.highlight] or [False])
    use = paint.smooth[f] & ill.face_whole[f] & on[paint.ramp[f]]
    exps = np.array([h[2] for h in paint.highlight] or [1.0])[paint.ramp[f]]
    strength = np.array([h[3] for h in paint.highlight] or [0.0])[paint.ramp[f]]
    w = np.maximum(paint.spec[f], 0)
    use &= strength * w.max(axis=1) ** exps > 0.5 / 255
    return use, w, exps, strength


def _affine_grads(tri, values):
    """Gradients on the page (n, 2) and centroid values (n,) of affine corner values."""
    T = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=1)  # rows: edges
    rhs = values[:, 1:] - values[:, :1]
    det = T[:, 0, 0] * T[:, 1, 1] - T[:, 0, 1] * T[:, 1, 0]
    det = np.where(np.abs(det) > 1e-300, det, 1.0)
    gx = (rhs[:, 0] * T[:, 1, 1] - rhs[:, 1] * T[:, 0, 1]) / det
    gy = (T[:, 0, 0] * rhs[:, 1] - T[:, 1, 0] * rhs[:, 0]) / det
    return np.stack([gx, gy], axis=1), values.mean(axis=1)


def _highlighted_gradients(ramp, tri, S, Wc, exponent, strength, samples=12):
    """Triangles' tone with the blended highlight, I + s (1 - I), as one linear gradient each.

    Tone and highlight vary along different directions, so no single linear gradient is
    exact: each runs along the direction in which the colour's luminance changes fastest at
    the centroid (the linearisation of the colour), with tone and highlight both evaluated
    at every sample. Returns end points a, b (n, 2), stops (n, samples, 3) and the largest
    colour error at the corners, edge midpoints and centroid (n,), all vectorised."""
    gt, tc = _affine_grads(tri, S)
    gw, wc = _affine_grads(tri, Wc)
    ex, st = exponent[:, None], strength[:, None]

    def colour(t, w):  # t, w: (n, k)
        tone = ramp(t)
        sp = st * np.maximum(0.0, w) ** ex
        return np.clip(tone + sp[..., None] * (1 - tone), 0, 1)

    lum = np.array([0.2126, 0.7152, 0.0722])
    h = 1e-4
    T, Wv = tc[:, None], wc[:, None]
    dLdt = ((colour(T + h, Wv) - colour(T - h, Wv)) @ lum)[:, 0] / (2 * h)
    dLdw = ((colour(T, Wv + h) - colour(T, Wv - h)) @ lum)[:, 0] / (2 * h)
    d = dLdt[:, None] * gt + dLdw[:, None] * gw
    weak = np.linalg.norm(d, axis=1) < 1e-12
    d[weak] = gw[weak]
    d[np.linalg.norm(d, axis=1) < 1e-12] = [1.0, 0.0]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centre = tri.mean(axis=1)
    u = np.einsum("nkj,nj->nk", tri - centre[:, None], d)
    a = centre + u.min(axis=1)[:, None] * d
    b = centre + u.max(axis=1)[:, None] * d
    k = np.linspace(0.0, 1.0, samples)
    pts = a[:, None] + k[None, :, None] * (b - a)[:, None]
    rel = pts - centre[:, None]
    stops = colour(tc[:, None] + np.einsum("nkj,nj->nk", rel, gt), wc[:, None] + np.einsum("nkj,nj->nk", rel, gw))
    probe = np.concatenate([tri, (tri + np.roll(tri, -1, axis=1)) / 2, centre[:, None]], axis=1)
    prel = probe - centre[:, None]
    exact = colour(tc[:, None] + np.einsum("nkj,nj->nk", prel, gt), wc[:, None] + np.einsum("nkj,nj->nk", prel, gw))
    ab = b - a
    off = np.clip(np.einsum("nkj,nj->nk", probe - a[:, None], ab) / np.maximum(np.einsum("nj,nj->n", ab, ab), 1e-300)[:, None], 0, 1)
    # piecewise-linear interpolation of the stops at the probes' offsets
    pos = off * (samples - 1)
    lo = np.minimum(pos.astype(int), samples - 2)
    fr = (pos - lo)[..., None]
    s0 = np.take_along_axis(stops, lo[..., None], axis=1)
    s1 = np.take_along_axis(stops, lo[..., None] + 1, axis=1)
    err = np.abs(exact - (s0 + fr * (s1 - s0))).max(axis=(1, 2))
    return a, b, stops, err


def _thin_stops(stops, tol):
    """Which of the evenly spaced stops (m, n, 3) to keep: greedily drop an interior stop
    while linear interpolation from the last kept stop to the next one reproduces every
    stop in between within `tol` (both ends kept). Most highlight gradients need only a
    few. Vectorised over the m gradients; the loop runs over the n stops."""
    m, n, _ = stops.shape
    offs = np.linspace(0.0, 1.0, n)
    keep = np.zeros((m, n), dtype=bool)
    keep[:, 0] = keep[:, -1] = True
    last = np.zeros(m, dtype=np.int64)
    rows = np.arange(m)
    j = np.arange(n)
    for k in range(1, n - 1):
        # can the span from the last kept stop to k + 1 skip every stop in between?
        u = (offs[None, :] - offs[last][:, None]) / (offs[k + 1] - offs[last])[:, None]
        interp = stops[rows, last][:, None, :] + u[..., None] * (stops[:, k + 1] - stops[rows, last])[:, None, :]
        between = (j[None, :] > last[:, None]) & (j[None, :] <= k)
        err = np.where(between[..., None], np.abs(interp - stops), 0.0).max(axis=(1, 2))
        need = err > tol
        keep[need, k] = True
        last[need] = k
    return keep


def _split4(tri, S, W):
    """Midpoint subdivision of triangles (n, 3, 2) and their affine corner values: 4n."""
    m = (tri + np.roll(tri, -1, axis=1)) / 2  # m0 = (0,1), m1 = (1,2), m2 = (2,0)
    idx = np.array([(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)])
    P = np.concatenate([tri, m], axis=1)[:, idx]  # (n, 4, 3, 2)
    out = []
    for v in (S, W):
        ext = np.concatenate([v, (v + np.roll(v, -1, axis=1)) / 2], axis=1)
        out.append(ext[:, idx].reshape(-1, 3))
    return P.reshape(-1, 3, 2), out[0], out[1]


def _highlighted_pieces(ramp, tri, S, W, geoms, exponent, strength, tol, depth=2):
    """For n faces: [(face k, geometry, a, b, stops)] covering each face's geometry, its
    triangle split (vectorised, level by level) while the approximation error exceeds `tol`,
    at most `depth` times."""
    owner = np.arange(len(tri))
    out = []
    for level in range(depth + 1):
        if len(tri) == 0:
            break
        a, b, stops, err = _highlighted_gradients(ramp, tri, S, W, exponent, strength)
        done = (err <= tol) | (level == depth)
        out += [(int(o), g, a[k], b[k], stops[k]) for k, (o, g) in
                enumerate(zip(owner, geoms)) if done[k]]
        split = ~done
        if not split.any():
            break
        tri, S, W = _split4(tri[split], S[split], W[split])
        owner = np.repeat(owner[split], 4)
        exponent, strength = np.repeat(exponent[split], 4), np.repeat(strength[split], 4)
        parent = np.repeat(np.array([polygonal(g) for g in geoms[split]], dtype=object), 4)
        geoms = shapely.intersection(parent, triangle_polygons(tri), grid_size=GRID)
        keep = shapely.area(geoms) > 1e-9
        tri, S, W, owner, exponent, strength, geoms = (x[keep] for x in (tri, S, W, owner, exponent, strength, geoms))
    return out


def _highlight_shape_paths(ill, prec):
    """Crisp highlight regions (highlight.mode: shape), one white path."""
    shapes = highlight_shapes(ill.paint, ill.fragments, ill.face_page, ill.face_whole)
    if shapes is None:
        return []
    d = path_strings([shapes], prec)[0]
    return [f'<path class="highlight shape" d="{d}" fill="#ffffff" id="highlight-shapes" />']


def precision_of(setting, page):
    """Decimals of the coordinates: 'auto' keeps rounding within 1e-5 of the page diagonal."""
    if setting != "auto":
        return int(setting)
    diag = float(np.hypot(page.width, page.height))
    return int(min(6, max(0, np.ceil(-np.log10(2e-5 * diag)))))


_NAMESPACES = {"xmlns": "http://www.w3.org/2000/svg", "xmlns:ev": "http://www.w3.org/2001/xml-events",
               "xmlns:xlink": "http://www.w3.org/1999/xlink"}
_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "\r": "&#13;",
                          "\n": "&#10;", "\t": "&#09;"})


def _attrs(attrs):
    """' name="value"' for each attribute, as svgwrite wrote them: sorted by name, values by
    str(), empty ones left out, escaped as xml.etree escapes attribute values."""
    out = []
    for name, value in sorted(attrs.items()):
        value = "" if value is None else str(value)
        if value:
            out.append(f' {name}="{value.translate(_ESCAPES)}"')
    return "".join(out)


@np.errstate(all="ignore")  # as `vecillus.render`: no numpy warning reaches stderr
def to_svg(ill, device_scale=1.0):
    """The SVG text; `device_scale` is device pixels per px, to size the seam strokes."""
    style = ill.style
    page = ill.page
    prec = precision_of(style.page.precision, page)
    root = {"width": page.attr(page.width), "height": page.attr(page.height), "baseProfile": "full",
            "version": "1.1", **_NAMESPACES, "class": "vecillus",
            "viewBox": ",".join(str(v) for v in (0, 0, round(page.width, 6), round(page.height, 6)))}
    body = []

    def layer(attrs, markup):
        body.append(f"<g{_attrs(attrs)}>{''.join(markup)}</g>")

    defs = []
    if ill.face_ids:
        root["shape-rendering"] = "crispEdges"
        fr = ill.fragments
        keys, geoms = grouped_union(fr.geometry, fr.face + 1, coverage=True)
        fills = [f'<path class="fill" d="{d}" fill="#{int(k):06x}" id="fill-{n}" />'
                 for n, (k, d) in enumerate(zip(keys.tolist(), path_strings(geoms, prec)))]
        highlights = []
    else:
        if style.page.background is not None:
            rect = {"x": 0, "y": 0, "width": page.width, "height": page.height,
                    "fill": hex_color(style.page.background), "id": "background", "class": "background"}
            body.append(f"<rect{_attrs(rect)} />")
        fills = _fill_paths(ill, round(style.page.seam_width / device_scale, 6), prec, defs)
        highlights = _highlight_shape_paths(ill, prec)
    # fill paths never overlap, so evenodd is exact for shells, holes and undissolved groups
    fill_attrs = {"id": "fills", "class": "fills", "fill-rule": "evenodd"}
    seam = round(style.page.seam_width / device_scale, 6)
    if not ill.face_ids and seam > 0:
        fill_attrs.update({"stroke-width": f"{seam:g}", "stroke-linejoin": "round"})
    layer(fill_attrs, fills)
    layer({"id": "highlights", "class": "highlights"}, highlights)
    if not ill.face_ids and style.lines.enabled:
        color = hex_color(style.lines.color)
        for kind in KINDS:
            width = getattr(style.lines, f"{kind}_width")
            g = {"id": f"lines-{kind}", "class": f"lines {kind}", "fill": "none", "stroke": color,
                 "stroke-width": width, "stroke-linecap": "round", "stroke-linejoin": "round"}
            paths = [f'<path class="line {kind}" d="{d}" id="{kind}-{n}" />'
                     for n, d in enumerate(line_strings(ill.lines.get(kind, []), prec))]
            layer(g, paths)
    return f"<svg{_attrs(root)}><defs>{''.join(defs)}</defs>{''.join(body)}</svg>"
