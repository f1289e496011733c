"""Callouts: a scene's labels and item balloons, placed around the drawing and joined to
their anchors by leaders (the Drawing's "labels" layer, drawing.Callouts).

A label has an anchor, a 3D point (`at: [x, y, z]`, scene coordinates) or a part
(`part: pulley`), and either text (`text: "..."`) or an item number (`item: 3`, drawn as a
balloon). `labels: auto` numbers every part in scene order and adds a parts list.

Anchors. A part's anchor is the pole of inaccessibility (shapely's polylabel) of the largest
piece of the part's visible region less a band around the drawing's lines: the point
farthest inside what shows of it, on a face rather than on an edge. A 3D point
is visible where the visible surface over its page point (the fragment there, its face's
plane) is not in front of it by more than ANCHOR_DEPTH of the scene's depth range. A hidden
point's leader goes to the nearest visible point of the same part (the part given beside
`at`, else the part whose surface is nearest the point), pulled inside its visible region by
twice the dot's radius where the region is that wide. A label whose part shows nothing is
dropped with a warning.

Placement (deterministic, outside the drawing). The silhouette is the union of every visible
fragment; labels stay `labels.gap` clear of it, of each other and of the page's edge.
Candidate places lie on offset contours of the silhouette's outline (the silhouette with
its notches narrower than eight label heights filled; three rings, one label height
apart, sampled every half label height). Labels are taken in the angular order of their
anchors around the drawing's centre, and each takes the free place with the shortest
leader (plus a small penalty for turning away from its anchor's direction, and a large one
for a leader that re-enters the silhouette) whose leader crosses no other leader or label
and whose box meets no other leader; ordering by angle alone prevents most crossings. A
repair pass then swaps the places of two labels wherever that shortens the leaders and keeps
every rule. Where a label finds no place, `place` reports it and the scene is rendered again
with a wider margin (the drawing smaller, the page the same), at most MAX_REFITS times; what
still finds no place then is dropped with a warning.

Text sizes are estimated without a font engine: ADVANCE holds, per ASCII character, the
larger advance width of DejaVu Sans and Liberation Sans (the first two of the font stack;
Arial's metrics are Liberation Sans's), in hundredths of an em rounded up, and any other
character counts one em; a box has a quarter em of padding each side. The text is centred
in its box, so a narrower font keeps inside it.

The parts list (`labels: auto`) is a table of item numbers and part names to the right of
the drawing: the page grows by the table's width (the drawing and its camera keep their
place and size on the page).
"""

from __future__ import annotations

import math
from dataclasses import field
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, Point, Polygon, box

from vecillus.drawing import Callouts, Text
from vecillus.errors import VecillusError, check_keys, quote
from vecillus.geom import distinct
from vecillus.records import frozen
from vecillus.tolerances import ANCHOR_DEPTH, GRID, SWAP_GAIN, TINY

Arr = npt.NDArray[Any]

FONT_FAMILY = "DejaVu Sans, Liberation Sans, Arial, sans-serif"
# advance widths of " " .. "~" in 1/100 em (the larger of DejaVu Sans and Liberation Sans, rounded up)
ADVANCE = dict(zip((chr(c) for c in range(32, 127)), (
    32, 41, 46, 84, 64, 96, 78, 28, 40, 40, 50, 84, 32, 37, 32, 34, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64,
    34, 34, 84, 84, 84, 56, 102, 69, 69, 73, 78, 67, 62, 78, 76, 30, 50, 67, 56, 87, 75, 79, 67, 79, 73, 67,
    62, 74, 69, 99, 69, 67, 69, 40, 34, 40, 84, 56, 50, 62, 64, 55, 64, 62, 36, 64, 64, 28, 28, 58, 28, 98,
    64, 62, 64, 64, 42, 53, 40, 64, 60, 82, 60, 60, 53, 64, 34, 64, 84)))
