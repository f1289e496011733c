"""Loading meshes in every format trimesh writes, and the CLI/API surface (CONTRACT.md).

Most checks run the CLI in a temporary folder, in a fork of the test process that runs its main
as `python -m vecillus` does (tests/support/helpers.cli_in_fork); renders that are independent
of each other run concurrently to keep the suite fast.  `--face-ids` output is
read back by counting the distinct `#RRGGBB` fills in `<g id="fills">` (colour = face + 1).
"""

from __future__ import annotations

import json
import os
import re
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh

import vecillus
from tests.support.helpers import cli_in_fork

SVG_NS = "{http://www.w3.org/2000/svg}"
ISO_TOWARD_CAMERA = np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)


# ---------------------------------------------------------------- helpers



def cli_many(jobs):
    """Run [(args, cwd[, env])...] concurrently; results in the same order."""
    with ThreadPoolExecutor(max(2, min(4, (os.cpu_count() or 2) + 1))) as pool:
        futures = [pool.submit(cli_in_fork, *job) for job in jobs]
        return [f.result() for f in futures]


def describe(r):
    return f"\nexit {r.returncode}\n--- stderr ---\n{r.stderr}--- stdout ---\n{r.stdout}"


def assert_ok(r, label=""):
    info = (f"\n[{label}]" if label else "") + describe(r)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, info
    assert r.returncode == 0, info
    for line in r.stderr.splitlines():
        if line.strip():
            assert line.startswith("vecillus: warning: "), "unexpected stderr" + info


def parse_svg(path_or_text):
    text = Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
    return ET.fromstring(text)


def _fill_of(el):
    fill = el.get("fill")
    style = el.get("style") or ""
    m = re.search(r"fill\s*:\s*(#[0-9a-fA-F]{6})", style)
    if m:
        fill = m.group(1)
    return fill


def fill_colours(svg_root):
    """The fills of the drawn shapes inside <g id="fills"> (inheriting from parent <g>s)."""
    groups = [g for g in svg_root.iter() if g.get("id") == "fills"]
    assert len(groups) == 1, 'the SVG must have exactly one <g id="fills">'
    out = []

    def walk(el, inherited):
        own = _fill_of(el) or inherited
        tag = el.tag.replace(SVG_NS, "")
        if tag in ("path", "polygon", "rect", "circle", "ellipse"):
            out.append(own)
        for child in el:
            walk(child, own)

    walk(groups[0], None)
    return out


def face_ids_of_svg(svg_root):
    ids = set()
    for fill in fill_colours(svg_root):
        assert fill is not None and re.fullmatch(r"#[0-9a-fA-F]{6}", fill), f"fill {fill!r} is not #RRGGBB"
        ids.add(int(fill[1:], 16) - 1)
    return ids


def write_obj(path, vertices, faces_1based):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(int(i)) for i in f) for f in faces_1based]
    Path(path).write_text("\n".join(lines) + "\n")


def export_all_formats(mesh, d: Path, stem):
    """Write `mesh` with trimesh in every format; returns {format label: filename}."""
    files = {}
    for label, file_type, ext in [
        ("stl-binary", "stl", "stl"),
        ("stl-ascii", "stl_ascii", "stl"),
        ("obj", "obj", "obj"),
        ("ply", "ply", "ply"),
        ("off", "off", "off"),
        ("glb", "glb", "glb"),
        ("gltf", "gltf", "gltf"),
    ]:
        name = f"{stem}-{label}.{ext}"
        data = mesh.export(file_type=file_type)
        if isinstance(data, dict):  # glTF: the JSON plus its buffers, referenced by name
            for key, blob in data.items():
                target = d / (name if key.endswith(".gltf") else key)
                target.write_bytes(blob)
        else:
            (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())
        files[label] = name
    return files


def centroids(mesh, faces):
    faces = sorted(faces)
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)[faces]].mean(axis=1)


