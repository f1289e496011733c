"""Scene files: several parts, each a mesh with a transform and a material, in one YAML file.

    parts:
      - mesh: plate.stl                 # relative paths resolve against the scene file
        material: {type: matte, color: "#8fa8c8"}
      - name: shaft
        mesh: shaft.stl
        translate: [0, 0, 10]
        rotate: [90, 0, 0]              # degrees about X, then Y, then Z (fixed axes)
        scale: 1                        # or [sx, sy, sz]; or `matrix:` a 4x4 instead of all three
        material: {type: metal, axis: [0, 0, 1]}
    camera: {view: iso}                 # view, azimuth, elevation, perspective, distance, up,
                                        # drawing_scale ("1:2") and units (mm)
    camera_in: cam.json                 # or: the camera of a --camera-out file (instead of camera)
    light: {direction: [1, 1, 0]}       # view space, like the style's light.direction
    style: {name: gooch, set: {shading.b: 0.55}}   # or just `style: gooch` or a .yaml path
    page: {size: 800x600, margin: 0.05, dpi: 300}  # margin: a fraction, or a length "5mm"
    labels: [{part: shaft, item: 2}, {at: [0, 0, 60], text: "key"}]  # or auto (vecillus.callouts)
    section: {plane: [1, 0, 0, 0]}      # cut by x = 0, keeping x <= 0 (vecillus.section)

Parsing (`load_scene_file`) reads no mesh, so a build can hash a scene's inputs cheaply;
`render_scene` reads every part's mesh as `vecillus.render` reads a path (what
`trimesh.load(path, force="mesh", process=False)` gives) and hands them to `vecillus.render`
as `MeshParts`, parts in file order, so face indices follow the face index convention (parts
in order, faces concatenated), and an error about a part's mesh names the scene file and the
part, e.g. `scene.yaml: 'parts[1]' (shaft): mesh has NaN or infinite vertex coordinates`.
A part's transform is 4x4 column-vector form, M = T R S (scale first, then rotate, then translate). Every error names the scene file
and the key, e.g. `scene.yaml: 'parts[1].rotate' must be [rx, ry, rz] in degrees, got 5`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from vecillus.confine import check_path
from vecillus.errors import VecillusError, check_keys, quote
from vecillus.names import printable
from vecillus.records import frozen
from vecillus.spec import CAMERA_KEYS, Label, RenderSpec, is_number
from vecillus.style import parse_color as style_color

SCENE_SUFFIXES = (".yaml", ".yml")
_TOP_KEYS = ("description", "parts", "camera", "camera_in", "light", "style", "page", "labels", "section",
             "explode")
_SECTION_KEYS = ("plane",)
_PAGE_KEYS = ("size", "margin", "dpi")
_PART_KEYS = ("name", "mesh", "translate", "rotate", "scale", "matrix", "material")
_MATERIAL_KEYS = {"matte": ("type", "color"), "metal": ("type", "axis", "color")}


@frozen
class Part:
    """One part of a scene file: its name, mesh file, placement matrix and material."""
    name: str
    mesh: Path  # absolute
    matrix: np.ndarray  # 4x4, applied to the part's vertices (column vectors)
    material: dict | None  # {"type": "matte"|"metal", "color": (r,g,b)|None, "axis": (x,y,z)|None}


@frozen
class SceneFile:
    """A scene file, read and checked: its parts, camera, style and page settings, labels,
    exploded view and section."""
    path: Path
    text: str
    parts: tuple
    camera: dict  # only the keys the file sets, checked
    style: str | None  # bundled name or absolute path
    style_set: dict  # "section.key" -> value, scene-level light/page settings included
    size: str | None
    spec: RenderSpec = RenderSpec()  # the camera and page size the file sets (`given`), checked
    label: Label = Label()  # how messages name the file's settings: the file, 'camera.view'
    labels: tuple = ()  # vecillus.callouts.Label, in file order (`labels: auto`: one per part)
    labels_auto: bool = False  # `labels: auto`: balloons 1..n and a parts list
    section: object = None  # `section: {plane: [a, b, c, d]}`: a vecillus.section.Plane, or None
    explode: Any = None  # vecillus.explode.Explode, or None: not exploded


def is_scene(path):
    """Is `path` a scene file (by its extension: .yaml or .yml)?"""
    return path is not None and Path(str(path)).suffix.lower() in SCENE_SUFFIXES




def resolve_style(value, base_dir, allowed=None, source=None):
    """A style value as the library takes it: a bundled name, or a path resolved against base_dir.

    Which it is follows `vecillus.style.is_style_path`, as in `load_style`. With `allowed`
    (folders, see vecillus.confine) a path outside them raises PathNotAllowed, naming `source`
    (the file that gave the value) when given.
    """
    from vecillus.style import is_style_path
    s = str(value)
    if is_style_path(s):
        p = Path(s).expanduser()
        p = p if p.is_absolute() else (Path(base_dir) / p).resolve()
        check_path(p, allowed, source, "style")
        return str(p)
    return s


def flatten_set(mapping, source, key):
    """Style overrides {"shading.b": 0.5} or {"shading": {"b": 0.5}} -> {"shading.b": 0.5}."""
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise VecillusError(source, f"'{key}' must be a mapping of style settings, e.g. {{shading.b: 0.55}}")
    out = {}
    for k, v in mapping.items():
        if isinstance(v, dict):
            for k2, v2 in v.items():
                out[f"{k}.{k2}"] = v2
        else:
            out[str(k)] = v
    return out


def check_overrides(style, overrides, source, key):
    """`style` with `overrides` applied, each error re-labelled to name `source` and `key`."""
    from vecillus.style import apply_overrides, check_style
    for dotted, value in overrides.items():
        try:
            style = apply_overrides(style, {dotted: value}, check=False)
        except VecillusError as e:
            raise VecillusError(source, f"{quote(f'{key}.{dotted}')}: {e.problem}") from None
    try:  # the rules between keys, once all are applied
        check_style(style, source)
    except VecillusError as e:
        raise VecillusError(source, f"{key}: {e.problem}") from None
    return style


# ------------------------------------------------------------------ values


def _vec3(v, source, key, what, nonzero=False):
    """[x, y, z] of finite numbers; `nonzero`: a direction, as styles take one (`vector3`)."""
    from vecillus.style import vector3
    if not (isinstance(v, (list, tuple)) and len(v) == 3 and all(is_number(c) for c in v)) \
            or (nonzero and vector3(v) is None):
        raise VecillusError(source, f"'{key}' must be {what}, got {quote(v)}")
    return tuple(float(c) for c in v)


def _number(v, source, key, lo=-math.inf, hi=math.inf, what=None):
    if not is_number(v) or not lo <= v <= hi:
        raise VecillusError(source, f"'{key}' must be {what or 'a number'}, got {quote(v)}")
    return float(v)


def parse_color(v, source, key):
    """A colour as styles take it (a CSS colour or [r, g, b] in [0, 1]), or an error naming key."""
    c = style_color(v)
    if c is None:
        raise VecillusError(source, f"'{key}' must be a colour \"#rrggbb\", \"#rgb\", a CSS name such as \"red\", or [r, g, b] in [0, 1], got {quote(v)}")
    return c


def _mapping(v, source, key):
    if not isinstance(v, dict):
        raise VecillusError(source, f"'{key}' must be a mapping")
    return v


def rotation(r):
    """Rotation matrix for [rx, ry, rz] degrees: about X first, then Y, then Z (fixed axes)."""
    rx, ry, rz = (math.radians(a) for a in r)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _part_matrix(p, source, key):
    if "matrix" in p:
        clash = [k for k in ("translate", "rotate", "scale") if k in p]
        if clash:
            raise VecillusError(source, f"'{key}' has both 'matrix' and '{clash[0]}': give one or the other")
        m = p["matrix"]
        ok = isinstance(m, (list, tuple)) and len(m) == 4 and all(
            isinstance(r, (list, tuple)) and len(r) == 4 and all(is_number(c) for c in r) for r in m)
        if not ok:
            raise VecillusError(source, f"'{key}.matrix' must be a 4x4 list of rows of numbers, got {quote(m)}")
        M = np.array(m, dtype=np.float64)
        if not np.allclose(M[3], [0, 0, 0, 1]):
            raise VecillusError(source, f"'{key}.matrix' must be affine: its last row must be [0, 0, 0, 1]")
        L = M[:3, :3] / max(np.abs(M[:3, :3]).max(), 1e-300)  # scale-free: a scale of 1e-5 or 1e300 is no flaw
        if abs(np.linalg.det(L)) < 1e-12:
            raise VecillusError(source, f"'{key}.matrix' is singular (it flattens the part)")
        return M
    S = np.ones(3)
    if "scale" in p:
        s = p["scale"]
        what = "a non-zero number or [sx, sy, sz] of non-zero numbers"
        if is_number(s):
            S = np.full(3, float(s))
        elif isinstance(s, (list, tuple)) and len(s) == 3 and all(is_number(c) for c in s):
            S = np.array(s, dtype=np.float64)
        else:
            raise VecillusError(source, f"'{key}.scale' must be {what}, got {quote(s)}")
        if not S.all():
            raise VecillusError(source, f"'{key}.scale' must be {what}, got {quote(s)}")
    R = rotation(_vec3(p["rotate"], source, f"{key}.rotate", "[rx, ry, rz] in degrees")) if "rotate" in p else np.eye(3)
    t = _vec3(p["translate"], source, f"{key}.translate", "[x, y, z]") if "translate" in p else (0.0, 0.0, 0.0)
    M = np.eye(4)
    M[:3, :3] = R * S[None, :]
    M[:3, 3] = t
    return M


def _material(m, source, key):
    if m is None:
        return None
    m = _mapping(m, source, key)
    kind = m.get("type")
    if not isinstance(kind, str) or kind not in _MATERIAL_KEYS:
        raise VecillusError(source, f"'{key}.type' must be one of matte, metal, got {quote(kind)}")
    check_keys(source, m, _MATERIAL_KEYS[kind], key)
    color = parse_color(m["color"], source, f"{key}.color") if "color" in m else None
    axis = None
    if "axis" in m and m["axis"] is not None:
        axis = _vec3(m["axis"], source, f"{key}.axis", "a non-zero vector [x, y, z] of length 1e-100 to 1e100", nonzero=True)
    return {"type": kind, "color": color, "axis": axis}


def _scene_spec(data, source, base, allowed=None):
    """The camera, camera file (resolved against `base`), page size and dpi the file sets,
    checked by the render spec's one rule (messages name the file and the key:
    `scene.yaml: 'camera.view': unknown view ...`)."""
    label = Label(source, sections=True)
    values = {}
    if data.get("camera_in") is not None:
        c = data["camera_in"]
        if not isinstance(c, str) or not c.strip():
            raise VecillusError(source, "'camera_in' must be the path of a camera file (.json)")
        cp = Path(c).expanduser()
        cp = cp if cp.is_absolute() else base / cp
        check_path(cp, allowed, source, "camera_in")
        values["camera_in"] = str(cp)
    if data.get("camera") is not None:
        c = _mapping(data["camera"], source, "camera")
        check_keys(source, c, CAMERA_KEYS, "camera")
        values.update(c)
    page = data.get("page")
    if page is not None and _mapping(page, source, "page").get("size") is not None:
        values["size"] = str(page["size"])
    if page is not None and page.get("dpi") is not None:
        values["dpi"] = page["dpi"]
    return RenderSpec.of(label, **values), label


def _check_top(data, source):
    check_keys(source, data, _TOP_KEYS)


def _parts(data, src, base, allowed):
    """The parts, in file order: explicit names must be unique, default names give way."""
    parts_in = data.get("parts")
    if not isinstance(parts_in, list) or not parts_in:
        raise VecillusError(src, "'parts' must be a non-empty list of parts, each with a 'mesh'")
    names, explicit = set(), set()
    for i, p in enumerate(parts_in):  # explicit names first: they must be unique, defaults give way
        if isinstance(p, dict) and "name" in p and isinstance(p["name"], (str, int)) and not isinstance(p["name"], bool):
            if str(p["name"]) in explicit:
                raise VecillusError(src, f"'parts[{i}].name': another part is already called {quote(str(p['name']))}")
            explicit.add(str(p["name"]))
    return [_part(p, f"parts[{i}]", src, base, allowed, names, explicit) for i, p in enumerate(parts_in)]


def _part(p, key, src, base, allowed, names, explicit):
    """One part: its mesh (resolved, confined), its name, its matrix and its material."""
    p = _mapping(p, src, key)
    check_keys(src, p, _PART_KEYS, key)
    mesh = p.get("mesh")
    if not isinstance(mesh, str) or not mesh.strip():
        raise VecillusError(src, f"'{key}.mesh' must be the path of a mesh file")
    mesh_path = Path(mesh).expanduser()
    mesh_path = mesh_path if mesh_path.is_absolute() else (base / mesh_path)
    check_path(mesh_path, allowed, src, f"{key}.mesh")
    name = p.get("name", mesh_path.stem)
    if not isinstance(name, (str, int)) or isinstance(name, bool) or not str(name).strip():
        raise VecillusError(src, f"'{key}.name' must be a non-empty string")
    name = n = str(name)
    k2 = 2
    while "name" not in p and (n in names or n in explicit):  # default names: bolt, bolt-2, ...
        n, k2 = f"{name}-{k2}", k2 + 1
    names.add(n)
    return Part(name=n, mesh=mesh_path, matrix=_part_matrix(p, src, key),
                material=_material(p.get("material"), src, f"{key}.material"))


def _light_and_margin(data, src):
    """The style settings a scene sets outside its style: light.direction and page.margin."""
    style_set = {}
    if data.get("light") is not None:
        light = _mapping(data["light"], src, "light")
        check_keys(src, light, ("direction",), "light")
        if "direction" in light:
            style_set["light.direction"] = list(_vec3(light["direction"], src, "light.direction",
                                                      "a non-zero vector [x, y, z] in view space, of length 1e-100 to 1e100",
                                                      nonzero=True))
    if data.get("page") is not None:
        page = _mapping(data["page"], src, "page")
        check_keys(src, page, _PAGE_KEYS, "page")
        if page.get("margin") is not None:
            from vecillus.style import check_key
            style_set["page.margin"] = check_key("page", "margin", page["margin"], src, "page.margin")
    return style_set


def _style(data, src, base, allowed):
    """(the style: a bundled name or an absolute path, or None; its `set` overrides)."""
    style, style_set = None, {}
    st = data.get("style")
    if isinstance(st, dict):
        check_keys(src, st, ("name", "set"), "style")
        if st.get("name") is not None:
            style = st["name"]
        style_set = flatten_set(st.get("set"), src, "style.set")
    elif st is not None:
        style = st
    if style is not None:
        if not isinstance(style, str) or not style.strip():
            raise VecillusError(src, "'style' must be a style name or the path of a style file")
        style = resolve_style(style, base, allowed, src)
    return style, style_set


def load_scene_file(path, allowed=None):
    """Parse and validate a scene file (no mesh is read).

    `allowed`: None reads any path; folders (vecillus.confine) confine the scene file, its
    part meshes and its style file to them (PathNotAllowed otherwise).
    """
    path = Path(path)
    check_path(path, allowed)
    from vecillus.yamlfile import read_yaml_mapping  # (PyYAML: only where a scene file is read)
    text, data = read_yaml_mapping(path, "scene")
    src, base = path, path.resolve().parent
    _check_top(data, src)
    parts = _parts(data, src, base, allowed)
    spec, label = _scene_spec(data, src, base, allowed)
    style_set = _light_and_margin(data, src)
    style, own_set = _style(data, src, base, allowed)
    style_set.update(own_set)
    camera = {k: getattr(spec, k) for k in CAMERA_KEYS if k in spec.given}
    size = str(data["page"]["size"]) if "size" in spec.given else None
    labels, auto = (), False
    if data.get("labels") is not None:
        from vecillus.callouts import parse_labels
        labels, auto = parse_labels(data["labels"], src, [p.name for p in parts])
    from vecillus.explode import parse_explode
    explode = parse_explode(data.get("explode"), [p.name for p in parts], src)
    return SceneFile(path=path, text=text, parts=tuple(parts), camera=camera, style=style,
                     style_set=style_set, size=size, spec=spec, label=label, labels=labels, labels_auto=auto,
                     section=_section(data, src), explode=explode)


def _section(data, src):
    """The scene's `section: {plane: [a, b, c, d]}` as a vecillus.section.Plane, or None."""
    if "section" not in data:
        return None
    from vecillus.section import parse_plane
    body = _mapping(data["section"], src, "section")
    check_keys(src, body, _SECTION_KEYS, "section")
    if "plane" not in body:
        raise VecillusError(src, "'section' needs a 'plane': [a, b, c, d], for a x + b y + c z + d = 0")
    return parse_plane(body["plane"], src)


