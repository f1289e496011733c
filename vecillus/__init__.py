"""vecillus: exact vector technical illustrations of triangle meshes.

Gooch, Gooch, Shirley & Cohen, "A Non-Photorealistic Lighting Model for Automatic Technical
Illustration", SIGGRAPH 1998. `render` is the whole pipeline, one stage per line.
"""

from __future__ import annotations

import dataclasses
import time
import warnings as _warnings
from typing import Any, Callable, Sequence, TypeVar

import numpy as np

from vecillus import compose, threads
from vecillus.errors import VecillusError, VecillusWarning, issuing_warnings
from vecillus.illustration import Illustration
from vecillus.lines import feature_lines, part_looks
from vecillus.projection import project
from vecillus.scene import load_scene, tessellation_of, used_vertices
from vecillus.paint import paint_faces
from vecillus.style import apply_overrides, load_style
from vecillus.spec import RenderSpec
from vecillus.tolerances import AREA_EPS
from vecillus.visibility import compute_fragments

__version__ = "0.1.0"
__all__ = ["render", "RenderSpec", "Illustration", "VecillusError", "VecillusWarning", "load_style", "load_scene", "__version__"]

_T = TypeVar("_T")
# render triangles from which the shading runs beside the visibility: below, the hand-off and
# the two stages' contention for the interpreter cost more than the overlap saves
SHADE_BESIDE = 20_000



@np.errstate(all="ignore")  # stderr carries vecillus's own lines only: inputs are checked where read
def render(mesh: Any = None, style: Any = "gooch", view: str | None = None, size: Any = None,
           perspective: float | None = None, azimuth: float | None = None, elevation: float | None = None,
           distance: float | None = None, up: str | None = None, overrides: Any = None, face_ids: bool = False,
           materials: Sequence[Any] | None = None, transforms: Sequence[Any] | None = None,
           visibility: str = "exact", progress: Any = None, drawing_scale: Any = None,
           units: str | None = None, camera_in: Any = None, dpi: float | None = None,
           section: Any = None, trails: tuple[Any, Any] | None = None) -> Illustration:
    """Render a mesh (path, trimesh object or (vertices, faces)) to an Illustration.

    `mesh` may also be a `vecillus.spec.RenderSpec`, which then gives every setting (the other
    keywords but materials, transforms and progress are ignored); otherwise the keywords are
    checked as one (vecillus.spec), and a message names them as Python does (`view=`). A
    keyword left None takes the default: view "iso", size "800x600", up "z".
    materials: one `vecillus.style.Material` (or None) per part; transforms: one 4x4 (or
    None) per part, applied to its vertices before anything else. visibility: "exact", the
    only mode (every fragment clipped to what shows); accepted so older calls keep working.
    progress: None (default: report nothing) or an object told of the stages, such as
    `vecillus.progress.Progress(sys.stderr)` (its methods: expect(*names), start(name), end(name)).
    Mesh warnings are kept in `Illustration.warnings` and also issued as VecillusWarning.
    drawing_scale: "1:2", "2:1", "1:1" (or a number): the model at that scale on the page,
    centred, in `units` (mm unless "cm", "m", "in", "pt" or "px"), instead of fitted; orthographic
    only. camera_in: a `--camera-out` file (or `Illustration.camera.to_json()`'s file) whose
    camera is taken exactly, page size included. dpi: what the PNGs `save` writes record.
    section: [a, b, c, d] (or a `vecillus.section.Plane`): the model cut by the plane
    a x + b y + c z + d = 0 (world coordinates, after `transforms`), the side where it is
    <= 0 kept, closed parts capped, hatched and outlined (vecillus.section); like materials
    and transforms, it is given beside a RenderSpec too.
    trails: the trail lines of an exploded view (vecillus.explode), as 3D segments (starts
    (S, 3), ends (S, 3)) in the mesh's coordinates after `transforms`; drawn dashed where no
    face hides them (with lines drawn), as the Drawing's layer "lines-trail".
    """
    spec = mesh if isinstance(mesh, RenderSpec) else RenderSpec.of(
        mesh=mesh, style=style, view=view, size=size, perspective=perspective, azimuth=azimuth,
        elevation=elevation, distance=distance, up=up, overrides=overrides, face_ids=face_ids,
        visibility=visibility, drawing_scale=drawing_scale, units=units, camera_in=camera_in, dpi=dpi)
    mesh, face_ids = spec.mesh, spec.face_ids
    threads.threads()  # (a bad VECILLUS_THREADS is an error before any work, whatever the mesh)
    clock = _Clock(progress)
    if mesh is None:
        from vecillus.samples import demo_model
        mesh = demo_model()
    st = apply_overrides(load_style(spec.style), spec.overrides)
    given_cam = spec.given_camera()
    page = spec.page if given_cam is None else given_cam.page
    draw_lines = st.lines.enabled and not face_ids
    plane = _section_plane(section)
    if progress is not None:
        progress.expect("load", *(["section"] if plane is not None else []), "project", "visibility", "shade",
                        *(["lines"] if draw_lines else []),
                        *(["trails"] if draw_lines and trails is not None else []), "compose")
    scene = clock("load", load_scene, mesh, transforms, tessellation_of(st))
    the_cut = None
    if plane is not None:
        from vecillus.section import cut
        scene, the_cut = clock("section", cut, scene, plane)
    cam = given_cam or spec.fitted_camera(used_vertices(scene.vertices, scene.faces), st.page.margin, scene.unit)
    proj = clock("project", project, scene, cam)
    warnings = scene.warnings + _inside_warnings(scene, cam)
    _issue(warnings)
    # the shading beside the visibility, on a second thread, where the mesh is large enough
    shaded = clock.aside("shade", len(proj.tri) >= SHADE_BESIDE, paint_faces, scene, proj, st, materials)
    piece_eps = AREA_EPS * page.width * page.height
    min_area = max(piece_eps, st.page.min_area)
    frags = clock("visibility", compute_fragments, proj, min_area, piece_eps)
    paint = shaded()
    # several parts (or page.layers parts): lines chained per part, each line's part recorded here
    line_parts: dict[str, list[int]] | None = {} if st.page.layers == "parts" or scene.n_parts > 1 else None
    lines, hidden = _lines(clock, draw_lines, scene, proj, st, materials, frags, line_parts)
    if the_cut is not None and draw_lines:
        from vecillus.section import section_lines
        lines.update(section_lines(scene, proj, frags, the_cut, st, line_parts))
    trail_lines = clock("trails", _trails, scene, proj, cam, trails) if draw_lines and trails is not None else None
    fills = dataclasses.replace(frags, face=scene.face_index[frags.ordinal], color=paint.color[frags.ordinal],
                                pairs=None, layering=None)
    names = _part_names(scene)
    face_part = scene.part  # by face ordinal, as paint and face_page
    drawing = clock("compose", compose.compose, fills, lines, page, st, paint, proj.face_page,
                    proj.face_whole, face_ids, hidden, face_part, names, line_parts, trail_lines)
    stats = _counts(scene, proj, frags, min_area)
    stats["seconds"] = clock.times
    return Illustration.composed(drawing, fragments=fills, lines=lines, camera=cam, page=page, style=st,
                                 face_ids=face_ids, warnings=warnings, stats=stats, paint=paint,
                                 face_page=proj.face_page, face_whole=proj.face_whole, dpi=spec.dpi,
                                 hidden_lines=hidden, face_part=face_part, part_names=names,
                                 line_parts=line_parts or {}, trail_lines=trail_lines)


