"""Exploded views: the scene key `explode:` checked, each part's explode offset (given, or
automatic along the assembly's main axis), and the trail lines back to where parts sit.

    explode: auto                                   # or, with settings:
    explode: {auto: true, axis: main, gap: 5mm, fixed: plate}   # axis: main, x, y, z or [x, y, z]
    explode: {pulley: [0, 0, 40], bolt-1: {axis: z, distance: 25}}   # per part, model units

An offset is an extra translation applied after the part's own transform (scene file
`translate`/`rotate`/`scale`/`matrix`), in the scene's coordinates.

The main axis is the principal axis of the parts' centres (the centres of their bounding
boxes), with the parts that share one mesh file counted once, at the mean of their centres:
repeated parts (four bolts) are a pattern around the axis, not along it, and the centre of
the pattern lies on it. The parts' vertices would give the axis of the largest part's extent
(a base plate's length), not the direction the parts are stacked in. Its sign makes its
largest component positive; with no spread at all it is z.

`auto` moves the parts out from the assembly's centre along the axis, in their order along
it. One group stays (parts of one mesh at one position along the axis are a group, and move
together): the group of the part `fixed` names, by default the largest part's (the largest
bounding-box diagonal), the base or housing the others are built on, as manuals draw them,
so that the trail lines end where the parts sit on it. The groups on each side of it move
away from it, each at least as far as the one before it, and each until the convex hull of every one of its parts on the
page is at least `gap` (a page length) from the hulls of all the parts placed before it. So
neighbours' silhouettes (inside their hulls) do not overlap. For an orthographic camera the
distance along the axis that separates two hulls is exact (the hulls on the view plane, a
Minkowski difference met by the line of the axis's page direction); the page scale of the fit
depends on the exploded extent, so the offsets are recomputed for the refitted scale until it
settles. For a perspective camera the same construction is made on the view plane, and the
gap is widened until the hulls of the real projection are apart.

Trail lines run from each moved part's leading point where it is drawn to the same point
where it sits: the point where the line through the centre of its bounding box, along its
offset, leaves the box on the side it came from. For a turned part or a bolt that is the end
of its axis, so the trail reads as the centre line it slides along, and it ends where the
part's end sits (a bolt's on the plate it goes into); a trail from the centre would stop in
mid-air, half the part's height from where it goes. They are 3D segments and go
through hidden-line removal (`lines.visible_segments`): every face may hide them, the moved
part's own included, so a trail leaves a part at its outline and enters where the part
belongs only where nothing is in front.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt
import shapely

from vecillus.errors import VecillusError, check_keys, quote
from vecillus.records import frozen
from vecillus.style import _is_number as is_number  # (spec.is_number's rule; spec imports explode)
from vecillus.tolerances import EXPLODE_LEVEL, TINY

Floats = npt.NDArray[np.float64]

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
AUTO_KEYS = ("auto", "axis", "gap", "fixed")
OFFSET_KEYS = ("axis", "distance")
DEFAULT_GAP = "5mm"
SETTLE = 1e-4  # relative change of the page scale at which the automatic offsets are final
ROUNDS = 12  # at most this many refits (the scale settles in a few)
EDGE_ON = 1e-3  # an axis whose page direction is shorter than this (x its length) points at the camera


@frozen
class Explode:
    """A checked `explode:` value. `auto`: the automatic form with `axis` ("main", "x", "y",
    "z" or a unit vector) and `gap` (px); else `offsets`: part name -> a vector (x, y, z) or
    (axis, distance) in model units."""
    auto: bool = False
    axis: Any = "main"
    gap: float = 0.0
    fixed: str | None = None  # the part whose group stays (None: the largest part)
    offsets: tuple[tuple[str, Any], ...] = ()


def _axis_value(v: object, source: object, key: str) -> Any:
    if isinstance(v, str) and (v in AXES or v == "main"):
        return v
    if isinstance(v, (list, tuple)) and len(v) == 3 and all(is_number(c) for c in v):
        a = np.asarray(v, dtype=np.float64)
        if np.abs(a).max() > 0:  # (scaled to at most 1 first, so its norm neither overflows nor vanishes)
            a = a / np.abs(a).max()
            return tuple(float(c) for c in a / np.linalg.norm(a))
    raise VecillusError(source, f"'{key}' must be main, x, y, z or a non-zero vector [x, y, z], got {quote(v)}")


def parse_explode(value: object, part_names: Sequence[str], source: object) -> Explode | None:
    """The checked `explode:` value of a scene (None: not exploded); errors name the key."""
    from vecillus.style import parse_length
    if value is None:
        return None
    if value == "auto":
        value = {"auto": True}
    if not isinstance(value, dict):
        raise VecillusError(source, f"'explode' must be auto, a mapping {{auto: true, axis: z, gap: 5mm}} or "
                            f"offsets per part {{part: [x, y, z]}}, got {quote(value)}")
    if "auto" in value:
        check_keys(source, value, AUTO_KEYS, "explode", beside=" beside 'explode.auto'")
        if not isinstance(value["auto"], bool):
            raise VecillusError(source, f"'explode.auto' must be true or false, got {quote(value['auto'])}")
        if not value["auto"]:
            return None
        axis = _axis_value(value.get("axis", "main"), source, "explode.axis")
        gap = parse_length(value.get("gap", DEFAULT_GAP))
        if gap is None or gap <= 0:
            raise VecillusError(source, f"'explode.gap' must be a length above 0 (px, or with a unit: 5mm), "
                                f"got {quote(value.get('gap'))}")
        fixed = value.get("fixed")
        if fixed is not None and str(fixed) not in set(part_names):
            raise VecillusError(source, f"'explode.fixed': no part is called {quote(str(fixed))} "
                                f"(parts: {', '.join(part_names)})")
        return Explode(auto=True, axis=axis, gap=float(gap), fixed=None if fixed is None else str(fixed))
    names = set(part_names)
    out: list[tuple[str, Any]] = []
    for name, v in value.items():
        key = f"explode.{name}"
        if str(name) not in names:
            raise VecillusError(source, f"'{key}': no part is called {quote(str(name))} "
                                f"(parts: {', '.join(part_names)}; or explode: auto)")
        if isinstance(v, dict):
            check_keys(source, v, OFFSET_KEYS, key)
            if "distance" not in v or not is_number(v["distance"]):
                raise VecillusError(source, f"'{key}.distance' must be a number (model units), got "
                                    f"{quote(v.get('distance'))}")
            out.append((str(name), (_axis_value(v.get("axis", "main"), source, f"{key}.axis"), float(v["distance"]))))
        elif isinstance(v, (list, tuple)) and len(v) == 3 and all(is_number(c) for c in v):
            out.append((str(name), tuple(float(c) for c in v)))
        else:
            raise VecillusError(source, f"'{key}' must be an offset [x, y, z] or {{axis: z, distance: 25}}, "
                                f"got {quote(v)}")
    return Explode(offsets=tuple(out)) if out else None


def centres(vertices: Sequence[Floats]) -> Floats:
    """The centre of each part's bounding box (P, 3)."""
    return np.array([(np.min(v, axis=0) + np.max(v, axis=0)) / 2 for v in vertices], dtype=np.float64)


