"""SVG output: writes a Drawing (vecillus.drawing) as markup, one <g> per layer in painting
order, with stable ids and classes. Every decision about what shows was made when the
Drawing was composed (vecillus.compose); this module only formats it.

Each fill region is one path (a highlighted one: one path per piece), each gradient one
userSpaceOnUse linearGradient. The anti-aliasing seams between paths are closed by a
stroke in each path's own paint, 1 device pixel wide (canvas.seam_width): it reaches half
a pixel into the neighbour, so along a shared edge the two fills together cover every
pixel and no background shows between them; because a part's paths are painted far to
near, a stroke that spills across an occlusion boundary is covered by the nearer fill, so no
hidden colour shows through (between parts, painted part by part, at most half a device
pixel can). Coordinates are rounded to `canvas.precision` decimals of a px.

In a scene of several parts the visible and hidden lines are written part by part (the
Drawing's line_sequence and hidden_sequence), one <g> per part and kind, id
lines-<kind>-<part>. A Drawing with part names
(page.layers parts) is written with Inkscape layers (<g inkscape:groupmode="layer"
inkscape:label="<part name>" id="layer-<part>">): one per part holding that part's fills,
then one of the highlights, one per part of its hidden lines ("<name> hidden lines"), one
of an exploded view's trail lines ("trail lines"), and one per part of its visible lines
("<name> lines"). The layers are
plain groups around the paths of the SVG without them, in the same order, and set no paint
of their own, so the image is the same pixel for pixel.

The whole document is written here as text, in the markup svgwrite wrote (attributes sorted
by name, `<x ... />` for empty elements): building one svgwrite element per path cost ~15 us
and dominated the run time at 100k faces, and importing svgwrite alone cost ~0.04 s of every
run's start-up (issue 9).
"""

from __future__ import annotations

import numpy as np
import shapely

from vecillus.drawing import Callouts, Drawing, LineLayer


def _rounded(xy, precision):
    return (np.round(xy, precision) + 0.0).ravel().tolist()  # + 0.0: no "-0.00"


BIGGEST = 1e15  # |value| * 10**precision up to which coordinates are written from integers


def _ring_text(xy, k, ring_geom, G, precision, close=True):
    """The path data of G geometries from their rings: ring r is the k[r] points that follow
    in xy (N, 2) (no closing point), and belongs to geometry ring_geom[r] (non-decreasing).
    Each ring is written 'Mx,y x,y ...' (+ 'Z' if `close`), a geometry's rings one after
    another; a geometry with no rings is ''. Same text as '%.{precision}f' of each value
    rounded to `precision` decimals (no '-0'), written by numpy from the values as integers
    of 10**-precision: formatting a float in Python costs ~0.5 µs, and a 1M-face figure has
    ~3M of them. Values too large for that go the %-formatting way (_ring_text_by_format)."""
    scaled = np.rint(np.asarray(xy, dtype=np.float64).reshape(-1, 2) * 10.0 ** precision)
    if (len(scaled) and not (np.abs(scaled) < BIGGEST).all()) or (k < 1).any():
        return _ring_text_by_format(xy, k, ring_geom, G, precision, close)
    value = scaled.astype(np.int64).ravel()
    neg = value < 0
    mag = np.abs(value)
    digits = np.ones(len(mag), dtype=np.int64)  # digits of the magnitude (0 has one)
    power = 10
    while True:
        more = mag >= power
        if not more.any():
            break
        digits += more
        power *= 10
    width = np.maximum(digits, precision + 1)  # at least one digit before the point
    length = neg + width + (precision > 0)
    # per point: a separator, x, ',' and y; a ring's first point is preceded by M (and by
    # one \x00 per geometry begun), its last followed by Z
    first = np.cumsum(k) - k
    gap = np.diff(np.concatenate([[0], ring_geom]))
    pre = np.ones(len(xy) if len(k) else 0, dtype=np.int64)
    pre[first] += gap
    post = np.zeros(len(pre), dtype=np.int64)
    if close:
        post[first + k - 1] = 1
    lx, ly = length[0::2], length[1::2]
    end = np.cumsum(pre + lx + 1 + ly + post)
    tail = G - 1 - (int(ring_geom[-1]) if len(ring_geom) else 0)
    buf = np.zeros(int(end[-1]) + tail if len(end) else tail, dtype=np.uint8)
    start = end - (pre + lx + 1 + ly + post)
    buf[start + pre - 1] = ord(" ")
    buf[start[first] + gap] = ord("M")  # (the gap's bytes are \x00 already)
    x_end = start + pre + lx
    buf[x_end] = ord(",")
    y_end = x_end + 1 + ly
    if close:
        buf[y_end[first + k - 1]] = ord("Z")
    at = np.empty(len(value), dtype=np.int64)
    at[0::2], at[1::2] = x_end, y_end  # one past each number's last byte
    # the digits from the last: j of them written, q = mag // 10**j (in 32 bits where the
    # values fit: numpy divides those four times as fast)
    q = mag.astype(np.uint32) if len(mag) and mag.max() < 2 ** 32 else mag
    for j in range(int(width.max()) if len(width) else 0):
        next_q = q // 10
        digit = (q - next_q * 10).astype(np.uint8) + ord("0")
        q = next_q
        pos = at - 1 - j - (precision > 0 and j >= precision)
        if j <= precision:  # (every number has these)
            buf[pos] = digit
        else:
            has = width > j
            buf[pos[has]] = digit[has]
    if precision > 0:
        buf[at - 1 - precision] = ord(".")
    buf[(at - length)[neg]] = ord("-")
    return buf.tobytes().decode("ascii").split("\x00")


