"""The Drawing stage (issue 11): what compose decides, that svg.py only writes it, and that
one Illustration written as SVG, PDF and PNG composes its Drawing once."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh

import vecillus
import vecillus.compose
import vecillus.svg
from vecillus.drawing import rgb24
from vecillus.lines import KINDS

ROOT = Path(__file__).resolve().parent.parent


def _torus():
    m = trimesh.creation.torus(1.0, 0.35, major_sections=32, minor_sections=16)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_a_flat_cube_has_one_fill_per_colour():
    box = trimesh.creation.box()
    ill = vecillus.render((box.vertices, box.faces), size="300x200", overrides=["shading.smooth=false"])
    d = ill.drawing
    colours = np.unique(rgb24(ill.fragments.color))
    assert len(colours) == 3  # three sides in view, two triangles each
    assert sorted(d.fills.color.tolist()) == colours.tolist()
    assert (d.fills.gradient == -1).all() and len(d.gradients) == 0 and len(d.pieces) == 0
    for colour, geom in zip(d.fills.color.tolist(), d.fills.geometry):
        members = ill.fragments.geometry[rgb24(ill.fragments.color) == colour]
        assert geom.area == pytest.approx(shapely.area(members).sum(), rel=1e-9)
        assert shapely.get_num_geometries(geom) == 1  # the two triangles merged into one region
    assert d.layers == ("fills", "highlights", *(f"lines-{k}" for k in KINDS))


def test_a_smooth_torus_has_gradients_that_follow_its_ramp():
    """At a point inside each gradient fill, the gradient's colour is the ramp's colour at the
    face's interpolated shading scalar (the exactness claim of compose's docstring)."""
    ill = vecillus.render(_torus(), size="400x300", overrides=["highlight.enabled=false"])
    d, paint = ill.drawing, ill.paint
    gr = d.gradients
    painted = np.nonzero(d.fills.gradient >= 0)[0]
    assert len(painted) > 100 and len(d.pieces) == 0
    counts = np.diff(gr.first_stop)
    assert (counts >= 2).all() and gr.first_stop[-1] == len(gr.stop_offset)
    # the fragments inside each gradient fill, and its face's shading scalar at a point of each
    pts = shapely.point_on_surface(ill.fragments.geometry)
    which, fill = shapely.STRtree(d.fills.geometry[painted]).query(pts, predicate="within")
    assert len(which) >= len(painted)
    checked = 0
    for i, n in zip(which.tolist(), painted[fill].tolist()):
        f = ill.fragments.ordinal[i]
        p = np.array(shapely.get_coordinates(pts[i])[0])
        P = ill.face_page[f]
        lam = np.linalg.solve(np.vstack([P.T, np.ones(3)]), np.append(p, 1.0))
        ramp = paint.ramps[paint.ramp[f]]
        exact = ramp(lam @ paint.scalar[f])
        g = d.fills.gradient[n]
        a, b = gr.start[g], gr.end[g]
        t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        k = slice(gr.first_stop[g], gr.first_stop[g + 1])
        offs, cols = gr.stop_offset[k], gr.stop_color[k]
        assert offs[0] == 0 and offs[-1] == 1 and (np.diff(offs) > 0).all()
        rgb = np.stack([(cols >> 16) & 255, (cols >> 8) & 255, cols & 255], axis=1) / 255
        drawn = np.array([np.interp(t, offs, rgb[:, c]) for c in range(3)])
        assert np.abs(drawn - exact).max() <= 1.01 / 255, (n, drawn, exact)
        checked += 1
    assert checked >= len(painted)


def test_the_face_id_drawing_holds_fills_only():
    V, F = _torus()
    ill = vecillus.render((V, F), size="300x200", face_ids=True, overrides=["page.background=#ff0000"])
    d = ill.drawing
    assert d.face_ids and d.layers == ("fills", "highlights")
    assert d.canvas.background is None and d.canvas.seam_width == 0 and d.lines == ()
    assert sorted(d.fills.color.tolist()) == np.unique(ill.fragments.face + 1).tolist()
    assert (d.fills.gradient == -1).all() and d.highlight_shapes is None
    # dataclasses.replace gives an Illustration that composes its own Drawing, never the
    # original's: the face-id one here, and the shaded one back again
    shaded = vecillus.render((V, F), size="300x200")
    shaded_svg = shaded.to_svg()
    again = dataclasses.replace(shaded, face_ids=True)
    assert again.to_svg() == ill.to_svg() != shaded_svg
    assert dataclasses.replace(again, face_ids=False).to_svg() == shaded_svg
    lines_off = dataclasses.replace(shaded, style=dataclasses.replace(shaded.style, lines=dataclasses.replace(
        shaded.style.lines, enabled=False)))
    assert 'class="line ' in shaded_svg and 'class="line ' not in lines_off.to_svg()


def test_svg_pdf_and_png_compose_the_drawing_once(monkeypatch, tmp_path):
    calls = {"compose": 0, "svg": 0}
    compose, to_svg = vecillus.compose.compose, vecillus.svg.to_svg

    def counted_compose(*args, **kw):
        calls["compose"] += 1
        return compose(*args, **kw)

    def counted_svg(*args, **kw):
        calls["svg"] += 1
        return to_svg(*args, **kw)

    monkeypatch.setattr(vecillus.compose, "compose", counted_compose)
    monkeypatch.setattr(vecillus.svg, "to_svg", counted_svg)
    ill = vecillus.render(_torus(), size="200x150")
    assert calls == {"compose": 1, "svg": 0} and "compose" in ill.stats["seconds"]
    for name in ("a.svg", "a.pdf", "a.png"):
        ill.save(tmp_path / name)
    assert calls == {"compose": 1, "svg": 1}  # SVG, PDF and PNG at scale 1: one serialisation
    ill.save(tmp_path / "b.png", scale=2)
    assert calls == {"compose": 1, "svg": 2}  # a PNG at another scale: its own seam width
    assert (tmp_path / "a.svg").read_text() == ill.to_svg() == ill._repr_svg_()
    assert 'stroke-width="0.5"' in ill.to_svg(2.0) and 'stroke-width="1"' in ill.to_svg()
    assert (tmp_path / "a.pdf").read_bytes().startswith(b"%PDF")
    assert calls["compose"] == 1
