"""Styles: YAML files of illustration settings, validated against one schema.

A style file sets any subset of the keys below; the rest keep their defaults, which are the
paper's Figure 7 (b = 0.4, y = 0.4, alpha = 0.2, beta = 0.6). Overrides (`--set a.b=v`) are
parsed as YAML scalars and checked exactly like file values, so every error names the key,
the file (or the override) and what is allowed.
"""

from __future__ import annotations

from typing import Any

import dataclasses
import functools
import math
import os
from dataclasses import field
from pathlib import Path

from vecillus.errors import VecillusError, override_source, quote
from vecillus.models import model_names
from vecillus.plainyaml import plain_mapping, plain_scalar
from vecillus.records import frozen


def _num(lo, hi, doc=""):
    return {"kind": "number", "range": (lo, hi), "doc": doc}


# The units a length in a style may carry, in px (CSS px, 1/96 in: the SVG's user unit). A bare
# number is px; the same table as the page sizes' (vecillus.camera).
LENGTH_UNITS = {"px": 1.0, "pt": 96.0 / 72.0, "mm": 96.0 / 25.4, "cm": 96.0 / 2.54, "in": 96.0}
LENGTH_PATTERN = r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(px|pt|mm|cm|in)\s*"


def _length(lo: float, hi: float) -> dict[str, Any]:
    """A length on the page: a number of px, or text with a unit ("0.35mm", "0.5pt"), kept
    in px; `lo`..`hi` is its range in px. Kind "length" (another key may share it: the
    range and `parse_length` are all it needs)."""
    return {"kind": "length", "range": (lo, hi)}


def _lengths(lo: float, hi: float, most: int = 16) -> dict[str, Any]:
    """A list of lengths (a dash pattern: [2mm, 1mm], or the text "2mm 1mm"), each a length
    as `_length` takes it within `lo`..`hi` px, at most `most` of them; kept as px floats."""
    return {"kind": "lengths", "range": (lo, hi), "most": most}


def parse_lengths(value: object, lo: float = 0.0, hi: float = math.inf, most: int = 16) -> tuple[float, ...] | None:
    """The px of each length of a list (or of text split at spaces and commas), else None."""
    items: Any = value
    if isinstance(value, str):  # in text a bare number is px too
        items = [_bare(t) for t in value.replace(",", " ").split()]
    if not isinstance(items, (list, tuple)) or not 1 <= len(items) <= most:
        return None
    out = [parse_length(v) for v in items]
    if any(v is None or not lo <= v <= hi for v in out):
        return None
    return tuple(float(v) for v in out)  # type: ignore[arg-type]


def _bare(token: str) -> object:
    """A token of a list of lengths as text: a number if it is one, else the text."""
    try:
        return float(token)
    except ValueError:
        return token


def _margin() -> dict[str, Any]:
    """page.margin: a bare number is a fraction of each page side (as it always was); a
    length with a unit ("5mm", "0.2in", "12px") is that distance from every edge."""
    return {"kind": "length", "range": (0.0, 1e6), "fraction": (0.0, 0.45)}


@frozen
class Length:
    """A length given with its unit (page.margin "5mm"): `px` on the page, `text` as given."""
    px: float
    text: str

    def __str__(self) -> str:
        return self.text


def parse_length(value: object) -> float | None:
    """The px of a length: a finite number (px) or text "<number><unit>" (px, pt, mm, cm, in),
    else None. "0.5mm" -> 1.8898 px: the SVG's user unit is the CSS px, so the line prints
    0.5 mm wide on a page given in mm, whatever the PNG scale."""
    if _is_number(value):
        return float(value)  # type: ignore[arg-type]
    if isinstance(value, Length):
        return value.px
    if not isinstance(value, str) or len(value) > 64:
        return None
    import re
    m = re.fullmatch(LENGTH_PATTERN, value)
    if m is None:
        return None
    v = float(m.group(1)) * LENGTH_UNITS[m.group(2)]
    return v if math.isfinite(v) else None