def _ring_text_by_format(xy, k, ring_geom, G, precision, close=True):
    """_ring_text by %-formatting every value (any magnitude)."""
    pair = f"%.{precision}f,%.{precision}f"
    gaps = np.diff(np.concatenate([[0], ring_geom])).tolist()
    cache, tpl = {}, []
    for n, gap in zip(np.asarray(k).tolist(), gaps):
        t = cache.get((n, gap))
        if t is None:
            t = cache[(n, gap)] = "\x00" * gap + "M" + " ".join([pair] * n) + "Z" * close
        tpl.append(t)
    tail = G - 1 - (int(ring_geom[-1]) if len(ring_geom) else 0)
    return (("".join(tpl) + "\x00" * tail) % tuple(_rounded(xy, precision))).split("\x00")


def path_strings(geoms, precision):
    """SVG path data for an array of (Multi)Polygons: every ring 'Mx,y x,y ... Z'.

    The rings are read by shapely's array functions: a polygon without holes is its
    coordinates, and only polygons with holes and MultiPolygons are taken apart into rings
    (no shapely object per part or ring for the rest); anything else (collections that
    overlays leave) goes by _path_strings_by_parts."""
    geoms = np.asarray(geoms, dtype=object)
    G = len(geoms)
    if G == 0:
        return []
    typ = shapely.get_type_id(geoms)
    if not np.isin(typ, (3, 6)).all():  # Polygon, MultiPolygon
        return _path_strings_by_parts(geoms, precision)
    count = shapely.get_num_coordinates(geoms)
    xy = shapely.get_coordinates(geoms)
    plain = (typ == 3) & (shapely.get_num_interior_rings(geoms) == 0)
    own = np.flatnonzero(plain & (count > 0))
    n_ring = count[own]
    if not plain.all():
        parts, pidx = shapely.get_parts(geoms[~plain], return_index=True)
        rings, ridx = shapely.get_rings(parts, return_index=True)
        own = np.concatenate([own, np.flatnonzero(~plain)[pidx[ridx]]])
        n_ring = np.concatenate([n_ring, shapely.get_num_coordinates(rings)])
        order = np.argsort(own, kind="stable")  # (a geometry's rings stay in their order)
        own, n_ring = own[order], n_ring[order]
    keep = np.ones(len(xy), dtype=bool)
    keep[np.cumsum(n_ring) - 1] = False  # each ring's closing point
    return _ring_text(xy[keep], n_ring - 1, own, G, precision)


