"""Print units (issue 12, items 2 and 3): lengths with units in styles, the PNG's DPI, the
drawing scale and camera reuse. Widths are measured in what a printer gets (the PDF's line
width operator under its transformation matrix, the PNG's pixels at its recorded DPI), not
read back from vecillus's own numbers."""

import json
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

import vecillus
from vecillus import cli
from vecillus.errors import VecillusError
from vecillus.scenefile import render_scene
from vecillus.style import Length, apply_overrides, load_style, parse_length

MM = 96 / 25.4  # px per mm
# a 10 mm x 10 mm square plate in the XY plane (open: its four sides are boundary lines)
SQUARE = (np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], dtype=float),
          np.array([[0, 1, 2], [0, 2, 3]]))
# white fills, no highlight, no seams: only the lines are dark
PLAIN = {"shading.model": "constant", "shading.color": "white", "highlight.enabled": False,
         "page.background": "white", "page.seam_width": 0}


def _stl(tmp_path):
    import trimesh
    p = tmp_path / "square.stl"
    trimesh.Trimesh(*SQUARE, process=False).export(p)
    return p


def _bushing(tmp_path):
    """A small flanged bushing (STL): silhouettes, creases, intersections, hidden faces."""
    import trimesh
    p = tmp_path / "bushing.stl"
    trimesh.util.concatenate([trimesh.creation.cylinder(5, 12, sections=24),
                              trimesh.creation.cylinder(9, 2, sections=24)]).export(p)
    return p


# ------------------------------------------------------------------ lengths in styles


@pytest.mark.parametrize("text, px", [("0.35mm", 0.35 * MM), ("0.5pt", 0.5 * 96 / 72), ("1px", 1.0),
                                      ("0.1in", 9.6), ("0.05cm", 0.5 * MM), (" 2 mm ", 2 * MM), (3, 3.0)])
def test_a_length_is_read_in_its_unit(text, px):
    assert parse_length(text) == pytest.approx(px, rel=1e-12)


@pytest.mark.parametrize("bad", ["0.5", "0.5 furlong", "mm", "-1mm", "1e400mm", True, None, [1]])
def test_a_length_without_a_known_unit_is_refused(bad):
    # "0.5" as text is no length: a bare number is one as YAML reads it, a number
    assert parse_length(bad) is None


def test_a_list_of_lengths_for_dash_patterns():
    from vecillus.style import _check, _lengths, parse_lengths
    spec = _lengths(0, 100, most=4)
    assert _check(["2mm", 1], spec) == pytest.approx((2 * MM, 1.0))
    assert _check("2mm, 0.5mm 3", spec) == pytest.approx((2 * MM, 0.5 * MM, 3.0))
    for bad in ([], "2mm 1mm 1mm 1mm 1mm", ["1 furlong"], [200], "x", 5):
        with pytest.raises(ValueError):
            _check(bad, spec)
    assert parse_lengths([1, "1pt"]) == pytest.approx((1.0, 96 / 72))


def test_set_takes_a_width_with_a_unit_and_refuses_one_out_of_range():
    st = apply_overrides(load_style("gooch"), ["lines.silhouette_width=0.5mm", "lines.crease_width=0.25pt"])
    assert st.lines.silhouette_width == pytest.approx(0.5 * MM)
    assert st.lines.crease_width == pytest.approx(0.25 * 96 / 72)
    with pytest.raises(VecillusError, match=r"'lines.silhouette_width' must be a length in \[0, 100\] px"):
        apply_overrides(load_style("gooch"), ["lines.silhouette_width=30mm"])  # 113 px
    with pytest.raises(VecillusError, match="must be a length"):
        apply_overrides(load_style("gooch"), ["lines.silhouette_width=2 miles"])


