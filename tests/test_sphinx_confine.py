"""Confinement of the Sphinx directive (issue 10, item 19): documentation sources are untrusted.

One Sphinx build (module fixture) of a project whose pages each try a way out of the source
folder: a mesh, a style, a scene, a scene's part or style given as `../`, as an absolute path
or through a symlink (to a file or to a folder). Each such figure must give exactly one error
naming its document and line, render nothing and echo nothing of the outside file, while the
build goes on and renders the good figures: those inside the source folder (`/x` paths are
relative to it, for `:style:` as for the mesh) and those in a folder that conf.py's
`vecillus_allowed_paths` adds. The library's own readers are checked directly too: confined
only when given `allowed`, never for the CLI and the Python API.
"""

from __future__ import annotations

import json
import re

import pytest
import trimesh

pytest.importorskip("sphinx")
from sphinx.cmd.build import build_main  # noqa: E402

from vecillus.errors import VecillusError  # noqa: E402

SECRET = "TOPSECRET-4711"  # a value of the outside style: it must never reach the build log
OUTSIDE = "is outside the allowed folders"


def _box():
    return trimesh.exchange.stl.export_stl(trimesh.creation.box())


def _figure(arg, style=None):  # three lines, four with a style
    return f".. vecillus:: {arg}\n   :size: 120x90\n" + (f"   :style: {style}\n" if style else "") + "\n"


def _page(title, *figures):
    # the first directive is on line 4 (see _figure for the next ones)
    return f"{title}\n{'=' * len(title)}\n\n" + "".join(figures)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("confine")
    src = d / "src"
    for sub in ("models", "styles", "scenes", "sub"):
        (src / sub).mkdir(parents=True)
    (d / "private").mkdir()
    (d / "shared").mkdir()
    (d / "outside.stl").write_bytes(_box())
    (d / "private" / "secret.stl").write_bytes(_box())
    (d / "outside.yaml").write_text(f"shading: {{model: {SECRET}}}\n")
    (d / "outside_scene.yaml").write_text("parts:\n  - {mesh: outside.stl}\n")
    (d / "shared" / "ball.stl").write_bytes(
        trimesh.exchange.stl.export_stl(trimesh.creation.icosphere(subdivisions=1)))
    (src / "models" / "box.stl").write_bytes(_box())
    (src / "models" / "link.stl").symlink_to("../../outside.stl")
    (src / "linked").symlink_to("../private", target_is_directory=True)
    (src / "styles" / "flat.yaml").write_text("shading: {model: constant}\n")
    (src / "styles" / "link.yaml").symlink_to("../../outside.yaml")
    (src / "scenes" / "parts_up.yaml").write_text("parts:\n  - {mesh: ../../outside.stl}\n")
    (src / "scenes" / "parts_abs.yaml").write_text(f"parts:\n  - {{mesh: {d / 'outside.stl'}}}\n")
    (src / "scenes" / "parts_link.yaml").write_text("parts:\n  - {mesh: ../models/box.stl}\n"
                                                    "  - {mesh: ../models/link.stl}\n")
    (src / "scenes" / "style_up.yaml").write_text("parts:\n  - {mesh: ../models/box.stl}\n"
                                                  "style: ../../outside.yaml\n")
    (src / "scenes" / "shared.yaml").write_text("parts:\n  - {mesh: ../../shared/ball.stl}\n"
                                                "style: ../styles/flat.yaml\n")
    # a glTF inside the tree whose buffer lies outside its folder (trimesh refuses to follow it)
    gl = trimesh.creation.box().export(file_type="gltf")
    doc = json.loads(gl.pop("model.gltf"))
    for i, buf in enumerate(doc["buffers"]):
        (d / f"buf{i}.bin").write_bytes(gl[buf["uri"]])
        buf["uri"] = f"../../buf{i}.bin"
    (src / "models" / "escape.gltf").write_text(json.dumps(doc))

    pages = {
        "mesh_up": _page("Up", _figure("../outside.stl")),
        "mesh_link": _page("Link", _figure("models/link.stl")),
        "mesh_dirlink": _page("Dirlink", _figure("linked/secret.stl")),
        "mesh_gltf": _page("Gltf", _figure("models/escape.gltf")),
        "style_up": _page("Style up", _figure("models/box.stl", "../outside.yaml")),
        "style_abs": _page("Style abs", _figure("models/box.stl", str(d / "outside.yaml"))),
        "style_link": _page("Style link", _figure("models/box.stl", "styles/link.yaml")),
        "scene_outside": _page("Scene", _figure("../outside_scene.yaml")),
        "scene_parts": _page("Parts", _figure("scenes/parts_up.yaml"), _figure("scenes/parts_abs.yaml"),
                             _figure("scenes/parts_link.yaml")),
        "scene_style": _page("Scene style", _figure("scenes/style_up.yaml")),
        # good figures, from a sub-folder: "/x" is relative to the source folder
        "sub/good": _page("Good", _figure("/models/box.stl", "/styles/flat.yaml"),
                          _figure("../models/box.stl"), _figure("/scenes/shared.yaml"),
                          _figure("../../shared/ball.stl", "../styles/flat.yaml")),
    }
    for name, text in pages.items():
        (src / f"{name}.rst").write_text(text)
    (src / "index.rst").write_text("T\n=\n\n.. toctree::\n\n" + "".join(f"   {n}\n" for n in pages))
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\nvecillus_allowed_paths = ["../shared"]\n')
    warnings = d / "warnings.txt"
    code = build_main(["-q", "-b", "html", "-d", str(d / "doctrees"), "-w", str(warnings),
                       str(src), str(d / "html")])
    return {"dir": d, "code": code, "log": warnings.read_text(), "html": d / "html"}