def main_axis(vertices: Sequence[Floats], meshes: Sequence[object]) -> Floats:
    """The assembly's main axis (a unit vector): the principal axis of the parts' centres,
    the parts of one mesh (`meshes`: a key per part) counted once at their mean centre."""
    c = centres(vertices)
    first: dict[object, list[int]] = {}
    for k in range(len(c)):
        first.setdefault(meshes[k], []).append(k)
    pts = np.array([c[ks].mean(axis=0) for ks in first.values()])
    if len(pts) < 2:
        return np.array(AXES["z"])
    d = pts - pts.mean(axis=0)
    w, v = np.linalg.eigh(d.T @ d)
    if w[-1] <= 0:
        return np.array(AXES["z"])
    a = v[:, -1]
    a = a * (1.0 if a[np.argmax(np.abs(a))] > 0 else -1.0)
    return np.asarray(a / np.linalg.norm(a), dtype=np.float64)


def axis_vector(axis: Any, vertices: Sequence[Floats], meshes: Sequence[object]) -> Floats:
    """An `axis` setting as a unit vector ("main": main_axis)."""
    if axis == "main":
        return main_axis(vertices, meshes)
    return np.asarray(AXES[axis] if isinstance(axis, str) else axis, dtype=np.float64)


def given_offsets(ex: Explode, names: Sequence[str], vertices: Sequence[Floats],
                  meshes: Sequence[object]) -> Floats:
    """The per-part offsets (P, 3) of the per-part form (zero for parts it leaves out)."""
    out = np.zeros((len(names), 3))
    index = {n: k for k, n in enumerate(names)}
    for name, v in ex.offsets:
        if isinstance(v[0], (str, tuple)) and len(v) == 2:
            out[index[name]] = axis_vector(v[0], vertices, meshes) * v[1]
        else:
            out[index[name]] = v
    return out