def margin_px(margin: float | Length, width: float, height: float) -> tuple[float, float]:
    """The margin (px) at the left/right and at the top/bottom of a `width` x `height` page:
    a fraction of each side, or a Length from every edge."""
    if isinstance(margin, Length):
        return margin.px, margin.px
    return float(margin) * width, float(margin) * height


def _choice(*options):
    return {"kind": "choice", "options": options}


_BOOL = {"kind": "bool"}
_COLOR = {"kind": "color"}
_COLOR_OR_NONE = {"kind": "color", "none": True}
_VEC3 = {"kind": "vec3"}
# a dash pattern: 1 to DASH_MAX lengths (dash, gap, dash, ...; an odd list repeats, as in
# SVG's stroke-dasharray), each in [0, 1000] px, not all zero
DASH_MAX = 8
_DASHES = {"kind": "lengths", "range": (0, 1000), "most": DASH_MAX, "nonzero": True}
_INT = lambda lo, hi: {"kind": "int", "range": (lo, hi)}  # noqa: E731


def _f(default, spec):
    return field(default=default, metadata=spec)


@frozen
class Shading:
    """The style's `shading:` section: the shading model and its parameters."""
    # one of the shading models registered in vecillus.models (each documented there)
    model: str = _f("gooch", _choice(*model_names()))
    # smooth: vertex normals (not across creases) interpolated across each face, drawn as
    # exact linear gradients; flat: one colour per face.
    smooth: bool = _f(False, _BOOL)
    color: tuple = _f((0.75, 0.75, 0.75), _COLOR)  # k_d, the object's diffuse colour
    b: float = _f(0.4, _num(0, 1))
    y: float = _f(0.4, _num(0, 1))
    alpha: float = _f(0.2, _num(0, 1))
    beta: float = _f(0.6, _num(0, 1))
    ambient: float = _f(0.1, _num(0, 1))  # k_a of Equation 1


@frozen
class Highlight:
    """The style's `highlight:` section: white Phong highlights, blended or as shapes."""
    enabled: bool = _f(True, _BOOL)
    exponent: float = _f(40.0, _num(1, 10000))
    strength: float = _f(0.8, _num(0, 1))
    # blend: the Phong term mixed toward white in the fill (a soft highlight layer when
    # smooth); shape: crisp white regions where the term passes `threshold`.
    mode: str = _f("blend", _choice("blend", "shape"))
    threshold: float = _f(0.5, _num(0, 1))


@frozen
class Metal:
    """The style's `metal:` section: the anisotropic stripes of the metal model."""
    # Section 4.3: `stripes` bands of random intensity in [low, high] (seeded), the band
    # nearest the light white; `warm` mixes in the cool-to-warm tone (Figure 10d).
    stripes: int = _f(20, _INT(2, 1000))
    seed: int = _f(1998, _INT(0, 2 ** 32 - 1))
    low: float = _f(0.0, _num(0, 1))
    high: float = _f(0.5, _num(0, 1))
    warm: float = _f(0.0, _num(0, 1))
    axis: tuple | None = _f(None, {"kind": "vec3", "none": True})  # world; None: estimate
    # part: one streak axis per part; vertex: the local direction of least curvature at each
    # vertex (parts that bend); auto: vertex where one axis fits the part poorly
    axis_mode: str = _f("auto", _choice("auto", "part", "vertex"))


@frozen
class Light:
    """The style's `light:` section: the light's direction in view space."""
    # View space (x right, y up, toward the viewer +z): up and to the right, perpendicular
    # to the gaze, as Section 4.2 recommends.
    direction: tuple = _f((1.0, 1.0, 0.0), _VEC3)


