"""The render spec: what one figure is (its input, camera, page, style, visibility, outputs),
checked once against one table of fields.

Every front end builds a `RenderSpec`: the Python API (`vecillus.render`), the command line,
scene files, build manifests and the Sphinx directive. `FIELDS` is the one table of what a
spec holds: each field's name, kind, range or choices, default and help. From it come the
validation (`check`, `RenderSpec.of`), the command line's help and choices (`cli_help`,
`cli_choices`) and the JSON Schema of scene files (`scene_schema`; `style_schema` adds the
style keys from vecillus.style's own field metadata), so that the four can never disagree.

A message about a bad value names it as the front end that took it spells it (a `Label`):
`--view isometric` on the command line, `view='isometric'` in Python, `:view: isometric` in
Sphinx (vecillus.errors.front_end), or the file and the key, `scene.yaml: 'camera.view': ...`,
in scene files and manifests. The problem text itself is the field's, the same everywhere.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from dataclasses import field
from pathlib import Path
from typing import Any, Callable, Mapping

from vecillus import errors
from vecillus.camera import _UNITS, MODEL_UNITS, VIEWS, Page
from vecillus.errors import VecillusError
from vecillus.records import frozen
from vecillus.style import _is_number

# typed views of vecillus.errors' helpers
_error: Callable[[object, str], VecillusError] = VecillusError
option_name: Callable[[str], str] = errors.option_name
option_source: Callable[[str, object, str], str] = errors.option_source
quote: Callable[[object], str] = errors.quote
# Is a value a finite real number as files give one (an int or a float, not a bool)? The one
# rule, style.py's, for styles, scene files and manifests.
is_number: Callable[[object], bool] = _is_number

# The camera's ranges: one rule for the CLI, the API, scene files, manifests and Sphinx.
FOV_MIN = 1e-3  # degrees; narrower puts the fitted camera farther than DISTANCE_MAX
FOV_MAX = 180.0  # degrees, exclusive
# Bounding radii. Beyond this a perspective picture differs from the orthographic one by
# under 2e-6 of the model (0.002 px on an 800 px page), while depths seen from there differ
# by under 2e-6 of their value: the precision the depth tests need would be gone (at 1e8
# visibility goes wrong, and at 1e16 near and far are the same float).
DISTANCE_MAX = 1e6
PAGE_MAX = 1e6  # px on each side of the page (and at least 1)
DPI_MAX = 1e6  # dots per inch a PNG may claim (the pHYs chunk holds up to 2^31 per metre)
# A drawing scale's terms: positive and at most this, so 1:1e6 (a map) and 1e6:1 (a chip) pass.
RATIO_MAX = 1e6

SIZE_PATTERN = r"\s*([0-9]*\.?[0-9]+)\s*(px|pt|mm|cm|in)?\s*x\s*([0-9]*\.?[0-9]+)\s*(px|pt|mm|cm|in)?\s*"
_FAST_REMOVED = ("fast mode was removed (exact visibility is about as fast, and the depth sort "
                 "overdrew and was wrong where faces cross); exact is the only mode")


@frozen
class Field:
    """One setting of a render spec: what it is, what values it takes, and its default.

    kind: "choice" (one of `choices`), "number" (a real number, finite, within low..high;
    `open_low`/`open_high` exclude the bound), "size" (a page size), "ratio" (a drawing scale
    "1:2", taken as the number 0.5), "text" (a non-empty string or path), "bool", or "any"
    (checked by the module that owns it: a mesh, a style, the overrides). `rule` is the problem a message states when a value breaks the field's rule.
    """

    name: str
    kind: str
    default: Any
    help: str
    rule: str = ""
    choices: tuple[str, ...] = ()
    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False
    metavar: str | None = None
    section: str = ""  # the mapping a scene file keeps it in ("camera", "page"), if any


FIELDS: tuple[Field, ...] = (
    Field("mesh", "any", None, "mesh file (STL, OBJ, PLY, OFF, GLB, glTF; STEP, 3MF, DAE with the cad extra) "
          "or a scene file (.yaml); default: the bundled demo"),
    Field("view", "choice", "iso", "iso, dimetric, trimetric, front, back, left, right, top, bottom",
          "unknown view (allowed: " + ", ".join(VIEWS) + ")", choices=tuple(VIEWS), section="camera"),
    Field("azimuth", "number", None, "degrees; 0 = front, positive turns toward +X",
          "azimuth must be a finite number of degrees", section="camera"),
    Field("elevation", "number", None, "degrees; positive looks from above",
          "elevation must be within [-90, 90] degrees", low=-90.0, high=90.0, section="camera"),
    Field("perspective", "number", None, "perspective with this field of view (degrees)",
          f"field of view must be at least {FOV_MIN:g} and less than {FOV_MAX:g} degrees",
          low=FOV_MIN, high=FOV_MAX, open_high=True, metavar="FOV", section="camera"),
    Field("distance", "number", None, "perspective camera distance in bounding-sphere radii",
          f"camera distance must be a positive number of bounding radii, at most {DISTANCE_MAX:g} "
          "(from farther, a perspective looks orthographic: leave the perspective out)",
          low=0.0, high=DISTANCE_MAX, open_low=True, section="camera"),
    Field("up", "choice", "z", "world up axis of the model (default z)", "up axis must be z or y",
          choices=("z", "y"), section="camera"),
    Field("drawing_scale", "ratio", None, "put the model on the page at this scale, centred, instead of "
          "fitting it: 1:2, 1:1, 2:1 (orthographic only; model units from --units)",
          f"drawing scale must look like 1:2, 2:1 or 1:1 (two positive numbers up to {RATIO_MAX:g}) or be "
          "a positive number", metavar="A:B", section="camera"),
    Field("units", "choice", "mm", "the model's length unit for a drawing scale: mm (default), cm, m, in, pt, px",
          "unknown model unit (allowed: " + ", ".join(MODEL_UNITS) + ")", choices=tuple(MODEL_UNITS),
          section="camera"),
    Field("camera_in", "text", None, "take the exact camera of an earlier --camera-out file (.json)",
          metavar="FILE.json"),
    Field("size", "size", "800x600", "page size: 800x600 (px), 120mmx90mm, 300ptx200pt",
          "page size must look like 800x600, 120mmx90mm or 300ptx200pt", section="page"),
    Field("style", "any", "gooch", "bundled style name or a .yaml path (default: gooch)"),
    Field("overrides", "any", None, "style settings over the style's, e.g. shading.b=0.55"),
    Field("visibility", "choice", "exact", "exact, the only mode (accepted so old calls keep working)",
          "unknown visibility mode (exact is the only mode)", choices=("exact",)),
    Field("face_ids", "bool", False, "fill each visible fragment with #RRGGBB = face index + 1"),
    Field("outputs", "any", (), "output files, .svg/.pdf/.png"),
    Field("scale", "number", 1.0, "PNG pixels per px (default 1; with --dpi on a page in mm, cm, in "
          "or pt: dpi/96)", "scale must be a finite positive number", low=0.0, open_low=True),
    Field("dpi", "number", None, "the PNG's resolution, written into it (pHYs); on a page in mm, cm, in "
          "or pt it also sets the PNG scale (dpi/96) unless a scale is given; default: 96 x scale "
          "on such a page, none on a px page", f"dpi must be a positive number up to {DPI_MAX:g}",
          low=0.0, high=DPI_MAX, open_low=True, section="page"),
)
FIELD: Mapping[str, Field] = {f.name: f for f in FIELDS}
CAMERA_KEYS: tuple[str, ...] = tuple(f.name for f in FIELDS if f.section == "camera")
# the settings a camera file (`camera_in`) gives: none of them may be given with it
CAMERA_FILE_KEYS: tuple[str, ...] = ("view", "azimuth", "elevation", "perspective", "distance", "up",
                                     "drawing_scale", "units")


class Invalid(ValueError):
    """A value breaks its field's rule; `problem` says how (a Label adds who gave it)."""

    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem


