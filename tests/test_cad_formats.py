"""STEP, 3MF and COLLADA through the `cad` extra's readers: parts with names and placements,
tessellation settings, visibility against the reference, and the one-line error without
the reader."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

import vecillus
from tests.support import compare
from tests.support import reference as R
from vecillus.errors import VecillusError
from vecillus.scene import Tessellation, read_named_mesh
from vecillus.style import Style

ROOT = Path(__file__).resolve().parents[1]
FEATURETYPE = ROOT.parent / "shared" / "models" / "cad" / "featuretype.STEP"
ASSEMBLY = ROOT / "tests" / "data" / "assembly.step"
W, H = 400, 300


def _step_reference(path: Path, tess: Tessellation) -> tuple[np.ndarray, np.ndarray]:
    """The STEP file as trimesh itself reads it with the same tolerances: one mesh."""
    scene = trimesh.load_scene(io.BytesIO(path.read_bytes()), file_type="step", process=False,
                               **tess.loader_args())
    mesh = trimesh.util.concatenate(scene.dump())
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def test_defaults_are_the_styles():
    assert Tessellation() == Tessellation(Style().mesh.linear_tolerance, Style().mesh.angular_tolerance)


def test_featuretype_step_face_ids_match_reference():
    v, f = _step_reference(FEATURETYPE, Tessellation())
    assert len(f) > 3000
    ill = vecillus.render(str(FEATURETYPE), face_ids=True, size=f"{W}x{H}")
    assert ill.stats["faces"] == len(f)
    ours = compare.decode_face_ids(compare.svg_to_rgba(ill.to_svg(), W, H))
    ref, _ = R.zbuffer(v, f, ill.mvp, W, H)
    frac, n_wrong, n_cov, _ = compare.id_disagreement(ours, ref)
    assert n_cov > 0.3 * W * H
    assert frac < 0.005, f"{n_wrong} of {n_cov} px disagree"


def test_step_drawing_scale_is_in_the_files_unit():
    """A STEP file comes in metres (cascadio's glTF): a drawing scale takes that unit unless
    --units says otherwise, so the inch part drawn 1:1 from its STEP file is as large on the
    page as the same part from its STL (in inches) with units="in"."""
    import shapely
    stl = FEATURETYPE.with_suffix(".STL")
    kw = dict(view="top", drawing_scale="1:1", size="400mmx300mm")
    step_ill = vecillus.render(FEATURETYPE, **kw)
    stl_ill = vecillus.render(stl, units="in", **kw)
    assert vecillus.load_scene(FEATURETYPE).unit == "m" and vecillus.load_scene(stl).unit is None
    a, b = (np.array(shapely.union_all(list(i.drawing.fills.geometry)).bounds) for i in (step_ill, stl_ill))
    # (both are the part's outline, 1:1; the tessellations differ by far less than 0.01 mm)
    assert np.allclose(a, b, atol=0.01 * 96 / 25.4)
    # a unit given still wins: metres read as millimetres draw the part 1000 times smaller
    small = vecillus.render(FEATURETYPE, units="mm", **kw)
    w = np.ptp(np.array(shapely.union_all(list(small.drawing.fills.geometry)).bounds).reshape(2, 2), axis=0)
    assert np.allclose(w * 1000, np.ptp(a.reshape(2, 2), axis=0), rtol=1e-6)


def test_step_tolerances_reach_the_tessellation():
    coarse = read_named_mesh(FEATURETYPE, Tessellation(linear=0.01, angular=60))[0]
    fine = read_named_mesh(FEATURETYPE, Tessellation(linear=0.0005, angular=10))[0]
    n_coarse, n_fine = (sum(len(f) for _, f in parts) for parts in (coarse, fine))
    assert n_fine > 1.5 * n_coarse
    # the style keys reach it through render
    a = vecillus.render(str(FEATURETYPE), size="200x150", overrides={"mesh.linear_tolerance": 0.01,
                                                                     "mesh.angular_tolerance": 60})
    assert a.stats["faces"] == n_coarse


@pytest.mark.parametrize("key,value,allowed", [("mesh.linear_tolerance", "0", "[1e-05, 0.5]"),
                                                ("mesh.linear_tolerance", "0.9", "[1e-05, 0.5]"),
                                                ("mesh.angular_tolerance", "0.5", "[1, 90]"),
                                                ("mesh.angular_tolerance", "fine", "[1, 90]")])
def test_tolerance_out_of_range(key, value, allowed):
    with pytest.raises(VecillusError) as e:
        vecillus.render(str(ASSEMBLY), overrides=[f"{key}={value}"])
    assert f"'{key}' must be a number in {allowed}" in e.value.problem


def test_tolerance_out_of_range_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "vecillus", "render", str(ASSEMBLY), "-o", str(tmp_path / "a.svg"),
                        "--set", "mesh.linear_tolerance=0.9"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr == ("vecillus: error: --set mesh.linear_tolerance: 'mesh.linear_tolerance' must be a number "
                        "in [1e-05, 0.5], got 0.9\n")
    assert not (tmp_path / "a.svg").exists()


def test_step_assembly_keeps_parts_names_and_placements():
    scene = vecillus.load_scene(str(ASSEMBLY))
    assert scene.n_parts == 3
    assert sorted(scene.part_names) == ["block", "pin", "plate"]
    assert scene.closed.all()
    # cascadio writes glTF, in metres: the file's millimetres / 1000
    want = {"plate": ([0, 0, 0], [40, 30, 5]), "pin": ([6, 11, 5], [14, 19, 25]),
            "block": ([25, 10, 5], [35, 20, 13])}
    for k, name in enumerate(scene.part_names):
        v = scene.vertices[np.unique(scene.faces[scene.part == k])]
        lo, hi = want[name]
        # (the pin's polygon reaches its circle's extent to within the tessellation's 0.1 %)
        assert np.allclose(v.min(axis=0), np.asarray(lo) / 1000, atol=1e-5), name
        assert np.allclose(v.max(axis=0), np.asarray(hi) / 1000, atol=1e-5), name


def test_step_assembly_part_names_reach_the_layers():
    ill = vecillus.render(str(ASSEMBLY), size=f"{W}x{H}", overrides={"page.layers": "parts"})
    svg = ill.to_svg()
    for name in ("plate", "pin", "block"):
        assert f'inkscape:label="{name}"' in svg
    assert set(ill.part_names) == {"plate", "pin", "block"}


def _two_boxes() -> trimesh.Scene:
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box((1, 1, 1)), geom_name="left", node_name="left")
    scene.add_geometry(trimesh.creation.box((1, 2, 1)), geom_name="right", node_name="right",
                       transform=trimesh.transformations.translation_matrix((3, 0, 0)))
    return scene


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cad")
    out = {}
    out["3mf"] = folder / "boxes.3mf"
    _two_boxes().export(str(out["3mf"]))
    out["dae"] = folder / "boxes.dae"  # (trimesh's COLLADA writer takes meshes, not a scene)
    from trimesh.exchange.dae import export_collada
    out["dae"].write_bytes(export_collada(_two_boxes().dump()))
    return out


@pytest.mark.parametrize("kind", ["3mf", "dae"])
def test_3mf_and_dae_render_with_their_parts(exported, kind):
    scene = vecillus.load_scene(str(exported[kind]))
    assert scene.n_parts == 2 and scene.closed.all()
    sizes = sorted(tuple(np.round(np.ptp(scene.vertices[np.unique(scene.faces[scene.part == k])], axis=0), 6))
                   for k in range(2))
    assert sizes == [(1.0, 1.0, 1.0), (1.0, 2.0, 1.0)]
    xs = sorted(float(scene.vertices[np.unique(scene.faces[scene.part == k])][:, 0].mean()) for k in range(2))
    assert xs == pytest.approx([0.0, 3.0])
    if kind == "3mf":  # 3MF keeps the object names (the COLLADA writer names geometry0, ...)
        assert sorted(scene.part_names) == ["left", "right"]
    ill = vecillus.render(str(exported[kind]), face_ids=True, size=f"{W}x{H}")
    ours = compare.decode_face_ids(compare.svg_to_rgba(ill.to_svg(), W, H))
    ref_mesh = trimesh.load(str(exported[kind]), force="mesh", process=False)
    ref, _ = R.zbuffer(np.asarray(ref_mesh.vertices), np.asarray(ref_mesh.faces), ill.mvp, W, H)
    frac, _, n_cov, _ = compare.id_disagreement(ours, ref)
    assert n_cov > 0 and frac < 0.005


BLOCK = """
import sys
for name in {blocked!r}:
    sys.modules[name] = None  # `import name` now raises ImportError, as when it is not installed
from vecillus.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("kind,blocked,reader", [
    ("step", ["cascadio"], "STEP needs the optional reader cascadio"),
    ("stp", ["cascadio"], "STEP needs the optional reader cascadio"),
    ("3mf", ["lxml", "networkx"], "3MF needs the optional readers lxml and networkx"),
    ("dae", ["collada"], "COLLADA needs the optional reader pycollada"),
])
def test_missing_reader_is_one_line_naming_the_extra(tmp_path, exported, kind, blocked, reader):
    src = ASSEMBLY if kind in ("step", "stp") else exported[kind]
    path = tmp_path / f"part.{kind}"
    path.write_bytes(src.read_bytes())
    (tmp_path / "out.svg").write_text("keep")
    r = subprocess.run([sys.executable, "-c", BLOCK.format(blocked=blocked), "render", str(path), "-o",
                        str(tmp_path / "out.svg")], capture_output=True, text=True, cwd=tmp_path,
                       env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    assert r.stderr == f"vecillus: error: {path}: reading {reader}: pip install 'vecillus[cad]'\n"
    assert (tmp_path / "out.svg").read_text() == "keep"


def test_missing_reader_in_python(monkeypatch, tmp_path):
    import vecillus.scene as scene_mod
    path = tmp_path / "part.step"
    path.write_bytes(ASSEMBLY.read_bytes())
    trimesh_mod = scene_mod.import_trimesh()
    monkeypatch.setattr(trimesh_mod, "available_formats", lambda: {"stl", "obj", "ply"})
    with pytest.raises(VecillusError) as e:
        vecillus.render(str(path))
    assert e.value.problem == "reading STEP needs the optional reader cascadio: pip install 'vecillus[cad]'"
