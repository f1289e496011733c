"""Writing files: SVG as text, PDF and PNG through cairosvg; always atomically, all or nothing.

Every file a run produces (all of a figure's outputs, and the camera file) goes through one
writer, `write_all`: it checks every destination, writes each to a temporary file beside it,
and only when all are complete renames them over their destinations. A failed, refused or
interrupted run (an error, Ctrl-C, SIGTERM) therefore leaves every existing file untouched and
no temporary file behind. An existing output without write permission is refused, as `cp`
does, unless the caller forces it. PDFs get a fixed creation date so that the same input gives
the same bytes.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

from vecillus.errors import VecillusError

FORMATS = (".svg", ".pdf", ".png")
FIXED_DATE = "2000-01-01T00:00:00Z"
FORCE_HINT = "force=True"  # how the caller overrides a read-only output; the CLI names its option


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


PHYSICAL_UNITS = ("pt", "mm", "cm", "in")  # page units that say how large the figure prints


def png_resolution(unit: str, scale: float | None, dpi: float | None) -> tuple[float, float | None]:
    """(PNG pixels per px, the dpi the PNG records or None) for a page in `unit`.

    The SVG's px is 1/96 in, so a PNG at scale s prints at the page's size at 96 s dpi. A
    page in a print unit (pt, mm, cm, in) records that by default; given a dpi and no scale,
    its raster is made at that dpi (scale dpi / 96). A px page is pixels: its PNG is at the
    scale given (default 1) and records a dpi only when one is given. None: not given."""
    physical = unit in PHYSICAL_UNITS
    if scale is None:
        scale = dpi / 96.0 if dpi is not None and physical else 1.0
    if dpi is None and physical:
        dpi = 96.0 * scale
    return float(scale), (None if dpi is None else float(dpi))


def with_dpi(png: bytes, dpi: float) -> bytes:
    """`png` with a pHYs chunk recording `dpi` (pixels per metre, rounded, both axes) right
    after its IHDR, as the PNG specification places it (before IDAT); cairo writes none."""
    import struct
    import zlib
    ppm = round(dpi / 0.0254)
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    end = 8 + 8 + 13 + 4  # signature, IHDR length and type, its 13 bytes, its CRC
    if png[12:16] != b"IHDR":
        raise AssertionError("not a PNG")
    return png[:end] + chunk + png[end:]


def encode(svg_text: str, suffix: str, scale: float = 1.0, dpi: float | None = None) -> bytes:
    """The bytes of the figure in the format named by `suffix`; a PNG records `dpi` if given.

    Cairo calls back into Python while it writes; a signal there is held until it returns
    (an exception raised inside the callback would be printed and lost)."""
    from vecillus.interrupt import deferred
    if suffix == ".svg":
        return svg_text.encode("utf-8")
    if suffix == ".pdf":
        with deferred():
            return _pdf_bytes(svg_text)
    if suffix == ".png":
        import cairosvg
        with deferred():
            png = cairosvg.svg2png(bytestring=svg_text.encode("utf-8"), scale=scale)
        return png if dpi is None else with_dpi(png, dpi)
    raise AssertionError(suffix)


def _folder(path):
    return path.parent if str(path.parent) else Path(".")


def check_target(path, force=False, hint=None):
    """Refuse a destination that cannot take a new file: no folder, a directory, read-only.

    Read-only means that the existing file has no write permission bit at all, or that this
    process may not write it; `force` replaces it anyway (keeping its mode), as `cp -f` does.
    `hint` names the override in the message (a CLI option or the API keyword).
    """
    path = Path(path)
    if not _folder(path).is_dir():
        raise VecillusError(path, "output folder does not exist")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return path
    except OSError as e:
        raise VecillusError(path, f"cannot write: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise VecillusError(path, "output path is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise VecillusError(path, "output path exists and is not a regular file")
    if not force and (not st.st_mode & 0o222 or not os.access(path, os.W_OK)):
        raise VecillusError(path, f"output file is read-only; not replaced ({hint or FORCE_HINT} replaces it)")
    return path


def output_format(path):
    """The lower-case format suffix of an output path (.svg, .pdf or .png)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise VecillusError(path, f"unknown output format '{path.suffix}' (use .svg, .pdf or .png)")
    return suffix