@frozen
class Label:
    """Who gave the values, for messages: a front end's options, or a file and its keys.

    file None: options of the current front end (vecillus.errors.front_end), named `--view`,
    `view=` or `:view:`; the message's source quotes the value. A file: the source is the file
    and its keys are named `'{prefix}{key}'` (a manifest's `'figures[0].view'`), or with
    `sections`, within the mapping the field's `section` names (a scene's `'camera.view'`).
    """

    file: str | Path | None = None
    prefix: str = ""
    sections: bool = False

    def name(self, key: str) -> str:
        """`key` as this front end spells it in a sentence."""
        if self.file is None:
            return option_name(key)
        section = FIELD[key].section if self.sections and key in FIELD else ""
        return f"'{self.prefix}{section + '.' if section else ''}{key}'"

    def error(self, key: str, value: object, problem: str) -> VecillusError:
        """The error for `value` of `key` that breaks a rule stated as `problem`."""
        if self.file is None:
            return _error(option_source(key, value, _shown(value)), problem)
        return _error(self.file, f"{self.name(key)}: {problem}, got {quote(value)}")


OPTIONS = Label()  # the options of the current front end


def _shown(value: object, limit: int = 40) -> str:
    """`value` as text for a message, cut to `limit` characters."""
    text = str(value) if isinstance(value, (str, numbers.Number)) else repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def parse_page(value: object) -> Page:
    """'800x600', '120mmx90mm', '300ptx200pt' (or a Page, or (w, h) in px) -> Page; Invalid if not."""
    if isinstance(value, Page):
        return value
    if isinstance(value, (tuple, list)) and len(value) == 2:
        value = f"{value[0]}x{value[1]}"
    m = re.fullmatch(SIZE_PATTERN, str(value))
    if not m:
        raise Invalid(FIELD["size"].rule)
    w, uw, h, uh = m.groups()
    unit = uw or uh or "px"
    if (uw or unit) != (uh or unit):
        raise Invalid("both page dimensions must use the same unit")
    W, H = float(w) * _UNITS[unit], float(h) * _UNITS[unit]
    if not (W >= 1 and H >= 1) or W > PAGE_MAX or H > PAGE_MAX:
        raise Invalid(f"page must be between 1 and {PAGE_MAX:g} px on each side")
    return Page(W, H, unit)


