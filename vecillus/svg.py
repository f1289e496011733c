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
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.round(np.asarray(ring.coords)[:-1], precision) + 0.0  # no "-0"
            pts = " ".join(f"{f.format(x)},{f.format(y)}" for x, y in xy)
            parts.append(f"M{pts}Z")
    return "".join(parts)


def line_data(line, precision):
    f = _fmt(precision)
    xy = np.round(np.asarray(line.coords), precision) + 0.0
    return "M" + " ".join(f"{f.format(x)},{f.format(y)}" for x, y in xy)


def merged_fills(fragments, colors):
    """Union fragments by colour; returns [(colour int, geometry)] painted far to near."""
    if len(fragments.geometry) == 0:
        return []
    keys = hex_colors(colors)
    uniq, geoms = grouped_union(fragments.geometry, keys)
    # painting order: mean depth of the members, farthest (largest depth) first
    _, inv = np.unique(keys, return_inverse=True)
    depth = np.bincount(inv, weights=fragments.depth) / np.bincount(inv)
    order = np.lexsort((uniq, -depth))
    return [(int(uniq[k]), geoms[k]) for k in order]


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
    if ill.face_ids:
        colors = ill.face_index_of_fragments() + 1
        groups = [(int(c), g) for c, g in zip(*grouped_union(ill.fragments.geometry, colors))]
        seam = 0.0
    else:
        groups = merged_fills(ill.fragments, ill.fragments.color)
        seam = round(style.page.seam_width / device_scale, 6)
    for n, (c, geom) in enumerate(groups):
        attrs = {"d": path_data(geom, prec), "fill": f"#{c:06x}", "id": f"fill-{n}", "class_": "fill"}
        if seam > 0:
            attrs.update(stroke=f"#{c:06x}", stroke_width=seam, stroke_linejoin="round")
        fills.add(dwg.path(**attrs))
    dwg.add(fills)
    dwg.add(dwg.g(id="highlights", class_="highlights"))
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