@frozen
class Lines:
    """The style's `lines:` section: which feature lines are drawn, and how."""
    enabled: bool = _f(True, _BOOL)
    crease_angle: float = _f(30.0, _num(0, 180))
    color: tuple = _f((0.0, 0.0, 0.0), _COLOR)
    # widths are lengths: px, or with a unit ("0.35mm", "0.5pt"), kept in px
    silhouette_width: float = _f(2.0, _length(0, 100))
    boundary_width: float = _f(2.0, _length(0, 100))
    crease_width: float = _f(1.0, _length(0, 100))
    material_width: float = _f(1.5, _length(0, 100))  # where two parts meet
    intersection_width: float = _f(1.5, _length(0, 100))  # where faces pass through each other
    intersections: bool = _f(True, _BOOL)
    # the hidden pieces of the feature lines, under the visible ones: none (not drawn, not
    # computed), dashed (hidden_dash, as ISO 128 draws hidden edges) or thin (solid)
    hidden: str = _f("none", _choice("none", "dashed", "thin"))
    hidden_width: float = _f(0.75, _length(0, 100))
    hidden_dash: tuple = _f((4.0, 2.0), _DASHES)  # dash, gap, ... lengths along the line (with units too)
    hidden_color: tuple | None = _f(None, _COLOR_OR_NONE)  # none: `color`
    # trail lines of exploded views (a scene's `explode:`): thin dashed lines from each moved
    # part back to where it sits, in `color`, under the visible feature lines
    trail_width: float = _f(0.75, _length(0, 100))
    trail_dash: tuple = _f((6.0, 3.0), _DASHES)  # dash, gap, ... lengths along the line (with units too)


@frozen
class PageStyle:
    """The page-style settings (the YAML section `page:`); the page's size is camera.Page."""
    background: tuple | None = _f(None, _COLOR_OR_NONE)
    # a fraction of each page side (0.05), or a Length from every edge ("5mm"); see _margin
    margin: float | Length = _f(0.05, _margin())
    # decimals of the SVG's coordinates (px); auto: enough that rounding moves a point by at
    # most 1e-5 of the page diagonal (0.005 px on an 800x600 page)
    precision: int | str = _f("auto", {"kind": "int", "range": (0, 6), "auto": True})
    # fragments and faces smaller than this (px^2) cannot show and are dropped
    min_area: float = _f(1e-4, _num(0, 1e6))
    seam_width: float = _f(1.0, _num(0, 10))  # own-colour stroke closing AA seams, device px
    # A smooth face whose colour varies by at most 2 x this (in 1/255) is drawn flat at its
    # middle colour, and flat fills merge: with 8-bit output's own 0.5/255 rounding, every
    # pixel stays within 2/255 of the exact tone, the accuracy the gradients are held to.
    gradient_tolerance: float = _f(1.5, _num(0, 255))
    # parts: the SVG's fills and lines grouped per part as Inkscape layers, labelled with
    # the part names, for editing (fills merge by colour within a part only)
    layers: str = _f("none", _choice("none", "parts"))


@frozen
class LabelStyle:
    """The callouts' settings (the YAML section `labels:`; a scene's `labels:` places them,
    vecillus.callouts): lengths with units, kept in px, so that labels print at a fixed size."""
    font_size: float = _f(3.5 * LENGTH_UNITS["mm"], _length(1, 500))
    balloon_radius: float = _f(3.5 * LENGTH_UNITS["mm"], _length(1, 500))  # the least: a long number grows it
    leader_width: float = _f(0.25 * LENGTH_UNITS["mm"], _length(0, 50))
    dot_radius: float = _f(0.6 * LENGTH_UNITS["mm"], _length(0, 50))
    gap: float = _f(2.0 * LENGTH_UNITS["mm"], _length(0, 500))  # clearance around the drawing and between labels
    color: tuple = _f((0.0, 0.0, 0.0), _COLOR)


@frozen
class Mesh:
    """How a STEP file's curved surfaces are cut into triangles (vecillus.scene.Tessellation).
    The defaults suit an 800 px figure: a deviation of 0.001 of an edge's or face's size is
    under 1 px for an edge spanning the whole page and smaller for smaller ones, and the
    30 degree bound only matters for small round features, which it keeps round."""
    # the largest distance of a triangle from its surface, as a fraction of the size of the
    # B-rep edge or face it comes from (so the same in a file in inches or in metres)
    linear_tolerance: float = _f(0.001, _num(0.00001, 0.5))
    # the largest angle (degrees) between the normals of neighbouring triangles
    angular_tolerance: float = _f(30.0, _num(1, 90))