def _path_strings_by_parts(geoms, precision):
    """path_strings for any geometries: their polygon parts (zero-area overlay by-products
    dropped)."""
    polys, pidx = shapely.get_parts(geoms, return_index=True)
    keep = shapely.get_type_id(polys) == 3  # polygons only: drop zero-area overlay by-products
    polys, pidx = polys[keep], pidx[keep]
    rings, ridx = shapely.get_rings(polys, return_index=True)
    n_ring = shapely.get_num_coordinates(rings)
    keep = np.ones(int(n_ring.sum()), dtype=bool)
    keep[np.cumsum(n_ring) - 1] = False
    xy = shapely.get_coordinates(rings)[keep]
    return _ring_text(xy, n_ring - 1, pidx[ridx], len(geoms), precision)


def line_strings(lines, precision):
    """SVG path data 'Mx,y x,y ...' for LineStrings."""
    if not lines:
        return []
    lines = np.asarray(lines, dtype=object)
    n = shapely.get_num_coordinates(lines)
    own = np.flatnonzero(n > 0)
    return _ring_text(shapely.get_coordinates(lines), n[own], own, len(lines), precision, close=False)


def _gradient_ids(dr):
    """Each gradient's id suffix: n for fill n's own gradient, n-k for piece k of fill n
    (piece 0: n)."""
    ids = np.empty(len(dr.gradients), dtype=object)
    own = np.nonzero(dr.fills.gradient >= 0)[0]
    ids[dr.fills.gradient[own]] = [str(n) for n in own.tolist()]
    ids[dr.pieces.gradient] = [f"{n}-{j}" if j else f"{n}" for n, j in
                               zip(dr.pieces.fill.tolist(), dr.pieces.place().tolist())]
    return ids


def _gradient_defs(dr, prec, ids):
    """The linearGradient definitions of every gradient, in the Drawing's order (`ids`: their
    id suffixes, _gradient_ids), formatted by one %-operation over one template (one template
    per number of stops)."""
    gr = dr.gradients
    G = len(gr)
    if G == 0:
        return ""
    c = f"%.{prec + 1}f"
    head = f'<linearGradient gradientUnits="userSpaceOnUse" id="g%s" x1="{c}" x2="{c}" y1="{c}" y2="{c}">'
    stop = '<stop offset="%.5g" stop-color="#%06x" />'
    count = np.diff(gr.first_stop).tolist()
    cache = {}
    tpl = [cache.get(k) or cache.setdefault(k, head + stop * k + "</linearGradient>") for k in count]
    # the values in template order: per gradient its id and end points, then (offset, colour)
    # per stop; gradient g's values start at 5 g + 2 first_stop[g]
    base = 5 * np.arange(G) + 2 * gr.first_stop[:-1]
    values = np.empty(5 * G + 2 * len(gr.stop_offset), dtype=object)
    values[base] = ids
    for j, col in enumerate((gr.start[:, 0], gr.end[:, 0], gr.start[:, 1], gr.end[:, 1])):
        values[base + 1 + j] = col.astype(object)
    at = 5 * np.repeat(np.arange(G), count) + 5 + 2 * np.arange(len(gr.stop_offset))
    values[at] = gr.stop_offset.astype(object)
    values[at + 1] = gr.stop_color.astype(object)
    return "".join(tpl) % tuple(values.tolist())


def _fill_paths(dr, prec, seam_on, gradient_ids):
    """One path per fill region, far to near; a region with highlight pieces is its pieces'
    paths, each painted with its own gradient (`gradient_ids`: _gradient_ids)."""
    fills, pieces = dr.fills, dr.pieces
    refs = [f"url(#g{n})" if g >= 0 else f"#{k:06x}"
            for n, (g, k) in enumerate(zip(fills.gradient.tolist(), fills.color.tolist()))]
    stroke = ' stroke="%s"' if seam_on else ""
    tpl = '<path class="fill" d="%s" fill="%s" id="fill-%s"' + stroke + " />"
    out = [tpl % ((d, r, n, r) if seam_on else (d, r, n))
           for n, (d, r) in enumerate(zip(path_strings(fills.geometry, prec), refs))]
    if len(pieces):
        ids = gradient_ids[pieces.gradient].tolist()
        d = path_strings(pieces.geometry, prec)
        by_fill = {}
        for n, sfx, dp in zip(pieces.fill.tolist(), ids, d):
            r = f"url(#g{sfx})"
            by_fill.setdefault(n, []).append(tpl % ((dp, r, sfx, r) if seam_on else (dp, r, sfx)))
        for n, markup in by_fill.items():
            out[n] = "".join(markup)
    return out