def _number(f: Field, value: object) -> float:
    v = math.nan
    if isinstance(value, (numbers.Real, str)) and not isinstance(value, bool):
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            pass
    low_ok = v > f.low if f.open_low else v >= f.low
    high_ok = v < f.high if f.open_high else v <= f.high
    if not (math.isfinite(v) and low_ok and high_ok):
        raise Invalid(f.rule)
    return v


def parse_ratio(value: object, rule: str = "") -> float:
    """A drawing scale "A:B" (or a positive number) as the number A/B; Invalid if not."""
    if is_number(value):
        terms = [float(value), 1.0]  # type: ignore[arg-type]
    elif isinstance(value, str) and re.fullmatch(r"\s*[0-9.eE+-]+\s*:\s*[0-9.eE+-]+\s*", value):
        try:
            terms = [float(t) for t in value.split(":")]
        except ValueError:
            raise Invalid(rule or FIELD["drawing_scale"].rule) from None
    else:
        raise Invalid(rule or FIELD["drawing_scale"].rule)
    if not all(math.isfinite(t) and 0 < t <= RATIO_MAX for t in terms):
        raise Invalid(rule or FIELD["drawing_scale"].rule)
    return terms[0] / terms[1]


def _value(f: Field, value: object) -> Any:
    """`value` of field `f` as a render takes it; Invalid if it breaks the field's rule."""
    if f.kind == "number":
        return _number(f, value)
    if f.kind == "ratio":
        return parse_ratio(value, f.rule)
    if f.kind == "choice":
        if isinstance(value, str) and value in f.choices:
            return value
        if f.name == "visibility" and str(value).lower() == "fast":
            raise Invalid(_FAST_REMOVED)
        raise Invalid(f.rule)
    if f.kind == "size":
        return parse_page(value)
    if f.kind == "bool":
        return bool(value)
    if f.kind == "text":
        if not isinstance(value, (str, Path)) or not str(value).strip():
            raise Invalid("must be a non-empty string")
    return value