PAD_EM = 0.25  # padding of a text box, each side
LINE_EM = 1.2  # a text box's height (without padding)
BASELINE_EM = 0.36  # baseline below a line's middle: half the cap height of DejaVu Sans (0.73 em)
CLOSING = 4  # notches of the silhouette narrower than twice this many label heights hold no label
RINGS = 3  # offset contours the candidate places lie on
MAX_REFITS = 3  # renders with a wider margin before labels without a place are dropped
TEXT_MAX = 200  # characters of a label's text
ITEM_MAX = 99999
_KEYS = ("at", "part", "text", "item")


@frozen
class Label:
    """One label of a scene: its key for messages ("labels[2]"), its anchor (`at`, a part
    name, or both: the point, and the part whose visible point replaces it if it is hidden)
    and its content (`text` or `item`)."""
    key: str
    at: tuple[float, float, float] | None
    part: str | None
    text: str | None
    item: int | None


# ------------------------------------------------------------------ scene key


def parse_labels(value: object, source: object, part_names: Sequence[str]) -> tuple[tuple[Label, ...], bool]:
    """A scene's `labels:` value: (the labels, whether it is `auto`). `auto` gives one balloon
    per part in scene order, items 1..n. Errors name the scene key ('labels[1].at')."""
    if value == "auto":
        return tuple(Label(key=f"labels (part {name})", at=None, part=name, text=None, item=k + 1)
                     for k, name in enumerate(part_names)), True
    if not isinstance(value, list):
        raise VecillusError(source, f"'labels' must be a list of labels or auto, got {quote(value)}")
    return tuple(_label(v, f"labels[{i}]", source, part_names) for i, v in enumerate(value)), False


def _label(v: object, key: str, source: object, part_names: Sequence[str]) -> Label:
    if not isinstance(v, dict):
        raise VecillusError(source, f"'{key}' must be a mapping with 'at' or 'part', and 'text' or 'item'")
    check_keys(source, v, _KEYS, key)
    at = None
    if "at" in v:
        a = v["at"]
        if not (isinstance(a, (list, tuple)) and len(a) == 3
                and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in a)):
            raise VecillusError(source, f"'{key}.at' must be a point [x, y, z] in scene coordinates, got {quote(a)}")
        at = (float(a[0]), float(a[1]), float(a[2]))
    part = None
    if "part" in v:
        p = v["part"]
        if not isinstance(p, (str, int)) or isinstance(p, bool) or str(p) not in part_names:
            raise VecillusError(source, f"'{key}.part': no part is called {quote(p)} (parts: "
                                + ", ".join(part_names) + ")")
        part = str(p)
    if at is None and part is None:
        raise VecillusError(source, f"'{key}' needs an anchor: 'at: [x, y, z]' or 'part: <name>'")
    if ("text" in v) == ("item" in v):
        raise VecillusError(source, f"'{key}' needs one of 'text' and 'item'")
    text = item = None
    if "text" in v:
        t = v["text"]
        if not isinstance(t, (str, int, float)) or isinstance(t, bool) or not str(t).strip() \
                or len(str(t)) > TEXT_MAX or not str(t).isprintable():
            raise VecillusError(source, f"'{key}.text' must be one line of printable text of 1 to {TEXT_MAX} "
                                f"characters, got {quote(t)}")
        text = str(t).strip()
    else:
        n = v["item"]
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= ITEM_MAX:
            raise VecillusError(source, f"'{key}.item' must be a whole number from 1 to {ITEM_MAX}, got {quote(n)}")
        item = n
    return Label(key=key, at=at, part=part, text=text, item=item)


# ------------------------------------------------------------------ sizes


def text_width(text: str, font_size: float) -> float:
    """The estimated advance width (px) of `text` at `font_size` px: ADVANCE per character,
    one em for any other."""
    return font_size * sum(ADVANCE.get(ch, 100) for ch in text) / 100


def label_size(label: Label, font_size: float, balloon_radius: float) -> tuple[float, float, bool]:
    """(width, height, is a balloon) of a label's box, px; a balloon's is its disc's square."""
    if label.item is not None:
        r = max(balloon_radius, text_width(str(label.item), font_size) / 2 + PAD_EM * font_size)
        return 2 * r, 2 * r, True
    return (text_width(label.text or "", font_size) + 2 * PAD_EM * font_size,
            (LINE_EM + 2 * PAD_EM) * font_size, False)


