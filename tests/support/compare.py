"""Comparisons with the independent reference (tests/support/reference.py), shared by the accuracy
and hard-case tests and by benchmarks/speed_vs_error.py.

  svg_to_rgba, decode_face_ids   a --face-ids SVG rasterised by cairosvg, decoded to face indices
  id_disagreement                face-id images compared under the 3x3 rule
  line_metrics, resample_lines   visible-line precision and recall against reference samples
  rasterize_fragments            fragment polygons sampled at pixel centres
  fragment_overlap_area          pairwise overlap of fragments of different faces
  load_ref_mesh                  a mesh file as the reference sees it (no processing)
"""

from __future__ import annotations

import io

import numpy as np
import shapely
import trimesh
from scipy.spatial import cKDTree
from shapely import STRtree

from tests.support import reference as R

LINE_TOL_PX = 1.5  # a line is where a visible reference sample is, within this many pixels


def svg_to_rgba(svg, width, height) -> np.ndarray:
    """Rasterise SVG text/bytes with cairosvg; (H,W,4) uint8 RGBA."""
    import cairosvg
    from PIL import Image

    if isinstance(svg, str):
        svg = svg.encode("utf-8")
    png = cairosvg.svg2png(bytestring=svg, output_width=width, output_height=height)
    img = Image.open(io.BytesIO(png)).convert("RGBA")
    assert img.size == (width, height), img.size
    return np.asarray(img)


def decode_face_ids(rgba: np.ndarray) -> np.ndarray:
    """#RRGGBB = face index + 1; black or transparent = background (-1)."""
    rgb = rgba[..., :3].astype(np.int64)
    code = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    ids = code - 1
    ids[rgba[..., 3] < 128] = -1
    return ids.astype(np.int64)


def id_disagreement(ours: np.ndarray, ref: np.ndarray):
    """(wrong fraction of covered pixels, wrong count, covered count) under the 3x3 rule."""
    nb = R.neighbourhood_ids(ref.astype(np.int64), 1, fill=-1)
    ok = (nb == ours[..., None]).any(axis=-1)
    covered = (ref >= 0) | (ours >= 0)
    wrong = covered & ~ok
    n_cov = int(covered.sum())
    return (wrong.sum() / max(n_cov, 1)), int(wrong.sum()), n_cov, wrong


def load_ref_mesh(path):
    """(vertices float64, faces int64) of a mesh file, loaded as the contract's face index says."""
    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _line_parts(geoms):
    out = []
    for g in geoms:
        if g is None or g.is_empty:
            continue
        for part in shapely.get_parts(np.array([g], dtype=object)):
            if part.geom_type in ("LineString", "LinearRing"):
                c = shapely.get_coordinates(part)
                if len(c) >= 2:
                    out.append(c)
    return out


def resample_lines(geoms, step=0.1):
    """Dense samples of line geometries: (midpoints, piece lengths, points incl. ends)."""
    parts = _line_parts(geoms)
    if not parts:
        z = np.zeros((0, 2))
        return z, np.zeros(0), z
    a = np.concatenate([c[:-1] for c in parts])
    b = np.concatenate([c[1:] for c in parts])
    seg = np.linalg.norm(b - a, axis=1)
    k = np.maximum(np.ceil(seg / step).astype(np.int64), 1)
    rep = np.repeat(np.arange(len(a)), k)
    j = np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)
    t_mid = (j + 0.5) / k[rep]
    t_pt = j / k[rep]
    d = b[rep] - a[rep]
    mids = a[rep] + t_mid[:, None] * d
    lens = seg[rep] / k[rep]
    pts = np.concatenate([a[rep] + t_pt[:, None] * d, b])
    return mids, lens, pts


def line_metrics(lines: dict, ref_pts: np.ndarray, width, height, tol=LINE_TOL_PX):
    """(precision, recall, our length in px) of `lines` (kind -> geometries) clipped to the page,
    against the visible reference samples `ref_pts`, within `tol` px."""
    geoms = [g for kind in lines for g in lines[kind]]
    box = shapely.box(0, 0, width, height)
    clipped = list(shapely.intersection(np.array(geoms, dtype=object), box)) if geoms else []
    mids, lens, pts = resample_lines(clipped)
    total = float(lens.sum())
    if len(ref_pts) == 0:
        precision = 1.0 if total == 0 else 0.0
        recall = 1.0
        return precision, recall, total
    if total == 0:
        return 0.0, 0.0, total
    d_ours, _ = cKDTree(ref_pts).query(mids, distance_upper_bound=tol * 2)
    precision = float(lens[d_ours <= tol].sum() / total)
    d_ref, _ = cKDTree(pts).query(ref_pts, distance_upper_bound=tol * 2)
    recall = float(np.mean(d_ref <= tol))
    return precision, recall, total


def rasterize_fragments(geoms, face, width, height):
    """Face id image from fragment polygons, sampled at pixel centres."""
    img = np.full(width * height, -1, dtype=np.int64)
    if len(geoms) == 0:
        return img.reshape(height, width)
    cy, cx = np.mgrid[0:height, 0:width]
    pts = shapely.points(cx.ravel() + 0.5, cy.ravel() + 0.5)
    tree = STRtree(geoms)
    pi, gi = tree.query(pts, predicate="intersects")
    img[pi] = np.asarray(face)[gi]
    return img.reshape(height, width)


def fragment_overlap_area(geoms, face):
    """Total pairwise intersection area of fragments of different faces (and the count of
    invalid fragment polygons)."""
    geoms = np.asarray(geoms, dtype=object)
    face = np.asarray(face)
    n_invalid = int((~shapely.is_valid(geoms)).sum()) if len(geoms) else 0
    if len(geoms) < 2:
        return 0.0, n_invalid, 0
    tree = STRtree(geoms)
    i, j = tree.query(geoms)  # bounding-box candidates
    m = (i < j) & (face[i] != face[j])
    i, j = i[m], j[m]
    if n_invalid:
        geoms = shapely.make_valid(geoms)
    area = 0.0
    for s in range(0, len(i), 20000):
        inter = shapely.intersection(geoms[i[s:s + 20000]], geoms[j[s:s + 20000]])
        area += float(shapely.area(inter).sum())
    return area, n_invalid, int(len(i))


def same_lines(got, want, gap_px=0.0):
    """Two renders draw the same lines, kind by kind: every vertex of one lies on the other
    (to 1e-6 px) and their lengths agree to 1e-6 of the whole; with gap_px, one may lack (or
    add) stretches of up to that many px in all, and the vertices are not compared (a
    stretch left out splits a line, so the two lines' ends differ). Returns the length of
    `want`'s lines."""
    assert sorted(got.lines) == sorted(want.lines)
    total = 0.0
    for kind in want.lines:
        x, y = np.asarray(got.lines[kind], dtype=object), np.asarray(want.lines[kind], dtype=object)
        length = float(shapely.length(y).sum()) if len(y) else 0.0
        total += length
        assert abs((float(shapely.length(x).sum()) if len(x) else 0.0) - length) <= 1e-6 * max(length, 1.0) + gap_px, kind
        for p, q in ((x, y), (y, x)):
            if not len(p):
                continue
            if gap_px == 0.0:  # every vertex of one on the other
                _, d = STRtree(q).query_nearest(shapely.points(shapely.get_coordinates(p)), return_distance=True)
                assert d.max() <= 1e-6, kind
            # what one draws, the other draws
            off = shapely.difference(shapely.union_all(p), shapely.union_all(q).buffer(1e-6)).length
            assert off <= gap_px + 1e-9, (kind, off)
    return total
