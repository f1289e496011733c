"""The Illustration: what a render produced, ready to be written in any format.

It carries the render's Drawing (vecillus.drawing), composed once; every output (SVG, PDF,
PNG, the notebook's picture) is written from that one Drawing, and the SVG text is kept per
device scale, so SVG and PDF (and PNG at scale 1) share one serialisation.

In a notebook (IPython's display protocol) an Illustration shows as one picture: its SVG
while the SVG text is at most `Illustration.svg_repr_limit` bytes (2 MB), a PNG of the same
page above that (a 50k-face model's SVG is several MB, which a notebook would store and
every browser redraw). `_repr_mimebundle_` makes that choice; `_repr_svg_` and `_repr_png_`
make the same one (each gives None when the other format is the choice), because IPython
also calls every `_repr_*_` whose type the bundle left out: that way a front end gets
exactly one image, whichever of the methods it uses.
"""

from __future__ import annotations

import io
import os
from dataclasses import field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, ClassVar, Collection

import numpy as np

from vecillus import export
from vecillus.camera import Camera, Page
from vecillus.drawing import Drawing
from vecillus.errors import VecillusError
from vecillus.records import frozen
from vecillus.style import Style

if TYPE_CHECKING:
    from vecillus.paint import Paint
    from vecillus.visibility import Fragments