# ------------------------------------------------------------------ the render as the page shows it


@frozen
class View:
    """What callouts need of a render: the visible fragments (page polygons, px) with each
    one's face index and part, the scene's faces (scene coordinates, transforms applied) with
    each one's part, the camera's mvp, the page and the part names."""
    fragments: Arr  # (n,) shapely Polygons, px
    fragment_face: Arr  # (n,) face index
    vertices: Arr  # (V, 3)
    faces: Arr  # (F, 3), by face index
    face_part: Arr  # (F,) part of each face
    mvp: Arr  # (4, 4)
    width: float
    height: float
    part_names: tuple[str, ...]
    lines: Arr = field(default_factory=lambda: np.zeros(0, dtype=object))  # the drawing's visible lines (LineStrings, px)

    @property
    def fragment_part(self) -> Arr:
        out: Arr = self.face_part[self.fragment_face]
        return out

    def page_point(self, p: Sequence[float]) -> tuple[Arr, float]:
        """A scene point's page point (px) and NDC depth."""
        c = self.mvp @ np.append(np.asarray(p, dtype=np.float64), 1.0)
        n = c[:3] / c[3]
        return np.array([(n[0] + 1) / 2 * self.width, (1 - n[1]) / 2 * self.height]), float(n[2])

    def ndc(self, faces: Arr) -> Arr:
        """NDC corners (k, 3, 3) of the given faces."""
        v = self.vertices[self.faces[faces]]
        c = np.concatenate([v, np.ones(v.shape[:2] + (1,))], axis=2) @ self.mvp.T
        out: Arr = c[..., :3] / c[..., 3:]
        return out


def is_hidden(view: View, p: Sequence[float]) -> bool:
    """Whether scene point p is hidden: every visible fragment over its page point shows a
    face whose plane lies in front of p there by more than ANCHOR_DEPTH of the scene's depth
    range (NDC z). NDC z is affine in NDC x, y across a face (a projective map keeps planes
    planar), so the face's depth at the point is exact. Over no fragment, nothing hides it."""
    q, z = view.page_point(p)
    near = np.nonzero(shapely.intersects(view.fragments, Point(float(q[0]), float(q[1]))))[0]
    if len(near) == 0:
        return False
    ndc = view.ndc(view.fragment_face[near])
    xy = np.array([2 * q[0] / view.width - 1, 1 - 2 * q[1] / view.height])
    a, b, c = ndc[:, 0], ndc[:, 1], ndc[:, 2]
    n = np.cross(b - a, c - a)
    ok = np.abs(n[:, 2]) > TINY  # an edge-on face shows no area there
    if not ok.any():
        return False
    zs = a[ok, 2] - (n[ok, 0] * (xy[0] - a[ok, 0]) + n[ok, 1] * (xy[1] - a[ok, 1])) / n[ok, 2]
    allz = view.ndc(distinct(view.fragment_face))[..., 2]
    tol = ANCHOR_DEPTH * max(float(allz.max() - allz.min()), TINY)
    return not bool((zs >= z - tol).any())


def nearest_part(view: View, p: Sequence[float]) -> int:
    """The part whose surface is nearest scene point p (the lowest face index on a tie)."""
    from vecillus.scene import import_trimesh
    trimesh = import_trimesh()
    closest_point: Any = trimesh.triangles.closest_point  # untyped
    tri = view.vertices[view.faces]
    pts = np.broadcast_to(np.asarray(p, dtype=np.float64), (len(tri), 3))
    d = np.linalg.norm(closest_point(tri, pts) - pts, axis=1)
    return int(view.face_part[int(np.argmin(d))])


def part_region(view: View, part: int) -> Any:
    """The visible region of a part (the union of its fragments), or None where it shows nothing."""
    g = view.fragments[view.fragment_part == part]
    if len(g) == 0:
        return None
    u = shapely.union_all(g, grid_size=GRID)
    return None if u.is_empty or u.area <= 0 else u