def _images(built, page):
    return re.findall(r'<img[^>]*src="([^"]+)"', (built["html"] / f"{page}.html").read_text())


def _errors(built, page, line):
    return [ln for ln in built["log"].splitlines() if ln.startswith(f"{built['dir'] / 'src' / page}.rst:{line}:")]


@pytest.mark.parametrize("page, line, names", [
    ("mesh_up", 4, "outside.stl"),
    ("mesh_link", 4, "outside.stl"),  # a symlink in the tree to a file outside
    ("mesh_dirlink", 4, "secret.stl"),  # a path through a symlinked folder
    ("style_up", 4, "outside.yaml"),
    ("style_link", 4, "outside.yaml"),
    ("scene_outside", 4, "outside_scene.yaml"),
    ("scene_parts", 4, "'parts[0].mesh'"),
    ("scene_parts", 7, "'parts[0].mesh'"),  # an absolute path
    ("scene_parts", 10, "'parts[1].mesh'"),  # through a symlink in the tree
    ("scene_style", 4, "'style'"),
])
def test_a_path_out_of_the_source_folder_is_one_error_at_its_line(built, page, line, names):
    [err] = _errors(built, page, line)
    assert "ERROR: vecillus:" in err and OUTSIDE in err and names in err, err
    assert "vecillus_allowed_paths" in err  # the way to allow more
    assert str(built["dir"] / "src") in err  # the allowed folders are listed
    assert _images(built, page) == []


def test_the_build_goes_on_and_nothing_outside_is_echoed(built):
    assert built["code"] == 0  # errors, not an aborted build
    assert SECRET not in built["log"]
    # the only error lines are the offending figures', one each
    errors = [ln for ln in built["log"].splitlines() if "ERROR" in ln]
    assert len(errors) == 12, built["log"]
    # only the four good figures were rendered (each an image and the note of its warnings)
    cached = sorted(p.name for p in (built["dir"] / "doctrees" / "vecillus").iterdir())
    keys = sorted(n.split(".")[0] for n in cached if n.endswith(".svg"))
    assert len(keys) == 4 and cached == sorted([f"{k}.svg" for k in keys] + [f"{k}.warnings.json" for k in keys])