def same_triangles(a, b, tol=1e-5):
    """Two centroid sets describe the same triangles (order-free, float32-tolerant)."""
    if len(a) != len(b):
        return False
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return bool(np.all(d.min(axis=1) < tol) and np.all(d.min(axis=0) < tol))


def make_box():
    return trimesh.creation.box(extents=(1.0, 2.0, 3.0))


def front_facing(mesh, toward_camera):
    return set(np.flatnonzero(mesh.face_normals @ toward_camera > 1e-9).tolist())


# ---------------------------------------------------------------- formats


@pytest.mark.cli
@pytest.mark.slow
def test_every_format_renders_the_same_visible_faces(tmp_path):
    meshes = {"box": make_box(), "ball": trimesh.creation.icosphere(subdivisions=1, radius=1.0)}
    jobs, labels = [], []
    for stem, mesh in meshes.items():
        sub = tmp_path / stem  # one folder each: trimesh names the glTF buffers the same
        sub.mkdir()
        for label, name in export_all_formats(mesh, sub, stem).items():
            name = f"{stem}/{name}"
            jobs.append((["render", name, "--face-ids", "-o", f"{stem}-{label}.svg"], tmp_path))
            labels.append((stem, label, name))
    results = cli_many(jobs)

    seen = {}
    for (stem, label, name), r in zip(labels, results):
        assert_ok(r)
        ids = face_ids_of_svg(parse_svg(tmp_path / f"{stem}-{label}.svg"))
        loaded = trimesh.load(tmp_path / name, force="mesh", process=False)
        assert ids and max(ids) < len(loaded.faces), f"{name}: face ids {sorted(ids)} out of range"
        seen[(stem, label)] = (ids, centroids(loaded, ids))

    for stem in meshes:
        counts = {label: len(seen[(stem, label)][0]) for (s, label) in seen if s == stem}
        assert len(set(counts.values())) == 1, f"{stem}: visible face counts differ by format: {counts}"
        triangles = {label: seen[(stem, label)][1] for (s, label) in seen if s == stem}
        first = triangles["obj"]
        for label, tris in triangles.items():
            assert same_triangles(tris, first), f"{stem}: {label} shows different triangles than obj"

    # the box, seen from the default iso view, shows exactly its three front sides whole
    box = meshes["box"]
    expected = front_facing(box, ISO_TOWARD_CAMERA)
    assert len(expected) == 6
    assert seen[("box", "obj")][0] == expected


@pytest.mark.cli
def test_glb_scene_keeps_two_parts_in_trimesh_order(tmp_path):
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.7)
    ball.apply_translation((2.5, 0.0, 0.0))
    scene = trimesh.Scene()
    scene.add_geometry(cube, geom_name="cube")
    scene.add_geometry(ball, geom_name="ball")
    path = tmp_path / "two.glb"
    scene.export(path)

    ref = trimesh.load(path, force="mesh", process=False)
    assert len(ref.faces) == 92
    # which faces belong to which part, in trimesh's concatenation order (not insertion order)
    is_ball = ref.triangles_center[:, 0] > 1.5
    ball_ids = set(np.flatnonzero(is_ball).tolist())
    cube_ids = set(np.flatnonzero(~is_ball).tolist())

    ill = vecillus.render(path, face_ids=True, size="800x600")
    faces = np.asarray(ill.fragments.face)
    assert len(faces) == len(ill.fragments.geometry) > 0
    visible = set(faces.tolist())
    assert visible & ball_ids and visible & cube_ids, "face ids must span both parts"
    assert max(visible) < 92

    # every fragment lies inside the projected triangle of the face it is tagged with
    mvp = np.asarray(ill.mvp, dtype=float)
    hom = np.c_[ref.vertices, np.ones(len(ref.vertices))] @ mvp.T
    ndc = hom[:, :3] / hom[:, 3:4]
    page = np.c_[(ndc[:, 0] + 1) / 2 * ill.width, (1 - ndc[:, 1]) / 2 * ill.height]
    tris = shapely.polygons(page[ref.faces])
    for geom, f in zip(ill.fragments.geometry, faces):
        if geom.is_empty or geom.area < 1e-3:
            continue
        p = geom.representative_point()
        assert tris[f].buffer(0.5).contains(p), f"fragment of face {f} lies outside its triangle"
        assert geom.difference(tris[f].buffer(0.5)).area < 1e-3 * max(geom.area, 1.0)

    # the CLI shows the same fragments' ids
    r = cli_in_fork(["render", "two.glb", "--face-ids", "-o", "two.svg"], tmp_path)
    assert_ok(r)
    assert face_ids_of_svg(parse_svg(tmp_path / "two.svg")) == visible


