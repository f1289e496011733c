"""Writing files: SVG as text, PDF and PNG through cairosvg; always atomically.

Every output is written to a temporary file in the destination folder and renamed over the
destination only when complete, so a failed run never leaves a partial or clobbered file.
PDFs get a fixed creation date so that the same input gives the same bytes.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from vecillus.errors import VecillusError

FORMATS = (".svg", ".pdf", ".png")
FIXED_DATE = "2000-01-01T00:00:00Z"


def _pdf_bytes(svg_text):
    import cairocffi
    import cairosvg.surface

    class _FixedDatePDF(cairosvg.surface.PDFSurface):
        def _create_surface(self, width, height):
            surface, w, h = super()._create_surface(width, height)
            surface.set_metadata(cairocffi.PDF_METADATA_CREATE_DATE, FIXED_DATE)
            surface.set_metadata(cairocffi.PDF_METADATA_CREATOR, "vecillus")
            return surface, w, h

    return _FixedDatePDF.convert(bytestring=svg_text.encode("utf-8"), write_to=None)


MAX_PNG_PIXELS = 2 ** 28  # 268 Mpx: a 1 GiB RGBA buffer
MAX_PNG_SIDE = 32767  # cairo's largest image surface side


def check_scale(scale, source):
    """The PNG scale (device pixels per px) as a float: a finite positive number, else a
    VecillusError naming `source`. The one rule for the CLI, `Illustration.save`/`to_svg`
    and builds."""
    import numbers
    value = math.nan
    if isinstance(scale, numbers.Real) and not isinstance(scale, bool):
        value = float(scale)
    if not (math.isfinite(value) and value > 0):
        shown = repr(scale)
        raise VecillusError(source, "scale must be a finite positive number, got "
                            + (shown if len(shown) <= 40 else shown[:37] + "..."))
    return value


def check_png_size(path, width, height, scale):
    """A PNG must fit in memory and in cairo: refuse one larger than MAX_PNG_PIXELS, or with a
    side over MAX_PNG_SIDE, before drawing it."""
    scale = check_scale(scale, path)
    w, h = round(width * scale), round(height * scale)
    if w < 1 or h < 1 or w * h > MAX_PNG_PIXELS or max(w, h) > MAX_PNG_SIDE:
        raise VecillusError(path, f"a PNG of {w}x{h} pixels is impossible or too large "
                            f"(at most {MAX_PNG_SIDE} px a side and {MAX_PNG_PIXELS // 1_000_000} Mpx; "
                            "lower --size or --scale, or write .svg/.pdf)")


def encode(svg_text, suffix, scale=1.0):
    """The bytes of the figure in the format named by `suffix`."""
    if suffix == ".svg":
        return svg_text.encode("utf-8")
    if suffix == ".pdf":
        return _pdf_bytes(svg_text)
    if suffix == ".png":
        import cairosvg
        return cairosvg.svg2png(bytestring=svg_text.encode("utf-8"), scale=scale)
    raise AssertionError(suffix)


def check_output_path(path):
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise VecillusError(path, f"unknown output format '{path.suffix}' (use .svg, .pdf or .png)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise VecillusError(path, "output folder does not exist")
    if path.is_dir():
        raise VecillusError(path, "output path is a directory")
    return path, suffix


def write_atomic(path, data):
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    except OSError as e:
        raise VecillusError(path, f"cannot write: {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        if path.exists():
            os.chmod(tmp, path.stat().st_mode & 0o777)
        else:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise VecillusError(path, f"cannot write: {e.strerror or e}") from None


def save(svg_text, path, scale=1.0):
    path, suffix = check_output_path(path)
    write_atomic(path, encode(svg_text, suffix, scale))
    return path