def test_style_with_a_leading_slash_is_relative_to_the_source_folder(built):
    # an absolute file system path in :style: names a file under the source folder, as Sphinx
    # does for its own paths: here there is none, so "not found", and the outside file is unread
    [err] = _errors(built, "style_abs", 4)
    assert "style file not found" in err, err
    assert str(built["dir"] / "src" / str(built["dir"]).lstrip("/") / "outside.yaml") in err


def test_a_glTF_buffer_outside_its_folder_is_refused(built):
    [err] = _errors(built, "mesh_gltf", 4)
    assert "escape.gltf" in err and "escapes" in err, err
    assert _images(built, "mesh_gltf") == []


def test_good_figures_render_inside_the_tree_and_the_allowed_folders(built):
    imgs = _images(built, "sub/good")
    assert len(imgs) == 4, imgs
    for img in imgs:
        assert (built["html"] / "sub" / img).resolve().read_text().startswith("<svg")
    assert not _errors(built, "sub/good", 4) and not _errors(built, "sub/good", 16)
    # "/models/box.stl" with "/styles/flat.yaml" differs from "../models/box.stl" (gooch)
    assert len(set(imgs)) == 4


def test_allowed_paths_must_be_a_list(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\nvecillus_allowed_paths = "/"\n')
    (src / "index.rst").write_text("T\n=\n\n.. vecillus:: /etc/hostname.stl\n")
    # a string would otherwise be taken one character a folder: "/" would allow everything
    assert build_main(["-q", "-b", "html", str(src), str(tmp_path / "out")]) != 0
    err = capsys.readouterr().err
    assert "vecillus_allowed_paths must be a list of folders" in err, err
    assert not (tmp_path / "out" / "index.html").exists()


# ------------------------------------------------------------ the library's readers


def test_scene_loader_confines_only_when_asked(tmp_path):
    from vecillus.confine import PathNotAllowed
    from vecillus.scenefile import load_scene_file, render_scene, resolve_style
    inner = tmp_path / "docs"
    inner.mkdir()
    (tmp_path / "box.stl").write_bytes(_box())
    (tmp_path / "flat.yaml").write_text("shading: {model: constant}\n")
    scene = inner / "s.yaml"
    scene.write_text("parts:\n  - {mesh: ../box.stl}\n")
    assert load_scene_file(scene).parts[0].mesh.name == "box.stl"  # trusted callers: unconfined
    with pytest.raises(PathNotAllowed) as e:
        load_scene_file(scene, allowed=[inner])
    assert e.value.source == str(scene) and "'parts[0].mesh'" in e.value.problem
    assert isinstance(e.value, VecillusError)
    with pytest.raises(PathNotAllowed):
        render_scene(scene, allowed=[inner])
    with pytest.raises(PathNotAllowed):
        load_scene_file(scene, allowed=[])
    assert load_scene_file(scene, allowed=[tmp_path]).parts[0].mesh.name == "box.stl"
    assert resolve_style("../flat.yaml", inner) == str(tmp_path / "flat.yaml")
    assert resolve_style("gooch", inner, allowed=[inner]) == "gooch"  # bundled names are not paths
    with pytest.raises(PathNotAllowed):
        resolve_style("../flat.yaml", inner, allowed=[inner])
    with pytest.raises(PathNotAllowed):
        resolve_style("~/x.yaml", inner, allowed=[inner])


def test_check_path_resolves_symlinks_and_survives_loops(tmp_path):
    from vecillus.confine import is_allowed
    a = tmp_path / "a"
    a.mkdir()
    (tmp_path / "ab").mkdir()  # a sibling whose name starts like the allowed folder's
    (a / "loop").symlink_to("loop")
    (a / "up").symlink_to("..", target_is_directory=True)
    assert is_allowed(a / "x.stl", [a]) and is_allowed(a / "loop", [a])
    assert not is_allowed(tmp_path / "ab" / "x.stl", [a])
    assert not is_allowed(a / "up" / "x.stl", [a]) and not is_allowed(a / ".." / "x.stl", [a])
    assert is_allowed(a / "up" / "a" / "x.stl", [a])
    assert is_allowed("/etc/passwd", None)
