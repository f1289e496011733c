"""page.layers parts: the SVG's fills and lines as Inkscape layers named after the parts, with
the image of the ungrouped SVG; and where part names come from."""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import dataclasses

import cairosvg
import numpy as np
import pytest
import trimesh
from PIL import Image

import vecillus
from vecillus.scenefile import render_scene
from vecillus.svg import to_svg

ROOT = Path(__file__).resolve().parents[1]
ASSEMBLY = ROOT / "samples" / "assembly" / "scene.yaml"
INK = "{http://www.inkscape.org/namespaces/inkscape}"
SVG = "{http://www.w3.org/2000/svg}"
# The part layers are plain groups around the paths of the SVG without them, in the same
# order (in a scene of several parts, fills and lines are painted part by part whether or not
# the layers are asked for), so both rasterisers give the same image, pixel for pixel.


@pytest.fixture(scope="module")
def assembly():
    return render_scene(ASSEMBLY), render_scene(ASSEMBLY, overrides=["page.layers=parts"])


def raster(svg: str) -> np.ndarray:
    png = cairosvg.svg2png(bytestring=svg.encode("utf-8"))
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"), dtype=np.int16)


def layers_of(svg: str) -> list[ET.Element]:
    return [g for g in ET.fromstring(svg) if g.get(f"{INK}groupmode") == "layer"]


def test_one_layer_per_part_labelled_with_its_name(assembly):
    plain, parts = assembly
    svg = parts.to_svg()
    assert 'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"' in svg
    assert "inkscape" not in plain.to_svg()  # the default is ungrouped
    layers = layers_of(svg)
    labels = [g.get(f"{INK}label") for g in layers]
    names = ["plate", "bushing", "shaft", "pulley", "bolt-1", "bolt-2", "bolt-3", "bolt-4"]
    fill_layers, lines_layers = layers[:8], layers[9:]
    assert sorted(labels[:8]) == sorted(names)  # fills: parts in order of their farthest fill
    assert labels[8] == "highlights"
    assert labels[9:] == [f"{n} lines" for n in names]  # lines: parts in order
    ids = [g.get("id") for g in layers]
    assert len(set(ids)) == len(ids)
    # every fill in exactly one layer, the fill ids those of the Drawing
    fills = [p.get("id") for g in fill_layers for p in g]  # fill-<n>, or fill-<n>-<k> for piece k
    assert len(set(fills)) == len(fills)
    assert {int(f.split("-")[1]) for f in fills} == set(range(len(parts.drawing.fills.geometry)))
    # painting order: the fills' numbers increase through the layers
    nums = [int(f.split("-")[1]) for f in fills]  # pieces of one fill share its number
    assert nums == sorted(nums)
    # the lines: all of them, each once, in its part's layer
    got = [p.get("id") for g in lines_layers for p in g.iter(f"{SVG}path")]
    assert len(set(got)) == len(got) == sum(len(v) for v in parts.lines.values())
    for g, k in zip(lines_layers, range(8)):
        for kind_group in g:
            kind = kind_group.get("class").split()[-1]
            owner = dict(zip(range(len(parts.lines[kind])), parts.line_parts[kind]))
            assert all(owner[int(p.get("id").rsplit("-", 1)[1])] == k for p in kind_group)
    assert parts.to_svg() == render_scene(ASSEMBLY, overrides=["page.layers=parts"]).to_svg()  # same bytes


def test_regions_never_span_parts(assembly):
    _, parts = assembly
    dr = parts.drawing
    assert dr.fill_part is not None and len(dr.fill_part) == len(dr.fills.geometry)
    assert set(dr.fill_part.tolist()) == set(range(8))


def ungrouped(ill) -> str:
    """The SVG of the same Drawing without the part layers."""
    svg = to_svg(dataclasses.replace(ill.drawing, part_names=()))
    assert "inkscape" not in svg
    return svg


def test_fills_unchanged_by_the_layers(assembly):
    _, parts = assembly
    no_lines = dataclasses.replace(parts.drawing, lines=(), line_sequence=None,
                                   layers=tuple(n for n in parts.drawing.layers if not n.startswith("lines-")))
    assert np.array_equal(raster(to_svg(no_lines)), raster(to_svg(dataclasses.replace(no_lines, part_names=()))))


def test_the_layers_only_group_the_default_svg(assembly):
    """Without the layer groups, the SVG with part layers is the default SVG, byte for byte."""
    plain, parts = assembly
    assert ungrouped(parts) == plain.to_svg()


