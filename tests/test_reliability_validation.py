"""Validation of values and names (issue 10): each bad value is refused by one rule, on every path.

- far cameras: a distance (or a field of view) that leaves no depth precision is refused by
  the camera's own ranges, on the CLI, the API, scene files and Sphinx; the scene and the CLI
  share one range;
- rules between style keys (metal.low <= metal.high) hold for style files, overrides, scenes,
  builds and hand-made Style objects;
- PNG limits (cairo's 32767 px side, a finite scale) on the CLI, `Illustration.save` and builds;
- style names: a bare name is always a bundled style, whatever the working folder holds;
- smaller ones: empty option values, wrongly typed API arguments (VecillusError, a ValueError),
  materials, `to_svg(0)`, complex vertices, and a warning for a camera inside a closed part.

The CLI cases run in forks of the test process (tests/support/helpers.cli_in_fork), started
together by one module fixture; each checks the contract: exit 2, one `vecillus: error:` line
naming the setting, no traceback, the existing output untouched (or, for the accepted cases,
exit 0).
"""

from __future__ import annotations

import io
import math
import pickle
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

import vecillus
from vecillus.errors import VecillusError
from tests.support.helpers import cli_in_fork, describe, snapshot

ORIGINAL = b"<!-- original output, must survive -->\n"
BOX_STL = trimesh.creation.box().export(file_type="stl")


def _box(d):
    (d / "box.stl").write_bytes(BOX_STL)


def _write(d, name, text):
    (d / name).write_text(text)


# ---------------------------------------------------------------- CLI cases, run together


@dataclass
class Case:
    id: str
    args: list  # CLI arguments (the first is the command)
    files: dict = field(default_factory=dict)  # extra files: name -> text (None: a folder)
    names: tuple = ()  # substrings of the one error line
    ok: bool = False  # expected to succeed (exit 0)
    out: str = "out.svg"  # an existing output that must survive a failure
    result: object = None
    before: dict = None
    dir: Path = None


SCENE_FAR = "parts: [{mesh: box.stl}]\ncamera: {perspective: 30, distance: 1.0e+20}\n"
SCENE_WIDE = "parts: [{mesh: box.stl}]\ncamera: {perspective: 179.9999}\n"
MANIFEST_EMPTY = "figures: [{name: a, mesh: box.stl, outputs: [a.svg]}]\n"