@frozen
class Section:
    """A section's caps (a scene's `section:`): hatching and outline. Neighbouring caps get
    the next of the hatch variants (the other 45 degree direction, then half the spacing)."""
    hatch_spacing: float = _f(8.0, _length(0.5, 1000))  # between hatch lines, on the page (about 2 mm)
    hatch_width: float = _f(0.75, _length(0, 100))
    outline_width: float = _f(3.0, _length(0, 100))  # the cap outline, heavier than a silhouette


@frozen
class Style:
    """A whole style, one member per section of its YAML file (`load_style` reads one)."""
    name: str = "gooch"
    description: str = ""
    shading: Shading = Shading()
    highlight: Highlight = Highlight()
    metal: Metal = Metal()
    light: Light = Light()
    lines: Lines = Lines()
    page: PageStyle = PageStyle()
    labels: LabelStyle = LabelStyle()
    mesh: Mesh = Mesh()
    section: Section = Section()


@frozen
class Material:
    """Per-part material: overrides the style's shading model, colour and metal axis.

    Checked like style values when made: a colour must be "#rrggbb" or [r, g, b] in [0, 1]
    (stored as an (r, g, b) tuple), an axis a finite non-zero vector."""
    model: str | None = None  # None keeps the style's model
    color: tuple | None = None  # k_d
    axis: tuple | None = None  # metal streak axis in the part's coordinates; None: estimate

    def __post_init__(self):
        models = dataclasses.fields(Shading)[0].metadata["options"]
        if self.model is not None and (not isinstance(self.model, str) or self.model not in models):
            raise VecillusError("Material", f"'model' must be None or one of {', '.join(models)}, got {quote(self.model, 60)}")
        if self.color is not None:
            c = parse_color(self.color)
            if c is None:
                raise VecillusError("Material", f"'color' must be None or {_allowed(_COLOR)}, got {quote(self.color, 60)}")
            object.__setattr__(self, "color", c)
        if self.axis is not None:
            a = vector3(self.axis)
            if a is None:
                raise VecillusError("Material", f"'axis' must be None or {_allowed(_VEC3)}, got {quote(self.axis, 60)}")
            object.__setattr__(self, "axis", a)


def style_for(style, material):
    """The style a part with `material` is shaded with."""
    if material is None:
        return style
    sh = style.shading
    if material.model is not None:
        sh = dataclasses.replace(sh, model=material.model)
    if material.color is not None:
        sh = dataclasses.replace(sh, color=tuple(material.color))
    return dataclasses.replace(style, shading=sh)


_SECTIONS = {f.name: f.type for f in dataclasses.fields(Style) if f.name not in ("name", "description")}
_SECTION_CLASSES = {"shading": Shading, "highlight": Highlight, "metal": Metal, "light": Light,
                    "lines": Lines, "page": PageStyle, "labels": LabelStyle, "mesh": Mesh, "section": Section}


def styles_dir():
    """The folder of bundled styles: the repository's `styles/`, installed as `vecillus/styles`."""
    here = Path(__file__).resolve().parent
    installed = here / "styles"
    return installed if installed.is_dir() else here.parent / "styles"


def is_style_path(value):
    """Is a style value a file path? The one rule wherever a style is named (CLI, API, scene
    files, manifests, Sphinx, the build cache): a path object, or text holding a '/' (or the
    system's separator) or ending in .yaml/.yml, is a file; any other text is the name of a
    bundled style. So a file or folder that happens to be called `gooch` or `lines` in the
    working folder never changes what a name means."""
    if isinstance(value, os.PathLike):
        return True
    text = str(value)
    seps = {"/", os.sep, os.altsep} - {None}
    return any(c in text for c in seps) or text.lower().endswith((".yaml", ".yml"))


def bundled_names():
    """The names of the bundled styles."""
    return {p.stem for p in styles_dir().glob("*.yaml")}


def available_styles():
    """Names and one-line descriptions of the bundled styles, sorted by name."""
    out = []
    for p in sorted(styles_dir().glob("*.yaml")):
        data = _read_bundled(p)
        out.append((p.stem, str(data.get("description", "")).strip().splitlines()[0:1]))
    return [(n, d[0] if d else "") for n, d in out]


def _read_yaml(path):
    from vecillus.yamlfile import read_yaml_mapping  # (PyYAML: only where a style needs it)
    return read_yaml_mapping(path, "style", empty_ok=True)[1]


