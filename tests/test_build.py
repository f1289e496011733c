"""Batch builds (README "Batch builds"): `vecillus build MANIFEST [-j N] [--force]`.

Runs the real CLI in a temporary project (meshes, a style file, a scene, a manifest) and
checks what a build system must: every output written and valid, an unchanged figure skipped
(outputs untouched), exactly the figures whose inputs changed rebuilt, a bad figure failing
alone (exit 1), a bad manifest refused (exit 2, one line), and the report lines. The README's
manifest example is built as it stands.
"""

from __future__ import annotations

import io
import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import cairosvg
import pytest
import trimesh
import yaml

import vecillus
import vecillus.build as vbuild
from vecillus.errors import VecillusError
from tests.support.helpers import ASSEMBLY, build_status, cli, describe, readme_block








MANIFEST = {
    "output_dir": "out",
    "figures": [
        {"name": "ball", "mesh": "models/ball.ply", "view": "front", "size": "240x180",
         "outputs": ["ball.svg", "ball.png", "ball.pdf"]},
        {"name": "box", "mesh": "models/box.stl", "style": "flat.yaml", "set": {"lines.crease_angle": 20},
         "outputs": ["box.svg"]},
        {"name": "pair", "scene": "pair.yaml", "size": "320x200", "scale": 2, "outputs": ["pair.svg", "pair.png"]},
    ],
}


