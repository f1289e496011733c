"""Callouts (a scene's `labels:`): placement rules, hidden anchors, the parts list, errors, and
the labelled figure in cairosvg and Chromium.

Placement is checked on the Drawing's own geometry with shapely, against a silhouette the
test builds itself from the drawing's fills: label boxes never overlap each other or the
silhouette and stay on the page, and leaders never cross. Hidden anchors are checked against
the independent reference (tests/support/reference.py): the point is hidden there, and the
dot the leader ends at shows the same part there.
"""

from __future__ import annotations

import subprocess
import sys
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
import yaml

import vecillus
from vecillus.errors import VecillusError, VecillusWarning
from vecillus.scenefile import load_scene_file, render_scene
from tests.support import reference

ROOT = Path(__file__).resolve().parents[1]
ASSEMBLY = ROOT / "samples" / "assembly" / "scene.yaml"


def _box(path, extents, centre):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    m.export(path)
    return path.name


def _scene(tmp_path, parts, labels, **extra):
    """A scene file of boxes {name: (extents, centre)} with these labels."""
    entries = [{"name": n, "mesh": _box(tmp_path / f"{n}.stl", e, c)} for n, (e, c) in parts.items()]
    data = {"parts": entries, "labels": labels, "page": {"size": "480x360"}, **extra}
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _assembly(tmp_path, labels="auto"):
    data = yaml.safe_load(ASSEMBLY.read_text(encoding="utf-8"))
    for p in data["parts"]:
        p["mesh"] = str(ASSEMBLY.parent / p["mesh"])
    data["labels"] = labels
    path = tmp_path / "assembly.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _silhouette(ill):
    return shapely.union_all([g for g in ill.drawing.fills.geometry if g is not None])


def check_placement(ill, expected):
    """The rules every placement keeps, checked on the Drawing's geometry."""
    c = ill.drawing.callouts
    assert c is not None and ill.drawing.layers[-1] == "labels"
    assert len(c.boxes) == len(c.leaders) == len(c.dots) == expected
    sil = _silhouette(ill)
    W, H = ill.camera.width, ill.camera.height
    for b in c.boxes:
        assert not b.intersects(sil), "a label overlaps the drawing"
        x0, y0, x1, y1 = b.bounds
        assert 0 <= x0 and 0 <= y0 and x1 <= W and y1 <= H, "a label leaves the page"
    for i, j in combinations(range(expected), 2):
        assert not c.boxes[i].intersects(c.boxes[j]), f"labels {i} and {j} overlap"
        assert not c.leaders[i].intersects(c.leaders[j]), f"leaders {i} and {j} cross"
        assert not c.leaders[i].intersects(c.boxes[j]) and not c.leaders[j].intersects(c.boxes[i])
    for lead, dot, b in zip(c.leaders, c.dots, c.boxes):
        coords = np.asarray(lead.coords)
        assert np.allclose(coords[0], dot), "a leader starts at its anchor's dot"
        assert b.buffer(0.01).contains(shapely.Point(coords[-1])), "a leader ends at its label"
    return c


# ------------------------------------------------------------------ three scenes


@pytest.fixture(scope="module")
def assembly(tmp_path_factory):
    return render_scene(_assembly(tmp_path_factory.mktemp("asm")))


def test_assembly_balloons_keep_clear(assembly):
    c = check_placement(assembly, 8)
    assert sorted(round(r, 6) for *_, r in c.balloons) == [round(c.balloons[0][2], 6)] * 8


def test_auto_parts_list(assembly):
    c = assembly.drawing.callouts
    numbers = sorted(int(t.text) for t in c.texts[:8])
    assert numbers == list(range(1, 9))  # one balloon per part
    table = [t.text for t in c.texts[8:]]
    names = ["plate", "bushing", "shaft", "pulley", "bolt-1", "bolt-2", "bolt-3", "bolt-4"]
    assert table == ["Item", "Part"] + [x for k, n in enumerate(names) for x in (str(k + 1), n)]
    # the table lies right of the drawing, on the grown page, and touches neither drawing nor labels
    assert c.table.bounds[0] > assembly.camera.width
    assert assembly.width > assembly.camera.width and c.table.bounds[2] <= assembly.width
    assert not c.table.intersects(_silhouette(assembly))
    svg = assembly.to_svg()
    assert f'width="{assembly.width:.6g}"' in svg and "<text" in svg and ">bushing</text>" in svg