def _largest(region: Any) -> Polygon:
    parts = [g for g in shapely.get_parts(region) if isinstance(g, Polygon)]
    return max(parts, key=lambda g: (g.area, -g.bounds[0], -g.bounds[1]))


def anchor_point(view: View, label: Label, dot_radius: float) -> tuple[Arr | None, str | None, bool]:
    """A label's anchor on the page: (point px or None if dropped, a warning or None, whether
    a hidden 3D anchor was moved to its part's nearest visible point)."""
    names = view.part_names
    if label.at is not None:
        if not is_hidden(view, label.at):
            return view.page_point(label.at)[0], None, False
        part = names.index(label.part) if label.part is not None else nearest_part(view, label.at)
        region = part_region(view, part)
        if region is None:
            return None, (f"{label.key}: the point {list(label.at)} is hidden and part {quote(names[part])} "
                          "shows nothing in this view: the label is dropped"), False
        q = view.page_point(label.at)[0]
        inner = region.buffer(-2 * dot_radius)
        target = inner if not inner.is_empty else region
        from shapely.ops import nearest_points
        near = nearest_points(target, Point(float(q[0]), float(q[1])))[0]
        return np.array([near.x, near.y]), None, True
    part = names.index(label.part or "")
    region = part_region(view, part)
    if region is None:
        return None, f"{label.key}: part {quote(label.part)} shows nothing in this view: the label is dropped", False
    from shapely.ops import polylabel
    c = polylabel(_largest(_between_lines(view, region, dot_radius)), tolerance=0.5)
    return np.array([c.x, c.y]), None, False


def _between_lines(view: View, region: Any, dot_radius: float) -> Any:
    """The region less a band around the drawing's lines (three dot radii wide each side),
    so that a part's dot sits inside a face rather than on an edge; the region itself where
    nothing is left."""
    if len(view.lines) == 0:
        return region
    near = view.lines[shapely.intersects(view.lines, shapely.box(*region.bounds))]
    if len(near) == 0:
        return region
    rest = region.difference(shapely.union_all(shapely.buffer(near, 3 * dot_radius, quad_segs=2)), grid_size=GRID)
    return rest if not rest.is_empty and rest.area > 0 else region


# ------------------------------------------------------------------ placement


@frozen
class Placed:
    """A placed label: its box (Polygon), its leader, and where its content goes."""
    box: Any
    leader: LineString
    centre: tuple[float, float]
    radius: float  # a balloon's radius, or 0 for a text box
    cost: float


@frozen
class _Item:
    """One callout to place: its label, the page point it marks (px), its box's size, and
    whether it is a balloon."""
    label: Label
    anchor: Arr  # (2,) px
    w: float
    h: float
    balloon: bool


