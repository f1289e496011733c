"""vecillus: exact vector technical illustrations of triangle meshes.

Gooch, Gooch, Shirley & Cohen, "A Non-Photorealistic Lighting Model for Automatic Technical
Illustration", SIGGRAPH 1998. `render` is the whole pipeline, one stage per line.
"""

from __future__ import annotations

import time

import numpy as np

from vecillus import compose
from vecillus.camera import make_camera, parse_size
from vecillus.errors import VecillusError, quote
from vecillus.illustration import Fills, Illustration
from vecillus.lines import part_looks, visible_lines
from vecillus.projection import project
from vecillus.scene import load_scene
from vecillus.paint import paint_faces
from vecillus.style import apply_overrides, load_style
from vecillus.visibility import compute_fragments

__version__ = "0.1.0"
__all__ = ["render", "Illustration", "VecillusError", "load_style", "load_scene", "__version__"]

AREA_EPS = 1e-12  # hidden pieces smaller than this fraction of the page are ignored


@np.errstate(all="ignore")  # stderr carries vecillus's own lines only: inputs are checked where read
def render(mesh=None, style="gooch", view="iso", size="800x600", perspective=None, azimuth=None,
           elevation=None, distance=None, up="z", overrides=None, face_ids=False,
           materials=None, transforms=None, visibility="exact", progress=None):
    """Render a mesh (path, trimesh object or (vertices, faces)) to an Illustration.

    materials: one `vecillus.style.Material` (or None) per part; transforms: one 4x4 (or
    None) per part, applied to its vertices before anything else. visibility: "exact", the
    only mode (every fragment clipped to what shows); accepted so older calls keep working.
    progress: None (default: report nothing) or an object told of the stages, such as
    `vecillus.progress.Progress(sys.stderr)` (its methods: expect(*names), start(name), end(name)).
    """
    _check_visibility(visibility, f"visibility={quote(visibility)}")
    clock = _Clock(progress)
    if mesh is None:
        from vecillus.samples import demo_model
        mesh = demo_model()
    st = apply_overrides(load_style(style), overrides)
    page = parse_size(size)
    draw_lines = st.lines.enabled and not face_ids
    if progress is not None:
        progress.expect("load", "project", "shade", "visibility", *(["lines"] if draw_lines else []), "compose")
    scene = clock("load", load_scene, mesh, transforms)
    cam = make_camera(scene.vertices[np.unique(scene.faces)], page, view=view, azimuth=azimuth,
                      elevation=elevation, perspective=perspective, distance=distance, up=up,
                      margin=st.page.margin)
    proj = clock("project", project, scene, cam)
    warnings = scene.warnings + _inside_warnings(scene, cam)
    paint = clock("shade", paint_faces, scene, proj, st, materials)
    piece_eps = AREA_EPS * page.width * page.height
    min_area = max(piece_eps, st.page.min_area)
    frags = clock("visibility", compute_fragments, proj, min_area, piece_eps)
    lines = {}
    if draw_lines:
        lines = clock("lines", visible_lines, scene, proj, st.lines.crease_angle, st.lines.intersections,
                      frags.pairs, frags.layering, part_looks(st, materials, scene.n_parts))
    fills = Fills(geometry=frags.geometry, face=scene.face_index[frags.face],
                  color=paint.color[frags.face], depth=frags.depth, ordinal=frags.face)
    drawing = clock("compose", compose.compose, fills, lines, page, st, paint, proj.face_page,
                    proj.face_whole, face_ids)
    stats = _counts(scene, proj, frags, min_area)
    stats["seconds"] = clock.times
    return Illustration(fragments=fills, lines=lines, camera=cam, page=page, style=st,
                        face_ids=face_ids, warnings=warnings, stats=stats, paint=paint,
                        face_page=proj.face_page, face_whole=proj.face_whole, drawing=drawing)


def _inside_warnings(scene, cam):
    """A warning for each closed part the (perspective) camera is inside: its faces are all
    seen from behind, culled as back faces, so the part is missing from the drawing."""
    from vecillus.scene import parts_around
    if not cam.perspective:  # an orthographic camera is outside the bounding sphere
        return ()
    inside = parts_around(scene, cam.eye)
    if not inside:
        return ()
    which = "the model" if scene.n_parts == 1 else "part " + ", ".join(str(k + 1) for k in inside) + f" of {scene.n_parts}"
    return (f"{scene.source}: the camera is inside {which}, a closed solid: its faces are seen from "
            "behind and culled as back faces, so it is not drawn; move the camera out (a larger distance)",)


def _check_visibility(value, source):
    """`exact` is the only visibility mode; `fast` (a depth sort) was removed (issue 9)."""
    if value == "exact":
        return
    if str(value).lower() == "fast":
        raise VecillusError(source, "fast mode was removed (exact visibility is about as fast, and the "
                            "depth sort overdrew and was wrong where faces cross); exact is the only mode")
    raise VecillusError(source, "unknown visibility mode (exact is the only mode)")


def _counts(scene, proj, frags, min_area):
    """How many faces each step dropped (each face counted at the first step that drops it)."""
    from vecillus.clip import polygon_area
    from vecillus.visibility import on_page
    F = len(scene.faces)
    page = on_page(proj.tri, proj.width, proj.height)
    big = np.abs(polygon_area(proj.tri, np.full(len(proj.tri), 3))) > min_area
    n_tri = np.bincount(proj.tri_face, minlength=F)
    n_page = np.bincount(proj.tri_face[page], minlength=F)
    n_big = np.bincount(proj.tri_face[page & big], minlength=F)
    seen = np.zeros(F, dtype=bool)
    seen[frags.face] = True
    drawn = proj.drawn
    return {"faces": int(scene.n_loaded), "degenerate": int(scene.n_loaded - F),
            "back_faces_culled": int((~drawn).sum()),
            "behind_camera": int((drawn & (n_tri == 0)).sum()),
            "off_page": int(((n_tri > 0) & (n_page == 0)).sum()),
            "too_small": int(((n_page > 0) & (n_big == 0)).sum()),
            "hidden": int(((n_big > 0) & ~seen).sum()),
            "visible_faces": int(seen.sum()), "fragments": int(len(frags.geometry)),
            "render_triangles": int(len(proj.tri))}


class _Clock:
    """Times each stage into `times`; tells `progress` (if any) when a stage starts and ends."""

    def __init__(self, progress=None):
        self.times = {}
        self.progress = progress

    def __call__(self, name, fn, *args):
        if self.progress is not None:
            self.progress.start(name)
        t = time.perf_counter()
        out = fn(*args)
        self.times[name] = time.perf_counter() - t
        if self.progress is not None:
            self.progress.end(name)
        return out