def test_bare_widths_stay_px_and_the_default_drawing_is_unchanged():
    a = vecillus.render(SQUARE, size="200x200", view="top")
    b = vecillus.render(SQUARE, size="200x200", view="top", overrides={"lines.boundary_width": "2px"})
    assert a.style.lines.boundary_width == b.style.lines.boundary_width == 2.0
    assert a.to_svg() == b.to_svg()


def _pdf_stroke_widths(pdf):
    """The width, in PDF points on the page, of every stroke (S) of every content stream:
    the line width `w` in effect, times the scale of the CTM (q/Q/cm tracked)."""
    widths = []
    for m in re.finditer(rb"stream\r?\n", pdf):
        end = pdf.find(b"endstream", m.end())
        try:
            text = zlib.decompress(pdf[m.end():end]).decode("latin-1")
        except zlib.error:
            continue
        ctm, w, stack, nums = np.eye(3), 1.0, [], []
        for tok in re.findall(r"[-+]?[0-9]*\.?[0-9]+|[A-Za-z*'\"]+", text):
            if re.fullmatch(r"[-+]?[0-9]*\.?[0-9]+", tok):
                nums.append(float(tok))
                continue
            if tok == "q":
                stack.append((ctm.copy(), w))
            elif tok == "Q":
                ctm, w = stack.pop()
            elif tok == "cm":
                a, b, c, d, e, f = nums[-6:]
                ctm = np.array([[a, b, 0], [c, d, 0], [e, f, 1]]) @ ctm
            elif tok == "w":
                w = nums[-1]
            elif tok in ("S", "s", "B", "b", "B*", "b*"):
                widths.append(w * np.sqrt(abs(np.linalg.det(ctm[:2, :2]))))
            nums = []
    return widths


@pytest.mark.parametrize("size", ["120mmx90mm", "4.5inx3.5in", "300ptx240pt"])
def test_a_half_millimetre_line_measures_half_a_millimetre_in_the_pdf(size, tmp_path):
    import dataclasses
    from vecillus.style import Lines
    widths = {f.name: "0.5mm" for f in dataclasses.fields(Lines) if f.metadata["kind"] == "length"}
    assert len(widths) >= 5
    ill = vecillus.render(_bushing(tmp_path), style="lines", size=size,
                          overrides={**{f"lines.{k}": v for k, v in widths.items()}, "page.seam_width": 0})
    out = ill.save(tmp_path / "f.pdf")
    strokes = _pdf_stroke_widths(out.read_bytes())
    assert len(strokes) >= 3  # the three kinds of line at least
    for pt in strokes:
        assert pt * 25.4 / 72 == pytest.approx(0.5, abs=1e-4)


def _png_rows(data):
    """(pixels per metre from pHYs or None, greyscale rows as floats in [0, 1], 0 black)."""
    from PIL import Image
    import io
    ppm = None
    i = 8
    while i < len(data):
        n, kind = struct.unpack(">I4s", data[i:i + 8])
        if kind == b"pHYs":
            x, y, unit = struct.unpack(">IIB", data[i + 8:i + 17])
            assert x == y and unit == 1
            ppm = x
        i += 12 + n
    img = Image.open(io.BytesIO(data)).convert("L")
    return ppm, np.asarray(img, dtype=float) / 255