def test_two_parts(tmp_path):
    path = _scene(tmp_path, {"left": ([2, 2, 2], [-2, 0, 0]), "right": ([2, 3, 1], [2, 0, 0])},
                  [{"part": "left", "text": "Left block"}, {"part": "right", "text": "Right & <b>"}])
    ill = render_scene(path)
    c = check_placement(ill, 2)
    assert [t.text for t in c.texts] == ["Left block", "Right & <b>"]
    assert ">Right &amp; &lt;b&gt;</text>" in ill.to_svg()
    # each part anchor's dot lies inside that part's visible region
    frag = ill.fragments
    for k, dot in enumerate(c.dots):
        part = frag.face // 12 == k  # 12 triangles per box, parts in order
        assert shapely.union_all(frag.geometry[part]).contains(shapely.Point(dot))
    assert render_scene(path).to_svg() == ill.to_svg()  # same input, same bytes


def test_many_labels(tmp_path):
    parts = {f"b{i}{j}": ([1, 1, 1 + (i + j) % 3], [2.2 * i, 2.2 * j, 0]) for i in range(4) for j in range(3)}
    labels = [{"part": n, "item": k + 1} for k, n in enumerate(parts)]
    labels += [{"at": [2.2 * i + 0.5, 2.2 * j, 0], "text": f"face {i}{j}"} for i, j in ((0, 0), (3, 2), (1, 2))]
    path = _scene(tmp_path, parts, labels, page={"size": "640x480"})
    ill = render_scene(path)
    check_placement(ill, 15)


def test_no_room_shrinks_the_drawing(tmp_path):
    # seen from the front with no margin, the panel fills the page: no room outside the
    # drawing, so the scene is refitted with a wider margin
    parts = {"a": ([4, 1, 3], [0, 0, 0]), "b": ([1, 1, 1], [0, -1, 0])}
    path = _scene(tmp_path, parts, [{"part": "a", "text": "panel"}, {"part": "b", "text": "knob"}],
                  style={"name": "gooch", "set": {"page.margin": 0}}, camera={"view": "front"})
    plain = vecillus.render(trimesh.creation.box(extents=[4, 1, 3]), size="480x360", view="front",
                            overrides={"page.margin": 0})
    assert _silhouette(plain).area > 0.99 * 480 * 360
    ill = render_scene(path)
    check_placement(ill, 2)
    assert ill.style.page.margin.px > 0 and _silhouette(ill).area < _silhouette(plain).area * 0.9


# ------------------------------------------------------------------ hidden anchors

# front view (camera on -Y): the plate at y = -3 hides the block's middle; the block reaches
# out to the right of the plate; `ghost` sits wholly behind the plate
HIDDEN = {"plate": ([4, 0.5, 4], [0, -3, 0]), "block": ([8, 2, 2], [2, 0, 0]), "ghost": ([1, 1, 1], [0, 2, 0])}


def _world(ill, path):
    sc = load_scene_file(path)
    V, F, off = [], [], 0
    for p in sc.parts:
        m = trimesh.load(p.mesh, force="mesh", process=False)
        V.append(m.vertices @ p.matrix[:3, :3].T + p.matrix[:3, 3])
        F.append(m.faces + off)
        off += len(m.vertices)
    return np.concatenate(V), np.concatenate(F)


def test_hidden_anchor_moves_to_a_visible_point_of_its_part(tmp_path):
    at = [0.0, -1.0, 0.0]  # the block's front face, behind the plate
    path = _scene(tmp_path, HIDDEN, [{"at": at, "part": "block", "text": "block"}, {"at": [3.5, -1.0, 0.0], "text": "seen"}],
                  camera={"view": "front"})
    ill = render_scene(path)
    c = check_placement(ill, 2)
    assert ill.stats["labels_moved"] == ["labels[0]"]
    V, F = _world(ill, path)
    W, H = int(ill.camera.width), int(ill.camera.height)
    face, depth = reference.zbuffer(V, F, ill.mvp, W, H)
    part_of = np.repeat(np.arange(3), 12)

    def pixel(xy):
        return int(xy[1]), int(xy[0])

    clip = reference.to_clip(np.array([at]), ill.mvp)[0]
    ndc = clip[:3] / clip[3]
    q = ((ndc[0] + 1) / 2 * W, (1 - ndc[1]) / 2 * H)
    assert part_of[face[pixel(q)]] == 0 and depth[pixel(q)] < ndc[2] - 1e-3, "the reference sees the plate in front"
    assert part_of[face[pixel(c.dots[0])]] == 1, "the moved anchor is a visible point of the block"
    # the nearest visible point of the block (pulled inside by twice the dot's radius), not any
    rows, cols = np.nonzero(part_of[np.maximum(face, 0)] * (face >= 0) == 1)
    nearest = np.hypot(cols + 0.5 - q[0], rows + 0.5 - q[1]).min()
    assert np.hypot(*(np.array(c.dots[0]) - q)) <= nearest + 2 * c.dot_radius + 1
    # the visible 3D anchor stays where it is: on the block, seen there by the reference too
    clip = reference.to_clip(np.array([[3.5, -1.0, 0.0]]), ill.mvp)[0]
    seen = ((clip[0] / clip[3] + 1) / 2 * W, (1 - clip[1] / clip[3]) / 2 * H)
    assert np.allclose(c.dots[1], seen) and part_of[face[pixel(seen)]] == 1