@pytest.mark.cli
def test_degenerate_faces_are_dropped_with_a_warning(tmp_path):
    box = make_box()
    verts = box.vertices.tolist()
    mid = ((box.vertices[0] + box.vertices[1]) / 2).tolist()
    verts.append(mid)  # index 8 (0-based): on the edge v0-v1
    good = (box.faces + 1).tolist()
    faces = [[1, 2, 9]] + good[:6] + [[3, 3, 4]] + good[6:]  # zero-area, repeated vertex
    write_obj(tmp_path / "deg.obj", verts, faces)
    ref = trimesh.load(tmp_path / "deg.obj", force="mesh", process=False)
    assert len(ref.faces) == 14

    r = cli_in_fork(["render", "deg.obj", "--face-ids", "-o", "deg.svg"], tmp_path)
    assert_ok(r)
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("vecillus: warning:")]
    assert warnings, "dropping degenerate faces must warn" + describe(r)
    assert any(re.search(r"\b2\b", ln) for ln in warnings), "the warning must give the count (2)" + describe(r)

    ids = face_ids_of_svg(parse_svg(tmp_path / "deg.svg"))
    assert 0 not in ids and 7 not in ids
    # ids stay the indices of the file's faces: box face k is file face k+1 (k<6) or k+2
    expected = {k + 1 if k < 6 else k + 2 for k in front_facing(box, ISO_TOWARD_CAMERA)}
    assert ids == expected


# ---------------------------------------------------------------- API