def input_files(scene):
    """Every file the rendering of `scene` reads (for build caches): meshes and the style file."""
    files = [p.mesh for p in scene.parts]
    if scene.style is not None and Path(scene.style).is_absolute():
        files.append(Path(scene.style))
    return files


# ------------------------------------------------------------------ rendering


def _load_part(part, source, key, tessellation=None):
    """(vertices, faces) of a part's mesh file, read as `vecillus.render` reads a path (its
    parts concatenated, as `trimesh.load(path, force="mesh")` gives them; a STEP file
    tessellated by `tessellation`); a read error names the scene file, the part's key and
    the mesh file."""
    from vecillus.scene import read_mesh
    try:
        meshes = read_mesh(part.mesh, tessellation)
    except VecillusError as e:
        raise VecillusError(source, f"'{key}.mesh': {e.source}: {e.problem}") from None
    faces, offset = [], 0
    for v, f in meshes:
        faces.append(np.asarray(f).reshape(-1, 3).astype(np.int64) + offset)
        offset += len(v)
    if not meshes or not sum(len(f) for f in faces):
        raise VecillusError(source, f"'{key}.mesh': {printable(part.mesh)}: mesh is empty: it has no triangles")
    return np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1, 3) for v, _ in meshes]), np.concatenate(faces)