def check_output_path(path, force=False, hint=None):
    """An output's path and format suffix, checked (`check_target`) before anything is rendered."""
    suffix = output_format(path)
    return check_target(path, force, hint), suffix


def _name_max(folder):
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _temp_name(path):
    """`.NAME.XXXXXXXX.tmp` beside `path`, with NAME shortened to fit the folder's NAME_MAX."""
    folder = _folder(path)
    tag = f".{os.urandom(4).hex()}.tmp".encode()  # (secrets.token_hex(4) is this, and imports hashlib)
    name = os.fsencode(path.name)
    room = max(1, _name_max(folder) - len(tag) - 1)
    return folder / os.fsdecode(b"." + name[:room] + tag)


def _unlink(p):
    try:
        os.unlink(p)
    except OSError:
        pass


def write_all(items, force=False, hint=None, digests=False):
    """Write every (path, bytes) of `items` or none of them; with `digests`, returns
    {path: sha256 hex} (what a build's cache records), else None.

    1. every destination is checked (`check_target`); 2. each is written to its own temporary
    file in its folder; 3. the temporaries are renamed over the destinations. If anything
    fails or is interrupted (any exception, KeyboardInterrupt and signals included) the
    temporaries are removed, and destinations already renamed in step 3 get their old contents
    back (hard-linked aside before step 3) or, if they did not exist, are removed again.
    """
    from vecillus.interrupt import deferred
    items = [(Path(p), bytes(d)) for p, d in items]
    _check_all(items, force, hint)
    temps, backups, renamed = [], {}, []
    existed = {path: os.path.lexists(path) for path, _ in items}
    try:
        for path, data in items:
            temps.append(_temp_name(path))  # registered before it exists: an interruption still removes it
            _write_temp(path, temps[-1], data)
        # not cut in two: every rename done is recorded, so a failure or a signal (acted on when
        # the block ends) undoes exactly those
        with deferred():
            _link_backups([path for path, _ in items], backups)  # the old files stay reachable
            for (path, _), tmp in zip(items, temps):
                try:
                    os.replace(tmp, path)
                except OSError as e:
                    raise VecillusError(path, f"cannot write: {e.strerror or e}") from None
                renamed.append(path)
    except BaseException:
        _undo(renamed, backups, existed, temps)
        raise
    finally:
        for bak in backups.values():
            _unlink(bak)
    if not digests:
        return None
    import hashlib  # (for `vecillus build` only: a render need not import it)
    return {str(path): hashlib.sha256(data).hexdigest() for path, data in items}


def _check_all(items, force, hint):
    """Step 1: no destination twice, and every one writable (`check_target`)."""
    seen = set()
    for path, _ in items:
        key = os.path.abspath(path)
        if key in seen:
            raise VecillusError(path, "written twice in one run")
        seen.add(key)
        check_target(path, force, hint)


def _write_temp(path, tmp, data):
    """Step 2 for one output: `data` into the new file `tmp`, with `path`'s mode if it exists."""
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        if path.exists():
            os.chmod(tmp, stat.S_IMODE(os.stat(path).st_mode))
    except OSError as e:
        raise VecillusError(path, f"cannot write: {e.strerror or e}") from None


def _link_backups(paths, backups):
    """Hard-link each existing destination aside ({path: backup} into `backups`), so a failed
    rename can be undone; where hard links are not possible, there is no backup."""
    for path in paths:
        if path.exists():
            bak = _temp_name(path).with_suffix(".bak")
            backups[path] = bak
            try:
                os.link(path, bak)
            except OSError:
                del backups[path]


def _undo(renamed, backups, existed, temps):
    """After a failure: the renamed destinations get their old contents back (or are removed
    if they were new), and every temporary file is removed."""
    for path in renamed:
        try:
            if path in backups:
                os.replace(backups.pop(path), path)
            elif not existed[path]:
                os.unlink(path)
        except OSError:
            pass
    for p in temps:
        _unlink(p)


def write_atomic(path, data, force=True):
    """Write one file atomically (see `write_all`); internal files such as caches use it."""
    return write_all([(path, data)], force=force)


def save(svg_text, path, scale=1.0, force=False, hint=None):
    """Encode `svg_text` for `path`'s format and write it (see `write_all`); returns the path."""
    path, suffix = check_output_path(path, force, hint)
    write_all([(path, encode(svg_text, suffix, scale))], force, hint)
    return path
