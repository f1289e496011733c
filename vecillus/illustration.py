"""The Illustration: what a render produced, ready to be written in any format.

It carries the render's Drawing (vecillus.drawing), composed once; every output (SVG, PDF,
PNG, the notebook's `_repr_svg_`) is written from that one Drawing, and the SVG text is
kept per device scale, so SVG and PDF (and PNG at scale 1) share one serialisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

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
    hidden_lines: dict = field(default_factory=dict)  # kind -> hidden pieces (lines.hidden not none)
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
                self.face_whole, self.face_ids, self.hidden_lines)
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

    def encoded(self, path, scale=1.0):
        """The bytes of this figure in `path`'s format (.svg, .pdf or .png); PNG at `scale`."""
        scale = export.check_scale(scale, path)
        suffix = export.output_format(path)
        if suffix == ".png":
            export.check_png_size(path, self.width, self.height, scale)
        return export.encode(self.to_svg(scale if suffix == ".png" else 1.0), suffix, scale)

    def save(self, path, scale=1.0, force=False):
        """Write SVG, PDF or PNG (by extension) atomically; returns the path.

        An existing file without write permission is refused (VecillusError) unless `force`.
        """
        path, _ = export.check_output_path(path, force)
        export.write_all([(path, self.encoded(path, scale))], force)
        return path