class _Layout:
    """The fixed geometry of one placement: the silhouette, its grown clearance zone, the
    page's usable rectangle, the drawing's centre and the candidate places."""

    def __init__(self, silhouette: Any, width: float, height: float, gap: float, row: float) -> None:
        self.sil = silhouette
        # the outline: the silhouette closed (grown and shrunk back by CLOSING rows), so that
        # labels keep out of the narrow notches between parts
        outline = silhouette.buffer(CLOSING * row, quad_segs=8).buffer(-CLOSING * row, quad_segs=8)
        silhouette = outline.union(self.sil)
        self.grown = silhouette.buffer(gap, quad_segs=8)
        shapely.prepare(self.sil)
        shapely.prepare(self.grown)
        self.gap = gap
        e = gap / 2
        self.page = (e, e, width - e, height - e)
        x0, y0, x1, y1 = silhouette.bounds
        self.centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        self.diag = math.hypot(width, height)
        pts = []
        for k in range(RINGS):
            rings = shapely.get_exterior_ring(shapely.get_parts(silhouette.buffer(1.5 * gap + k * row, quad_segs=8)))
            for ring in rings:
                n = max(8, int(ring.length // (row / 2)))
                pts.append(shapely.get_coordinates(shapely.line_interpolate_point(ring, np.arange(n) * ring.length / n)))
        q = np.concatenate(pts) if pts else np.zeros((0, 2))
        inside = (q[:, 0] > self.page[0]) & (q[:, 0] < self.page[2]) & (q[:, 1] > self.page[1]) & (q[:, 1] < self.page[3])
        self.q = q[inside]

    def geometry(self, it: _Item, q: Arr) -> tuple[Arr, Arr, Arr, Arr]:
        """For places q (m, 2): box bounds (m, 4), box polygons, leaders and costs (without
        the clearance rules), the label's box on the side of q away from the centre."""
        d = q - self.centre
        u = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), TINY)
        a = it.anchor
        if it.balloon:
            r = it.w / 2
            c = q + u * r
            # the disc's box: a 32-gon around the circle (its edges' middles on it)
            boxes = shapely.buffer(shapely.points(c), r / math.cos(math.pi / 32), quad_segs=8)
            to_a = a - c
            attach = c + to_a / np.maximum(np.linalg.norm(to_a, axis=1, keepdims=True), TINY) * r
            bounds = np.concatenate([c - r, c + r], axis=1)
        else:
            t = 1 / np.maximum(np.abs(u[:, 0]) / (it.w / 2), np.abs(u[:, 1]) / (it.h / 2))
            c = q + u * t[:, None]
            half = np.array([it.w / 2, it.h / 2])
            bounds = np.concatenate([c - half, c + half], axis=1)
            boxes = shapely.box(bounds[:, 0], bounds[:, 1], bounds[:, 2], bounds[:, 3])
            mids = np.stack([c - [half[0], 0], c + [half[0], 0], c - [0, half[1]], c + [0, half[1]]], axis=1)
            pick = np.argmin(np.linalg.norm(mids - a, axis=2), axis=1)
            attach = mids[np.arange(len(c)), pick]
        leaders = shapely.linestrings(np.stack([np.broadcast_to(a, attach.shape), attach], axis=1))
        length = np.linalg.norm(attach - a, axis=1)
        turn = np.abs(np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - _angle(a, self.centre)))))
        cost = length + 0.25 * self.diag * turn / math.pi
        return np.c_[bounds, c], boxes, leaders, cost

    def free(self, bounds: Arr, boxes: Arr, leaders: Arr, others: Sequence[Placed]) -> Arr:
        """Which candidates keep every rule: the box on the page and clear of the grown
        silhouette and (by the gap) of the other boxes; the leader crossing no other leader
        or box; the box meeting no other leader."""
        ok = (bounds[:, 0] >= self.page[0]) & (bounds[:, 1] >= self.page[1]) \
            & (bounds[:, 2] <= self.page[2]) & (bounds[:, 3] <= self.page[3])
        ok &= ~shapely.intersects(boxes, self.grown)
        if others:
            own = shapely.union_all([o.box for o in others])
            taken = own.buffer(self.gap, quad_segs=4)
            lines = shapely.union_all([o.leader for o in others])
            for g in (taken, lines, own):
                shapely.prepare(g)
            ok &= ~shapely.intersects(boxes, taken)
            ok &= ~shapely.intersects(leaders, lines)
            ok &= ~shapely.intersects(leaders, own)
            ok &= ~shapely.intersects(boxes, lines)
        return np.asarray(ok, dtype=bool)

    def reentry(self, leaders: Arr) -> Arr:
        """Leaders that leave the silhouette and come back into it (more than one piece
        outside it)."""
        out: Arr = shapely.get_num_geometries(shapely.difference(leaders, self.sil, grid_size=GRID)) > 1
        return out

    def best(self, it: _Item, others: Sequence[Placed], q: Arr | None = None) -> Placed | None:
        """The cheapest free place for `it` among places q (default: all), or None."""
        q = self.q if q is None else q
        if len(q) == 0:
            return None
        bounds, boxes, leaders, cost = self.geometry(it, q)
        ok = self.free(bounds[:, :4], boxes, leaders, others)
        if not ok.any():
            return None
        idx = np.nonzero(ok)[0]
        cost = cost[idx] + self.reentry(leaders[idx]) * 10 * self.diag
        k = idx[int(np.argmin(cost))]
        return Placed(box=boxes[k], leader=leaders[k], centre=(float(bounds[k, 4]), float(bounds[k, 5])),
                      radius=it.w / 2 if it.balloon else 0.0, cost=float(cost.min()))