def check(key: str, value: object, label: Label = OPTIONS) -> Any:
    """The value of setting `key` as a render takes it, or a VecillusError that names `label`."""
    try:
        return _value(FIELD[key], value)
    except Invalid as e:
        raise label.error(key, value, e.problem) from None


@frozen
class RenderSpec:
    """One figure, checked: its input, camera, page, style, visibility mode and outputs.

    Build one with `RenderSpec.of(...)`, which checks every value (a value left None takes the
    field's default); `given` holds the settings the front end set itself, so that a scene
    file's own camera and page can give way to exactly those (`over`).
    """

    mesh: Any = None  # a path, trimesh object, (vertices, faces) or vecillus.scene.MeshParts; None: the demo
    view: str = "iso"
    azimuth: float | None = None
    elevation: float | None = None
    perspective: float | None = None
    distance: float | None = None
    up: str = "z"
    page: Page = field(default_factory=lambda: parse_page("800x600"))
    style: Any = "gooch"  # a bundled name, a .yaml path or a vecillus.style.Style
    overrides: Any = None  # {"section.key": value} or ["section.key=value", ...]
    visibility: str = "exact"
    face_ids: bool = False
    drawing_scale: float | None = None  # page length / model length (1:2 is 0.5); None: fit
    units: str = "mm"  # the model's unit, for a drawing scale
    camera_in: str | Path | None = None  # a --camera-out file: its camera, exactly
    outputs: tuple[str, ...] = ()
    scale: float = 1.0
    dpi: float | None = None
    given: frozenset[str] = frozenset()
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)  # given, as given

    @classmethod
    def of(cls, label: Label = OPTIONS, rules: bool = True, **values: Any) -> RenderSpec:
        """A spec of `values` (FIELDS names; None: not given), each checked, messages naming
        `label`. `rules`: also check the rules between settings (`check_rules`); a scene's
        options are checked that way only once merged with the scene's own (`over`)."""
        kw: dict[str, Any] = {}
        for key, value in values.items():
            if key not in FIELD:
                raise TypeError(f"RenderSpec has no setting {key!r}")
            if value is None:
                continue
            kw["page" if key == "size" else key] = check(key, value, label)
        if "outputs" in kw:
            kw["outputs"] = tuple(str(o) for o in kw["outputs"])
        raw = {k: v for k, v in values.items() if v is not None}
        spec = cls(**kw, given=frozenset(raw), raw=raw)
        if rules:
            spec.check_rules(label)
        return spec

    def check_rules(self, label: Label = OPTIONS) -> None:
        """The rules between settings: a camera distance needs a perspective; a drawing scale
        an orthographic camera; model units a drawing scale; a camera file no other camera
        setting (it gives them all)."""
        if self.distance is not None and self.perspective is None:
            raise _needs(label, "distance", self.raw.get("distance", self.distance), "perspective")
        if self.camera_in is not None:
            clash = [k for k in CAMERA_FILE_KEYS if k in self.given]
            if clash:
                problem = (f"{label.name('camera_in')} gives the whole camera: leave out "
                           + ", ".join(label.name(k) for k in clash))
                return _raise(label, "camera_in", self.raw.get("camera_in", self.camera_in), problem)
        if self.drawing_scale is not None and self.perspective is not None:
            return _raise(label, "drawing_scale", self.raw.get("drawing_scale", self.drawing_scale),
                          f"{label.name('drawing_scale')} needs an orthographic camera: leave out "
                          f"{label.name('perspective')}")
        if "units" in self.given and self.drawing_scale is None:
            raise _needs(label, "units", self.raw.get("units", self.units), "drawing_scale")

    def given_camera(self) -> Any:
        """The camera of `camera_in` (None without one); a size given beside it must be the
        camera's own."""
        if self.camera_in is None:
            return None
        from vecillus.camera import load_camera
        cam = load_camera(self.camera_in)
        if "size" in self.given and (self.page.width, self.page.height) != (cam.width, cam.height):
            raise VecillusError(self.camera_in, f"the camera is for a {cam.page.attr(cam.width)} x "
                                f"{cam.page.attr(cam.height)} page, not "
                                f"{self.page.attr(self.page.width)} x {self.page.attr(self.page.height)}: "
                                "leave out the size")
        return cam

    def fitted_camera(self, vertices: Any, margin: Any, unit: str | None = None) -> Any:
        """The camera for drawing `vertices` ((N, 3), the points the render draws): the given
        one (given_camera), else this spec's view fitted to its page within `margin` (the
        style's page.margin), a drawing scale in `unit` (the file's own, as a STEP file's
        metres) unless units is given. The render and an exploded view's placement both take
        their camera from here."""
        given = self.given_camera()
        if given is not None:
            return given
        from vecillus.camera import make_camera
        camera = self.camera()
        if unit is not None and "units" not in self.given:
            camera["units"] = unit
        return make_camera(vertices, self.page, **camera, margin=margin)

    def over(self, base: RenderSpec, base_label: Label, label: Label = OPTIONS) -> RenderSpec:
        """This spec's given settings over `base`'s (a scene file's); a given view replaces
        base's view and angles. The rules between settings are checked on the result, naming
        whichever gave the setting the rule is about."""
        kw = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.name not in ("given", "raw")}
        given = set(base.given)
        if "view" in self.given:
            kw["azimuth"] = kw["elevation"] = None
        if "camera_in" in self.given:  # a camera file replaces base's whole camera
            for k in CAMERA_FILE_KEYS:
                kw[k] = FIELD[k].default
            given -= set(CAMERA_FILE_KEYS)
        elif set(CAMERA_FILE_KEYS) & self.given:  # and a camera setting given replaces base's file
            kw["camera_in"] = None
            given.discard("camera_in")
        for key in self.given:
            name = "page" if key == "size" else key
            kw[name] = getattr(self, name)
        merged = RenderSpec(**kw, given=frozenset(given) | self.given, raw={**base.raw, **self.raw})
        mine = {"distance", "drawing_scale", "units", "camera_in", "perspective"} & self.given
        merged.check_rules(label if mine else base_label)
        return merged

    def camera(self) -> dict[str, Any]:
        """The camera settings, as `vecillus.camera.make_camera` takes them."""
        return {k: getattr(self, k) for k in CAMERA_KEYS}