def _line_layer(layer: LineLayer, color: int, prec: int, only: list[int] | None = None, suffix: str = "",
                strings: list[str] | None = None) -> str:
    """One <g> of the lines of one kind: id lines-<kind>, paths <kind>-<n>; hidden pieces:
    id lines-hidden-<kind>, class "lines hidden <kind>", paths hidden-<kind>-<n>. `only`: just
    those lines, in that order, in a <g> with id lines-<kind><suffix>; `strings`: the layer's
    path data, if the caller has it already."""
    kind = layer.kind
    name = f"hidden-{kind}" if layer.hidden else kind
    if strings is None:
        strings = line_strings(list(layer.geometry), prec)
    numbered = list(enumerate(strings)) if only is None else [(n, strings[n]) for n in only]
    g = {"id": f"lines-{name}{suffix}",
         "class": f"lines {'hidden ' * layer.hidden}{kind}", "fill": "none",
         "stroke": f"#{color:06x}", "stroke-width": layer.width, "stroke-linecap": "butt" if layer.dash else "round",
         "stroke-linejoin": "round"}
    if layer.dash:
        g["stroke-dasharray"] = ",".join(f"{d:g}" for d in layer.dash)
    paths = [f'<path class="line {"hidden " * layer.hidden}{kind}" d="{d}" id="{name}-{n}" />'
             for n, d in numbered]
    return f"<g{_attrs(g)}>{''.join(paths)}</g>"


_NAMESPACES = {"xmlns": "http://www.w3.org/2000/svg", "xmlns:ev": "http://www.w3.org/2001/xml-events",
               "xmlns:xlink": "http://www.w3.org/1999/xlink"}
_INKSCAPE = "http://www.inkscape.org/namespaces/inkscape"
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


def to_svg(drawing: Drawing, device_scale: float = 1.0) -> str:
    """The SVG text of a Drawing; `device_scale` is device pixels per px, to size the seam
    strokes (1 device pixel wide whatever the scale)."""
    canvas = drawing.canvas
    page, prec = canvas.size, canvas.precision
    root = {"width": page.attr(page.width), "height": page.attr(page.height), "baseProfile": "full",
            "version": "1.1", **_NAMESPACES, "class": "vecillus",
            "viewBox": ",".join(str(v) for v in (0, 0, round(page.width, 6), round(page.height, 6)))}
    if drawing.face_ids:
        root["shape-rendering"] = "crispEdges"
    seam = round(canvas.seam_width / device_scale, 6)
    parts = bool(drawing.part_names) and drawing.fill_part is not None
    if parts:
        root["xmlns:inkscape"] = _INKSCAPE
    lines = {f"lines-{layer.kind}": (layer, drawing.line_color) for layer in drawing.lines}
    lines.update({f"lines-hidden-{layer.kind}": (layer, drawing.hidden_color) for layer in drawing.hidden_lines})
    lines.update({"lines-trail": (layer, drawing.line_color) for layer in drawing.trails})
    body = []
    runs = _sequenced(drawing)
    gradient_ids = _gradient_ids(drawing)
    for name in drawing.layers:
        if name == "labels" or (parts and name.startswith("lines-")):
            continue  # labels: painted last, after the part layers too; lines: as part layers, below
        if name == "background":
            rect = {"x": 0, "y": 0, "width": page.width, "height": page.height,
                    "fill": f"#{canvas.background:06x}", "id": "background", "class": "background"}
            body.append(f"<rect{_attrs(rect)} />")
        elif name == "fills":
            # fill paths never overlap, so evenodd is exact for shells, holes and undissolved groups
            attrs = {"id": "fills", "class": "fills", "fill-rule": "evenodd"}
            if seam > 0:
                attrs.update({"stroke-width": f"{seam:g}", "stroke-linejoin": "round"})
            paths = _fill_paths(drawing, prec, seam > 0, gradient_ids)
            if parts:
                body.append(_part_layers(drawing, paths, attrs))
            else:
                body.append(f"<g{_attrs(attrs)}>{''.join(paths)}</g>")
        elif name == "highlights":
            hl = {"id": "highlights", "class": "highlights"}
            if parts:
                hl.update({"inkscape:groupmode": "layer", "inkscape:label": "highlights", "id": "layer-highlights"})
            body.append(f'<g{_attrs(hl)}>{_shape_paths(drawing, prec)}</g>')
        elif name in runs:  # lines with a sequence: all of their kinds at the first, part by part
            if name == runs[name][0]:
                layers, sequence, color = runs[name][1]
                body.extend(markup for _, markup in _line_runs(layers, sequence, color, prec))
        else:
            body.append(_line_layer(*lines[name], prec))
    if parts:  # (the line layers come last in drawing.layers, before the labels)
        body.extend(_line_layers(drawing, lines, prec))
    if "labels" in drawing.layers and drawing.callouts is not None:
        body.append(_labels(drawing.callouts, prec))
    return f"<svg{_attrs(root)}><defs>{_gradient_defs(drawing, prec, gradient_ids)}</defs>{''.join(body)}</svg>"