def _angle(p: Arr, c: Arr) -> float:
    return math.atan2(float(p[1] - c[1]), float(p[0] - c[0]))


def place(items: Sequence[_Item], layout: _Layout) -> list[Placed | None]:
    """Each item's place (None: no free place), items taken in the angular order of their
    anchors, then the repair pass (swaps that shorten the leaders and keep every rule)."""
    order = sorted(range(len(items)), key=lambda i: (_angle(items[i].anchor, layout.centre), i))
    out: list[Placed | None] = [None] * len(items)
    for i in order:
        out[i] = layout.best(items[i], [p for p in out if p is not None])
    for _ in range(2):
        changed = False
        for i in range(len(items)):
            for j in range(i + 1, len(items)):
                pi, pj = out[i], out[j]
                if pi is None or pj is None:
                    continue
                rest = [p for k, p in enumerate(out) if p is not None and k not in (i, j)]
                qi, qj = _place_point(pi, items[i], layout), _place_point(pj, items[j], layout)
                ni = layout.best(items[i], rest, qj[None])
                if ni is None:
                    continue
                nj = layout.best(items[j], rest + [ni], qi[None])
                if nj is not None and ni.cost + nj.cost < pi.cost + pj.cost - SWAP_GAIN * layout.diag:
                    out[i], out[j], changed = ni, nj, True
        if not changed:
            break
    return out


def _place_point(p: Placed, it: _Item, layout: _Layout) -> Arr:
    """The candidate place (ring point) a placed label was put at: its box's point toward the
    centre (the inverse of _Layout.geometry)."""
    c = np.array(p.centre)
    d = c - layout.centre
    u = d / max(float(np.linalg.norm(d)), TINY)
    if it.balloon:
        out: Arr = c - u * p.radius
        return out
    t = 1 / max(abs(u[0]) / (it.w / 2), abs(u[1]) / (it.h / 2))
    edge: Arr = c - u * t
    return edge


# ------------------------------------------------------------------ the layer


@frozen
class Result:
    """Callouts for one render: the layer, the warnings, how many labels found no place, the
    keys of hidden anchors moved to a visible point of their part, and the page's new size."""
    callouts: Callouts
    warnings: tuple[str, ...]
    unplaced: int
    moved: tuple[str, ...]
    size: tuple[float, float]


def callouts(view: View, labels: Sequence[Label], auto: bool, st: Any, silhouette: Any,
             drop_unplaced: bool = False, top: float = 0.0) -> Result:
    """The labels layer of a render (st: the style's LabelStyle; silhouette: the union of
    the visible fragments). Labels without a place count in `unplaced`; with `drop_unplaced`
    they are dropped with a warning instead. `auto`: a parts list right of the drawing, its
    top at `top` px."""
    fs = float(st.font_size)
    row = (LINE_EM + 2 * PAD_EM) * fs
    warnings: list[str] = []
    items, moved = [], []
    for lb in labels:
        a, warn, mv = anchor_point(view, lb, float(st.dot_radius))
        if warn:
            warnings.append(warn)
        if a is None:
            continue
        if mv:
            moved.append(lb.key)
        w, h, balloon = label_size(lb, fs, float(st.balloon_radius))
        items.append(_Item(lb, a, w, h, balloon))
    placed: list[Placed | None] = []
    if items and silhouette is not None and not silhouette.is_empty:
        placed = place(items, _Layout(silhouette, view.width, view.height, float(st.gap), row))
    else:
        placed = [None] * len(items)
    unplaced = [it for it, p in zip(items, placed) if p is None]
    if drop_unplaced:
        warnings += [f"{it.label.key}: no room for the label outside the drawing: it is dropped" for it in unplaced]
    leaders, dots, balloons, texts, boxes = [], [], [], [], []
    for it, p in zip(items, placed):
        if p is None:
            continue
        leaders.append(p.leader)
        dots.append((float(it.anchor[0]), float(it.anchor[1])))
        boxes.append(p.box)
        cx, cy = p.centre
        if it.balloon:
            balloons.append((cx, cy, p.radius))
        texts.append(Text(cx, cy + BASELINE_EM * fs, str(it.label.item) if it.balloon else it.label.text or ""))
    size = (view.width, view.height)
    rules: list[Any] = []
    table = None
    if auto:
        rules, table_texts, table, size = parts_list(view.part_names, fs, float(st.gap), view.width, view.height, top)
        texts += table_texts
    from vecillus.drawing import rgb24
    layer = Callouts(color=int(rgb24(st.color)), font_family=FONT_FAMILY, font_size=fs,
                     leader_width=float(st.leader_width), dot_radius=float(st.dot_radius),
                     leaders=tuple(leaders), dots=tuple(dots), balloons=tuple(balloons), texts=tuple(texts),
                     boxes=tuple(boxes), rules=tuple(rules), table=table)
    return Result(layer, tuple(warnings), 0 if drop_unplaced else len(unplaced), tuple(moved), size)