def _groups(s: Floats, meshes: Sequence[object], size: float) -> list[list[int]]:
    """Parts of one mesh at one position along the axis, as groups, in order along it."""
    tol = EXPLODE_LEVEL * max(size, TINY)
    groups: list[list[int]] = []
    for k in np.lexsort((np.arange(len(s)), s)).tolist():
        for g in groups:
            if meshes[g[0]] == meshes[k] and abs(s[g[0]] - s[k]) <= tol:
                g.append(k)
                break
        else:
            groups.append([k])
    groups.sort(key=lambda g: (float(np.mean(s[g])), g[0]))
    return groups


def _hull(xy: Floats) -> Any:
    """The convex hull of points (N, 2), N >= 2 (a line through them builds fastest)."""
    return shapely.convex_hull(shapely.linestrings(np.asarray(xy, dtype=np.float64)))


def _blocked(moving: Floats, fixed: Floats, d: Floats, gap: float) -> tuple[float, float] | None:
    """The interval of t for which the hull of `moving` (its hull's corners, view plane)
    moved by t d comes within `gap` of the hull of `fixed`, or None if it never does: the
    Minkowski difference fixed - moving, widened by gap, met by the line t d."""
    diff = (fixed[:, None, :] - moving[None, :, :]).reshape(-1, 2)
    m = shapely.buffer(_hull(diff), gap, quad_segs=8)
    dd = float(d @ d)
    reach = (float(np.abs(diff).max()) + gap) * 2 / math.sqrt(dd) + 1.0
    cut = shapely.intersection(m, shapely.linestrings([-reach * d, reach * d]))
    if cut.is_empty or cut.length == 0:
        return None
    xy = shapely.get_coordinates(cut)
    t = xy @ d / dd
    return float(t.min()), float(t.max())


def _corners(xy: Floats) -> Floats:
    h = _hull(xy)
    return np.asarray(shapely.get_coordinates(h), dtype=np.float64)


def _place(plane: list[Floats], d: Floats, groups: list[list[int]], anchor: int, gap: float) -> Floats:
    """The distance along the axis (in units of d) of each part: the anchor group stays, the
    groups on each side move out in order (_blocked)."""
    corners = [_corners(p) for p in plane]
    t = np.zeros(len(plane))
    placed = [corners[k] for k in groups[anchor]]
    for side in (1.0, -1.0):
        seq = groups[anchor + 1:] if side > 0 else groups[:anchor][::-1]
        placed_side = list(placed)
        prev = 0.0
        for g in seq:
            blocks = []
            for k in g:
                for f in placed_side:
                    b = _blocked(corners[k], f, side * d, gap)
                    if b is not None:
                        blocks.append(b)
            u = prev
            for lo, hi in sorted(blocks):  # the smallest u >= prev outside every interval
                if lo <= u <= hi:
                    u = hi
            for k in g:
                t[k] = side * u
                placed_side.append(corners[k] + side * u * d)
            prev = u
    return t


def auto_offsets(ex: Explode, vertices: Sequence[Floats], meshes: Sequence[object],
                 fit: Callable[[Floats], Any], source: object, names: Sequence[str] = ()) -> Floats:
    """The automatic offsets (P, 3) of the parts (`vertices`: each part's, after its own
    transform, `names` theirs) for the camera `fit` makes of the exploded vertices (see the
    module's text)."""
    a = axis_vector(ex.axis, vertices, meshes)
    allv = np.concatenate(vertices)
    size = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)))
    c = centres(vertices)
    s = c @ a
    groups = _groups(s, meshes, size)
    if ex.fixed is not None and ex.fixed in names:
        stay = list(names).index(ex.fixed)
    else:
        diag = [float(np.linalg.norm(np.max(v, axis=0) - np.min(v, axis=0))) for v in vertices]
        stay = int(np.argmax(diag))  # the first of the largest
    anchor = next(g for g in range(len(groups)) if stay in groups[g])
    offsets = np.zeros((len(vertices), 3))
    gap = ex.gap
    for _widen in range(8):
        scale = None
        for _round in range(ROUNDS):
            cam = fit(np.concatenate([v + o for v, o in zip(vertices, offsets)]))
            R = np.asarray(cam.view, dtype=np.float64)[:3, :3]
            k = float(np.linalg.norm(cam.mvp[0, :3])) * cam.width / 2 if not cam.perspective else \
                _perspective_scale(cam, c + offsets)
            d = (R @ a)[:2]
            if float(np.linalg.norm(d)) < EDGE_ON:
                raise VecillusError(source, "'explode.axis' points at the camera: its parts would move along "
                                    "the line of sight; choose another axis or view")
            plane = [(v @ R.T)[:, :2] for v in vertices]
            t = _place(plane, d, groups, anchor, gap / k)
            offsets = t[:, None] * a[None, :]
            if scale is not None and abs(k - scale) <= SETTLE * scale:
                break
            scale = k
        if not cam.perspective or _apart_on_page(cam, vertices, offsets, groups):
            return offsets
        gap *= 1.5
    return offsets