def test_api_accepts_path_trimesh_and_arrays(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    mesh.apply_scale((1.0, 1.5, 0.8))
    path = tmp_path / "egg.ply"
    mesh.export(path)
    ref = trimesh.load(path, force="mesh", process=False)
    kw = dict(size="400x300")

    from_path = vecillus.render(path, **kw).to_svg()
    from_str = vecillus.render(str(path), **kw).to_svg()
    from_mesh = vecillus.render(ref.copy(), **kw).to_svg()
    from_arrays = vecillus.render((np.array(ref.vertices), np.array(ref.faces)), **kw).to_svg()
    assert "<svg" in from_path
    assert from_str == from_path
    assert from_mesh == from_path
    assert from_arrays == from_path


# ---------------------------------------------------------------- CLI surface


@pytest.mark.cli
def test_render_without_mesh_writes_the_demo(tmp_path):
    r = cli_in_fork(["render"], tmp_path)
    assert_ok(r)
    files = [p for p in tmp_path.iterdir()]
    assert len(files) == 1 and files[0].suffix == ".svg", f"expected one new .svg, got {files}"
    assert files[0].stat().st_size > 0
    root = parse_svg(files[0])
    assert root.tag == SVG_NS + "svg"
    assert len(fill_colours(root)) > 0, "the demo must draw some filled regions"


@pytest.mark.cli
@pytest.mark.slow
def test_outputs_are_valid_and_deterministic(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    mesh.export(tmp_path / "ball.ply")
    outs = ["a.svg", "a.png", "a.pdf"]
    first = cli_many([(["render", "ball.ply", "-o", o], tmp_path, {"PYTHONHASHSEED": "1"}) for o in outs])
    time.sleep(1.2)  # a timestamp in the file would now differ
    again = ["b.svg", "b.png", "b.pdf"]
    second = cli_many([(["render", "ball.ply", "-o", o], tmp_path, {"PYTHONHASHSEED": "2"}) for o in again])
    for r in first + second:
        assert_ok(r)

    svg = (tmp_path / "a.svg").read_bytes()
    assert svg.lstrip().startswith((b"<?xml", b"<svg"))
    png = (tmp_path / "a.png").read_bytes()
    pdf = (tmp_path / "a.pdf").read_bytes()
    assert parse_svg(tmp_path / "a.svg").tag == SVG_NS + "svg"
    assert pdf.startswith(b"%PDF-") and b"%%EOF" in pdf[-64:]
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    from PIL import Image

    with Image.open(tmp_path / "a.png") as im:
        im.verify()
    for a, b in zip(outs, again):
        assert (tmp_path / a).read_bytes() == (tmp_path / b).read_bytes(), f"{a} and {b} differ"


@pytest.mark.cli
def test_styles_lists_the_bundled_styles(tmp_path):
    r = cli_in_fork(["styles"], tmp_path)
    assert_ok(r)
    names = set(re.findall(r"[\w-]+", r.stdout))
    for name in ("gooch", "gooch-fig8", "phong", "lines"):
        assert name in names, f"`vecillus styles` does not list {name}" + describe(r)


@pytest.mark.cli
@pytest.mark.slow
def test_set_changes_the_output_and_camera_out_and_sizes(tmp_path):
    make_box().export(tmp_path / "box.ply")
    jobs = [
        (["render", "box.ply", "-o", "default.svg"], tmp_path),
        (["render", "box.ply", "--set", "shading.b=0.55", "-o", "b055.svg"], tmp_path),
        (["render", "box.ply", "--size", "640x480", "--camera-out", "cam.json", "-o", "cam.svg"], tmp_path),
        (["render", "box.ply", "--size", "120mmx90mm", "-o", "mm.svg"], tmp_path),
        (["render", "box.ply", "--size", "300ptx200pt", "-o", "pt.svg"], tmp_path),
    ]
    for r in cli_many(jobs):
        assert_ok(r)

    assert (tmp_path / "default.svg").read_bytes() != (tmp_path / "b055.svg").read_bytes(), \
        "--set shading.b=0.55 must change the picture"

    cam = json.loads((tmp_path / "cam.json").read_text())
    mvp = np.asarray(cam["mvp"], dtype=float)
    assert mvp.shape == (4, 4) and np.all(np.isfinite(mvp))
    assert cam["width"] == pytest.approx(640) and cam["height"] == pytest.approx(480)
    root = parse_svg(tmp_path / "cam.svg")
    assert [float(v) for v in root.get("viewBox").replace(",", " ").split()] == pytest.approx([0, 0, 640, 480])

    for name, (w, h), (wpx, hpx) in [
        ("mm.svg", ("120mm", "90mm"), (120 / 25.4 * 96, 90 / 25.4 * 96)),
        ("pt.svg", ("300pt", "200pt"), (300 / 72 * 96, 200 / 72 * 96)),
    ]:
        root = parse_svg(tmp_path / name)
        assert root.get("width") == w and root.get("height") == h, (root.get("width"), root.get("height"))
        vb = root.get("viewBox")
        assert vb, f"{name} needs a viewBox"
        x0, y0, vw, vh = (float(v) for v in vb.replace(",", " ").split())
        assert (x0, y0) == (0, 0)
        assert vw == pytest.approx(wpx, abs=0.01) and vh == pytest.approx(hpx, abs=0.01)


@pytest.mark.cli
def test_help(tmp_path):
    r = cli_in_fork(["--help"], tmp_path)
    assert r.returncode == 0, describe(r)
    assert "render" in r.stdout and "styles" in r.stdout
    r = cli_in_fork(["render", "--help"], tmp_path)
    assert r.returncode == 0, describe(r)
    for option in ("--style", "--set", "--view", "--size", "--face-ids", "--camera-out", "--perspective"):
        assert option in r.stdout, option


def _lumpy():
    rng = np.random.default_rng(7)
    return trimesh.convex.convex_hull(rng.normal(size=(40, 3)) * (1.0, 1.6, 0.8))


def test_named_views_differ():
    mesh = _lumpy()
    views = ["iso", "dimetric", "trimetric", "front", "back", "left", "right", "top", "bottom"]
    svgs = {v: vecillus.render(mesh.copy(), view=v, size="300x200").to_svg() for v in views}
    for i, a in enumerate(views):
        for b in views[i + 1:]:
            assert svgs[a] != svgs[b], f"views {a} and {b} give the same picture"


@pytest.mark.slow
@pytest.mark.cli
def test_azimuth_elevation_zero_is_front(tmp_path):
    _lumpy().export(tmp_path / "lumpy.ply")
    r1, r2, r3 = cli_many([
        (["render", "lumpy.ply", "--view", "front", "-o", "front.svg"], tmp_path),
        (["render", "lumpy.ply", "--azimuth", "0", "--elevation", "0", "-o", "ae.svg"], tmp_path),
        (["render", "lumpy.ply", "-o", "iso.svg"], tmp_path),
    ])
    for r in (r1, r2, r3):
        assert_ok(r)
    front = (tmp_path / "front.svg").read_bytes()
    assert (tmp_path / "ae.svg").read_bytes() == front
    assert (tmp_path / "iso.svg").read_bytes() != front


@pytest.mark.cli
@pytest.mark.slow
def test_every_named_view_renders_cleanly_through_the_cli(tmp_path):
    """An off-centre box, axis-aligned, so some faces are exactly edge-on in most views:
    exit 0 and nothing on stderr but `vecillus: warning:` lines (no raw Python warnings)."""
    box = make_box()
    box.apply_translation((5.0, -3.0, 1.0))
    box.export(tmp_path / "box.ply")
    views = ["iso", "dimetric", "trimetric", "front", "back", "left", "right", "top", "bottom"]
    results = cli_many([(["render", "box.ply", "--view", v, "-o", f"{v}.svg"], tmp_path) for v in views])
    for view, r in zip(views, results):
        assert_ok(r, f"--view {view}")
        assert len(fill_colours(parse_svg(tmp_path / f"{view}.svg"))) > 0, view


def _closed_by_sets(v, f):
    """Every directed edge once and its reverse present, by Python sets of merged corners."""
    ids = {}
    corner = [[ids.setdefault(tuple(np.round(v[i], 9)), len(ids)) for i in row] for row in f.tolist()]
    edges = [(r[k], r[(k + 1) % 3]) for r in corner for k in range(3)]
    seen = set(edges)
    return len(seen) == len(edges) and all((b, a) in seen for a, b in edges)


def test_closed_parts_match_a_set_count():
    """Scene.closed per part against sets of directed edges, on shells opened, doubled,
    flipped and closed, several parts at once (a wrong part id or a missed reverse edge in
    the sorted comparison shows here)."""
    from vecillus.scene import MeshParts, load_scene
    rng = np.random.default_rng(11)
    meshes, want = [], []
    for k in range(24):
        s = trimesh.creation.icosphere(subdivisions=1) if k % 2 else trimesh.creation.box()
        v, f = s.vertices + rng.normal(size=3) * 3, s.faces.copy()
        change = k % 4
        if change == 1:  # a face gone: open
            f = np.delete(f, rng.integers(len(f)), axis=0)
        elif change == 2:  # a face flipped: its edges run the way of their neighbours'
            j = rng.integers(len(f))
            f[j] = f[j, ::-1]
        elif change == 3 and k % 8 == 3:  # a face doubled
            f = np.vstack([f, f[:1]])
        meshes.append((v, f))
        want.append(_closed_by_sets(v, f))
    scene = load_scene(MeshParts(meshes=tuple(meshes), source="<test>", labels=tuple(f"p{k}" for k in range(24))))
    assert want.count(True) >= 6 and want.count(False) >= 12
    assert scene.closed.tolist() == want