def parts_list(names: Sequence[str], fs: float, gap: float, width: float, height: float,
               top: float) -> tuple[list[Any], list[Text], Polygon, tuple[float, float]]:
    """The parts list: a table (header "Item", "Part"; a row per part, numbered 1..n) `gap`
    right of the page's old right edge, its top at `top`: its rules, texts, outline and the
    page's new size."""
    pad = PAD_EM * fs
    rh = (LINE_EM + 2 * PAD_EM) * fs
    rows = [("Item", "Part")] + [(str(k + 1), n) for k, n in enumerate(names)]
    w1 = max(text_width(a, fs) for a, _ in rows) + 4 * pad
    w2 = max(text_width(b, fs) for _, b in rows) + 4 * pad
    x0, y0 = width + gap, max(top, gap)
    x1, xm, y1 = x0 + w1 + w2, x0 + w1, y0 + rh * len(rows)
    rules = [LineString([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]), LineString([(xm, y0), (xm, y1)])]
    rules += [LineString([(x0, y0 + rh * k), (x1, y0 + rh * k)]) for k in range(1, len(rows))]
    texts = []
    for k, (a, b) in enumerate(rows):
        base = y0 + rh * (k + 0.5) + BASELINE_EM * fs
        texts.append(Text(x0 + w1 / 2, base, a, "middle"))
        texts.append(Text(xm + 2 * pad, base, b, "start"))
    return rules, texts, box(x0, y0, x1, y1), (x1 + gap, max(height, y1 + gap))


# ------------------------------------------------------------------ a scene's render, labelled


def view_of(ill: Any, meshes: Any, matrices: Sequence[Arr]) -> View:
    """The View of a scene's render: the parts' meshes ((vertices, faces) per part, as read)
    with their matrices applied, faces concatenated in part order (the face index)."""
    verts, faces, owner, offset = [], [], [], 0
    for k, ((v, f), m) in enumerate(zip(meshes.meshes, matrices)):
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        verts.append(v @ np.asarray(m)[:3, :3].T + np.asarray(m)[:3, 3])
        faces.append(f + offset)
        owner.append(np.full(len(f), k, dtype=np.int64))
        offset += len(v)
    frags = ill.fragments
    # (a section's caps are faces after the file's: they are not anchors)
    mine = np.asarray(frags.face, dtype=np.int64) < sum(len(f) for f in faces)
    return View(fragments=np.asarray(frags.geometry, dtype=object)[mine],
                fragment_face=np.asarray(frags.face, dtype=np.int64)[mine],
                vertices=np.concatenate(verts), faces=np.concatenate(faces), face_part=np.concatenate(owner),
                mvp=np.asarray(ill.mvp, dtype=np.float64), width=float(ill.width), height=float(ill.height),
                part_names=tuple(meshes.names), lines=np.array(
                    [g for kind in sorted(ill.lines) for g in ill.lines[kind]] or [], dtype=object))