def _raise(label: Label, key: str, value: object, problem: str) -> None:
    if label.file is None:
        raise _error(option_source(key, value, _shown(value)), problem)
    raise _error(label.file, problem)


def _needs(label: Label, key: str, value: object, other: str) -> VecillusError:
    problem = f"{label.name(key)} needs {label.name(other)}"
    if label.file is None:
        return _error(option_source(key, value, _shown(value)), problem)
    return _error(label.file, problem)


# ------------------------------------------------------------------ the command line


def cli_help(key: str) -> str:
    """The command line's help text for setting `key`."""
    return FIELD[key].help


def cli_choices(key: str) -> list[str] | None:
    """The choices argparse offers for `key` (None: the spec checks the value itself)."""
    return list(FIELD[key].choices) if key == "up" else None


# ------------------------------------------------------------------ JSON Schema

SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"
_NUMBER = {"type": "number"}
_VECTOR = {"type": "array", "items": _NUMBER, "minItems": 3, "maxItems": 3}
# a colour string as vecillus.style.parse_color reads it (CSS Color Level 3); the library
# checks the names and the functions' arguments, the schema only their shape
_COLOR = {"oneOf": [{"type": "string", "pattern": r"^\s*(#[0-9a-fA-F]{3}|#[0-9a-fA-F]{6}|[A-Za-z]+|(rgb|hsl)\(.*\))\s*$",
                     "description": 'a CSS colour: "#rrggbb", "#rgb", a name such as "red", rgb(...) or hsl(...)'},
                    {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                     "minItems": 3, "maxItems": 3}]}