def _materials(scene, style):
    from vecillus.style import Material
    out = []
    for part in scene.parts:
        m = part.material
        if m is None:
            out.append(None)
        elif m["type"] == "metal":
            axis = m["axis"]
            if axis is not None:  # the axis turns with the part (its linear map acts on directions)
                a = part.matrix[:3, :3] @ np.asarray(axis)
                a = a / np.abs(a).max()  # first to about 1: a huge scale must not overflow the norm
                axis = tuple(float(c) for c in a / np.linalg.norm(a))
            out.append(Material(model="metal", color=m["color"], axis=axis))
        else:
            # matte: the style's tone model with k_d = color (CONTRACT.md), never the metal one
            model = "gooch" if style.shading.model == "metal" else None
            out.append(Material(model=model, color=m["color"]))
    return out


def render_scene(path, spec=None, *, style=None, view=None, size=None, perspective=None, azimuth=None,
                 elevation=None, distance=None, up=None, overrides=None, face_ids=False, progress=None,
                 allowed=None) -> Any:
    """Render a scene file to an Illustration.

    `spec`: a `vecillus.spec.RenderSpec` of the settings given over the scene's (the command
    line's); without one, the keywords make it (checked, messages as in Python). Every
    setting not given keeps the scene's value (or the library default). `view` replaces the
    scene's view and angles; `azimuth`/`elevation` replace single angles. `style` replaces
    the scene's style; the scene's `light`, `page.margin` and `style.set` still apply, then
    `overrides` (like `--set`) on top. `progress` as for `vecillus.render`. `allowed`
    confines the scene's files as for `load_scene_file`.
    """
    import vecillus

    if spec is None:
        spec = RenderSpec.of(rules=False, mesh=path, style=style, view=view, size=size, perspective=perspective,
                             azimuth=azimuth, elevation=elevation, distance=distance, up=up,
                             overrides=overrides, face_ids=face_ids or None)
    scene, meshes, merged, st = _prepared(path, spec, allowed, progress)
    offsets, trails = _exploded(scene, meshes, merged)
    transforms = _moved(scene, offsets)
    ill = vecillus.render(merged, materials=_materials(scene, st), transforms=transforms, progress=progress,
                          section=scene.section, trails=trails)
    if (scene.labels or scene.labels_auto) and not merged.face_ids:  # the face-id variant is fills only
        from vecillus.callouts import labelled
        ill = labelled(ill, scene, meshes, merged, lambda m: vecillus.render(
            m, materials=_materials(scene, st), transforms=transforms, section=scene.section, trails=trails),
            transforms)
    return ill