def _runs(owner):
    """Runs of equal values in `owner`: (value, start, end), in order."""
    out = []
    for n, p in enumerate(owner):
        if out and out[-1][0] == p:
            out[-1][2] = n + 1
        else:
            out.append([p, n, n + 1])
    return [tuple(r) for r in out]


def _part_layers(dr, paths, attrs):
    """The fills as one Inkscape layer per part (compose paints each part's fills in one run),
    id layer-<part>, labelled with the part's name, in painting order; the fills' group
    attributes on every layer."""
    out = []
    for p, s, e in _runs(np.asarray(dr.fill_part).tolist()):
        a = {**attrs, "id": f"layer-{p}", "inkscape:groupmode": "layer", "inkscape:label": dr.part_names[p]}
        out.append(f"<g{_attrs(a)}>{''.join(paths[s:e])}</g>")
    return "".join(out)


def _sequenced(dr):
    """The line layers written part by part (those with a sequence: in a scene of several
    parts): layer name -> (the first such name, (layers, sequence, colour))."""
    out = {}
    for layers, seq, color, prefix in ((dr.hidden_lines, dr.hidden_sequence, dr.hidden_color, "lines-hidden-"),
                                       (dr.lines, dr.line_sequence, dr.line_color, "lines-")):
        if seq is None:
            continue
        names = [f"{prefix}{ly.kind}" for ly in layers]
        out.update({n: (names[0], (layers, seq, color)) for n in names})
    return out


def _line_runs(layers, sequence, color, prec):
    """The lines of `layers` in the order of `sequence` (compose paints them part by part),
    as (part, markup) per part: its lines kind by kind, one <g> per kind, id
    lines-<kind>-<part> (lines-hidden-<kind>-<part> for hidden ones)."""
    rows = np.asarray(sequence).tolist()
    strings = [line_strings(list(ly.geometry), prec) for ly in layers]  # (once per layer, not per part)
    out = []
    for p, s, e in _runs([layers[k].part[n] for k, n in rows]):
        sub = rows[s:e]  # kind by kind: runs of one layer index
        out.append((p, "".join(_line_layer(layers[k], color, prec, [n for _, n in sub[a:b]], f"-{p}", strings[k])
                               for k, a, b in _runs([k for k, _ in sub]))))
    return out


