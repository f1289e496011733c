"""The Drawing: what goes on the page, decided once per render and written in any format.

`compose.compose` makes every colour, gradient, subdivision and visibility-of-gradient
decision and records the outcome here; a writer (`svg.to_svg`) only formats it. So the
work is done once however many outputs a figure has, it shows in the render's stage
timings, and a new output format reads this model instead of re-deriving the shading.

Units: page coordinates are CSS px with the origin at the top left and y down (SVG user
units). Colours are 0xRRGGBB integers, 8 bits per channel, as written. Arrays of
geometries are numpy object arrays of shapely objects.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from vecillus.camera import Page
from vecillus.records import frozen

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
Objects = npt.NDArray[np.object_]

WHITE = 0xFFFFFF


def rgb24(rgb: npt.ArrayLike) -> Ints:
    """RGB in [0, 1] (..., 3) -> 0xRRGGBB (...): each channel rounded to 8 bits (half to
    even), clipped to [0, 255]."""
    q = np.clip(np.round(np.asarray(rgb, dtype=np.float64) * 255), 0, 255).astype(np.int64)
    out: Ints = q[..., 0] << 16 | q[..., 1] << 8 | q[..., 2]
    return out


@frozen
class Canvas:
    """The page: its size and the page-style settings a writer needs."""
    size: Page  # width and height in px, and the unit they were given in
    background: int | None  # 0xRRGGBB painted under everything, or None (transparent)
    # width in device px of the stroke in each fill's own paint that closes the
    # anti-aliasing seams between fills (0: none); a writer divides it by its device scale
    seam_width: float
    precision: int  # decimals of px to which coordinates are rounded


@frozen
class Gradients:
    """Linear gradients in page coordinates, numbered in painting order: the gradients of
    fill n (its own, or its highlight pieces' in piece order) come before those of fill n + 1.

    Gradient g runs from `start[g]` (offset 0) to `end[g]` (offset 1), constant beyond both
    ends along that direction; its stops are `first_stop[g]:first_stop[g + 1]` of the stop
    arrays, in increasing offset, the colour linear in between."""
    start: Floats  # (G, 2) px
    end: Floats  # (G, 2) px
    stop_offset: Floats  # (S,) in [0, 1]
    stop_color: Ints  # (S,) 0xRRGGBB
    first_stop: Ints  # (G + 1,) increasing, first_stop[0] == 0, first_stop[G] == S

    def __len__(self) -> int:
        return len(self.start)


@frozen
class Fills:
    """The fill regions, painted far to near. Regions never overlap. Region n is painted
    with gradient `gradient[n]`, or flat `color[n]` where that is -1; a region that has
    highlight pieces is drawn as its pieces instead (Drawing.pieces)."""
    geometry: Objects  # (N,) (Multi)Polygons, px; a collection's non-polygon parts are not drawn
    color: Ints  # (N,) 0xRRGGBB (in the face-id variant: face index + 1)
    gradient: Ints  # (N,) index into Drawing.gradients, -1: flat


@frozen
class Pieces:
    """Soft highlights: a smooth face whose blended highlight shows is drawn as pieces of
    its fill region, each with its own gradient (tone and highlight vary along different
    directions, so the region is cut until one linear gradient per piece is close enough)."""
    fill: Ints  # (P,) the fill region each piece belongs to, non-decreasing
    geometry: Objects  # (P,) (Multi)Polygons, px; the pieces of one fill tile its region
    gradient: Ints  # (P,) index into Drawing.gradients

    def __len__(self) -> int:
        return len(self.fill)

    def place(self) -> Ints:
        """Each piece's place among its fill's pieces (0 for the first)."""
        return place_in_fill(self.fill)


def place_in_fill(fill: Ints) -> Ints:
    """For pieces ordered by fill (`fill` non-decreasing): each one's place among its fill's."""
    out: Ints = np.arange(len(fill)) - np.searchsorted(fill, fill)
    return out


@frozen
class LineLayer:
    """The visible lines of one kind, stroked with round caps and joins; or (`hidden`) the
    hidden pieces of one kind, solid with round caps, or dashed (`dash`) with butt caps, so
    that dashes and gaps have the lengths the pattern gives."""
    kind: str  # silhouette, boundary, crease, material, intersection; trail (exploded views)
    width: float  # stroke width, px, as the style gives it
    geometry: tuple[Any, ...]  # shapely LineStrings, px
    hidden: bool = False
    dash: tuple[float, ...] = ()  # dash, gap, ... lengths in px (empty: solid)
    part: tuple[int, ...] = ()  # page.layers parts: the part of each line (empty: not known)


@frozen
class Text:
    """One line of text: `x`, `y` (px) the point its baseline is anchored at, `anchor` which
    point of the line that is (SVG's text-anchor: start, middle or end)."""
    x: float
    y: float
    text: str
    anchor: str = "middle"


@frozen
class Callouts:
    """The labels layer (vecillus.callouts): leaders, anchor dots, balloons, text and the
    parts list's rules, all in one colour, painted over everything else.

    `boxes` are the estimated extents of the placed labels (a text box or a balloon's disc,
    px), which placement kept clear of each other and of the drawing; a writer draws none of
    them, they are the geometry placement was checked on."""
    color: int  # 0xRRGGBB of every leader, dot, balloon outline and text
    font_family: str  # a CSS font stack
    font_size: float  # px
    leader_width: float  # px, also the balloons' and the parts list's stroke
    dot_radius: float  # px
    leaders: tuple[Any, ...]  # LineStrings, px, each from its anchor to its label
    dots: tuple[tuple[float, float], ...]  # the anchors, px
    balloons: tuple[tuple[float, float, float], ...]  # centre x, y and radius, px (white discs)
    texts: tuple[Text, ...]
    boxes: tuple[Any, ...]  # shapely Polygons, px, one per placed label
    rules: tuple[Any, ...] = ()  # LineStrings of the parts list's table, px
    table: Any = None  # the parts list's outline (a Polygon, px), or None


@frozen
class Drawing:
    """Everything on the page, in painting order (`layers`).

    Layer names: "background" (a rectangle of canvas.background over the whole page),
    "fills", "highlights" (the crisp highlight shapes), "lines-hidden-<kind>" for each
    entry of `hidden_lines` (painted under every visible line), "lines-trail" for the trail
    lines of an exploded view (`trails`), and "lines-<kind>" for each entry of `lines`, in
    that order, then "labels" (`callouts`) when a scene has labels. In a scene of several
    parts, the fills are in runs of one part each (fill_part), and so are the visible and
    the hidden lines (line_sequence, hidden_sequence; each line's part in LineLayer.part);
    with `part_names`, a writer groups
    each run as a layer. The face-id variant (`face_ids`) holds fills only,
    flat in face index + 1, with no seams, to be rasterised without anti-aliasing."""
    canvas: Canvas
    face_ids: bool
    fills: Fills
    gradients: Gradients
    pieces: Pieces
    highlight_shapes: Any  # one (Multi)Polygon in px painted `highlight_color`, or None
    highlight_color: int
    lines: tuple[LineLayer, ...]  # in drawing order (lines.KINDS at composition)
    line_color: int  # 0xRRGGBB of every visible line
    layers: tuple[str, ...]
    hidden_lines: tuple[LineLayer, ...] = ()  # the hidden pieces, in drawing order (lines.KINDS)
    hidden_color: int = 0  # 0xRRGGBB of every hidden line
    # page.layers parts: each part's name (Inkscape layer labels), and per fill region the
    # part it belongs to (regions never span parts); () and None: no part layers
    part_names: tuple[str, ...] = ()
    fill_part: Ints | None = None
    # several parts: the visible lines' painting order, part by part, as (L, 2) rows (index
    # into `lines`, line index in it); None: kind by kind, each in its order
    line_sequence: Ints | None = None
    hidden_sequence: Ints | None = None  # likewise for `hidden_lines`
    callouts: Callouts | None = None  # the "labels" layer (vecillus.callouts), or None
    # exploded views: the trail lines (one LineLayer of kind "trail", layer "lines-trail",
    # dashed, in line_color, painted after the hidden lines and under the visible ones); ()
    # when the render has none
    trails: tuple[LineLayer, ...] = ()


def no_gradients() -> Gradients:
    """An empty gradient table."""
    return Gradients(start=np.zeros((0, 2)), end=np.zeros((0, 2)), stop_offset=np.zeros(0),
                     stop_color=np.zeros(0, dtype=np.int64), first_stop=np.zeros(1, dtype=np.int64))


def no_pieces() -> Pieces:
    """No highlight pieces."""
    return Pieces(fill=np.zeros(0, dtype=np.int64), geometry=np.zeros(0, dtype=object),
                  gradient=np.zeros(0, dtype=np.int64))