@pytest.mark.parametrize("scale", [1, 2, 3.5])
def test_a_half_millimetre_line_measures_half_a_millimetre_in_the_png_at_any_scale(scale, tmp_path):
    ill = vecillus.render(SQUARE, view="top", size="40mmx40mm", drawing_scale="1:1",
                          overrides={**PLAIN, "lines.boundary_width": "0.5mm"})
    ppm, rows = _png_rows(ill.encoded(tmp_path / "f.png", scale))
    assert ppm == round(96 * scale / 0.0254)
    dots_per_mm = ppm / 1000
    row = rows[rows.shape[0] // 2]
    left = 1 - row[: len(row) // 2]  # the square's left side, crossed once
    assert left.sum() / dots_per_mm == pytest.approx(0.5, abs=0.02)
    # and where it is: 15 mm from the page's edge (the 10 mm square centred on 40 mm)
    centre = (left * np.arange(len(left))).sum() / left.sum() + 0.5
    assert centre / dots_per_mm == pytest.approx(15, abs=0.05)


# ------------------------------------------------------------------ margins


def test_a_margin_with_a_unit_is_a_distance_from_every_edge():
    ill = vecillus.render(SQUARE, view="top", size="60mmx40mm", overrides={"page.margin": "5mm"})
    assert ill.style.page.margin == Length(5 * MM, "5mm")
    xs = np.concatenate([np.asarray(g.coords)[:, 0] for g in ill.lines["boundary"]])
    ys = np.concatenate([np.asarray(g.coords)[:, 1] for g in ill.lines["boundary"]])
    # fitted into 50 x 30 mm: the square is 30 mm, centred
    assert (ys.min() / MM, ys.max() / MM) == pytest.approx((5, 35), abs=1e-6)
    assert (xs.min() / MM, xs.max() / MM) == pytest.approx((15, 45), abs=1e-6)


def test_a_bare_margin_is_still_a_fraction_of_the_page():
    ill = vecillus.render(SQUARE, view="top", size="200x100", overrides={"page.margin": 0.1})
    ys = np.concatenate([np.asarray(g.coords)[:, 1] for g in ill.lines["boundary"]])
    assert (ys.min(), ys.max()) == pytest.approx((10, 90), abs=1e-6)


def test_a_margin_that_leaves_no_room_is_refused():
    with pytest.raises(VecillusError, match="'page.margin' \\(30mm\\) leaves no room"):
        vecillus.render(SQUARE, size="50mmx50mm", overrides={"page.margin": "30mm"})
    with pytest.raises(VecillusError, match="a fraction of the page in \\[0, 0.45\\]"):
        apply_overrides(load_style("gooch"), ["page.margin=0.6"])


# ------------------------------------------------------------------ the PNG's DPI


def _cli_png(tmp_path, *args):
    out = tmp_path / "f.png"
    assert cli.main(["render", str(_stl(tmp_path)), "-o", str(out), *args]) == 0
    return out.read_bytes()


def _size(png):
    return struct.unpack(">II", png[16:24])


def _ppm(png):
    i = png.find(b"pHYs")
    return None if i < 0 else struct.unpack(">IIB", png[i + 4:i + 13])


def test_dpi_is_recorded_and_sets_the_raster_of_a_print_page(tmp_path):
    png = _cli_png(tmp_path, "--size", "120mmx90mm", "--dpi", "300")
    assert _ppm(png) == (11811, 11811, 1)  # 300 / 0.0254
    assert _size(png) == (round(120 / 25.4 * 300), round(90 / 25.4 * 300))


def test_a_print_page_records_96_dpi_times_the_scale(tmp_path):
    png = _cli_png(tmp_path, "--size", "60mmx40mm", "--scale", "2")
    assert _ppm(png) == (round(192 / 0.0254),) * 2 + (1,)
    assert _size(png) == (round(60 * MM * 2), round(40 * MM * 2))


def test_a_px_page_records_a_dpi_only_when_given_and_keeps_its_pixels(tmp_path):
    plain = _cli_png(tmp_path, "--size", "200x100")
    assert _ppm(plain) is None
    tagged = _cli_png(tmp_path, "--size", "200x100", "--dpi", "150")
    assert _ppm(tagged) == (5906, 5906, 1) and _size(tagged) == (200, 100)
    # the same image: only the chunk was added, right after IHDR
    assert tagged[:33] + tagged[33 + 21:] == plain


def test_dpi_in_python_and_its_rule(tmp_path):
    ill = vecillus.render(SQUARE, size="20mmx20mm", dpi=200)
    png = ill.encoded(tmp_path / "f.png")
    assert _ppm(png)[0] == round(200 / 0.0254) and _size(png) == (round(20 / 25.4 * 200),) * 2
    with pytest.raises(VecillusError, match="^dpi=0: dpi must be a positive number"):
        vecillus.render(SQUARE, dpi=0)


# ------------------------------------------------------------------ drawing scale


def _extent(ill):
    pts = np.concatenate([np.asarray(g.coords) for g in ill.lines["boundary"]])
    return pts.min(axis=0), pts.max(axis=0)


@pytest.mark.parametrize("ratio, units, side_mm", [("1:1", None, 10), ("1:2", None, 5), ("2:1", None, 20),
                                                   ("1:2", "cm", 50), ("1:1", "in", 254), (0.5, "px", 5 / MM)])
def test_a_drawing_scale_puts_the_model_at_that_scale_centred(ratio, units, side_mm):
    ill = vecillus.render(SQUARE, view="top", size="300mmx300mm", drawing_scale=ratio, units=units)
    lo, hi = _extent(ill)
    assert (hi - lo) / MM == pytest.approx([side_mm, side_mm], rel=1e-9)
    assert (lo + hi) / 2 / MM == pytest.approx([150, 150], abs=1e-9)


def test_a_drawing_scale_ignores_the_page_size_and_the_view_keeps_lengths():
    a = vecillus.render(SQUARE, view="top", size="100mmx80mm", drawing_scale="1:1")
    b = vecillus.render(SQUARE, view="top", size="200mmx80mm", drawing_scale="1:1")
    (la, ha), (lb, hb) = _extent(a), _extent(b)
    assert np.allclose(ha - la, hb - lb)


def test_a_drawing_scale_needs_an_orthographic_camera(tmp_path, capsys):
    with pytest.raises(VecillusError, match="^drawing_scale='1:2': drawing_scale needs an orthographic camera"):
        vecillus.render(SQUARE, drawing_scale="1:2", perspective=40)
    assert cli.main(["render", "-o", str(tmp_path / "x.svg"), "--drawing-scale", "1:2", "--perspective", "40"]) == 2
    err = capsys.readouterr().err
    assert err == ("vecillus: error: --drawing-scale 1:2: --drawing-scale needs an orthographic camera: "
                   "leave out --perspective\n")
    for bad in ("1:0", "0:2", "a:b", "1:2:3", "2e6:1"):
        assert cli.main(["render", "-o", str(tmp_path / "x.svg"), "--drawing-scale", bad]) == 2
        assert capsys.readouterr().err.startswith(f"vecillus: error: --drawing-scale {bad}: drawing scale must look like")
    assert cli.main(["render", "-o", str(tmp_path / "x.svg"), "--units", "cm"]) == 2
    assert "--units needs --drawing-scale" in capsys.readouterr().err


# ------------------------------------------------------------------ camera reuse


@pytest.mark.parametrize("args", [["--size", "120mmx90mm"], ["--view", "front", "--azimuth", "20"],
                                  ["--perspective", "35", "--distance", "3"],
                                  ["--drawing-scale", "1:2", "--size", "80mmx60mm"]])
def test_camera_in_reproduces_the_same_bytes(args, tmp_path):
    mesh = str(_bushing(tmp_path))
    first, again, cam = tmp_path / "a.svg", tmp_path / "b.svg", tmp_path / "cam.json"
    assert cli.main(["render", mesh, "-o", str(first), "--camera-out", str(cam), *args]) == 0
    data = json.loads(cam.read_text())
    assert {"mvp", "width", "height"} <= data.keys()  # the contract's keys are still there
    assert cli.main(["render", mesh, "-o", str(again), "--camera-in", str(cam)]) == 0
    assert again.read_bytes() == first.read_bytes()
    png_a, png_b = tmp_path / "a.png", tmp_path / "b.png"
    assert cli.main(["render", mesh, "-o", str(png_a), *args]) == 0
    assert cli.main(["render", mesh, "-o", str(png_b), "--camera-in", str(cam)]) == 0
    assert png_a.read_bytes() == png_b.read_bytes()


def test_one_camera_for_a_series_of_figures(tmp_path):
    """Two different meshes seen through the camera of the first: the same projection."""
    cam = tmp_path / "cam.json"
    a = vecillus.render(SQUARE, view="dimetric", size="300x200")
    cam.write_text(json.dumps(a.camera.to_json()))
    moved = (SQUARE[0] * 0.5, SQUARE[1])  # another part, smaller: no refit
    b = vecillus.render(moved, camera_in=cam)
    assert np.array_equal(a.mvp, b.mvp) and (b.width, b.height) == (300, 200)
    la, ha = _extent(a)
    lb, hb = _extent(b)
    assert np.allclose(hb - lb, (ha - la) * 0.5)


BAD_CAMERAS = {
    "not-json": (b"{mvp:", "not a vecillus camera file: not JSON"),
    "a-list": (b"[1, 2]", "not a vecillus camera file: it must be a JSON object"),
    "old": (json.dumps({"mvp": np.eye(4).tolist(), "width": 8, "height": 6}).encode(),
            "it has no 'view', 'proj' (written by an older vecillus: write it again with --camera-out)"),
    "short": (json.dumps({"view": [[1, 0], [0, 1]], "proj": np.eye(4).tolist(), "width": 8, "height": 6}).encode(),
              "'view' must be 4x4 finite numbers"),
    "nan": (b'{"view": [[NaN,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "proj": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], '
            b'"width": 8, "height": 6}', "not JSON"),
    "zero-page": (json.dumps({"view": np.eye(4).tolist(), "proj": np.eye(4).tolist(), "width": 0, "height": 6}).encode(),
                  "'width' must be a number of px from 1 to 1e6"),
    "binary": (b"\xff\xfe\x00", "not JSON"),
    "huge": (b" " * (64 * 1024 + 1), "larger than 64 kB"),
}


@pytest.mark.parametrize("case", sorted(BAD_CAMERAS))
def test_a_bad_camera_file_is_one_line_and_exit_2(case, tmp_path, capsys):
    data, problem = BAD_CAMERAS[case]
    cam = tmp_path / "cam.json"
    cam.write_bytes(data)
    out = tmp_path / "x.svg"
    out.write_bytes(b"keep")
    assert cli.main(["render", "-o", str(out), "--camera-in", str(cam)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vecillus: error: {cam}: ") and problem in err and err.count("\n") == 1
    assert out.read_bytes() == b"keep"


def test_camera_in_refuses_other_camera_settings_and_another_page(tmp_path, capsys):
    cam = tmp_path / "cam.json"
    square = str(_stl(tmp_path))
    assert cli.main(["render", square, "-o", str(tmp_path / "a.svg"), "--size", "300x200", "--camera-out", str(cam)]) == 0
    assert cli.main(["render", "-o", str(tmp_path / "b.svg"), "--camera-in", str(cam), "--view", "top"]) == 2
    assert capsys.readouterr().err.endswith("--camera-in gives the whole camera: leave out --view\n")
    assert cli.main(["render", "-o", str(tmp_path / "b.svg"), "--camera-in", str(cam), "--size", "400x200"]) == 2
    assert "the camera is for a 300 x 200 page, not 400 x 200" in capsys.readouterr().err
    assert cli.main(["render", square, "-o", str(tmp_path / "b.svg"), "--camera-in", str(cam), "--size", "300x200"]) == 0
    assert cli.main(["render", "-o", str(tmp_path / "b.svg"), "--camera-in", str(tmp_path / "none.json")]) == 2
    assert capsys.readouterr().err.endswith("none.json: camera file not found\n")


# ------------------------------------------------------------------ scenes and manifests


def _scene(tmp_path, extra):
    mesh = _stl(tmp_path)
    (tmp_path / "scene.yaml").write_text(f"parts:\n  - mesh: {mesh.name}\n" + extra)
    return tmp_path / "scene.yaml"


def test_a_scene_takes_a_drawing_scale_a_dpi_and_a_camera_file_beside_it(tmp_path):
    scene = _scene(tmp_path, "camera: {view: top, drawing_scale: '1:2'}\npage: {size: 40mmx40mm, dpi: 200, margin: 2mm}\n")
    ill = render_scene(scene)
    lo, hi = _extent(ill)
    assert (hi - lo) / MM == pytest.approx([5, 5]) and ill.dpi == 200
    assert ill.style.page.margin == Length(2 * MM, "2mm")
    (tmp_path / "cams").mkdir()
    (tmp_path / "cams" / "c.json").write_text(json.dumps(ill.camera.to_json()))
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "square.stl").write_bytes((tmp_path / "square.stl").read_bytes())
    (tmp_path / "sub" / "s2.yaml").write_text("parts:\n  - mesh: square.stl\ncamera_in: ../cams/c.json\n"
                                              "page: {margin: 2mm}\n")
    again = render_scene(tmp_path / "sub" / "s2.yaml")
    assert again.to_svg() == ill.to_svg()
    # an option given over the scene's camera file replaces it
    front = render_scene(tmp_path / "sub" / "s2.yaml", view="front")
    assert not np.array_equal(front.mvp, ill.mvp)


def test_a_scene_with_a_bad_drawing_scale_names_the_key(tmp_path):
    scene = _scene(tmp_path, "camera: {drawing_scale: '1:x'}\n")
    with pytest.raises(VecillusError, match=r"'camera.drawing_scale': drawing scale must look like"):
        render_scene(scene)
    scene = _scene(tmp_path, "camera: {drawing_scale: '1:2', perspective: 30}\n")
    with pytest.raises(VecillusError, match=r"'camera.drawing_scale' needs an orthographic camera"):
        render_scene(scene)


def test_a_manifest_takes_the_camera_file_relative_to_itself(tmp_path):
    from vecillus.build import build_figure, figure_key, load_manifest
    _stl(tmp_path)
    first = vecillus.render(tmp_path / "square.stl", view="trimetric", size="50mmx30mm", drawing_scale="2:1")
    (tmp_path / "cam.json").write_text(json.dumps(first.camera.to_json()))
    (tmp_path / "m.yaml").write_text(
        "figures:\n  - {name: a, mesh: square.stl, camera_in: cam.json, dpi: 150, outputs: [a.svg, a.png]}\n"
        "  - {name: b, mesh: square.stl, view: trimetric, size: 50mmx30mm, drawing_scale: '2:1', units: mm,"
        " outputs: [b.svg]}\n")
    specs = load_manifest(tmp_path / "m.yaml")
    assert specs[0]["camera_in"] == str(tmp_path / "cam.json")
    for s in specs:
        assert build_figure(s)["ok"]
    assert (tmp_path / "a.svg").read_bytes() == (tmp_path / "b.svg").read_bytes() == first.to_svg().encode()
    png = (tmp_path / "a.png").read_bytes()
    assert _ppm(png)[0] == round(150 / 0.0254) and _size(png) == (round(50 / 25.4 * 150), round(30 / 25.4 * 150))
    key = figure_key(specs[0])
    (tmp_path / "cam.json").write_text(json.dumps(vecillus.render(SQUARE).camera.to_json()))
    assert figure_key(specs[0]) != key  # the camera file's bytes are an input of the figure


def test_a_manifest_refuses_camera_in_with_a_view(tmp_path):
    from vecillus.build import load_manifest
    _stl(tmp_path)
    (tmp_path / "m.yaml").write_text("figures:\n  - {name: a, mesh: square.stl, camera_in: c.json, view: top,"
                                     " outputs: [a.svg]}\n")
    with pytest.raises(VecillusError, match=r"'figures\[0\].camera_in' gives the whole camera: leave out "
                                            r"'figures\[0\].view'"):
        load_manifest(tmp_path / "m.yaml")
