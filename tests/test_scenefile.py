"""Scene files (README "Scene files"): parts, transforms, materials, camera, style, errors.

Transforms are checked against an independent construction (trimesh's own Euler matrices,
applied to the meshes before rendering), materials through flat `constant` shading, where a
fragment's colour is exactly its part's k_d, and every bad key through the error message,
which must name the scene file and the key. The README's scene example is rendered as-is.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

import vecillus
from vecillus.errors import VecillusError
from vecillus.scenefile import is_scene, load_scene_file, render_scene, rotation
from tests.support.helpers import ASSEMBLY, readme_block

FLAT = {"shading.model": "constant", "highlight.enabled": False}




def cli(args, cwd):
    return subprocess.run([sys.executable, "-m", "vecillus", *map(str, args)], cwd=cwd,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    d = tmp_path_factory.mktemp("parts")
    box = trimesh.creation.box(extents=[2.0, 1.0, 0.5])
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.6)
    cyl = trimesh.creation.cylinder(radius=0.3, height=1.5, sections=24)
    (d / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(box))
    (d / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    (d / "cyl.obj").write_text(trimesh.exchange.obj.export_obj(cyl))
    return d


def write_scene(d, data, name="scene.yaml"):
    p = Path(d) / name
    p.write_text(yaml.safe_dump(data, sort_keys=False) if not isinstance(data, str) else data)
    return p


def loaded(path):
    return trimesh.load(str(path), force="mesh", process=False)


def test_is_scene():
    assert is_scene("a/b.yaml") and is_scene("B.YML") and is_scene(Path("x.yml"))
    assert not is_scene("part.stl") and not is_scene(None) and not is_scene("yaml")


def test_rotation_is_xyz_fixed_axes():
    # about X first, then Y, then Z: the same as trimesh's static-frame 'sxyz' Euler angles
    for angles in ([30, 0, 0], [0, 45, 0], [0, 0, 60], [10, 20, 30], [-75, 130, 5]):
        ref = trimesh.transformations.euler_matrix(*np.radians(angles), axes="sxyz")[:3, :3]
        assert np.allclose(rotation(angles), ref)
    # +90 about Z takes +X to +Y
    assert np.allclose(rotation([0, 0, 90]) @ [1, 0, 0], [0, 1, 0])


def test_transforms_match_pre_transformed_meshes(parts, tmp_path):
    """translate/rotate/scale and `matrix` give the same picture as moving the meshes first."""
    T = {"translate": [1.5, -0.5, 0.25], "rotate": [20, -35, 70], "scale": [1.2, 0.8, 1.5]}
    scene = write_scene(parts, {"parts": [
        {"mesh": "box.stl"},
        {"mesh": "ball.ply", **T},
        {"mesh": "cyl.obj", "translate": [-1.2, 0.3, 0.4], "rotate": [90, 0, 0], "scale": 0.9},
    ]}, "moved.yaml")
    ill = render_scene(scene, size="400x300")

    def trs(t, r, s):
        M = trimesh.transformations.euler_matrix(*np.radians(r), axes="sxyz")
        M[:3, :3] = M[:3, :3] @ np.diag(np.broadcast_to(np.asarray(s, float), 3))
        M[:3, 3] = t
        return M

    ref = trimesh.Scene()
    for i, (name, M) in enumerate([("box.stl", np.eye(4)),
                                   ("ball.ply", trs(T["translate"], T["rotate"], T["scale"])),
                                   ("cyl.obj", trs([-1.2, 0.3, 0.4], [90, 0, 0], 0.9))]):
        m = loaded(parts / name)
        m.apply_transform(M)
        ref.add_geometry(m, geom_name=f"ref{i}")
    want = vecillus.render(ref, size="400x300")
    assert ill.to_svg() == want.to_svg()
    assert np.allclose(ill.mvp, want.mvp)

    # the same placement as a 4x4 matrix
    M = trs(T["translate"], T["rotate"], T["scale"])
    scene2 = write_scene(parts, {"parts": [
        {"mesh": "box.stl"},
        {"mesh": "ball.ply", "matrix": M.tolist()},
        {"mesh": "cyl.obj", "matrix": trs([-1.2, 0.3, 0.4], [90, 0, 0], 0.9).tolist()},
    ]}, "matrix.yaml")
    assert render_scene(scene2, size="400x300").to_svg() == want.to_svg()


def test_face_indices_follow_part_order(parts):
    scene = write_scene(parts, {"parts": [{"mesh": "box.stl"}, {"mesh": "ball.ply", "translate": [3, 0, 0]}]},
                        "order.yaml")
    ill = render_scene(scene, face_ids=True)
    n_box = len(loaded(parts / "box.stl").faces)
    n_ball = len(loaded(parts / "ball.ply").faces)
    face = np.asarray(ill.fragments.face)
    assert face.max() < n_box + n_ball
    assert (face < n_box).any() and (face >= n_box).any()


def test_materials_set_each_parts_colour(parts):
    scene = write_scene(parts, {
        "parts": [
            {"mesh": "box.stl", "material": {"type": "matte", "color": "#ff0000"}},
            {"mesh": "ball.ply", "translate": [0, 0, 1], "material": {"type": "matte", "color": [0, 0.5, 1]}},
            {"mesh": "cyl.obj", "translate": [0, 1.5, 0]},
        ],
        "style": {"name": "gooch", "set": {"shading.model": "constant", "highlight": {"enabled": False}}},
    }, "colours.yaml")
    ill = render_scene(scene)
    face = np.asarray(ill.fragments.face)
    color = np.asarray(ill.fragments.color)
    n_box = len(loaded(parts / "box.stl").faces)
    n_ball = len(loaded(parts / "ball.ply").faces)
    box, ball, cyl = face < n_box, (face >= n_box) & (face < n_box + n_ball), face >= n_box + n_ball
    assert box.any() and ball.any() and cyl.any()
    assert np.allclose(color[box], [1, 0, 0])
    assert np.allclose(color[ball], [0, 0.5, 1])
    assert np.allclose(color[cyl], vecillus.load_style("gooch").shading.color)  # no material: the style


def test_metal_material_loads(parts):
    # the metal look is not tested here (issue 3): only that such a scene loads and renders
    scene = write_scene(parts, {"parts": [
        {"mesh": "box.stl", "material": {"type": "matte", "color": "#8899aa"}},
        {"mesh": "cyl.obj", "translate": [0, 0, 1], "rotate": [90, 0, 0], "material": {"type": "metal", "axis": [0, 0, 1]}},
        {"mesh": "ball.ply", "translate": [1, 0, 1], "material": {"type": "metal"}},
    ]}, "metal.yaml")
    sf = load_scene_file(scene)
    assert [p.material["type"] if p.material else None for p in sf.parts] == ["matte", "metal", "metal"]
    assert sf.parts[1].material["axis"] == (0.0, 0.0, 1.0)
    ill = render_scene(scene, size="300x200")
    assert len(ill.fragments.geometry) > 0


def test_camera_light_style_page_from_the_scene(parts):
    scene = write_scene(parts, {
        "parts": [{"mesh": "box.stl"}, {"mesh": "ball.ply", "translate": [0, 0, 1]}],
        "camera": {"azimuth": 30, "elevation": 20, "perspective": 40, "distance": 3},
        "light": {"direction": [0, 1, 0]},
        "style": "phong",
        "page": {"size": "300x200", "margin": 0.1},
    }, "camera.yaml")
    ill = render_scene(scene)
    both = trimesh.Scene()
    both.add_geometry(loaded(parts / "box.stl"), geom_name="a")
    both.add_geometry(loaded(parts / "ball.ply"), geom_name="b", transform=trimesh.transformations.translation_matrix([0, 0, 1]))
    want = vecillus.render(both, style="phong", azimuth=30, elevation=20, perspective=40, distance=3,
                           size="300x200", overrides={"light.direction": [0, 1, 0], "page.margin": 0.1})
    assert (ill.width, ill.height) == (300, 200)
    assert np.allclose(ill.mvp, want.mvp)
    assert ill.style.light.direction == (0.0, 1.0, 0.0) and ill.style.page.margin == 0.1
    assert ill.style.shading.model == "phong"
    assert ill.to_svg() == want.to_svg()

    # the caller's settings win: a view replaces the scene's angles, the rest stay
    front = render_scene(scene, view="front", style="gooch", overrides=["lines.crease_angle=10"])
    ref = vecillus.render(both, style="gooch", view="front", perspective=40, distance=3, size="300x200",
                          overrides={"light.direction": [0, 1, 0], "page.margin": 0.1, "lines.crease_angle": 10})
    assert np.allclose(front.mvp, ref.mvp)
    assert front.style.shading.model == "gooch" and front.style.lines.crease_angle == 10
    assert front.to_svg() == ref.to_svg()


def test_relative_paths_resolve_against_the_scene_file(parts, tmp_path, monkeypatch):
    sub = tmp_path / "scenes" / "deep"
    sub.mkdir(parents=True)
    shutil.copy(parts / "box.stl", sub.parent / "box.stl")
    (sub / "flat.yaml").write_text("shading: {model: constant}\nhighlight: {enabled: false}\n")
    scene = write_scene(sub, {"parts": [{"mesh": "../box.stl"}], "style": "flat.yaml"})
    monkeypatch.chdir(tmp_path)
    ill = render_scene(Path("scenes/deep/scene.yaml"))
    assert ill.style.shading.model == "constant"
    assert load_scene_file(scene).parts[0].mesh.resolve() == (sub.parent / "box.stl").resolve()


def test_repeated_mesh_gets_unique_part_names(parts):
    scene = write_scene(parts, {"parts": [{"mesh": "ball.ply"}, {"mesh": "ball.ply", "translate": [2, 0, 0]},
                                          {"mesh": "ball.ply", "translate": [4, 0, 0]}]}, "three.yaml")
    assert [p.name for p in load_scene_file(scene).parts] == ["ball", "ball-2", "ball-3"]
    assert len(render_scene(scene, size="300x100").fragments.geometry) > 0


def test_repr_svg_returns_svg_text(parts):
    scene = write_scene(parts, {"parts": [{"mesh": "box.stl"}]}, "repr.yaml")
    ill = render_scene(scene, size="200x150")
    text = ill._repr_svg_()
    assert isinstance(text, str)
    root = ET.fromstring(text)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.find(".//{http://www.w3.org/2000/svg}g[@id='fills']") is not None
    assert text == ill.to_svg()


BAD = [
    # (scene mapping or YAML text, words the message must contain)
    ({"parts": [{"mesh": "box.stl"}], "lights": {}}, ["unknown key 'lights'", "parts"]),
    ({"parts": []}, ["'parts'"]),
    ({"parts": [{"mesh": "box.stl", "colour": "red"}]}, ["parts[0].colour", "parts[0].material"]),
    ({"parts": [{"mesh": "missing.stl"}]}, ["parts[0].mesh", "missing.stl", "no such file"]),
    ({"parts": [{"mesh": "box.stl"}, {"mesh": "notes.txt"}]}, ["parts[1].mesh", "unknown mesh format"]),
    ({"parts": [{"name": "a"}]}, ["parts[0].mesh"]),
    ({"parts": [{"mesh": "box.stl", "rotate": 5}]}, ["parts[0].rotate", "degrees"]),
    ({"parts": [{"mesh": "box.stl", "translate": [1, 2]}]}, ["parts[0].translate"]),
    ({"parts": [{"mesh": "box.stl", "scale": 0}]}, ["parts[0].scale", "non-zero"]),
    ({"parts": [{"mesh": "box.stl", "scale": [1, 1, "x"]}]}, ["parts[0].scale"]),
    ({"parts": [{"mesh": "box.stl", "matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}]}, ["parts[0].matrix", "4x4"]),
    ({"parts": [{"mesh": "box.stl", "matrix": np.eye(4).tolist(), "translate": [0, 0, 1]}]}, ["parts[0]", "matrix", "translate"]),
    ({"parts": [{"mesh": "box.stl", "matrix": np.diag([1, 0, 1, 1]).tolist()}]}, ["parts[0].matrix", "singular"]),
    ({"parts": [{"mesh": "box.stl", "material": {"type": "wood"}}]}, ["parts[0].material.type", "matte, metal"]),
    ({"parts": [{"mesh": "box.stl", "material": {"type": "matte", "color": "#12345"}}]}, ["parts[0].material.color", "#rrggbb"]),
    ({"parts": [{"mesh": "box.stl", "material": {"type": "matte", "color": [2, 0, 0]}}]}, ["parts[0].material.color"]),
    ({"parts": [{"mesh": "box.stl", "material": {"type": "matte", "axis": [0, 0, 1]}}]}, ["parts[0].material.axis"]),
    ({"parts": [{"mesh": "box.stl", "material": {"type": "metal", "axis": [0, 0, 0]}}]}, ["parts[0].material.axis", "non-zero"]),
    ({"parts": [{"mesh": "box.stl"}, {"name": "box", "mesh": "box.stl"}, {"name": "box", "mesh": "box.stl"}]},
     ["parts[2].name", "box"]),
    ({"parts": [{"mesh": "box.stl"}], "camera": {"view": "isometric"}}, ["camera.view", "iso"]),
    ({"parts": [{"mesh": "box.stl"}], "camera": {"elevation": 120}}, ["camera.elevation"]),
    ({"parts": [{"mesh": "box.stl"}], "camera": {"distance": 2}}, ["camera.distance", "camera.perspective"]),
    ({"parts": [{"mesh": "box.stl"}], "camera": {"zoom": 2}}, ["camera.zoom"]),
    ({"parts": [{"mesh": "box.stl"}], "light": {"direction": [0, 0, 0]}}, ["light.direction"]),
    ({"parts": [{"mesh": "box.stl"}], "light": {"color": [1, 1, 1]}}, ["light.color"]),
    ({"parts": [{"mesh": "box.stl"}], "page": {"size": "huge"}}, ["page.size"]),
    ({"parts": [{"mesh": "box.stl"}], "page": {"margin": 0.9}}, ["page.margin"]),
    ({"parts": [{"mesh": "box.stl"}], "page": {"paper": "a4"}}, ["page.paper"]),
    ({"parts": [{"mesh": "box.stl"}], "style": {"name": "gooch", "set": {"shading.b": 7}}}, ["style.set.shading.b"]),
    ({"parts": [{"mesh": "box.stl"}], "style": {"name": "gooch", "set": {"shading.bogus": 1}}}, ["style.set.shading.bogus"]),
    ({"parts": [{"mesh": "box.stl"}], "style": {"nmae": "gooch"}}, ["style.nmae"]),
    ("parts: [{mesh: box.stl}\n", ["invalid YAML"]),
    ("- just\n- a list\n", ["mapping"]),
]


@pytest.mark.parametrize("data, words", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_errors_name_the_scene_file_and_the_key(parts, data, words):
    (parts / "notes.txt").write_text("not a mesh\n")
    scene = write_scene(parts, data, "bad.yaml")
    with pytest.raises(VecillusError) as e:
        render_scene(scene)
    assert Path(e.value.source) == scene, str(e.value)
    for w in words:
        assert w in e.value.problem, (w, str(e.value))


def test_missing_scene_file(tmp_path):
    with pytest.raises(VecillusError) as e:
        render_scene(tmp_path / "nope.yaml")
    assert "nope.yaml" in e.value.source and "not found" in e.value.problem


@pytest.mark.slow
@pytest.mark.cli
def test_cli_renders_a_scene_and_options_win(parts, tmp_path):
    scene = write_scene(parts, {"parts": [{"mesh": "box.stl"}, {"mesh": "ball.ply", "translate": [0, 0, 1]}],
                                "camera": {"view": "dimetric"}, "page": {"size": "320x240"}}, "cli.yaml")
    r = cli(["render", scene, "-o", tmp_path / "out.pdf", "--camera-out", tmp_path / "cam.json"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.pdf").read_bytes().startswith(b"%PDF")
    cam = json.loads((tmp_path / "cam.json").read_text())
    assert (cam["width"], cam["height"]) == (320, 240)
    assert np.allclose(cam["mvp"], render_scene(scene).mvp)

    r = cli(["render", scene, "-o", tmp_path / "front.svg", "--view", "front", "--size", "200x100",
             "--camera-out", tmp_path / "front.json"], tmp_path)
    assert r.returncode == 0, r.stderr
    cam = json.loads((tmp_path / "front.json").read_text())
    assert (cam["width"], cam["height"]) == (200, 100)
    assert np.allclose(cam["mvp"], render_scene(scene, view="front", size="200x100").mvp)
    assert ET.parse(tmp_path / "front.svg").getroot().tag.endswith("svg")


@pytest.mark.cli
def test_cli_scene_error_is_one_line_exit_2(parts, tmp_path):
    scene = write_scene(parts, {"parts": [{"mesh": "box.stl", "rotate": [0, 0]}]}, "clibad.yaml")
    out = tmp_path / "out.svg"
    out.write_text("original")
    r = cli(["render", scene, "-o", out], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"vecillus: error: {scene}: ") and "parts[0].rotate" in lines[0]
    assert out.read_text() == "original"


def test_readme_scene_example_renders(tmp_path):
    text = readme_block("# scene.yaml")
    data = yaml.safe_load(text)
    for part in data["parts"]:
        shutil.copy(ASSEMBLY / part["mesh"], tmp_path / part["mesh"])
    (tmp_path / "scene.yaml").write_text(text)
    ill = render_scene(tmp_path / "scene.yaml")
    assert (ill.width, ill.height) == (800, 600)
    assert ill.style.lines.crease_angle == 25
    assert len(ill.fragments.geometry) > 100
    n = sum(len(loaded(tmp_path / p["mesh"]).faces) for p in data["parts"])
    assert int(np.max(ill.fragments.face)) < n
    ill.save(tmp_path / "scene.png")
    assert (tmp_path / "scene.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sample_assembly_scene_renders():
    ill = render_scene(ASSEMBLY / "scene.yaml", size="400x300")
    sf = load_scene_file(ASSEMBLY / "scene.yaml")
    assert len(sf.parts) >= 3
    assert {p.material["type"] for p in sf.parts if p.material} == {"matte", "metal"}
    n = sum(len(loaded(p.mesh).faces) for p in sf.parts)
    face = np.asarray(ill.fragments.face)
    assert face.max() < n and len(np.unique(face)) > 200