CASES = [
    # item 2: far cameras
    Case("distance-1e16", ["render", "box.stl", "--perspective", "30", "--distance", "1e16"], names=("--distance",)),
    Case("distance-1e20", ["render", "box.stl", "--perspective", "30", "--distance", "1e20"], names=("--distance",)),
    Case("fov-1e-20", ["render", "box.stl", "--perspective", "1e-20"], names=("--perspective",)),
    Case("scene-distance-1e20", ["render", "far.yaml"], files={"far.yaml": SCENE_FAR},
         names=("far.yaml", "camera.distance")),
    Case("scene-fov-179.9999", ["render", "wide.yaml"], files={"wide.yaml": SCENE_WIDE}, ok=True),
    # item 3: inverted metal range
    Case("metal-inverted", ["render", "box.stl", "--style", "metal", "--set", "metal.low=0.9",
                            "--set", "metal.high=0.1"], names=("metal.low", "metal.high")),
    Case("metal-warm-low", ["render", "box.stl", "--style", "metal-warm", "--set", "metal.low=0.6"],
         names=("--set metal.low", "metal.high")),
    Case("style-file-inverted", ["render", "box.stl", "--style", "inv.yaml"],
         files={"inv.yaml": "shading: {model: metal}\nmetal: {low: 0.8, high: 0.2}\n"}, names=("inv.yaml", "metal.low")),
    # item 4: PNG limits
    Case("png-scale-inf", ["render", "box.stl", "--scale", "inf", "-o", "x.png"], names=("--scale",), out="x.png"),
    Case("png-side-32768", ["render", "box.stl", "--size", "32768x10", "-o", "x.png"], names=("x.png", "32767"),
         out="x.png"),
    Case("png-side-32767", ["render", "box.stl", "--size", "32767x10", "-o", "x.png"], ok=True, out="x.png"),
    # item 11: the working folder does not change what a style name means
    Case("folder-named-gooch", ["render", "box.stl"], files={"gooch": None}, ok=True),
    Case("folder-named-lines", ["render", "box.stl", "--style", "lines"], files={"lines": None}, ok=True),
    # smaller: empty option values are refused, not read as "not given"
    Case("empty-output", ["render", "box.stl", "-o", ""], names=("-o",)),
    Case("empty-mesh", ["render", ""], names=("mesh",)),
    Case("empty-camera-out", ["render", "box.stl", "--camera-out", ""], names=("--camera-out",)),
    Case("empty-scheduler", ["build", "m.yaml", "--scheduler", ""], files={"m.yaml": MANIFEST_EMPTY},
         names=("--scheduler",)),
    # smaller: a camera inside a closed part draws nothing: a warning says so
    Case("camera-inside", ["render", "box.stl", "--perspective", "60", "--distance", "0.3"], ok=True),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    for case in CASES:
        d = case.dir = tmp_path_factory.mktemp(case.id)
        _box(d)
        for name, text in case.files.items():
            (d / name).mkdir() if text is None else _write(d, name, text)
        (d / case.out).write_bytes(ORIGINAL)
        args = list(case.args)
        if args[0] == "render" and "-o" not in args:
            args += ["-o", case.out]
        case.args = args
        case.before = snapshot(d)
    with ThreadPoolExecutor(2) as pool:
        futures = {case.id: pool.submit(cli_in_fork, case.args, case.dir) for case in CASES}
        for case in CASES:
            case.result = futures[case.id].result()
    return {case.id: case for case in CASES}


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("cid", [c.id for c in CASES if not c.ok])
def test_cli_refuses_with_one_line(runs, cid):
    case = runs[cid]
    r = case.result
    assert r.returncode == 2, describe(r)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("vecillus: error: "), describe(r)
    assert "Traceback" not in r.stderr
    for name in case.names:
        assert name in lines[0], describe(r)
    assert snapshot(case.dir) == case.before, "a failed run changed the folder"


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("cid", [c.id for c in CASES if c.ok and c.id != "camera-inside"])
def test_cli_accepts(runs, cid):
    r = runs[cid].result
    assert r.returncode == 0 and r.stderr == "", describe(r)
    assert (runs[cid].dir / runs[cid].out).read_bytes() != ORIGINAL


@pytest.mark.slow
@pytest.mark.cli
def test_camera_inside_a_closed_part_warns(runs):
    r = runs["camera-inside"].result
    assert r.returncode == 0, describe(r)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("vecillus: warning: ") and "inside" in lines[0], describe(r)


@pytest.mark.slow
@pytest.mark.cli
def test_a_folder_named_like_a_style_leaves_the_bundled_style(runs, tmp_path):
    """`--style lines` beside a folder called `lines` draws the bundled style's picture."""
    want = vecillus.render(tmp_path_box(tmp_path), style="lines").to_svg().encode()
    assert (runs["folder-named-lines"].dir / "out.svg").read_bytes() == want


def tmp_path_box(d):
    _box(d)
    return d / "box.stl"


# ---------------------------------------------------------------- item 2: far cameras, one range


BOX = trimesh.creation.box()
ARRAYS = (BOX.vertices, BOX.faces)


@pytest.mark.parametrize("kw", [dict(perspective=30, distance=1e16), dict(perspective=30, distance=1e20),
                                dict(perspective=1e-20), dict(perspective=1e-300)], ids=str)
def test_api_far_camera_is_refused(kw):
    with pytest.raises(VecillusError) as e:
        vecillus.render(ARRAYS, **kw)
    assert ("distance" if "distance" in kw else "perspective") in str(e.value)


@pytest.mark.parametrize("key, value", [("perspective", 179.9999), ("perspective", 180.0), ("perspective", 1e-4),
                                        ("perspective", 1e-3), ("distance", 1e6), ("distance", 1.5e6),
                                        ("elevation", 90.0), ("elevation", 90.5)])
def test_scene_and_api_share_the_camera_ranges(tmp_path, key, value):
    """A camera value the API accepts is accepted in a scene file, and the other way round."""
    from vecillus.scenefile import load_scene_file
    cam = {key: value, **({"perspective": 30} if key == "distance" else {})}
    try:
        vecillus.render(ARRAYS, size="80x60", **cam)
        api_ok = True
    except VecillusError:
        api_ok = False
    _box(tmp_path)
    scene = tmp_path / "s.yaml"
    scene.write_text(yaml.safe_dump({"parts": [{"mesh": "box.stl"}], "camera": cam}))
    try:
        load_scene_file(scene)
        scene_ok = True
    except VecillusError:
        scene_ok = False
    assert api_ok == scene_ok, (key, value, api_ok, scene_ok)


def test_sphinx_far_camera_is_one_figure_error(tmp_path, capsys):
    """`:perspective: 1e-300` is that figure's error; the build goes on (it aborted)."""
    pytest.importorskip("sphinx")
    from sphinx.cmd.build import build_main
    src = tmp_path / "src"
    src.mkdir()
    _box(src)
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\n')
    (src / "index.rst").write_text("T\n=\n\n.. vecillus:: box.stl\n   :perspective: 1e-300\n   :size: 80x60\n\n"
                                   ".. vecillus:: box.stl\n   :size: 80x60\n")
    assert build_main(["-q", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "perspective" in err and "Traceback" not in err and "ZeroDivisionError" not in err, err
    assert (tmp_path / "out" / "index.html").exists()
    assert len(list((tmp_path / "out" / "_images").glob("*.svg"))) == 1


# ---------------------------------------------------------------- item 3: rules between style keys


def test_inverted_metal_range_everywhere(tmp_path, monkeypatch):
    from vecillus.scenefile import render_scene
    from vecillus.style import Metal, Style
    with pytest.raises(VecillusError, match="metal.low"):
        vecillus.render(ARRAYS, style="metal", overrides={"metal.low": 0.9, "metal.high": 0.1})
    with pytest.raises(VecillusError, match="metal.low"):
        vecillus.render(ARRAYS, style=Style(metal=Metal(low=0.9, high=0.1)))
    # overrides may pass through an inverted state on their way to a good one
    ill = vecillus.render(ARRAYS, style="metal", overrides=["metal.low=0.7", "metal.high=0.9"], size="80x60")
    assert (ill.style.metal.low, ill.style.metal.high) == (0.7, 0.9)
    _box(tmp_path)
    scene = tmp_path / "s.yaml"
    scene.write_text("parts: [{mesh: box.stl}]\nstyle: {name: metal, set: {metal.low: 0.9}}\n")
    with pytest.raises(VecillusError) as e:
        render_scene(scene)
    assert "s.yaml" in str(e.value) and "metal.low" in str(e.value)
    scene.write_text("parts: [{mesh: box.stl}]\nstyle: {name: metal, set: {metal.high: 0.9, metal.low: 0.7}}\n")
    render_scene(scene, size="80x60")


def test_inverted_metal_range_in_a_build_is_a_clean_failure(tmp_path):
    from vecillus.build import build
    _box(tmp_path)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "a", "mesh": "box.stl", "style": "metal", "set": {"metal.low": 0.9}, "outputs": ["a.svg"]}]}))
    out = io.StringIO()
    counts = build(tmp_path / "m.yaml", jobs=1, stream=out)
    assert counts["failed"] == 1
    assert "metal.low" in out.getvalue() and "internal error" not in out.getvalue(), out.getvalue()