def _line_layers(dr, lines, prec):
    """The lines as Inkscape layers, in the Drawing's order: the hidden lines of each part in
    one (id layer-hidden-lines-<part>, labelled "<name> hidden lines"), the trail lines of an
    exploded view in one (layer-trail-lines, "trail lines"), then the visible lines of each
    part in one (id layer-lines-<part>, labelled "<name> lines"). Lines whose parts are not
    known go in one layer each: hidden ones (layer-hidden-lines) and visible ones
    (layer-lines). `lines`: layer name -> (LineLayer, colour)."""
    def layer(ident, label, inner):
        return f"<g{_attrs({'id': ident, 'inkscape:groupmode': 'layer', 'inkscape:label': label})}>{inner}</g>"

    def grouped(layers, sequence, color, ident, label, prefix):
        if sequence is None:
            return [layer(ident, label, "".join(_line_layer(*lines[f"{prefix}{ly.kind}"], prec) for ly in layers))]
        return [layer(f"{ident}-{p}", f"{dr.part_names[p]} {label}", markup)
                for p, markup in _line_runs(layers, sequence, color, prec)]

    out = []
    if dr.hidden_lines:
        out += grouped(dr.hidden_lines, dr.hidden_sequence, dr.hidden_color, "layer-hidden-lines", "hidden lines",
                       "lines-hidden-")
    if dr.trails:  # the trail lines of an exploded view: one layer of their own
        out.append(layer("layer-trail-lines", "trail lines", "".join(_line_layer(*lines["lines-trail"], prec))))
    out += grouped(dr.lines, dr.line_sequence, dr.line_color, "layer-lines", "lines", "lines-")
    return out


def _shape_paths(dr, prec):
    """The crisp highlight shapes (highlight.mode: shape), one path."""
    if dr.highlight_shapes is None:
        return ""
    d = path_strings([dr.highlight_shapes], prec)[0]
    return f'<path class="highlight shape" d="{d}" fill="#{dr.highlight_color:06x}" id="highlight-shapes" />'


_TEXT_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;"})


def _labels(c: Callouts, prec: int) -> str:
    """The labels layer (id labels): leaders, anchor dots, balloons (white discs), the parts
    list's rules, then the text (real <text>, in the callouts' font stack)."""
    f = f"%.{prec}f"
    color = f"#{c.color:06x}"
    width = f"{c.leader_width:g}"
    out = []
    leaders = line_strings(list(c.leaders), prec)
    out.append(f"<g{_attrs({'id': 'leaders', 'class': 'leaders', 'fill': 'none', 'stroke': color, 'stroke-width': width, 'stroke-linecap': 'round'})}>"
               + "".join(f'<path class="leader" d="{d}" id="leader-{n}" />' for n, d in enumerate(leaders)) + "</g>")
    circle = '<circle cx="' + f + '" cy="' + f + '" r="%s" />'
    out.append(f"<g{_attrs({'id': 'label-dots', 'class': 'label-dots', 'fill': color})}>"
               + "".join(circle % (x, y, f"{c.dot_radius:g}") for x, y in c.dots) + "</g>")
    out.append(f"<g{_attrs({'id': 'balloons', 'class': 'balloons', 'fill': '#ffffff', 'stroke': color, 'stroke-width': width})}>"
               + "".join(circle % (x, y, f % r) for x, y, r in c.balloons) + "</g>")
    if c.rules:
        out.append(f"<g{_attrs({'id': 'parts-list', 'class': 'parts-list', 'fill': 'none', 'stroke': color, 'stroke-width': width, 'stroke-linecap': 'square'})}>"
                   + "".join(f'<path d="{d}" />' for d in line_strings(list(c.rules), prec)) + "</g>")
    text = '<text text-anchor="%s" x="' + f + '" y="' + f + '">%s</text>'
    out.append(f"<g{_attrs({'id': 'label-text', 'class': 'label-text', 'fill': color, 'font-family': c.font_family, 'font-size': f'{c.font_size:g}'})}>"
               + "".join(text % (t.anchor, t.x, t.y, t.text.translate(_TEXT_ESCAPES)) for t in c.texts) + "</g>")
    return f'<g class="labels" id="labels">{"".join(out)}</g>'