def silhouette_of(ill: Any) -> Any:
    """The union of everything the drawing fills (its merged fill regions), or None."""
    g = [x for x in ill.drawing.fills.geometry if x is not None and not x.is_empty]
    return shapely.union_all(g, grid_size=GRID) if g else None


def labelled(ill: Any, scene: Any, meshes: Any, spec: Any, rerender: Any,
             matrices: Sequence[Arr] | None = None) -> Any:
    """`ill` (a scene's render) with its labels layer. Where some label finds no place and
    the camera is fitted to the page, the scene is rendered again (`rerender(spec)`) with a
    margin wider by the largest label and twice the gap, at most MAX_REFITS times; labels
    still without a place are then dropped with a warning. Warnings are kept in
    `ill.warnings` and issued as VecillusWarning."""
    import dataclasses
    import warnings as _warnings

    from vecillus.camera import Page
    from vecillus.errors import VecillusWarning
    from vecillus.illustration import Illustration
    from vecillus.style import Length, margin_px

    if matrices is None:  # each part's matrix (an exploded view's: with its offset)
        matrices = [p.matrix for p in scene.parts]
    fitted = spec.camera_in is None and spec.drawing_scale is None
    for attempt in range(MAX_REFITS + 1):
        st = ill.style.labels
        view = view_of(ill, meshes, matrices)
        sil = silhouette_of(ill)
        last = attempt == MAX_REFITS or not fitted or sil is None  # a wider margin helps only a fitted drawing
        res = callouts(view, scene.labels, scene.labels_auto, st, sil, drop_unplaced=last,
                       top=sil.bounds[1] if sil is not None else 0.0)
        if res.unplaced == 0:
            break
        mx, my = margin_px(ill.style.page.margin, ill.width, ill.height)
        fs = float(st.font_size)
        extra = max(max(label_size(lb, fs, float(st.balloon_radius))[:2]) for lb in scene.labels) + 2 * float(st.gap)
        px = max(mx, my) + extra
        page_style = dataclasses.replace(ill.style.page, margin=Length(px, f"{px:.6g}px"))
        ill = rerender(dataclasses.replace(spec, style=dataclasses.replace(ill.style, page=page_style), overrides=None))
    unit = ill.page.unit
    page = Page(res.size[0], res.size[1], unit)
    dr = ill.drawing
    drawing = dataclasses.replace(dr, callouts=res.callouts, layers=dr.layers + ("labels",),
                                  canvas=dataclasses.replace(dr.canvas, size=page))
    fields = {f.name: getattr(ill, f.name) for f in dataclasses.fields(ill) if f.init}
    fields.update(page=page, warnings=tuple(ill.warnings) + res.warnings,
                  stats={**ill.stats, "labels_moved": list(res.moved)})
    for text in res.warnings:
        _warnings.warn(text, VecillusWarning, stacklevel=3)
    return Illustration.composed(drawing, **fields)


def labels_schema() -> dict[str, Any]:
    """The JSON Schema of a scene's `labels:` key."""
    point = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
             "description": "a point [x, y, z] in scene coordinates"}
    label = {"type": "object", "additionalProperties": False, "anyOf": [{"required": ["at"]}, {"required": ["part"]}],
             "oneOf": [{"required": ["text"]}, {"required": ["item"]}], "properties": {
                 "at": point,
                 "part": {"type": ["string", "integer"], "description": "a part's name: a visible point of it, "
                          "or (with at) the part whose nearest visible point stands in for a hidden point"},
                 "text": {"type": ["string", "number"], "minLength": 1, "maxLength": TEXT_MAX},
                 "item": {"type": "integer", "minimum": 1, "maximum": ITEM_MAX, "description": "drawn as a balloon"}}}
    return {"description": "callouts placed around the drawing, each with a leader to its anchor; auto: "
            "a balloon per part (1..n in scene order) and a parts list right of the drawing",
            "oneOf": [{"const": "auto"}, {"type": "array", "items": label}]}
