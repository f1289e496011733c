"""SVG path data written by numpy (svg._ring_text) against the same text written one value
at a time by Python's %-formatting: every ring of every polygon, holes, MultiPolygons,
empty geometries, negative values that round to zero, and values too large for integers."""

import numpy as np
import pytest
import shapely

from vecillus import svg


def _value(x, p):
    return f"%.{p}f" % (float(np.round(x, p)) + 0.0)  # (+ 0.0: "0.00", never "-0.00")


def _ring(coords, p, close=True):
    return "M" + " ".join(f"{_value(x, p)},{_value(y, p)}" for x, y in coords) + ("Z" if close else "")


def _expected(g, p):
    out = []
    for part in shapely.get_parts(g):
        if shapely.get_type_id(part) != 3:
            continue
        for ring in [part.exterior, *part.interiors]:
            if not ring.is_empty:
                out.append(_ring(np.asarray(ring.coords)[:-1], p))
    return "".join(out)


def _polygons(rng, n, scale):
    P = rng.random((n, 3, 2)) * scale - scale / 8
    return shapely.polygons(np.concatenate([P, P[:, :1]], axis=1))


def _cases():
    rng = np.random.default_rng(7)
    tri = _polygons(rng, 300, 900.0)
    holed = shapely.difference(shapely.box(0, 0, 10, 10), shapely.box(2.125, 2, 4, 4.375))
    multi = shapely.union(shapely.box(0, 0, 1, 1), shapely.difference(shapely.box(3, 3, 5, 5), shapely.box(3.5, 3.5, 4, 4)))
    near_zero = shapely.Polygon([(-0.004, -0.006), (-1e-9, 5), (-123.455, 0.005)])
    wide = shapely.polygons(  # corners from 1e-4 to 1e6 px
        np.concatenate([rng.random((200, 3, 2)) * 10.0 ** rng.integers(-4, 7, (200, 1, 1)) - 1.0,
                        np.zeros((200, 1, 2))], axis=1)[:, [0, 1, 2, 0]])
    huge = shapely.Polygon([(1e14, 0), (1e14, 1), (0, -3e15)])
    empty = shapely.Polygon()
    return {
        "triangles": tri,
        "mixed": np.array([tri[0], empty, holed, multi, tri[1], empty, empty], dtype=object),
        "all empty": np.array([empty, empty, empty], dtype=object),
        "empty first": np.array([empty, tri[2]], dtype=object),
        "near zero": np.array([near_zero, holed], dtype=object),
        "magnitudes": wide,
        "too large for integers": np.array([tri[3], huge, tri[4]], dtype=object),
        "a collection": np.array([shapely.GeometryCollection([tri[5], shapely.LineString([(0, 0), (1, 1)])]),
                                  holed], dtype=object),
    }


@pytest.mark.parametrize("case", list(_cases()))
@pytest.mark.parametrize("precision", [0, 1, 2, 4])
def test_path_strings_match_percent_formatting(case, precision):
    geoms = _cases()[case]
    got = svg.path_strings(geoms, precision)
    assert got == [_expected(g, precision) for g in geoms]


@pytest.mark.parametrize("precision", [0, 2, 3])
def test_line_strings_match_percent_formatting(precision):
    rng = np.random.default_rng(3)
    lines = [shapely.LineString(rng.random((int(rng.integers(2, 9)), 2)) * 900 - 450) for _ in range(300)]
    lines.append(shapely.LineString([(-0.001, 0.004), (2.5e-3, -7.0)]))
    got = svg.line_strings(lines, precision)
    assert got == [_ring(np.asarray(ln.coords), precision, close=False) for ln in lines]