def test_label_of_a_part_that_shows_nothing_is_dropped(tmp_path):
    path = _scene(tmp_path, HIDDEN, [{"part": "ghost", "item": 1}, {"at": [0, 1.5, 0], "part": "ghost", "item": 2},
                                     {"part": "block", "item": 3}], camera={"view": "front"})
    with pytest.warns(VecillusWarning, match="ghost"):
        ill = render_scene(path)
    assert sum("labels[0]" in w and "dropped" in w for w in ill.warnings) == 1
    assert sum("labels[1]" in w and "hidden" in w for w in ill.warnings) == 1
    c = check_placement(ill, 1)
    assert [t.text for t in c.texts] == ["3"]
    V, F = _world(ill, path)
    face, _ = reference.zbuffer(V, F, ill.mvp, int(ill.width), int(ill.height))
    assert not (np.repeat(np.arange(3), 12)[face[face >= 0]] == 2).any(), "the reference shows no ghost"


# ------------------------------------------------------------------ errors and style keys


@pytest.mark.parametrize("labels, message", [
    ([{"at": [0, 0], "text": "x"}], "'labels[0].at' must be a point [x, y, z]"),
    ([{"part": "nope", "text": "x"}], "'labels[0].part': no part is called 'nope'"),
    ([{"part": "left"}], "'labels[0]' needs one of 'text' and 'item'"),
    ([{"part": "left", "text": "a", "item": 2}], "'labels[0]' needs one of 'text' and 'item'"),
    ([{"text": "a"}], "'labels[0]' needs an anchor"),
    ([{"part": "left", "item": 0}], "'labels[0].item' must be a whole number"),
    ([{"part": "left", "text": "a\nb"}], "'labels[0].text' must be one line"),
    ([{"part": "left", "text": "a", "colour": 1}], "unknown key 'labels[0].colour'"),
    ("all", "'labels' must be a list of labels or auto"),
])
def test_errors_name_the_scene_key(tmp_path, labels, message):
    path = _scene(tmp_path, {"left": ([1, 1, 1], [0, 0, 0])}, labels)
    with pytest.raises(VecillusError) as e:
        load_scene_file(path)
    assert message in str(e.value)