def test_directions_too_long_or_short_to_normalise_are_refused(tmp_path):
    from vecillus.scenefile import load_scene_file
    for v in ([1e300, 1e300, 1e300], [1e-300, 0, 0]):
        with pytest.raises(VecillusError, match="light.direction"):
            vecillus.render(ARRAYS, overrides={"light.direction": v})
    _box(tmp_path)
    scene = tmp_path / "s.yaml"
    scene.write_text(yaml.safe_dump({"parts": [{"mesh": "box.stl", "material": {"type": "metal",
                                                                                  "axis": [1e300, 1e300, 0]}}]}))
    with pytest.raises(VecillusError, match="axis"):
        load_scene_file(scene)


# ---------------------------------------------------------------- item 4: PNG limits through the API and builds


def test_png_limits_in_save_and_build(tmp_path):
    from vecillus.build import build
    ill = vecillus.render(ARRAYS, size="80x60")
    for scale in (math.inf, math.nan, 0, -1, "2"):
        with pytest.raises(VecillusError, match="scale"):
            ill.save(tmp_path / "x.png", scale=scale)
    wide = vecillus.render(ARRAYS, size="32768x10")
    with pytest.raises(VecillusError, match="32767"):
        wide.save(tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
    _box(tmp_path)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "a", "mesh": "box.stl", "size": "32768x10", "outputs": ["a.png"]}]}))
    out = io.StringIO()
    assert build(tmp_path / "m.yaml", jobs=1, stream=out)["failed"] == 1
    assert "32767" in out.getvalue() and "internal error" not in out.getvalue(), out.getvalue()


# ---------------------------------------------------------------- item 11: style names