def _read_bundled(path):
    """A bundled style file's mapping, read by plainyaml where it can (no PyYAML to import),
    else as any style file."""
    try:
        data = plain_mapping(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        data = None
    return _read_yaml(path) if data is None else data


def _allowed(spec):
    k = spec["kind"]
    if k == "number":
        lo, hi = spec["range"]
        return f"a number in [{lo:g}, {hi:g}]"
    if k == "int":
        lo, hi = spec["range"]
        return f"a whole number in [{lo}, {hi}]" + (' or "auto"' if spec.get("auto") else "")
    if k == "length":
        lo, hi = spec["range"]
        if "fraction" in spec:
            flo, fhi = spec["fraction"]
            return (f"a fraction of the page in [{flo:g}, {fhi:g}] or a length with a unit "
                    f'(px, pt, mm, cm, in) such as "5mm", up to {hi:g} px')
        return f'a length in [{lo:g}, {hi:g}] px: a number (px) or with a unit (px, pt, mm, cm, in) such as "0.35mm"'
    if k == "lengths":
        lo, hi = spec["range"]
        return (f"a list of 1 to {spec['most']} lengths in [{lo:g}, {hi:g}] px, each a number (px) or "
                'with a unit, such as [2mm, 1mm] or "2mm 1mm"' + (", not all 0" if spec.get("nonzero") else ""))
    if k == "choice":
        return "one of " + ", ".join(spec["options"])
    if k == "bool":
        return "true or false"
    if k == "color":
        extra = ' or "none"' if spec.get("none") else ""
        return f'a colour "#rrggbb", "#rgb", a CSS name such as "red", or [r, g, b] in [0, 1]{extra}'
    if k == "vec3":
        return ("a non-zero vector [x, y, z] of length 1e-100 to 1e100"
                + (' or "none"' if spec.get("none") else ""))
    raise AssertionError(k)


def _is_number(v: object) -> bool:
    """A finite int or float, not a bool: the one rule for numbers in settings (spec.is_number)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# The lengths a direction may have: its squared components neither overflow nor vanish,
# so normalising it (numpy squares them) is exact enough.
VEC_MIN, VEC_MAX = 1e-100, 1e100


def vector3(v):
    """(x, y, z) floats of a finite direction of length VEC_MIN..VEC_MAX, else None."""
    if not (isinstance(v, (list, tuple)) and len(v) == 3 and all(_is_number(c) for c in v)):
        return None
    if not VEC_MIN <= math.hypot(*v) <= VEC_MAX:
        return None
    return tuple(float(c) for c in v)


def parse_color(v):
    """(r, g, b) in [0, 1] from a CSS colour string or [r, g, b], or None.

    Strings are read as CSS Color Level 3 reads them (tinycss2, which cairosvg already needs):
    "#rrggbb", "#rgb", the 147 colour names ("red", "steelblue"), "rgb(255, 0, 0)" and
    "hsl(0, 100%, 50%)". A colour that is not opaque is refused, as is "transparent" and
    "currentColor": a figure's colours are plain RGB."""
    if isinstance(v, str):
        return _css_color(v.strip())
    if isinstance(v, (list, tuple)) and len(v) == 3 and all(_is_number(c) and 0 <= c <= 1 for c in v):
        return tuple(float(c) for c in v)
    return None


def _css_color(text):
    if len(text) == 7 and text[0] == "#":  # the common case, without the CSS parser
        try:
            return tuple(int(text[i:i + 2], 16) / 255.0 for i in (1, 3, 5))
        except ValueError:
            return None
    if not text or len(text) > 64:
        return None
    from tinycss2.color3 import parse_color as css
    c = css(text)
    if c is None or isinstance(c, str) or c.alpha != 1.0:  # a str: "currentColor"
        return None
    return (float(c.red), float(c.green), float(c.blue))


def _check(value, spec):
    """The validated value, or raise ValueError."""
    k = spec["kind"]
    if k == "int" and spec.get("auto") and value == "auto":
        return "auto"
    if k in ("number", "int"):
        lo, hi = spec["range"]
        if not _is_number(value) or (k == "int" and value != int(value)) or not lo <= value <= hi:
            raise ValueError
        return int(value) if k == "int" else float(value)
    if k == "length":
        lo, hi = spec["range"]
        if "fraction" in spec and (_is_number(value) or isinstance(value, float)):
            flo, fhi = spec["fraction"]
            if not (_is_number(value) and flo <= value <= fhi):
                raise ValueError
            return float(value)
        px = parse_length(value)
        if px is None or not lo <= px <= hi:
            raise ValueError
        if "fraction" in spec:
            return value if isinstance(value, Length) else Length(px, str(value).strip())
        return px
    if k == "lengths":
        lo, hi = spec["range"]
        got = parse_lengths(value, lo, hi, spec["most"])
        if got is None or (spec.get("nonzero") and not any(v > 0 for v in got)):  # a dash pattern of gaps only
            raise ValueError
        return got
    if k == "choice":
        if value not in spec["options"]:
            raise ValueError
        return value
    if k == "bool":
        if not isinstance(value, bool):
            raise ValueError
        return value
    if k == "color":
        if spec.get("none") and (value is None or value == "none"):
            return None
        c = parse_color(value)
        if c is None:
            raise ValueError
        return c
    if k == "vec3":
        if spec.get("none") and (value is None or value == "none"):
            return None
        v = vector3(value)
        if v is None:
            raise ValueError
        return v
    raise AssertionError(k)


def check_key(section: str, key: str, value: object, source: object, name: str | None = None) -> Any:
    """`value` of style key `section.key`, checked as a style file's is; a VecillusError naming
    `source` and `name` (default the dotted key) if it breaks the key's rule."""
    spec = {f.name: f.metadata for f in dataclasses.fields(_SECTION_CLASSES[section])}[key]
    try:
        return _check(value, spec)
    except ValueError:
        raise VecillusError(source, f"{quote(name or f'{section}.{key}')} must be {_allowed(spec)}, "
                            f"got {quote(value)}") from None


def _apply(style, section, key, value, source):
    cls = _SECTION_CLASSES.get(section)
    if cls is None:
        raise VecillusError(source, f"unknown style section {quote(section)} (allowed: {', '.join(_SECTIONS)})")
    specs = {f.name: f.metadata for f in dataclasses.fields(cls)}
    if key not in specs:
        raise VecillusError(source, f"unknown style key {quote(f'{section}.{key}')} (allowed: "
                            + ", ".join(f"{section}.{k}" for k in specs) + ")")
    try:
        checked = _check(value, specs[key])
    except ValueError:
        raise VecillusError(source, f"{quote(f'{section}.{key}')} must be {_allowed(specs[key])}, got {quote(value)}") from None
    sub = dataclasses.replace(getattr(style, section), **{key: checked})
    return dataclasses.replace(style, **{section: sub})


# Rules between keys: (keys, holds(style), problem). A style is checked against them once it
# is complete (a file read, or all of one set of overrides applied), so overrides may pass
# through a state that breaks a rule on their way to one that keeps it.
CROSS_RULES = (
    (("metal.low", "metal.high"), lambda s: s.metal.low <= s.metal.high,
     lambda s: f"'metal.low' ({s.metal.low:g}) must not exceed 'metal.high' ({s.metal.high:g}): "
               "the stripe intensities are drawn from [low, high]"),
)


def check_style(style, source, touched=()):
    """Raise VecillusError unless `style` keeps every key's range and every rule between keys.

    Styles read from files or overrides are checked key by key as they are applied; this
    checks the whole, and also a `Style` built by hand in Python. `touched`: the dotted keys
    the latest overrides set; a rule they break is reported as theirs (`--set metal.low`).
    """
    if not isinstance(style, Style):
        raise VecillusError(source, f"a style must be a name, a path or a vecillus.style.Style, got {quote(style, 60)}")
    for section, cls in _SECTION_CLASSES.items():
        body = getattr(style, section)
        if not isinstance(body, cls):
            raise VecillusError(source, f"style section '{section}' must be a {cls.__name__}, got {quote(body, 60)}")
        for f in dataclasses.fields(cls):
            value = getattr(body, f.name)
            try:
                _check(value, f.metadata)
            except ValueError:
                raise VecillusError(source, f"'{section}.{f.name}' must be {_allowed(f.metadata)}, "
                                    f"got {quote(value, 60)}") from None
    for keys, holds, problem in CROSS_RULES:
        if not holds(style):
            mine = [k for k in touched if k in keys]
            raise VecillusError(override_source(", ".join(mine)) if mine else source, problem(style))


def style_from_mapping(data, source, name="custom"):
    style = Style(name=name)
    for section, body in data.items():
        if section == "description":
            if not isinstance(body, str):
                raise VecillusError(source, "'description' must be a string")
            style = dataclasses.replace(style, description=body)
            continue
        if section not in _SECTION_CLASSES:
            raise VecillusError(source, f"unknown style section {quote(section)} (allowed: description, "
                                + ", ".join(_SECTIONS) + ")")
        if not isinstance(body, dict):
            raise VecillusError(source, f"style section {quote(section)} must be a mapping of keys")
        for key, value in body.items():
            style = _apply(style, section, str(key), value, source)
    check_style(style, source)
    return style


def load_style(name_or_path: Any = "gooch") -> Style:
    """A bundled style by name, or a style file by path (`is_style_path` tells which)."""
    if isinstance(name_or_path, Style):
        return name_or_path
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise VecillusError("style", f"must be a bundled style name, a .yaml path or a Style, not "
                            f"{type(name_or_path).__name__}")
    if is_style_path(name_or_path):
        p = Path(name_or_path)
        return style_from_mapping(_read_yaml(p), p, name=p.stem)
    s = str(name_or_path)
    if s not in bundled_names():
        names = ", ".join(n for n, _ in available_styles())
        shown = s if isinstance(name_or_path, str) and len(s) <= 60 else quote(name_or_path, 60)
        raise VecillusError(shown, f"unknown style (bundled styles: {names}; or give a .yaml path)")
    path = styles_dir() / f"{s}.yaml"
    st = path.stat()
    return _bundled(s, str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _bundled(name: str, path: str, mtime_ns: int, size: int) -> Style:
    """A bundled style, read once per version of its file (a Style is immutable, so one
    object serves every render; a batch of figures reads and checks it once)."""
    return style_from_mapping(_read_bundled(path), Path(path), name=name)


def apply_overrides(style: Style, overrides: Any, check: bool = True) -> Style:
    """Apply `{"section.key": value}` or a list of "section.key=value" strings.

    With `check`, the result is then checked whole (`check_style`: every range, and the rules
    between keys); without, the caller checks it once it has applied everything."""
    if not overrides:
        if check:
            check_style(style, "style")
        return style
    if isinstance(overrides, str):
        overrides = [overrides]
    if not isinstance(overrides, (dict, list, tuple)):
        raise VecillusError("overrides", "must be a mapping {\"section.key\": value} or a list of "
                            f"\"section.key=value\" strings, not {type(overrides).__name__}")
    items = overrides.items() if isinstance(overrides, dict) else [_split(o) for o in overrides]
    touched = []
    for dotted, value in items:
        source = override_source(dotted)
        if isinstance(value, str) and not value.strip().startswith("#"):  # "#rrggbb" is a colour
            plain = plain_scalar(value)
            if plain is not None:
                value = plain
            elif value.strip():
                from vecillus.yamlfile import parse_value
                value = parse_value(value, source)
        elif isinstance(value, str):
            value = value.strip()
        parts = str(dotted).split(".")
        if len(parts) != 2:
            raise VecillusError(source, "an override is SECTION.KEY=VALUE, e.g. shading.b=0.55")
        style = _apply(style, parts[0], parts[1], value, source)
        touched.append(str(dotted))
    if check:
        check_style(style, "style", touched)
    return style


def _split(text):
    if not isinstance(text, str) or "=" not in text:
        shown = text if isinstance(text, str) else quote(text, 60)
        raise VecillusError(override_source(shown), "an override is SECTION.KEY=VALUE, e.g. shading.b=0.55")
    k, v = text.split("=", 1)
    return k.strip(), v