def test_cli_error_is_one_line(tmp_path):
    path = _scene(tmp_path, {"left": ([1, 1, 1], [0, 0, 0])}, [{"part": "right", "item": 1}])
    r = subprocess.run([sys.executable, "-m", "vecillus", "render", str(path), "-o", str(tmp_path / "x.svg")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "'labels[0].part': no part is called 'right'" in r.stderr
    assert not (tmp_path / "x.svg").exists()


def test_label_style_keys(tmp_path):
    path = _scene(tmp_path, {"left": ([1, 1, 1], [0, 0, 0])}, [{"part": "left", "item": 7}])
    big = render_scene(path, overrides={"labels.font_size": "5mm", "labels.balloon_radius": "6mm",
                                        "labels.leader_width": "0.5pt", "labels.color": "#336699"})
    c = big.drawing.callouts
    assert c.font_size == pytest.approx(5 * 96 / 25.4) and c.balloons[0][2] == pytest.approx(6 * 96 / 25.4)
    assert c.leader_width == pytest.approx(0.5 * 96 / 72) and c.color == 0x336699
    with pytest.raises(VecillusError, match="labels.font_size"):
        render_scene(path, overrides={"labels.font_size": "0mm"})


def test_scenes_without_labels_have_no_labels_layer():
    ill = vecillus.render(trimesh.creation.box(), size="200x150")
    assert "labels" not in ill.drawing.layers and ill.drawing.callouts is None
    assert "<text" not in ill.to_svg()


# ------------------------------------------------------------------ text sizes and rasterisers


@pytest.mark.parametrize("font", ["dejavu/DejaVuSans.ttf", "liberation/LiberationSans-Regular.ttf"])
def test_text_width_estimate_is_conservative(font):
    from PIL import ImageFont

    from vecillus.callouts import text_width
    path = Path("/usr/share/fonts/truetype") / font
    if not path.exists():
        pytest.skip(f"{path} is not installed")
    f = ImageFont.truetype(str(path), 100)
    rng = np.random.default_rng(13)
    samples = ["Item", "bolt-4", "WWWWMMMM", "iiiilll", "Ünïcödé €", "パーツ"]
    samples += ["".join(chr(c) for c in rng.integers(32, 127, 24)) for _ in range(50)]
    for s in samples:
        assert text_width(s, 100) >= f.getlength(s) - 0.5, s


@pytest.mark.slow
def test_labelled_figure_in_chromium_matches_cairosvg(tmp_path):
    """Outside the labels' text, the figure within test_browser's tolerance; the text itself
    is hinted and anti-aliased differently by the two (glyph edges differ by up to a pixel,
    about 0.5 % of this small page's pixels), so each label's ink (text or balloon number) is
    compared by its extent instead: the same in both to within a pixel, and inside its box."""
    from PIL import Image

    from tests import test_browser as tb
    tb._need_chromium()
    path = _scene(tmp_path, {"left": ([2, 2, 2], [-2, 0, 0]), "right": ([2, 3, 1], [2, 0, 0])},
                  [{"part": "left", "text": "Left block"}, {"part": "right", "item": 12},
                   {"at": [2, 0, 0.5], "text": "top face"}])
    ill = render_scene(path)
    w, h = int(round(ill.width)), int(round(ill.height))
    browser = tb.screenshot(ill.to_svg(), w, h, tmp_path / "shot")
    cairo = tb.cairo_png(ill, tmp_path / "cairo.png")
    c = ill.drawing.callouts
    text = np.zeros((h, w), dtype=bool)  # every label's box, grown by a pixel
    for b in c.boxes:
        x0, y0, x1, y1 = b.buffer(1).bounds
        text[int(y0):int(np.ceil(y1)), int(x0):int(np.ceil(x1))] = True
    assert text.mean() < 0.05
    mean, within = tb.difference(browser[~text][None], cairo[~text][None])
    assert mean < tb.MEAN_TOL and within >= tb.SHARE_WITHIN, (mean * 255, within)
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    balloons = {(round(x, 3), round(y, 3)): r for x, y, r in c.balloons}
    for b in c.boxes:
        x0, y0, x1, y1 = b.bounds
        r = balloons.get((round((x0 + x1) / 2, 3), round((y0 + y1) / 2, 3)))
        if r is None:  # a text box: its inside, 1.5 px in from its edges
            inside = (xx > x0 + 1.5) & (xx < x1 - 1.5) & (yy > y0 + 1.5) & (yy < y1 - 1.5)
            edge = ~((xx > x0 + 2.5) & (xx < x1 - 2.5) & (yy > y0 + 2.5) & (yy < y1 - 2.5))
        else:  # a balloon: inside its outline
            d = np.hypot(xx - (x0 + x1) / 2, yy - (y0 + y1) / 2)
            inside, edge = d < r - 2, d >= r - 3
        inks = []
        for img in (browser, cairo):
            ink = inside & (img.min(axis=2) < 128)
            rows, cols = np.nonzero(ink)
            assert len(rows) > 5, "the label's text shows"
            assert not (ink & edge).any(), "the text stays well inside its box"
            inks.append(np.array([cols.min(), rows.min(), cols.max(), rows.max()]))
        assert np.abs(inks[0] - inks[1]).max() <= 1, inks
    assert Image.open(tmp_path / "cairo.png").size == (w, h)


def test_face_ids_of_a_labelled_scene_have_no_labels(tmp_path):
    path = _scene(tmp_path, {"left": ([1, 1, 1], [0, 0, 0])}, [{"part": "left", "item": 1}])
    ill = render_scene(path, face_ids=True)
    assert ill.drawing.callouts is None and "<text" not in ill.to_svg()


def test_labels_with_part_layers(tmp_path):
    # the labels layer comes last, after the Inkscape part layers
    path = _scene(tmp_path, {"left": ([1, 1, 1], [-1, 0, 0]), "right": ([1, 1, 1], [1, 0, 0])},
                  [{"part": "left", "item": 1}, {"part": "right", "text": "right"}])
    svg = render_scene(path, overrides={"page.layers": "parts"}).to_svg()
    assert svg.index('id="layer-lines-1"') < svg.index('id="labels"') and svg.endswith("</g></svg>")
