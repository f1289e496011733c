"""One render spec (issue 11): every front end checks its settings by the same rule, naming them
its own way; the JSON Schemas come from the same table; the package has no import cycle.

- the same bad value through Python, the command line, Sphinx, a scene file and a manifest
  gives the same problem text, each with its own label (`elevation=`, `--elevation`,
  `:elevation:`, `'camera.elevation'`, `'figures[0].elevation'`);
- `--visibility fast` reaches scene renders (the removal error) as it reaches mesh renders;
- docs/schema/*.json are what `vecillus schema` prints, and the bundled styles and the sample
  scene validate against them, while a misspelt key does not;
- mesh warnings are issued as VecillusWarning, and the command line prints each once.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
import trimesh
import yaml

import vecillus
from vecillus import cli
from vecillus.errors import VecillusError, VecillusWarning, front_end
from vecillus.spec import SCHEMAS, RenderSpec
from tests.support.helpers import ROOT

RULE = "elevation must be within [-90, 90] degrees"
BOX = trimesh.creation.box()


@pytest.fixture
def box(tmp_path):
    path = tmp_path / "box.stl"
    BOX.export(path)
    return path


def test_python_cli_and_sphinx_share_the_rule_and_name_the_option(box, tmp_path, capsys):
    with pytest.raises(VecillusError) as e:
        vecillus.render(box, elevation=100)
    assert (e.value.source, e.value.problem) == ("elevation=100", RULE)
    with front_end("sphinx"), pytest.raises(VecillusError) as e:
        vecillus.render(box, elevation=100)
    assert (e.value.source, e.value.problem) == (":elevation: 100", RULE)
    assert cli.main(["render", str(box), "-o", str(tmp_path / "x.svg"), "--elevation", "100"]) == 2
    assert capsys.readouterr().err == f"vecillus: error: --elevation 100.0: {RULE}\n"
    assert not (tmp_path / "x.svg").exists()


def test_scene_and_manifest_share_the_rule_and_name_the_key(box, tmp_path):
    from vecillus.build import load_manifest
    from vecillus.scenefile import load_scene_file
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump({"parts": [{"mesh": "box.stl"}], "camera": {"elevation": 100}}))
    with pytest.raises(VecillusError) as e:
        load_scene_file(scene)
    assert (Path(e.value.source), e.value.problem) == (scene, f"'camera.elevation': {RULE}, got 100")
    manifest = tmp_path / "m.yaml"
    manifest.write_text(yaml.safe_dump({"figures": [{"name": "a", "mesh": "box.stl", "elevation": 100,
                                                     "outputs": ["a.svg"]}]}))
    with pytest.raises(VecillusError) as e:
        load_manifest(manifest)
    assert (Path(e.value.source), e.value.problem) == (manifest, f"'figures[0].elevation': {RULE}, got 100")
    manifest.write_text(yaml.safe_dump({"defaults": {"view": "isometric"}, "figures": [
        {"name": "a", "mesh": "box.stl", "outputs": ["a.svg"]}]}))
    with pytest.raises(VecillusError, match=r"'defaults\.view': unknown view \(allowed: front, .*\), got 'isometric'"):
        load_manifest(manifest)
    manifest.write_text(yaml.safe_dump({"figures": [{"name": "a", "mesh": "box.stl", "distance": 3,
                                                     "outputs": ["a.svg"]}]}))
    with pytest.raises(VecillusError, match=r"'figures\[0\]\.distance' needs 'figures\[0\]\.perspective'$"):
        load_manifest(manifest)


def test_the_python_api_names_view_not_the_cli_option():
    with pytest.raises(VecillusError) as e:
        vecillus.render(view="isometric")
    assert e.value.source == "view='isometric'" and "--view" not in str(e.value)
    assert e.value.problem.startswith("unknown view (allowed: front, ")


def test_scene_renders_get_the_visibility_check(box, tmp_path, capsys):
    scene = tmp_path / "scene.yaml"
    scene.write_text("parts:\n  - mesh: box.stl\n")
    out = tmp_path / "x.svg"
    assert cli.main(["render", str(scene), "-o", str(out), "--visibility", "fast"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vecillus: error: --visibility fast: fast mode was removed") and err.count("\n") == 1
    assert not out.exists()
    from vecillus.scenefile import render_scene
    with pytest.raises(VecillusError, match="fast mode was removed"):
        render_scene(scene, RenderSpec.of(rules=False, visibility="fast"))


def test_scene_options_given_win_and_rules_hold_after_merging(box, tmp_path):
    from vecillus.scenefile import load_scene_file, render_scene
    scene = tmp_path / "scene.yaml"
    scene.write_text("parts:\n  - mesh: box.stl\ncamera: {perspective: 40, azimuth: 10}\npage: {size: 100x80}\n")
    sc = load_scene_file(scene)
    assert sc.spec.given == {"perspective", "azimuth", "size"} and sc.spec.page.width == 100
    ill = render_scene(scene, distance=3)  # the scene's perspective takes the option's distance
    assert ill.width == 100 and ill.camera.perspective
    front = RenderSpec.of(view="front", distance=3, rules=False).over(sc.spec, sc.label)
    assert (front.view, front.azimuth, front.perspective, front.distance) == ("front", None, 40.0, 3.0)
    flat = tmp_path / "flat.yaml"
    flat.write_text("parts:\n  - mesh: box.stl\n")
    with pytest.raises(VecillusError, match=r"^distance=3: distance needs perspective$"):
        render_scene(flat, distance=3)


def test_a_spec_renders_as_its_keywords_do(box):
    spec = RenderSpec.of(mesh=box, view="front", size="120x90", overrides={"shading.b": 0.5})
    with pytest.raises(AttributeError):
        spec.view = "top"  # frozen
    assert vecillus.render(spec).to_svg() == vecillus.render(box, view="front", size="120x90",
                                                             overrides={"shading.b": 0.5}).to_svg()
    with pytest.raises(TypeError):
        RenderSpec.of(zoom=2)


def test_mesh_warnings_are_issued_and_the_cli_prints_each_once(box, tmp_path, capfd):
    with pytest.warns(VecillusWarning, match="inside the model") as caught:
        ill = vecillus.render(box, perspective=60, distance=0.3, size="80x60")
    assert [str(w.message) for w in caught] == list(ill.warnings) and len(ill.warnings) == 1
    assert caught[0].filename == __file__  # points at the caller
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # as `python -W always`: still printed once
        assert cli.main(["render", str(box), "-o", str(tmp_path / "x.svg"), "--perspective", "60",
                         "--distance", "0.3"]) == 0
    err = capfd.readouterr().err
    assert err.count("inside the model") == 1 and err.startswith("vecillus: warning: "), err


# ---------------------------------------------------------------- schemas


@pytest.mark.parametrize("kind", sorted(SCHEMAS))
def test_committed_schemas_are_generated(kind, capsys):
    committed = (ROOT / "docs" / "schema" / f"{kind}.json").read_text()
    assert json.loads(committed) == SCHEMAS[kind]()
    assert cli.main(["schema", kind]) == 0
    assert capsys.readouterr().out == committed


def _schema(kind):
    import jsonschema  # the test extra's
    schema = json.loads((ROOT / "docs" / "schema" / f"{kind}.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_bundled_styles_and_the_sample_scene_validate():
    styles = sorted((ROOT / "styles").glob("*.yaml"))
    assert len(styles) >= 5
    check = _schema("style")
    for path in styles:
        errors = list(check.iter_errors(yaml.safe_load(path.read_text()) or {}))
        assert not errors, (path.name, [e.message for e in errors])
    scene = _schema("scene")
    for path in [ROOT / "samples" / "assembly" / "scene.yaml"]:
        assert not list(scene.iter_errors(yaml.safe_load(path.read_text())))


def test_css_colours_validate_as_the_loaders_read_them():
    check = _schema("style")
    for colour in ["#f00", "#FF0000", "red", "steelblue", "rgb(255, 0, 0)", [1, 0, 0]]:
        assert not list(check.iter_errors({"lines": {"color": colour}})), colour
    for colour in ["#12345", "", "red!", [2, 0, 0]]:
        assert list(check.iter_errors({"lines": {"color": colour}})), colour


@pytest.mark.parametrize("kind, doc", [
    ("style", {"shading": {"bb": 0.4}}),
    ("style", {"shading": {"b": 2}}),
    ("scene", {"parts": [{"mesh": "a.stl"}], "camera": {"veiw": "iso"}}),
    ("scene", {"parts": [{"mesh": "a.stl"}], "camera": {"view": "isometric"}}),
    ("scene", {"parts": [{"mesh": "a.stl"}], "camera": {"elevation": 100}}),
    ("scene", {"parts": [{"mesh": "a.stl"}], "page": {"size": "huge"}}),
    ("scene", {"parts": [{"mesh": "a.stl"}], "style": {"name": "gooch", "set": {"shading.bogus": 1}}}),
    ("scene", {"parts": []}),
])
def test_schemas_refuse_what_the_loaders_refuse(kind, doc):
    assert list(_schema(kind).iter_errors(doc))