def field_schema(f: Field) -> dict[str, Any]:
    """The JSON Schema of one field's values in a file."""
    out: dict[str, Any] = {"description": f.help}
    if f.kind == "choice":
        out["enum"] = list(f.choices)
    elif f.kind == "number":
        out["type"] = "number"
        if math.isfinite(f.low):
            out["exclusiveMinimum" if f.open_low else "minimum"] = f.low
        if math.isfinite(f.high):
            out["exclusiveMaximum" if f.open_high else "maximum"] = f.high
    elif f.kind == "size":
        out.update(type="string", pattern="^" + SIZE_PATTERN + "$")
    elif f.kind == "ratio":
        out["oneOf"] = [{"type": "string", "pattern": r"^\s*[0-9.eE+-]+\s*:\s*[0-9.eE+-]+\s*$"},
                        {"type": "number", "exclusiveMinimum": 0}]
    elif f.kind == "text":
        out["type"] = "string"
    if f.default is not None and f.kind != "any":
        out["default"] = f.default
    return out


def _style_key_schema(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON Schema of a style key from its vecillus.style field metadata."""
    kind = spec["kind"]
    none = [{"const": "none"}, {"type": "null"}] if spec.get("none") else []
    if kind in ("number", "int"):
        lo, hi = spec["range"]
        out: dict[str, Any] = {"type": "number" if kind == "number" else "integer", "minimum": lo, "maximum": hi}
        return {"oneOf": [out, {"const": "auto"}]} if spec.get("auto") else out
    if kind == "choice":
        return {"enum": list(spec["options"])}
    if kind == "bool":
        return {"type": "boolean"}
    if kind == "color":
        return {"oneOf": [*_COLOR["oneOf"], *none]} if none else dict(_COLOR)
    if kind == "vec3":
        return {"oneOf": [_VECTOR, *none]} if none else dict(_VECTOR)
    if kind == "length":
        from vecillus.style import LENGTH_PATTERN
        lo, hi = spec["range"]
        lo, hi = spec.get("fraction", (lo, hi))
        text = {"type": "string", "pattern": "^" + LENGTH_PATTERN + "$",
                "description": 'a length with a unit: px, pt, mm, cm or in, e.g. "0.35mm"'}
        what = "a fraction of each page side" if "fraction" in spec else "px"
        return {"oneOf": [{"type": "number", "minimum": lo, "maximum": hi, "description": what}, text]}
    if kind == "lengths":
        from vecillus.style import LENGTH_PATTERN
        lo, hi = spec["range"]
        one = {"oneOf": [{"type": "number", "minimum": lo, "maximum": hi},
                         {"type": "string", "pattern": "^" + LENGTH_PATTERN + "$"}]}
        return {"oneOf": [{"type": "array", "items": one, "minItems": 1, "maxItems": spec["most"]},
                          {"type": "string", "description": 'lengths split by spaces or commas, e.g. "2mm 1mm"'}]}
    raise AssertionError(kind)


def _style_sections() -> dict[str, Any]:
    from vecillus.style import _SECTION_CLASSES, Style
    props: dict[str, Any] = {"description": {"type": "string"}}
    defaults = Style()
    for section, cls in _SECTION_CLASSES.items():
        keys = {}
        for f in dataclasses.fields(cls):
            s = _style_key_schema(f.metadata)
            default = getattr(getattr(defaults, section), f.name)
            if default is None or isinstance(default, (bool, int, float, str)):
                s["default"] = default
            elif isinstance(default, tuple):
                s["default"] = list(default)
            keys[f.name] = s
        props[section] = {"type": "object", "properties": keys, "additionalProperties": False}
    return props


def style_schema() -> dict[str, Any]:
    """The JSON Schema of a style file (vecillus.style's keys, ranges and defaults)."""
    return {"$schema": SCHEMA_DRAFT, "title": "vecillus style", "type": "object",
            "properties": _style_sections(), "additionalProperties": False}


def _overrides_schema(sections: Mapping[str, Any]) -> dict[str, Any]:
    """Style overrides as scene files give them: {"section.key": value} or nested mappings,
    each key referring to its definition in the scene schema's `$defs`."""
    dotted: dict[str, Any] = {}
    nested: dict[str, Any] = {}
    for section, body in sections.items():
        if section == "description":
            continue
        nested[section] = {"$ref": f"#/$defs/style/{section}"}
        for key in body["properties"]:
            dotted[f"{section}.{key}"] = {"$ref": f"#/$defs/style/{section}/properties/{key}"}
    return {"type": "object", "properties": {**dotted, **nested}, "additionalProperties": False}


def scene_schema() -> dict[str, Any]:
    """The JSON Schema of a scene file: parts, camera, light, style, page, labels, section and explode."""
    from vecillus.explode import explode_schema
    from vecillus.style import PageStyle as StylePage
    margin = next(f for f in dataclasses.fields(StylePage) if f.name == "margin")
    camera = {f.name: field_schema(f) for f in FIELDS if f.section == "camera"}
    material = {"type": "object", "required": ["type"], "oneOf": [
        {"properties": {"type": {"const": "matte"}, "color": _COLOR}, "additionalProperties": False},
        {"properties": {"type": {"const": "metal"}, "color": _COLOR, "axis": _VECTOR},
         "additionalProperties": False}]}
    matrix = {"type": "array", "minItems": 4, "maxItems": 4,
              "items": {"type": "array", "items": _NUMBER, "minItems": 4, "maxItems": 4}}
    part = {"type": "object", "required": ["mesh"], "additionalProperties": False, "properties": {
        "name": {"type": ["string", "integer"], "description": "unique part name (default: the mesh file's stem)"},
        "mesh": {"type": "string", "description": "mesh file, relative to the scene file"},
        "translate": _VECTOR, "rotate": {**_VECTOR, "description": "degrees about X, then Y, then Z (fixed axes)"},
        "scale": {"oneOf": [_NUMBER, _VECTOR]}, "matrix": {**matrix, "description": "4x4 affine, column vectors"},
        "material": material}}
    style_name = {"type": "string", "description": FIELD["style"].help}
    sections = _style_sections()
    from vecillus.callouts import labels_schema
    return {"$schema": SCHEMA_DRAFT, "title": "vecillus scene", "type": "object", "required": ["parts"], "additionalProperties": False,
            "properties": {
                "description": {"type": "string"},
                "parts": {"type": "array", "minItems": 1, "items": part},
                "camera": {"type": "object", "properties": camera, "additionalProperties": False},
                "camera_in": {"type": "string", "description": FIELD["camera_in"].help
                              + ", relative to the scene file; instead of camera"},
                "light": {"type": "object", "additionalProperties": False,
                          "properties": {"direction": {**_VECTOR, "description": "view space"}}},
                "style": {"oneOf": [style_name, {"type": "object", "additionalProperties": False, "properties": {
                    "name": style_name, "set": _overrides_schema(sections)}}]},
                "page": {"type": "object", "additionalProperties": False, "properties": {
                    "size": field_schema(FIELD["size"]), "dpi": field_schema(FIELD["dpi"]),
                    "margin": {**_style_key_schema(margin.metadata), "default": margin.default}}},
                "labels": labels_schema(),
                "section": {"type": "object", "required": ["plane"], "additionalProperties": False, "properties": {
                    "plane": {"type": "array", "items": _NUMBER, "minItems": 4, "maxItems": 4,
                              "description": "[a, b, c, d]: cut by a x + b y + c z + d = 0 (world coordinates), "
                                             "keeping the side where it is <= 0"}}},
                "explode": explode_schema(),
            },
            "$defs": {"style": {k: v for k, v in sections.items() if k != "description"}}}


SCHEMAS = {"style": style_schema, "scene": scene_schema}