def _perspective_scale(cam: Any, points: Floats) -> float:
    """Page px per model unit on the view plane through the points' centre (perspective)."""
    centre = points.mean(axis=0)
    view = np.asarray(cam.view, dtype=np.float64)
    depth = -float((view[:3, :3] @ centre + view[:3, 3])[2])
    return float(cam.proj[0, 0]) * float(cam.width) / 2 / max(depth, TINY)


def _apart_on_page(cam: Any, vertices: Sequence[Floats], offsets: Floats, groups: list[list[int]]) -> bool:
    """Are the page hulls (the real projection) of every two parts of different groups apart?"""
    from vecillus.projection import page_xy
    hulls, group = [], []
    for n, g in enumerate(groups):
        for k in g:
            pts = vertices[k] + offsets[k]
            clip = np.concatenate([pts, np.ones((len(pts), 1))], axis=1) @ np.asarray(cam.mvp).T
            hulls.append(_hull(page_xy(clip[:, [0, 1, 3]], cam.width, cam.height)))
            group.append(n)
    return not any(shapely.intersects(hulls[i], hulls[j]) for i in range(len(hulls)) for j in range(i + 1, len(hulls))
                   if group[i] != group[j])


def trails(vertices: Sequence[Floats], offsets: Floats) -> tuple[Floats, Floats]:
    """The trail lines as 3D segments (start (S, 3), end (S, 3)), parts in order: for each
    moved part, from its leading point where it is drawn (where the line through the centre
    of its bounding box, along its offset, leaves the box on the side it came from) to the
    same point where it sits."""
    moved = np.nonzero(np.abs(offsets).max(axis=1) > 0)[0]
    starts, ends = [], []
    for k in moved.tolist():
        lo, hi = np.min(vertices[k], axis=0), np.max(vertices[k], axis=0)
        u = offsets[k] / np.linalg.norm(offsets[k])
        half = (hi - lo) / 2
        along = np.abs(u) > 0
        h = float(np.min(half[along] / np.abs(u[along])))
        lead = (lo + hi) / 2 - h * u
        starts.append(lead + offsets[k])
        ends.append(lead)
    return np.array(starts).reshape(-1, 3), np.array(ends).reshape(-1, 3)


def translations(offsets: Floats) -> list[Floats]:
    """Each offset as a 4x4 translation (to apply after the part's own matrix)."""
    out = []
    for o in offsets:
        T = np.eye(4)
        T[:3, 3] = o
        out.append(T)
    return out


def explode_schema() -> dict[str, Any]:
    """The JSON Schema of a scene's `explode:` value."""
    number = {"type": "number"}
    vector = {"type": "array", "items": number, "minItems": 3, "maxItems": 3}
    axis = {"oneOf": [{"enum": ["main", *AXES]}, vector],
            "description": "main (the principal axis of the parts' centres), x, y, z or a vector"}
    length = {"oneOf": [number, {"type": "string"}], "description": "a page length: px, or with a unit (5mm)"}
    auto = {"type": "object", "required": ["auto"], "additionalProperties": False, "properties": {
        "auto": {"type": "boolean"}, "axis": axis, "gap": {**length, "default": DEFAULT_GAP},
        "fixed": {"type": "string", "description": "the part that stays (default: the largest)"}}}
    offset = {"oneOf": [{**vector, "description": "an offset [x, y, z], model units"},
                        {"type": "object", "required": ["distance"], "additionalProperties": False,
                         "properties": {"axis": axis, "distance": {**number, "description": "model units"}}}]}
    return {"description": "exploded view: auto (along the main axis until the parts' outlines are apart), "
            "or an offset per part name; trail lines back to where each part sits",
            "oneOf": [{"const": "auto"}, auto,
                      {"type": "object", "not": {"required": ["auto"]}, "additionalProperties": offset}]}


__all__ = ["explode_schema", "Explode", "parse_explode", "main_axis", "given_offsets", "auto_offsets", "trails", "translations"]