@pytest.mark.parametrize("scale", [1.0, 0.5, 2.0])
def test_same_image_in_cairo(assembly, scale):
    plain, parts = assembly
    a = np.asarray(Image.open(io.BytesIO(plain.encoded(format="png", scale=scale))).convert("RGBA"))
    b = np.asarray(Image.open(io.BytesIO(parts.encoded(format="png", scale=scale))).convert("RGBA"))
    assert a.shape == b.shape and np.array_equal(a, b)


@pytest.fixture(scope="module")
def drawing_with_hidden():
    """The assembly as a technical drawing (hidden lines dashed), without and with layers."""
    return (render_scene(ASSEMBLY, style="hidden-lines"),
            render_scene(ASSEMBLY, style="hidden-lines", overrides=["page.layers=parts"]))


@pytest.mark.slow
@pytest.mark.parametrize("which", ["gooch", "hidden-lines"])
def test_same_image_in_chromium(assembly, drawing_with_hidden, tmp_path, which):
    from tests.test_browser import _need_chromium, screenshot
    _need_chromium()
    plain, parts = assembly if which == "gooch" else drawing_with_hidden
    w, h = int(plain.width), int(plain.height)
    a = screenshot(plain.to_svg(), w, h, tmp_path / "plain")
    b = screenshot(parts.to_svg(), w, h, tmp_path / "parts")
    assert np.array_equal(a, b)


def test_hidden_lines_are_layers_per_part_too(drawing_with_hidden):
    """Hidden lines go in one layer per part ("<name> hidden lines"), each line in its own
    part's layer; a page line is still drawn once across parts (dashes in step); the image is
    the default one, pixel for pixel."""
    plain, parts = drawing_with_hidden
    svg = parts.to_svg()
    layers = {g.get(f"{INK}label"): g for g in layers_of(svg)}
    names = ["plate", "bushing", "shaft", "pulley", "bolt-1", "bolt-2", "bolt-3", "bolt-4"]
    hidden = [n for n in layers if n.endswith(" hidden lines")]
    assert hidden == [f"{n} hidden lines" for n in names]
    for k, n in enumerate(names):
        for p in layers[f"{n} hidden lines"].iter(f"{SVG}path"):
            kind, idx = p.get("id").split("-")[1], int(p.get("id").rsplit("-", 1)[1])
            assert parts.line_parts[f"hidden-{kind}"][idx] == k
    every = [g for kind in parts.hidden_lines for g in parts.hidden_lines[kind]]
    assert sum(len(parts.hidden_lines[kind]) for kind in parts.hidden_lines) == sum(
        len(v) for k, v in parts.line_parts.items() if k.startswith("hidden-"))
    import shapely
    total = sum(g.length for g in every)
    assert shapely.union_all(every).length == pytest.approx(total, rel=1e-9)  # no piece drawn twice
    a = np.asarray(Image.open(io.BytesIO(plain.encoded(format="png"))).convert("RGBA"))
    b = np.asarray(Image.open(io.BytesIO(parts.encoded(format="png"))).convert("RGBA"))
    assert np.array_equal(a, b)


def test_names_are_escaped_and_from_geometry_names():
    s = trimesh.Scene()
    s.add_geometry(trimesh.creation.box(), geom_name='a<b & "c"')
    s.add_geometry(trimesh.creation.icosphere().apply_translation([3, 0, 0]), geom_name="ball")
    ill = vecillus.render(s, size="200x100", overrides={"page.layers": "parts"})
    svg = ill.to_svg()
    assert 'inkscape:label="a&lt;b &amp; &quot;c&quot;"' in svg
    labels = [g.get(f"{INK}label") for g in layers_of(svg)]
    assert set(labels[:2]) == {'a<b & "c"', "ball"}


def test_one_part_file_is_named_by_its_stem(tmp_path):
    p = tmp_path / "bracket.stl"
    trimesh.creation.box().export(p)
    svg = vecillus.render(p, size="200x100", overrides={"page.layers": "parts"}).to_svg()
    assert re.findall(r'inkscape:label="([^"]*)"', svg)[0] == "bracket"
    assert vecillus.load_scene(p).part_names == ("bracket",)


def test_flat_style_has_few_plain_paths():
    """The flat style: no gradients, no highlights, no seam strokes, and a part of one colour
    (a matte torus) is one path."""
    t = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=48, minor_sections=24)
    svg = vecillus.render(t, style="flat", size="300x200").to_svg()
    assert "<linearGradient" not in svg and "stroke-width" not in svg.split('id="lines-')[0]
    assert svg.count('class="fill"') == 1 and "highlight shape" not in svg
    gooch = vecillus.render(t, size="300x200").to_svg()
    assert gooch.count('class="fill"') > 100  # (the default: a gradient per curved face)