def make_project(d):
    d = Path(d)
    (d / "models").mkdir(parents=True)
    ball = trimesh.creation.icosphere(subdivisions=1)
    box = trimesh.creation.box(extents=[2, 1, 1])
    (d / "models" / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    (d / "models" / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(box))
    (d / "flat.yaml").write_text("shading: {model: constant}\nhighlight: {enabled: false}\n")
    (d / "pair.yaml").write_text(yaml.safe_dump({
        "parts": [{"mesh": "models/box.stl", "material": {"type": "matte", "color": "#80a0c0"}},
                  {"mesh": "models/ball.ply", "translate": [0, 0, 1.2]}],
        "style": "flat.yaml"}))
    (d / "figures.yaml").write_text(yaml.safe_dump(MANIFEST, sort_keys=False))
    return d


def outputs(d):
    return sorted(p.name for p in (Path(d) / "out").iterdir())


def mtimes(d):
    return {p.name: p.stat().st_mtime_ns for p in (Path(d) / "out").iterdir()}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A project built once with -j 2 (the state later tests start from, each in a copy)."""
    d = make_project(tmp_path_factory.mktemp("built") / "proj")
    r = cli(["build", "figures.yaml", "-j", "2"], d)
    return d, r


def copy_of(built, tmp_path):
    d = tmp_path / "proj"
    shutil.copytree(built[0], d)
    return d


@pytest.mark.slow
@pytest.mark.cli
def test_first_build_writes_every_output(built):
    d, r = built
    assert r.returncode == 0, describe(r)
    st, summary = build_status(r)
    assert st == {"ball": "built", "box": "built", "pair": "built"}, describe(r)
    assert summary == "3 built, 0 skipped, 0 failed"
    assert outputs(d) == ["ball.pdf", "ball.png", "ball.svg", "box.svg", "pair.png", "pair.svg"]
    out = d / "out"
    for svg in out.glob("*.svg"):
        assert ET.parse(svg).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    assert (out / "ball.pdf").read_bytes().startswith(b"%PDF")
    assert (out / "ball.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    root = ET.parse(out / "ball.svg").getroot()
    assert root.get("viewBox").replace(",", " ").split()[2:] in (["240", "180"], ["240.0", "180.0"])
    # every output comes from the same Illustration: the PNG is the SVG rasterised
    assert (out / "ball.png").read_bytes() == cairosvg.svg2png(bytestring=(out / "ball.svg").read_bytes())
    # scale 2: twice the pixels
    import struct
    w, h = struct.unpack(">II", (out / "pair.png").read_bytes()[16:24])
    assert (w, h) == (640, 400)
    cache = json.loads((d / ".vecillus-cache.json").read_text())
    figures = cache["manifests"]["figures.yaml"]  # per manifest file, then per figure
    assert set(figures) == {"ball", "box", "pair"}
    assert set(figures["ball"]["outputs"]) == {"out/ball.svg", "out/ball.png", "out/ball.pdf"}


@pytest.mark.slow
@pytest.mark.cli
def test_unchanged_figures_are_skipped(built, tmp_path):
    d = copy_of(built, tmp_path)
    before = mtimes(d)
    r = cli(["build", "figures.yaml"], d)
    assert r.returncode == 0, describe(r)
    st, summary = build_status(r)
    assert st == {"ball": "skipped", "box": "skipped", "pair": "skipped"}
    assert "skipped ball (up to date)" in r.stdout.splitlines()
    assert summary == "0 built, 3 skipped, 0 failed"
    assert mtimes(d) == before

    # --force rebuilds everything
    r = cli(["build", "figures.yaml", "--force", "-j", "1"], d)
    assert build_status(r)[1] == "3 built, 0 skipped, 0 failed", describe(r)


@pytest.mark.slow
@pytest.mark.cli
def test_exactly_the_changed_figures_are_rebuilt(built, tmp_path):
    d = copy_of(built, tmp_path)
    # a mesh both 'ball' and the scene 'pair' read
    ball = trimesh.creation.icosphere(subdivisions=2)
    (d / "models" / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    r = cli(["build", "figures.yaml"], d)
    assert build_status(r)[0] == {"ball": "built", "box": "skipped", "pair": "built"}, describe(r)

    # the style file ('box' names it, and the scene does)
    (d / "flat.yaml").write_text("shading: {model: constant, color: [0.5, 0.6, 0.7]}\nhighlight: {enabled: false}\n")
    r = cli(["build", "figures.yaml"], d)
    assert build_status(r)[0] == {"ball": "skipped", "box": "built", "pair": "built"}, describe(r)

    # the scene text
    (d / "pair.yaml").write_text((d / "pair.yaml").read_text() + "camera: {view: top}\n")
    # a figure's own settings
    m = yaml.safe_load((d / "figures.yaml").read_text())
    m["figures"][0]["view"] = "left"
    (d / "figures.yaml").write_text(yaml.safe_dump(m, sort_keys=False))
    r = cli(["build", "figures.yaml"], d)
    assert build_status(r)[0] == {"ball": "built", "box": "skipped", "pair": "built"}, describe(r)

    # a deleted output
    (d / "out" / "box.svg").unlink()
    r = cli(["build", "figures.yaml"], d)
    assert build_status(r)[0] == {"ball": "skipped", "box": "built", "pair": "skipped"}, describe(r)
    assert (d / "out" / "box.svg").exists()


@pytest.mark.slow
@pytest.mark.cli
def test_a_bad_figure_fails_alone(built, tmp_path):
    d = copy_of(built, tmp_path)
    m = yaml.safe_load((d / "figures.yaml").read_text())
    m["figures"][0]["mesh"] = "models/gone.ply"
    m["figures"][1]["set"] = {"shading.b": 9}  # out of range: fails when rendered
    m["figures"].append({"name": "new", "mesh": "models/box.stl", "view": "top", "outputs": ["new.svg"]})
    (d / "figures.yaml").write_text(yaml.safe_dump(m, sort_keys=False))
    r = cli(["build", "figures.yaml", "-j", "2"], d)
    assert r.returncode == 1, describe(r)
    st, summary = build_status(r)
    assert st == {"ball": "FAILED", "box": "FAILED", "pair": "skipped", "new": "built"}, describe(r)
    assert summary == "1 built, 1 skipped, 2 failed"
    failed = {line.split(":")[0]: line for line in r.stdout.splitlines() if line.startswith("FAILED")}
    assert "gone.ply" in failed["FAILED ball"] and "not found" in failed["FAILED ball"]
    assert "shading.b" in failed["FAILED box"]
    assert "Traceback" not in r.stdout + r.stderr

    # fixed, the failed figures are built (they were not cached as done)
    m["figures"][0]["mesh"] = "models/ball.ply"
    m["figures"][1]["set"] = {"shading.b": 0.5}
    (d / "figures.yaml").write_text(yaml.safe_dump(m, sort_keys=False))
    r = cli(["build", "figures.yaml"], d)
    assert r.returncode == 0, describe(r)
    assert build_status(r)[0] == {"ball": "built", "box": "built", "pair": "skipped", "new": "skipped"}


BAD_MANIFESTS = [
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"]}], "outdir": "x"}, "unknown key 'outdir'"),
    ({"figures": []}, "'figures'"),
    ({"figures": [{"mesh": "m.stl", "outputs": ["a.svg"]}]}, "figures[0].name"),
    ({"figures": [{"name": "a", "outputs": ["a.svg"]}]}, "exactly one of 'mesh' and 'scene'"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "scene": "s.yaml", "outputs": ["a.svg"]}]}, "exactly one"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.jpg"]}]}, "'.jpg'"),
    ({"figures": [{"name": "a", "mesh": "m.stl"}]}, "figures[0].outputs"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"], "veiw": "iso"}]}, "figures[0].veiw"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"], "view": "sideways"}]}, "figures[0].view"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"], "scale": -1}]}, "figures[0].scale"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"]},
                  {"name": "a", "mesh": "m.stl", "outputs": ["b.svg"]}]}, "already called 'a'"),
    ({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"]},
                  {"name": "b", "mesh": "m.stl", "outputs": ["a.svg"]}]}, "also an output of 'a'"),
    ({"defaults": {"zoom": 2}, "figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"]}]}, "defaults.zoom"),
    ("figures: [\n", "invalid YAML"),
]


@pytest.mark.cli
def test_bad_manifests_exit_2_with_one_line(tmp_path):
    # one subprocess for the CLI contract, the rest through the same function in-process
    cases = []
    for i, (data, words) in enumerate(BAD_MANIFESTS):
        p = tmp_path / f"m{i}.yaml"
        p.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
        cases.append((p, words))
        with pytest.raises(VecillusError) as e:
            vbuild.load_manifest(p)
        assert Path(e.value.source) == p and words in e.value.problem, (words, str(e.value))
    p, words = cases[7]
    r = cli(["build", p.name], tmp_path)
    assert r.returncode == 2, describe(r)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"vecillus: error: {p.name}: ") and words in lines[0], describe(r)
    assert r.stdout == ""
    r = cli(["build", "missing.yaml"], tmp_path)
    assert r.returncode == 2 and "missing.yaml" in r.stderr and "not found" in r.stderr, describe(r)
    (tmp_path / "ok.yaml").write_text(yaml.safe_dump({"figures": [{"name": "a", "mesh": "m.stl", "outputs": ["a.svg"]}]}))
    r = cli(["build", "ok.yaml", "-j", "0"], tmp_path)
    assert r.returncode == 2 and "-j 0" in r.stderr, describe(r)


def test_defaults_and_output_dir(tmp_path):
    d = make_project(tmp_path / "proj")
    (d / "figures.yaml").write_text(yaml.safe_dump({
        "output_dir": "../site/img",
        "defaults": {"mesh": "models/box.stl", "size": "100x80", "style": "lines"},
        "figures": [{"name": "d1", "outputs": ["d1.svg"]},
                    {"name": "d2", "mesh": "models/ball.ply", "size": "120x90", "outputs": ["sub/d2.svg"]}],
    }))
    counts = vbuild.build(d / "figures.yaml", jobs=1, stream=io.StringIO())
    assert counts == {"built": 2, "skipped": 0, "failed": 0}
    site = tmp_path / "site" / "img"
    r1, r2 = ET.parse(site / "d1.svg").getroot(), ET.parse(site / "sub" / "d2.svg").getroot()
    assert (r1.get("width"), r1.get("height")) == ("100", "80")
    assert (r2.get("width"), r2.get("height")) == ("120", "90")
    specs = {s["name"]: s for s in vbuild.load_manifest(d / "figures.yaml")}
    assert specs["d1"]["mesh"].endswith("box.stl") and specs["d2"]["mesh"].endswith("ball.ply")
    assert specs["d1"]["style"] == "lines"


def test_render_once_per_figure(tmp_path, monkeypatch):
    d = make_project(tmp_path / "proj")
    calls = []
    real = vecillus.render

    def counting(*a, **k):
        calls.append(a[0])
        return real(*a, **k)

    monkeypatch.setattr(vecillus, "render", counting)
    out = io.StringIO()
    counts = vbuild.build(d / "figures.yaml", jobs=1, stream=out)
    assert counts == {"built": 3, "skipped": 0, "failed": 0}, out.getvalue()
    assert len(calls) == 3  # six outputs, three renders
    assert out.getvalue().splitlines()[-1] == "3 built, 0 skipped, 0 failed"


def test_a_figure_in_three_formats_composes_one_drawing_and_writes_it_once(tmp_path, monkeypatch):
    import vecillus.compose
    import vecillus.svg
    mesh = tmp_path / "box.stl"
    trimesh.creation.box().export(mesh)
    (tmp_path / "figures.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "box", "mesh": "box.stl", "size": "200x150",
         "outputs": ["out/box.svg", "out/box.pdf", "out/box.png"]}]}))
    calls = {"compose": 0, "svg": 0}
    compose, to_svg = vecillus.compose.compose, vecillus.svg.to_svg

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(vecillus.compose, "compose", counted("compose", compose))
    monkeypatch.setattr(vecillus.svg, "to_svg", counted("svg", to_svg))
    counts = vbuild.build(tmp_path / "figures.yaml", jobs=1, stream=io.StringIO())
    assert counts == {"built": 1, "skipped": 0, "failed": 0}
    assert calls == {"compose": 1, "svg": 1}  # SVG, PDF and PNG from one Drawing and one SVG text
    assert cairosvg.svg2png(bytestring=(tmp_path / "out" / "box.svg").read_bytes()) == \
        (tmp_path / "out" / "box.png").read_bytes()


def test_figure_key(tmp_path):
    d = make_project(tmp_path / "proj")
    specs = {s["name"]: s for s in vbuild.load_manifest(d / "figures.yaml")}
    k = {n: vbuild.figure_key(s) for n, s in specs.items()}
    assert len(set(k.values())) == 3
    assert vbuild.figure_key(specs["ball"]) == k["ball"]  # stable
    # a moved tree keeps its keys (contents are hashed, not paths)
    moved = shutil.copytree(d, tmp_path / "moved")
    specs2 = {s["name"]: s for s in vbuild.load_manifest(moved / "figures.yaml")}
    assert {n: vbuild.figure_key(s) for n, s in specs2.items()} == k
    # settings and the version change the key; the outputs do not
    assert vbuild.figure_key({**specs["ball"], "view": "top"}) != k["ball"]
    assert vbuild.figure_key({**specs["box"], "set": {"lines.crease_angle": 21}}) != k["box"]
    assert vbuild.figure_key({**specs["ball"], "outputs": ["elsewhere.svg"]}) == k["ball"]
    old = vecillus.__version__
    try:
        vecillus.__version__ = old + ".post1"
        assert vbuild.figure_key(specs["ball"]) != k["ball"]
    finally:
        vecillus.__version__ = old
    with pytest.raises(VecillusError):
        vbuild.figure_key({**specs["ball"], "mesh": str(d / "nope.ply")})


class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_line_on_a_tty():
    tty = _TTY()
    rep = vbuild._Report(3, tty)
    rep("skipped", "a")
    rep("built", "b")
    rep("failed", "c", "boom")
    rep.summary()
    text = tty.getvalue()
    assert "\r[" in text and "1/3" in text and "2/3" in text
    assert "FAILED c: boom\n" in text
    assert "built b" not in text  # on a TTY only failures get their own line
    assert text.endswith("1 built, 1 skipped, 1 failed\n")
    plain = io.StringIO()
    rep = vbuild._Report(2, plain)
    rep("built", "a")
    rep("skipped", "b")
    rep.summary()
    assert plain.getvalue() == "built a\nskipped b (up to date)\n1 built, 1 skipped, 0 failed\n"


@pytest.mark.slow
@pytest.mark.cli
def test_corrupt_cache_means_rebuild(built, tmp_path):
    d = copy_of(built, tmp_path)
    (d / ".vecillus-cache.json").write_text("{not json")
    r = cli(["build", "figures.yaml", "-j", "1"], d)
    assert r.returncode == 0 and build_status(r)[1] == "3 built, 0 skipped, 0 failed", describe(r)
    assert json.loads((d / ".vecillus-cache.json").read_text())["format"] == vbuild.CACHE_FORMAT


@pytest.mark.slow
@pytest.mark.cli
def test_readme_manifest_example_builds(tmp_path):
    for name in ("plate.stl", "shaft.ply", "bolt.stl"):
        shutil.copy(ASSEMBLY / name, tmp_path / name)
    (tmp_path / "scene.yaml").write_text(readme_block("# scene.yaml"))
    (tmp_path / "figures.yaml").write_text(readme_block("# figures.yaml"))
    r = cli(["build", "figures.yaml", "-j", "2"], tmp_path)
    assert r.returncode == 0, describe(r)
    assert build_status(r)[1] == "2 built, 0 skipped, 0 failed"
    out = tmp_path / "figures"
    assert sorted(p.name for p in out.iterdir()) == ["assembly-iso.pdf", "assembly-iso.png", "assembly-iso.svg",
                                                     "shaft-front.png", "shaft-front.svg"]
    r = cli(["build", "figures.yaml"], tmp_path)
    assert build_status(r)[1] == "0 built, 2 skipped, 0 failed", describe(r)


def test_sample_assembly_manifest_loads():
    specs = vbuild.load_manifest(ASSEMBLY / "figures.yaml")
    assert len(specs) >= 2
    for s in specs:
        assert {Path(o).suffix for o in s["outputs"]} == {".svg", ".png", ".pdf"}
        assert Path(s["scene"] or s["mesh"]).exists()
