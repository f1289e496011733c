"""SVG output with svgwrite: one <g> per layer in painting order, stable ids and classes.

Fills: fragments of one colour are merged into one path (fewer, larger paths and no seams
inside them), painted far to near. The anti-aliasing seams that remain between paths of
different colours are closed by a thin stroke in each path's own colour (page.seam_width, 1 device
pixel: it reaches half a pixel into the neighbour, so along a shared edge the two fills
together cover every pixel and no background shows between them), and because paths are painted far to
near, a stroke that spills across an occlusion boundary is covered by the nearer fill, so no
hidden colour shows through. Coordinates are rounded to `page.precision` decimals of a px.
"""

from __future__ import annotations

import numpy as np
import shapely
import svgwrite

from vecillus.geom import grouped_union
from vecillus.lines import KINDS
from vecillus.paint import affine_on_page, gradient_stops, highlight_shapes


def hex_color(rgb):
    r, g, b = (int(round(float(c) * 255)) for c in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def hex_colors(rgb):
    q = np.clip(np.round(np.asarray(rgb) * 255), 0, 255).astype(np.int64)
    return q[:, 0] << 16 | q[:, 1] << 8 | q[:, 2]


def _fmt(precision):
    return f"{{:.{precision}f}}"


def path_data(geom, precision):
    """SVG path data of a Polygon/MultiPolygon: every ring 'Mx,y x,y ... Z'."""
    f = _fmt(precision)
    parts = []
    for poly in shapely.get_parts(geom):
        if not isinstance(poly, shapely.Polygon):  # overlay by-products of zero area
            continue
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.round(np.asarray(ring.coords)[:-1], precision) + 0.0  # no "-0"
            pts = " ".join(f"{f.format(x)},{f.format(y)}" for x, y in xy)
            parts.append(f"M{pts}Z")
    return "".join(parts)


def line_data(line, precision):
    f = _fmt(precision)
    xy = np.round(np.asarray(line.coords), precision) + 0.0
    return "M" + " ".join(f"{f.format(x)},{f.format(y)}" for x, y in xy)


def merged_fills(fragments, keys):
    """Union fragments by key; returns [(key, geometry)] painted far to near."""
    if len(fragments.geometry) == 0:
        return []
    uniq, geoms = grouped_union(fragments.geometry, keys)
    # painting order: mean depth of the members, farthest (largest depth) first
    _, inv = np.unique(keys, return_inverse=True)
    depth = np.bincount(inv, weights=fragments.depth) / np.bincount(inv)
    order = np.lexsort((uniq, -depth))
    return [(int(uniq[k]), geoms[k]) for k in order]


def _gradient(dwg, gid, a, b, stops, prec, opacity=None):
    f = _fmt(prec + 2)
    grad = dwg.linearGradient(id=gid, gradientUnits="userSpaceOnUse", x1=f.format(a[0]), y1=f.format(a[1]),
                              x2=f.format(b[0]), y2=f.format(b[1]))
    for k, (off, rgb) in enumerate(stops):
        if opacity is None:
            grad.add_stop_color(f"{off:.6f}", hex_color(rgb))
        else:
            grad.add_stop_color(f"{off:.6f}", "#ffffff", f"{opacity[k]:.4f}")
    dwg.defs.add(grad)


def _paint_fills(dwg, fills, highlights, ill, seam, prec):
    """Flat fragments merged by colour; smooth ones one gradient per face; highlights."""
    fr, paint = ill.fragments, ill.paint
    f = fr.ordinal
    ok, A, B, smin, smax = affine_on_page(ill.face_page[f], paint.scalar[f])
    grad = paint.smooth[f] & ill.face_whole[f] & ok
    keys = np.where(grad, (1 << 24) + f, hex_colors(fr.color))
    face_of_key = dict(zip(keys[grad].tolist(), np.nonzero(grad)[0].tolist()))
    for n, (key, geom) in enumerate(merged_fills(fr, keys)):
        if key < (1 << 24):
            paint_ref = f"#{key:06x}"
        else:
            i = face_of_key[key]
            paint_ref = f"url(#grad-{n})"
            _gradient(dwg, f"grad-{n}", A[i], B[i], gradient_stops(paint.ramps[paint.ramp[f[i]]], smin[i], smax[i]), prec)
        attrs = {"d": path_data(geom, prec), "fill": paint_ref, "id": f"fill-{n}", "class_": "fill"}
        if seam > 0:
            attrs.update(stroke=paint_ref, stroke_width=seam, stroke_linejoin="round")
        fills.add(dwg.path(**attrs))
    shapes = highlight_shapes(paint, fr, ill.face_page, ill.face_whole)
    if shapes is not None:
        highlights.add(dwg.path(d=path_data(shapes, prec), fill="#ffffff", id="highlight-shapes",
                                class_="highlight shape"))
    _soft_highlights(dwg, highlights, ill, prec)


def _soft_highlights(dwg, layer, ill, prec, samples=12):
    """Smooth shading, blend mode: white with an opacity gradient along n.h per face (the
    opacity s composited over the fill c gives c + s (1 - c), the blend of the flat case)."""
    fr, paint = ill.fragments, ill.paint
    f = fr.ordinal
    on = np.array([h[0] and h[1] == "blend" and h[3] > 0 for h in paint.highlight] or [False])
    use = paint.smooth[f] & ill.face_whole[f] & on[paint.ramp[f]]
    if not use.any():
        return
    exps = np.array([h[2] for h in paint.highlight])[paint.ramp[f]]
    strength = np.array([h[3] for h in paint.highlight])[paint.ramp[f]]
    w = np.maximum(paint.spec[f], 0)
    peak = strength * w.max(axis=1) ** exps
    use &= peak > 0.5 / 255
    ok, A, B, wmin, wmax = affine_on_page(ill.face_page[f], w)
    idx = np.nonzero(use)[0]
    uniq, geoms = grouped_union(fr.geometry[idx], f[idx])
    first = {int(o): int(i) for i, o in zip(idx[::-1], f[idx][::-1])}
    for n, (o, geom) in enumerate(zip(uniq.tolist(), geoms)):
        i = first[o]
        attrs = {"d": path_data(geom, prec), "id": f"highlight-{n}", "class_": "highlight soft"}
        if ok[i]:
            s = np.linspace(wmin[i], wmax[i], samples)
            alpha = strength[i] * s ** exps[i]
            _gradient(dwg, f"hl-{n}", A[i], B[i], [(k / (samples - 1), None) for k in range(samples)],
                      prec, opacity=alpha)
            attrs["fill"] = f"url(#hl-{n})"
        else:
            attrs.update(fill="#ffffff", fill_opacity=f"{float(peak[i]):.4f}")
        layer.add(dwg.path(**attrs))


def to_svg(ill, device_scale=1.0):
    """The SVG text; `device_scale` is device pixels per px, to size the seam strokes."""
    style = ill.style
    page = ill.page
    prec = style.page.precision
    dwg = svgwrite.Drawing(size=(page.attr(page.width), page.attr(page.height)), profile="full", debug=False)
    dwg.viewbox(0, 0, round(page.width, 6), round(page.height, 6))
    dwg.attribs["class"] = "vecillus"
    if ill.face_ids:
        dwg.attribs["shape-rendering"] = "crispEdges"
    elif style.page.background is not None:
        dwg.add(dwg.rect((0, 0), (page.width, page.height), fill=hex_color(style.page.background),
                         id="background", class_="background"))
    fills = dwg.g(id="fills", class_="fills")
    highlights = dwg.g(id="highlights", class_="highlights")
    if ill.face_ids:
        colors = ill.face_index_of_fragments() + 1
        for n, (c, geom) in enumerate(zip(*grouped_union(ill.fragments.geometry, colors))):
            fills.add(dwg.path(d=path_data(geom, prec), fill=f"#{int(c):06x}", id=f"fill-{n}", class_="fill"))
    else:
        _paint_fills(dwg, fills, highlights, ill, round(style.page.seam_width / device_scale, 6), prec)
    dwg.add(fills)
    dwg.add(highlights)
    if not ill.face_ids and style.lines.enabled:
        color = hex_color(style.lines.color)
        for kind in KINDS:
            width = getattr(style.lines, f"{kind}_width")
            g = dwg.g(id=f"lines-{kind}", class_=f"lines {kind}", fill="none", stroke=color,
                      stroke_width=width, stroke_linecap="round", stroke_linejoin="round")
            for n, line in enumerate(ill.lines.get(kind, [])):
                g.add(dwg.path(d=line_data(line, prec), id=f"{kind}-{n}", class_=f"line {kind}"))
            dwg.add(g)
    return dwg.tostring()