def explode_offsets(path: str | Path, spec: RenderSpec | None = None, allowed: Any = None,
                    **keywords: Any) -> np.ndarray:
    """The explode offsets (P, 3) of a scene's parts (zeros without `explode:`), as
    `render_scene(path, spec, **keywords)` applies them after each part's own matrix."""
    if spec is None:
        spec = RenderSpec.of(rules=False, mesh=path, **keywords)
    scene, meshes, merged, _ = _prepared(path, spec, allowed, None)
    offsets, _ = _exploded(scene, meshes, merged)
    return np.zeros((len(scene.parts), 3)) if offsets is None else offsets


def _prepared(path, spec, allowed, progress):
    """(the scene file, its parts' meshes, the render spec over the scene's, the style)."""
    import dataclasses

    from vecillus.scene import MeshParts, tessellation_of
    from vecillus.style import apply_overrides, load_style

    scene = load_scene_file(path, allowed)
    src = scene.path
    style = spec.style if "style" in spec.given else None
    if allowed is not None and isinstance(style, (str, Path)):
        style = resolve_style(style, Path.cwd(), allowed)
    base = load_style(scene.style or "gooch") if style is None else load_style(style)
    st = check_overrides(base, scene.style_set, src, "style.set")
    merged = spec.over(scene.spec, scene.label)

    if progress is not None:
        progress.start("read parts")
    # every later error about a part (its coordinates, its faces) names the scene file and the part
    tess = tessellation_of(apply_overrides(st, spec.overrides))  # the style the render will use
    meshes = MeshParts(meshes=tuple(_load_part(part, src, f"parts[{i}]", tess) for i, part in enumerate(scene.parts)),
                       source=printable(src), labels=tuple(f"'parts[{i}]' ({part.name})"
                                                           for i, part in enumerate(scene.parts)),
                       names=tuple(part.name for part in scene.parts))
    if progress is not None:
        progress.end("read parts")
    merged = dataclasses.replace(merged, mesh=meshes, style=st, overrides=spec.overrides)
    return scene, meshes, merged, st