def _trails(scene: Any, proj: Any, cam: Any, trails: tuple[Any, Any]) -> tuple[Any, ...]:
    """The visible pieces of the trail lines (3D segments), as page LineStrings in order."""
    import shapely

    from vecillus.lines import visible_segments
    from vecillus.tolerances import GRID
    _, q0, q1 = visible_segments(scene, proj, cam.mvp, np.asarray(trails[0]), np.asarray(trails[1]))
    if not len(q0):
        return ()
    # each page line once (trails along one axis overlap): overlapping dashes out of step look solid
    merged = shapely.line_merge(shapely.union_all(shapely.linestrings(np.stack([q0, q1], axis=1)), grid_size=GRID))
    parts = shapely.get_parts(merged)
    return tuple(parts[shapely.get_type_id(parts) == 1])


def _lines(clock: _Clock, draw: bool, scene: Any, proj: Any, st: Any, materials: Any, frags: Any,
           line_parts: dict[str, list[int]] | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """The lines stage (when lines are drawn): visible lines by kind, and hidden ones if asked."""
    if not draw:
        return {}, {}
    out: tuple[dict[str, Any], dict[str, Any]] = clock(
        "lines", feature_lines, scene, proj, st.lines.crease_angle, st.lines.intersections, frags.pairs,
        frags.layering, part_looks(st, materials, scene.n_parts), st.lines.hidden != "none", line_parts,
        None if frags.untied is None else (frags.geometry, frags.ordinal, frags.untied))
    return out


def _section_plane(section: Any) -> Any:
    """The section's Plane (None without a section), checked (vecillus.section.parse_plane)."""
    if section is None:
        return None
    from vecillus.section import Plane, parse_plane
    return section if isinstance(section, Plane) else parse_plane(section, "section=")


def _part_names(scene: Any) -> tuple[str, ...]:
    """The part names: the scene's, else "part-1", ... (one part: "model")."""
    if scene.part_names:
        return tuple(scene.part_names)
    return ("model",) if scene.n_parts == 1 else tuple(f"part-{k + 1}" for k in range(scene.n_parts))


def _inside_warnings(scene: Any, cam: Any) -> tuple[str, ...]:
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


def _issue(messages: Sequence[str]) -> None:
    """Issue each mesh warning as a VecillusWarning, pointing at the caller of `render`
    (none inside errors.warnings_kept)."""
    if not issuing_warnings():
        return
    for text in messages:
        _warnings.warn(text, VecillusWarning, stacklevel=4)  # past _issue, render and np.errstate


def _counts(scene: Any, proj: Any, frags: Any, min_area: float) -> dict[str, Any]:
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
    seen[frags.ordinal] = True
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

    def __init__(self, progress: Any = None) -> None:
        self.times: dict[str, float] = {}
        self.progress = progress

    def __call__(self, name: str, fn: Callable[..., _T], *args: Any) -> _T:
        if self.progress is not None:
            self.progress.start(name)
        t = time.perf_counter()
        out = fn(*args)
        self.times[name] = time.perf_counter() - t
        if self.progress is not None:
            self.progress.end(name)
        return out

    def aside(self, name: str, worth: bool, fn: Callable[..., _T], *args: Any) -> Callable[[], _T]:
        """Stage `name`, fn(*args), started beside the stages that follow where `worth` it
        (vecillus.threads.aside). Returns the call that waits for its result; the stage is
        reported then, and timed by its own run."""
        took = [0.0]

        def job() -> _T:
            t = time.perf_counter()
            out = fn(*args)
            took[0] = time.perf_counter() - t
            return out
        wait = threads.aside(job, worth)

        def result() -> _T:
            if self.progress is not None:
                self.progress.start(name)
            out = wait()
            self.times[name] = took[0]
            if self.progress is not None:
                self.progress.end(name)
            return out
        return result