def test_bare_style_names_ignore_the_working_folder(tmp_path, monkeypatch):
    """A file `lines` (a valid, different style) and a folder `gooch` in the working folder
    change nothing: bare names are bundled styles, paths are paths; the build cache agrees."""
    from vecillus.build import _style_digest
    from vecillus.scenefile import render_scene
    from vecillus.style import load_style, styles_dir
    want = {name: vecillus.render(ARRAYS, style=name, size="80x60").to_svg() for name in ("lines", "gooch")}
    monkeypatch.chdir(tmp_path)
    (tmp_path / "gooch").mkdir()
    (tmp_path / "lines").write_text("description: a decoy\nshading: {model: constant, color: '#ff0000'}\n")
    assert vecillus.render(ARRAYS, size="80x60").to_svg() == want["gooch"]
    assert vecillus.render(ARRAYS, style="lines", size="80x60").to_svg() == want["lines"]
    assert load_style("./lines").shading.model == "constant"  # a path is a path
    _box(tmp_path)
    (tmp_path / "s.yaml").write_text("parts: [{mesh: box.stl}]\nstyle: lines\n")
    assert render_scene("s.yaml", size="80x60").style.shading == load_style("lines").shading
    digest = _style_digest("lines")
    assert digest[0] == "bundled" and digest[2] is not None
    (styles_dir() / "lines.yaml").read_text()  # the bundled style the digest names


# ---------------------------------------------------------------- smaller: the Python API


def test_vecillus_error_is_a_value_error_and_pickles():
    assert issubclass(VecillusError, ValueError)
    e = pickle.loads(pickle.dumps(VecillusError("src", "problem")))
    assert (e.source, e.problem, str(e)) == ("src", "problem", "src: problem")


class _Opaque:
    """A value of no type the camera knows, with a repr that is the same in every process (the
    test ids must be, for pytest-xdist's workers to agree on them)."""
    def __repr__(self):
        return "<opaque>"


@pytest.mark.parametrize("kw", [dict(azimuth="abc"), dict(elevation=[1]), dict(view=[1]), dict(view=3),
                                dict(perspective="wide"), dict(perspective=30, distance=_Opaque()),
                                dict(azimuth=1j), dict(up=["z"]), dict(azimuth=True)], ids=str)
def test_api_wrong_typed_camera_arguments(kw):
    with pytest.raises(VecillusError):
        vecillus.render(ARRAYS, **kw)


@pytest.mark.parametrize("kw", [dict(color=(2, 0, 0)), dict(color=(0.5, 0.5)), dict(color="reddish"),
                                dict(axis=(0, 0, 0)), dict(axis=(math.nan, 0, 1)), dict(axis=(1, 2)),
                                dict(model="chrome")], ids=str)
def test_bad_materials_are_refused(kw):
    from vecillus.style import Material
    with pytest.raises(VecillusError):
        Material(**kw)


def test_good_materials_are_normalised():
    from vecillus.style import Material
    m = Material(model="metal", color="#ff0000", axis=[0, 0, 2])
    assert m.color == (1.0, 0.0, 0.0) and m.axis == (0.0, 0.0, 2.0)


def test_to_svg_scale_must_be_positive():
    ill = vecillus.render(ARRAYS, size="80x60")
    for s in (0, -1, math.inf):
        with pytest.raises(VecillusError):
            ill.to_svg(s)


def test_complex_vertices_are_refused():
    with pytest.raises(VecillusError, match="complex"):
        vecillus.render((BOX.vertices + 1e-3j, BOX.faces))
    with pytest.raises(VecillusError, match="complex"):
        vecillus.render(ARRAYS, transforms=[np.eye(4) * (1 + 0j) + 1e-9j])


def test_camera_inside_a_closed_part_is_reported_in_warnings():
    inside = vecillus.render(ARRAYS, perspective=60, distance=0.3, size="80x60")
    assert len(inside.warnings) == 1 and "inside" in inside.warnings[0]
    outside = vecillus.render(ARRAYS, perspective=60, distance=2, size="80x60")
    assert outside.warnings == ()
    ring = trimesh.creation.annulus(0.5, 1.0, 1.0)  # the eye in the hole of a ring is outside it
    assert vecillus.render(ring, view="top", perspective=60, distance=0.05, size="80x60").warnings == ()


@pytest.mark.parametrize("doc, key", [
    ({"parts": [{"mesh": "box.stl"}], "camera": {"view": [1]}}, "camera.view"),
    ({"parts": [{"mesh": "box.stl", "material": {"type": [1]}}]}, "material.type"),
    ({"figures": [{"name": "a", "mesh": "box.stl", "view": [1], "outputs": ["a.svg"]}]}, "figures[0].view"),
], ids=["scene-view", "scene-material-type", "manifest-view"])
def test_wrong_typed_file_values_are_refused(tmp_path, doc, key):
    """A list where a name belongs was an unhashable-key TypeError in scenes and manifests."""
    from vecillus.build import load_manifest
    from vecillus.scenefile import load_scene_file
    _box(tmp_path)
    f = tmp_path / "f.yaml"
    f.write_text(yaml.safe_dump(doc))
    with pytest.raises(VecillusError, match=re.escape(key)):
        (load_manifest if "figures" in doc else load_scene_file)(f)