def _moved(scene, offsets):
    """Each part's matrix, with its explode offset (if any) applied after it."""
    matrices = [p.matrix for p in scene.parts]
    if offsets is None:
        return matrices
    from vecillus.explode import translations
    return [T @ M for T, M in zip(translations(offsets), matrices)]


def _exploded(scene, meshes, spec):
    """The parts' explode offsets (`explode:`, vecillus.explode) and the trail lines; None
    and None when not exploded. The automatic offsets are computed for the camera the render
    will fit (or is given)."""
    matrices = [p.matrix for p in scene.parts]
    if scene.explode is None:
        return None, None
    from vecillus import explode as ex
    from vecillus.style import apply_overrides
    placed = [v @ M[:3, :3].T + M[:3, 3] for (v, _), M in zip(meshes.meshes, matrices)]
    keys = [str(p.mesh) for p in scene.parts]
    if scene.explode.auto:
        margin = apply_overrides(spec.style, spec.overrides).page.margin
        given = spec.given_camera()

        def fit(vertices):  # the camera the render will take (vecillus.spec.RenderSpec.fitted_camera)
            return given or spec.fitted_camera(vertices, margin)
        offsets = ex.auto_offsets(scene.explode, placed, keys, fit, scene.path, [p.name for p in scene.parts])
    else:
        offsets = ex.given_offsets(scene.explode, [p.name for p in scene.parts], placed, keys)
    return offsets, ex.trails(placed, offsets)


__all__ = ["is_scene", "load_scene_file", "render_scene", "explode_offsets", "input_files", "resolve_style",
           "SceneFile", "Part"]