@frozen
class Illustration:
    """A rendered figure: the visible fragments and feature lines on the page, with the camera,
    page and style that made them; `to_svg`, `encoded` and `save` write it."""
    fragments: Fragments  # with face and color filled in
    lines: dict  # kind -> list of shapely LineStrings, page units
    camera: Camera
    page: Page
    style: Style
    face_ids: bool = False
    warnings: tuple = ()
    stats: dict = field(default_factory=dict)
    paint: Paint | None = None  # by face ordinal
    face_page: np.ndarray | None = None  # (F, 3, 2) page corners of each face (gradients)
    face_whole: np.ndarray | None = None  # (F,) face not cut by the near plane or guard band
    dpi: float | None = None  # the resolution PNGs record (pHYs); None: from the page unit
    hidden_lines: dict = field(default_factory=dict)  # kind -> hidden pieces (lines.hidden not none)
    face_part: np.ndarray | None = None  # (F,) each face's part, by face ordinal (page.layers parts)
    part_names: tuple = ()  # each part's name (Scene.part_names)
    line_parts: dict = field(default_factory=dict)  # kind -> the part of each line (page.layers parts)
    trail_lines: tuple | None = None  # exploded views: the visible pieces of the trail lines, px
    # the Drawing and the SVG text by device scale, made once per Illustration: not a field
    # that dataclasses.replace copies, so a replaced Illustration (other fields, other style)
    # composes its own Drawing instead of writing a stale one
    _written: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    # The largest SVG text (UTF-8 bytes) a notebook is given; a larger figure shows as a PNG.
    # Set it on the class: `vecillus.Illustration.svg_repr_limit = 10_000_000` (0: always PNG).
    svg_repr_limit: ClassVar[int] = 2_000_000

    def __repr__(self) -> str:
        """A one-line summary (a notebook shows it as the text form beside the picture: the
        fields' own repr would be megabytes of polygons for a large model)."""
        n_lines = sum(len(v) for v in self.lines.values())
        return (f"<Illustration {self.width:g}x{self.height:g} px: {len(self.fragments.geometry)} fragments, "
                f"{n_lines} lines, {len(self.warnings)} warnings>")

    @property
    def mvp(self):
        return self.camera.mvp

    @property
    def width(self):
        return self.page.width

    @property
    def height(self):
        return self.page.height

    def face_index_of_fragments(self):
        return self.fragments.face

    @classmethod
    def composed(cls, drawing: Drawing, **fields: Any) -> Illustration:
        """An Illustration of `fields` whose Drawing (composed from them by `vecillus.render`,
        as its timed stage) is `drawing`."""
        ill = cls(**fields)
        ill._written["drawing"] = drawing
        return ill

    @property
    def drawing(self) -> Drawing:
        """What goes on the page (vecillus.drawing.Drawing), composed once."""
        return self.the_drawing()

    def the_drawing(self) -> Drawing:
        """The Drawing: the one `render` composed, or (for an Illustration made by hand or by
        dataclasses.replace) one composed now from the fields, once."""
        if "drawing" not in self._written:
            from vecillus import compose
            self._written["drawing"] = compose.compose(
                self.fragments, self.lines, self.page, self.style, self.paint, self.face_page,
                self.face_whole, self.face_ids, self.hidden_lines, self.face_part, self.part_names,
                self.line_parts, self.trail_lines)
        return self._written["drawing"]

    def to_svg(self, device_scale: float = 1.0) -> str:
        """SVG text; device_scale = device pixels per px (PNG scale) sizes the seam strokes.
        Written once per device scale."""
        scale = export.check_scale(device_scale, "device_scale")
        key = ("svg", float(scale))
        if key not in self._written:
            from vecillus.svg import to_svg
            self._written[key] = to_svg(self.the_drawing(), scale)
        return self._written[key]

    def _notebook_format(self, include: Collection[str] | None = None,
                         exclude: Collection[str] | None = None) -> str | None:
        """The one MIME type a notebook gets: SVG up to `svg_repr_limit` bytes, else PNG; as
        `include`/`exclude` allow (IPython's arguments); SVG when no PNG can be drawn (a page
        too large for cairo); None when neither is allowed."""
        svg, png = "image/svg+xml", "image/png"
        allowed = [t for t in (svg, png) if (include is None or t in include) and not (exclude and t in exclude)]
        if png in allowed and svg in allowed:
            if len(self.to_svg().encode("utf-8")) <= self.svg_repr_limit:
                return svg
            try:
                export.check_png_size("png", self.width, self.height, 1.0)
            except VecillusError:
                return svg
            return png
        return allowed[0] if allowed else None

    def _repr_mimebundle_(self, include: Collection[str] | None = None,
                          exclude: Collection[str] | None = None) -> dict[str, Any]:
        """IPython's display: {"image/svg+xml": text} or, for an SVG over `svg_repr_limit`
        bytes, {"image/png": bytes} (one page pixel a px)."""
        kind = self._notebook_format(include, exclude)
        if kind == "image/svg+xml":
            return {kind: self.to_svg()}
        if kind == "image/png":
            return {kind: self.encoded(format="png", scale=1.0)}
        return {}

    def _repr_svg_(self) -> str | None:
        """The SVG text, unless the notebook's choice is PNG (`_repr_mimebundle_`)."""
        return self.to_svg() if self._notebook_format() == "image/svg+xml" else None

    def _repr_png_(self) -> bytes | None:
        """The PNG, when the notebook's choice is PNG (`_repr_mimebundle_`), else None."""
        return self.encoded(format="png", scale=1.0) if self._notebook_format() == "image/png" else None

    def png_resolution(self, scale: float | None = None, dpi: float | None = None) -> tuple[float, float | None]:
        """(PNG scale, recorded dpi or None) of this figure (`vecillus.export.png_resolution`):
        `dpi` None takes the render's (`dpi=`); `scale` None: 1, or dpi/96 on a page in a print unit."""
        if scale is not None:
            scale = export.check_scale(scale, "scale")
        return export.png_resolution(self.page.unit, scale, self.dpi if dpi is None else dpi)

    def encoded(self, path: str | os.PathLike[str] | None = None, scale: float | None = None,
                dpi: float | None = None, *, format: str | None = None) -> bytes:
        """The bytes of this figure in `path`'s format (.svg, .pdf or .png) or in `format`
        ("svg", "pdf" or "png"; with a path, it must agree with the extension); a PNG at
        `scale`, recording its dpi (`png_resolution`)."""
        source: object = path if path is not None else f"format={format!r}"
        if scale is not None:
            scale = export.check_scale(scale, source)
        suffix = _suffix(path, format)
        if suffix != ".png":
            return export.encode(self.to_svg(1.0), suffix, 1.0)
        scale, dpi = self.png_resolution(scale, dpi)
        export.check_png_size(source, self.width, self.height, scale)
        return export.encode(self.to_svg(scale), suffix, scale, dpi)

    def save(self, path: str | os.PathLike[str] | IO[bytes], scale: float | None = None, force: bool = False,
             dpi: float | None = None, *, format: str | None = None) -> str | os.PathLike[str] | IO[bytes]:
        """Write SVG, PDF or PNG; returns `path`. A PNG is at `scale` and records its dpi
        (`png_resolution`).

        A path: the format is its extension (`format`, if given, must agree), the file is
        written atomically, and an existing file without write permission is refused
        (VecillusError) unless `force`. A binary file object (open(..., "wb"), io.BytesIO):
        `format` is required ("svg", "pdf" or "png"); the bytes are written to it at its
        position, and it is left open.
        """
        if isinstance(path, (str, os.PathLike)):
            _suffix(path, format)
            checked, _ = export.check_output_path(path, force)
            export.write_all([(checked, self.encoded(checked, scale, dpi))], force)
            return checked
        write = getattr(path, "write", None)
        name = getattr(path, "name", None)
        source = name if isinstance(name, str) else "file object"
        if not callable(write):
            raise VecillusError(source, "save() takes a path or a binary file object, "
                                f"not {type(path).__name__}")
        if isinstance(path, io.TextIOBase):
            raise VecillusError(source, "the file object is open for text; the figure is bytes "
                                "(open it with 'wb', or use io.BytesIO)")
        if format is None:
            raise VecillusError(source, "a file object needs format='svg', 'pdf' or 'png' "
                                "(a path takes its format from its extension)")
        data = memoryview(self.encoded(scale=scale, dpi=dpi, format=format))
        while data:  # a raw file may take part of it at a time
            n = write(data)
            if not isinstance(n, int) or n >= len(data):
                break
            data = data[n:]
        return path


def _suffix(path: str | os.PathLike[str] | None, format: str | None) -> str:
    """The format suffix (.svg, .pdf, .png) of an output: `format` (svg, pdf or png, any case,
    a leading dot allowed), the extension of `path`, or both when they agree."""
    from vecillus.errors import quote
    suffix = None
    if format is not None:
        text = format.lower().lstrip(".") if isinstance(format, str) else None
        if text not in ("svg", "pdf", "png"):
            raise VecillusError(f"format={quote(format)}", "unknown format (use 'svg', 'pdf' or 'png')")
        suffix = f".{text}"
    if path is None:
        if suffix is None:
            raise VecillusError("encoded()", "give a path or format='svg', 'pdf' or 'png'")
        return suffix
    own = export.output_format(path)
    if suffix is not None and suffix != own:
        raise VecillusError(path, f"format={quote(format)} does not match the extension {Path(path).suffix!r}")
    return own
