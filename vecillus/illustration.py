"""The Illustration: what a render produced, ready to be written in any format.

It carries the render's Drawing (vecillus.drawing), composed once; every output (SVG, PDF,
PNG, the notebook's `_repr_svg_`) is written from that one Drawing, and the SVG text is
kept per device scale, so SVG and PDF (and PNG at scale 1) share one serialisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vecillus import export
from vecillus.camera import Camera, Page
from vecillus.drawing import Drawing
from vecillus.style import Style

if TYPE_CHECKING:
    from vecillus.paint import Paint
    from vecillus.visibility import Fragments


@dataclass(frozen=True)
class Illustration:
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
    # what goes on the page, composed once by `vecillus.render`; None: composed from the
    # fields above when first needed (an Illustration made by hand or by dataclasses.replace)
    drawing: Drawing | None = None
    dpi: float | None = None  # the resolution PNGs record (pHYs); None: from the page unit
    _written: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # drawing, SVG by scale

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

    def the_drawing(self) -> Drawing:
        """The Drawing: the one `render` composed, or (if none) one composed now, once."""
        if self.drawing is not None:
            return self.drawing
        if "drawing" not in self._written:
            from vecillus import compose
            self._written["drawing"] = compose.compose(
                self.fragments, self.lines, self.page, self.style, self.paint, self.face_page,
                self.face_whole, self.face_ids)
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

    def _repr_svg_(self):
        return self.to_svg()

    def png_resolution(self, scale: float | None = None, dpi: float | None = None) -> tuple[float, float | None]:
        """(PNG scale, recorded dpi or None) of this figure (`vecillus.export.png_resolution`):
        `dpi` None takes the render's (`dpi=`); `scale` None: 1, or dpi/96 on a page in a print unit."""
        if scale is not None:
            scale = export.check_scale(scale, "scale")
        return export.png_resolution(self.page.unit, scale, self.dpi if dpi is None else dpi)

    def encoded(self, path: Any, scale: float | None = None, dpi: float | None = None) -> bytes:
        """The bytes of this figure in `path`'s format (.svg, .pdf or .png); PNG at `scale`,
        recording its dpi (`png_resolution`)."""
        if scale is not None:
            scale = export.check_scale(scale, path)
        suffix = export.output_format(path)
        if suffix != ".png":
            return export.encode(self.to_svg(1.0), suffix, 1.0)
        scale, dpi = self.png_resolution(scale, dpi)
        export.check_png_size(path, self.width, self.height, scale)
        return export.encode(self.to_svg(scale), suffix, scale, dpi)

    def save(self, path: Any, scale: float | None = None, force: bool = False, dpi: float | None = None) -> Path:
        """Write SVG, PDF or PNG (by extension) atomically; returns the path. A PNG is at
        `scale` and records its dpi (`png_resolution`).

        An existing file without write permission is refused (VecillusError) unless `force`.
        """
        path, _ = export.check_output_path(path, force)
        export.write_all([(path, self.encoded(path, scale, dpi))], force)
        return path
