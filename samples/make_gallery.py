"""Regenerate the gallery of the paper's Figures 3-11 (issue 3), byte-identically.

    python samples/make_gallery.py                    # samples/gallery/ and samples/README.md
    python samples/make_gallery.py --only fig07       # one figure (the page is rewritten too)
    python samples/make_gallery.py --quick --out DIR  # 200x150 previews of coarse models, DIR/README.md

It needs the `gallery` extra (`pip install -e '.[gallery]'`: pyoxipng, pinned, since the PNG
bytes depend on its version).

Every figure is one `vecillus.render(...)` call on a bundled model (samples/models/, made by
make_models.py) saved as SVG and PNG with `ill.save`; Figure 9 is a 2x7 grid of spheres,
each sphere its own render, composed into one SVG (each sphere a nested <svg> with x/y, its
ids prefixed) and one PNG (the spheres' PNGs pasted with Pillow). The page that shows them,
README.md, is written from the same table of figures and from the styles themselves
(`vecillus.style.load_style`), so its parameters are the ones that were rendered.
Nothing depends on the clock or on the order work finishes in: same code, same bytes.

What the repository keeps of the output is small: every PNG (800x600, web-sized, recompressed
losslessly with oxipng, so the pixels are cairo's), and only the SVGs of the figures named in
COMMITTED_SVG (the smallest ones, to show the vector output). The other SVGs take 1-6 MB
each; samples/gallery/.gitignore ignores them, and this script writes them on demand into the
same paths, so a regeneration leaves the tree clean. The page links an image to its SVG where
the SVG is committed, and otherwise says which command writes it.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import re
import shlex
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run from a checkout without installing
sys.path.insert(0, str(HERE))

import vecillus  # noqa: E402
import vecillus.export  # noqa: E402
from vecillus.errors import VecillusError  # noqa: E402
from vecillus.style import apply_overrides, load_style  # noqa: E402

MODELS = HERE / "models"
GALLERY = HERE / "gallery"
README = HERE / "README.md"
FALLBACK = "gooch"
# The figures whose SVG is committed (the two smallest: lines only, and gradient fills); keep
# samples/gallery/.gitignore in step (tests/test_gallery.py checks both).
COMMITTED_SVG = ("fig04", "fig11d")

# The page of every figure: white, like the paper's (the styles leave it transparent).
PAGE = {"page.background": [1.0, 1.0, 1.0]}
# Settings a figure wants but that an older library may not know: dropped with a warning.
OPTIONAL = {"shading.smooth": True}

CLAW_VIEW = {"azimuth": 20.0, "elevation": 30.0}
SHAFT_VIEW = {"azimuth": 35.0, "elevation": 25.0}
SPHERE_VIEW = {"view": "front"}

# Figure 9: the paper's row starts with violet and ends with white (its caption).
SPHERES = [("violet", (0.45, 0.1, 0.75)), ("blue", (0.1, 0.25, 0.85)), ("green", (0.1, 0.6, 0.2)),
           ("yellow", (0.9, 0.8, 0.1)), ("orange", (0.95, 0.5, 0.1)), ("red", (0.8, 0.1, 0.1)),
           ("white", (1.0, 1.0, 1.0))]
SHAFT_GREY = [0.8, 0.8, 0.82]  # Figure 10a: a light grey, so that the lit side shows
SHAFT_COLOR = [0.85, 0.15, 0.1]  # Figure 11: a red part (Figure 2 shows the tone of pure red)


@dataclasses.dataclass(frozen=True)
class Figure:
    key: str  # file stem prefix and --only name, e.g. "fig07"
    stem: str  # file stem, e.g. "fig07_gooch"
    label: str  # "Figure 7"
    model: str  # "claw", "shaft", "sphere"
    style: str
    overrides: tuple = ()  # ((key, value), ...) the figure needs
    optional: tuple = tuple(OPTIONAL.items())
    view: tuple = ()
    text: str = ""


def _fig(key, name, label, model, style, view, text, overrides=None, optional=True):
    return Figure(key=key, stem=f"{key}_{name}", label=label, model=model, style=style,
                  overrides=tuple((overrides or {}).items()),
                  optional=tuple(OPTIONAL.items()) if optional else (), view=tuple(view.items()),
                  text=" ".join(text.split()))


FIGURES = [
    _fig("fig03", "diffuse", "Figure 3", "claw", "diffuse", CLAW_VIEW, """
        Equation 1 with k_d = 1 and k_a = 0: everything facing away from the light is black, so
        the toes and small claws in shadow lose their shape, and the lit side washes toward white,
        where a white highlight could not show; edge lines added here would vanish in the black."""),
    _fig("fig04", "lines", "Figure 4", "claw", "lines", CLAW_VIEW, """
        Highlights and edge lines only, no shading: the silhouettes divide the toes and claws from
        each other and the white highlight shapes give the direction of the light, but the surface
        between the lines looks flat."""),
    _fig("fig05", "phong", "Figure 5", "claw", "phong", CLAW_VIEW, """
        Phong shading with hand-tuned k_d = 0.5 and k_a = 0.1, edge lines and highlights: both are
        now visible, but the regions facing away from the light are the constant dark grey
        k_d k_a, so the small claws underneath show no shape and their silhouettes are hard to
        see against them."""),
    _fig("fig06", "tone-constant-luminance", "Figure 6", "claw", "tone-constant-luminance", CLAW_VIEW, """
        A cool-to-warm hue shift with (nearly) constant luminance: edge lines and highlights are
        clearly visible and the claws in the shaded part show a little shape, but without a
        luminance shift the depth cue is subtle and the colours look unnatural."""),
    _fig("fig07", "gooch", "Figure 7", "claw", "gooch", CLAW_VIEW, """
        The paper's tone model, Equations 2-3 with b = 0.4, y = 0.4, alpha = 0.2, beta = 0.6:
        luminance and hue shift together, so the black edge lines stay visible in the cool dark
        regions, the white highlights in the warm light ones, and the ridges and growth bands of
        the claws in the shadowed region remain readable."""),
    _fig("fig08", "gooch-fig8", "Figure 8", "claw", "gooch-fig8", CLAW_VIEW, """
        The same model with b = 0.55, y = 0.3, alpha = 0.25, beta = 0.5: a stronger blue, a weaker
        yellow and a different share of the object colour change the look but not what can be
        seen, which shows the exact values are not crucial."""),
    _fig("fig10a", "phong", "Figure 10a", "shaft", "phong", SHAFT_VIEW, """
        The milled shaft Phong-shaded in a light grey, with highlights and edge lines: it looks
        like plastic rather than metal, and its dark side swallows the silhouette lines.""", {"shading.color": SHAFT_GREY}),
    _fig("fig10b", "metal", "Figure 10b", "shaft", "metal", SHAFT_VIEW, """
        Metal shading of Section 4.3 without edge lines: twenty stripes of random intensity in
        [0, 0.5], the one nearest the light white, interpolated between their centres and laid
        across the shaft's axis so that the streaks run along it, as on a turned part."""),
    _fig("fig10c", "metal-lines", "Figure 10c", "shaft", "metal-lines", SHAFT_VIEW, """
        The same metal shading with edge lines: the silhouettes and the creases at the chamfers and
        the groove separate the steps of the shaft."""),
    _fig("fig10d", "metal-warm", "Figure 10d", "shaft", "metal-warm", SHAFT_VIEW, """
        Metal shading with a cool-to-warm shift: less convincing as metal than 10c but consistent
        with the matte tone model, for a picture that shows both."""),
    _fig("fig11a", "phong", "Figure 11a", "shaft", "phong", SHAFT_VIEW, """
        Phong shading of a coloured part: the hue is kept on the lit side, but the dark side turns
        a near-black red on which the edge lines are lost.""", {"shading.color": SHAFT_COLOR}),
    _fig("fig11b", "gooch-nolines", "Figure 11b", "shaft", "gooch", SHAFT_VIEW, """
        The tone model with highlights and the cool-to-warm shift but no edge lines: the shape
        reads from shading alone, and the part keeps its hue (k_d is red; its warm side turns
        orange, as the paper's Figure 2 shows for a pure red object).""",
         {"shading.color": SHAFT_COLOR, "lines.enabled": False}),
    _fig("fig11c", "gooch", "Figure 11c", "shaft", "gooch", SHAFT_VIEW, """
        The tone model with edge lines, highlights and the cool-to-warm shift: lines visible all
        round, highlights visible on the warm side.""", {"shading.color": SHAFT_COLOR}),
    _fig("fig11d", "phong-approx", "Figure 11d", "shaft", "phong-approx", SHAFT_VIEW, """
        The approximation of Section 4.4 with ordinary Phong lighting: two coloured lights at l and
        -l over an ambient term on a white object, with edge lines; equal to Figure 11c wherever
        no channel clamps, without the highlight.""", {"shading.color": SHAFT_COLOR}),
]
GRID = Figure(key="fig09", stem="fig09_spheres", label="Figure 9", model="sphere", style="phong gooch",
              view=tuple(SPHERE_VIEW.items()), text=" ".join("""
    Top row: Phong-shaded coloured spheres with edge lines and highlights; bottom row: the same
    colours with the hue and luminance shift. On the Phong violet sphere (first) the silhouette
    is lost in the dark side and on the Phong white sphere (last) the highlight vanishes in the
    lit side; both are visible in the tone-shaded row, whose spheres keep their colour names.""".split()))
GRID_ROWS = ("phong", "gooch")
ALL = sorted([*FIGURES, GRID], key=lambda f: (int(re.sub(r"\D", "", f.key[3:5])), f.key))


# ---------------------------------------------------------------------------------------------
# models


def model_paths():
    return {m: MODELS / f"{m}.ply" for m in ("claw", "shaft", "sphere")}


_CACHE = {}


def load_model(name, quick):
    """The bundled model (a path), or in quick mode a coarse in-memory version of it."""
    if not quick:
        path = model_paths()[name]
        if not path.exists():
            raise SystemExit(f"make_gallery: {path} is missing; run python samples/make_models.py")
        return path
    if name not in _CACHE:
        import make_models
        _CACHE[name] = {"claw": lambda: make_models.claw(detail=0.35),
                        "shaft": lambda: make_models.shaft(sections=32),
                        "sphere": lambda: make_models.sphere(subdivisions=1)}[name]()
    return _CACHE[name]


def face_count(name, quick):
    import trimesh
    m = load_model(name, quick)
    if isinstance(m, Path):
        m = trimesh.load(m, force="mesh", process=False)
    return len(m.faces)


# ---------------------------------------------------------------------------------------------
# styles: fallback for a style that does not exist yet, optional settings dropped if unknown


def resolve(style, overrides, optional, warn=print):
    """(style name used, overrides dict) with missing styles and unknown optional keys handled."""
    used = style
    try:
        load_style(style)
    except VecillusError:
        warn(f"make_gallery: warning: style '{style}' does not exist yet; using '{FALLBACK}'")
        used = FALLBACK
    base = apply_overrides(load_style(used), dict(overrides))
    ov = dict(overrides)
    for k, v in optional:
        try:
            apply_overrides(base, {k: v})
            ov[k] = v
        except VecillusError:
            warn(f"make_gallery: warning: style setting '{k}' is unknown to this vecillus; dropped")
    ov.update(PAGE)
    return used, ov


# ---------------------------------------------------------------------------------------------
# rendering (one task per figure, or per sphere of Figure 9; run in worker processes)


def _render(model, style, overrides, view, size, quick):
    return vecillus.render(load_model(model, quick), style=style, overrides=overrides, size=size, **dict(view))


def optimise_png(data):
    """The same image as a smaller PNG: oxipng's lossless recompression (default level), which
    keeps every pixel and gives the same bytes for the same input."""
    import oxipng
    return oxipng.optimize_from_memory(data)


def render_figure(fig, out, size, quick):
    used, ov = resolve(fig.style, fig.overrides, fig.optional, warn=lambda m: None)
    ill = _render(fig.model, used, ov, fig.view, size, quick)
    ill.save(out / f"{fig.stem}.svg")
    png = out / f"{fig.stem}.png"
    ill.save(png)
    vecillus.export.write_atomic(png, optimise_png(png.read_bytes()))
    return fig.stem


def render_sphere(row, col, size, quick, tmp):
    style = GRID_ROWS[row]
    used, ov = resolve(style, {"shading.color": list(SPHERES[col][1])}.items(), GRID.optional,
                       warn=lambda m: None)
    ill = _render("sphere", used, ov, GRID.view, size, quick)
    png = Path(tmp) / f"sphere-{row}-{col}.png"
    ill.save(png)
    return row, col, ill.to_svg(), png.read_bytes()


def nest_svg(text, prefix, x, y):
    """An SVG document as a nested <svg> element at (x, y) with every id prefixed."""
    text = re.sub(r"^<\?xml[^>]*\?>\s*", "", text)
    text = re.sub(r'\bid="([^"]+)"', rf'id="{prefix}\1"', text)
    text = re.sub(r"url\(#([^)]+)\)", rf"url(#{prefix}\1)", text)
    text = re.sub(r'href="#([^"]+)"', rf'href="#{prefix}\1"', text)
    return re.sub(r"^<svg\b", f'<svg x="{x}" y="{y}"', text, count=1)


def compose_grid(tiles, tile, out):
    """Figure 9: tiles[(row, col)] = (svg text, png bytes) -> one SVG and one PNG."""
    from PIL import Image
    import vecillus.export

    rows, cols = len(GRID_ROWS), len(SPHERES)
    w, h = tile
    W, H = cols * w, rows * h
    body = [nest_svg(tiles[r, c][0], f"r{r}c{c}-", c * w, r * h) for r in range(rows) for c in range(cols)]
    svg = (f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
           f'version="1.1" width="{W}" height="{H}" viewBox="0 0 {W} {H}" class="vecillus-grid">'
           f'<rect width="{W}" height="{H}" fill="#ffffff"/>' + "".join(body) + "</svg>\n")
    vecillus.export.write_atomic(out / f"{GRID.stem}.svg", svg.encode("utf-8"))
    canvas = Image.new("RGBA", (W, H), (255, 255, 255, 255))
    for (r, c), (_, png) in sorted(tiles.items()):
        im = Image.open(io.BytesIO(png)).convert("RGBA")
        canvas.alpha_composite(im, (c * w, r * h))
    buf = io.BytesIO()
    canvas.convert("RGB").save(buf, format="PNG")
    vecillus.export.write_atomic(out / f"{GRID.stem}.png", optimise_png(buf.getvalue()))


# ---------------------------------------------------------------------------------------------
# the page


_NAMES = {"color": "k_d", "ambient": "k_a", "alpha": "α", "beta": "β"}
_MODEL_KEYS = {"gooch": ("color", "b", "y", "alpha", "beta"), "two-light": ("color", "b", "y", "alpha", "beta"),
               "phong": ("color", "ambient"), "constant": ("color",), "metal": ()}
_KNOWN = {"model", "smooth", "color", "b", "y", "alpha", "beta", "ambient"}


def _val(v):
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(_val(c) for c in v) + ")"
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _kv(section, keys):
    return ", ".join(f"{_NAMES.get(k, k)} = {_val(getattr(section, k))}" for k in keys)


def describe(style, skip=()):
    """The style's parameters that matter for its model, as one Markdown line."""
    sh = style.shading
    fields = [f.name for f in dataclasses.fields(sh)]
    keys = list(_MODEL_KEYS.get(sh.model, [k for k in fields if k != "model"]))
    metal = getattr(style, "metal", None)
    if sh.model == "metal" and metal is not None and getattr(metal, "warm", 0) > 0:
        keys += ["color", "b", "y", "alpha", "beta"]
    keys += [k for k in fields if k not in _KNOWN and k not in keys]  # settings added later
    keys = [k for k in keys if k not in skip]
    out = [f"model {sh.model}" + (", smooth" if getattr(sh, "smooth", False) else ", flat"),
           _kv(sh, keys)]
    if sh.model == "metal" and metal is not None:
        out.append("stripes: " + _kv(metal, [f.name for f in dataclasses.fields(metal)]))
    hl = style.highlight
    if hl.enabled:
        hk = ["exponent", "strength"] + (["threshold"] if getattr(hl, "mode", "") == "shape" else [])
        out.append(f"highlights ({getattr(hl, 'mode', 'blend')}): " + _kv(hl, hk))
    else:
        out.append("no highlights")
    ln = style.lines
    out.append(f"edge lines, crease angle {ln.crease_angle:g}°" if ln.enabled else "no edge lines")
    out.append(f"light {_val(style.light.direction)} (view space)")
    return "; ".join(p for p in out if p)


def _cli(fig, used, ov, model_rel):
    args = ["vecillus", "render", model_rel, "-o", f"{fig.stem}.svg", "--style", used]
    for k, v in fig.view:
        args += [f"--{k}", _val(v) if not isinstance(v, str) else v]
    for k, v in ov.items():
        if isinstance(v, (list, tuple)):
            v = "[" + ",".join(f"{c:g}" for c in v) + "]"
        elif isinstance(v, bool):
            v = "true" if v else "false"
        args += ["--set", f"{k}={v}"]
    return " ".join(shlex.quote(a) for a in args)


def _labels(keys):
    """The labels of the figures with these keys, in page order ("Figure 4", ...)."""
    return [f.label for f in ALL if f.key in keys]


def _and(items):
    """'a, b and c'."""
    return ", ".join(items[:-1]) + " and " + items[-1] if len(items) > 1 else "".join(items)


def page(out, readme, quick):
    rel = os.path.relpath(out, readme.parent)
    link = (lambda name: name) if rel == "." else (lambda name: f"{rel}/{name}")
    models_rel = os.path.relpath(MODELS, HERE.parent)
    inside = HERE == readme.parent or HERE in readme.parent.parents
    licence = os.path.relpath(MODELS / "LICENSE.md", readme.parent) if inside else None
    notes = []

    def note(msg):
        notes.append(msg)

    L = ["# Gallery: the paper's Figures 3-11",
         "",
         "Generated by `samples/make_gallery.py` (do not edit by hand): every image below is one",
         "`vecillus.render(...)` call on a model from `samples/models/` (generated by",
         "`samples/make_models.py`, CC0: see " + (f"[models/LICENSE.md]({licence})" if licence else
                                                  "`samples/models/LICENSE.md`") + "), saved as SVG and PNG. The",
         "figure numbers are those of Gooch, Gooch, Shirley & Cohen, *A Non-Photorealistic Lighting",
         "Model for Automatic Technical Illustration*, SIGGRAPH 1998; the parameters are read from",
         "the styles in `styles/` when the page is written. The PNGs are in the repository, and so",
         f"are the SVGs of {_and(_labels(COMMITTED_SVG))} (click those images for them); every other",
         "SVG takes 1 MB or more, so it is not committed: the command under each figure writes it",
         "next to the PNG.",
         "",
         "Regenerate everything (same bytes every run):",
         "",
         "    python samples/make_models.py   # the models (only if make_models.py changed)",
         "    python samples/make_gallery.py",
         ""]
    if quick:
        L += ["**Quick preview** (`--quick`): small pages and coarse versions of the models.", ""]
    L += ["| model | faces | used for |", "|---|---|---|"]
    uses = {"claw": "Figures 3-8: a three-toed clawed foot standing in for the paper's dinosaur claw",
            "sphere": "Figure 9: the same sphere in seven colours",
            "shaft": "Figures 10-11: a milled stepped shaft with fillets, chamfers and a groove"}
    for m in ("claw", "sphere", "shaft"):
        L.append(f"| `{models_rel}/{m}.ply` | {face_count(m, quick)} | {uses[m]} |")
    L += ["", "Figures 3-8 view the foot from azimuth 20°, elevation 30°; Figures 10-11 the shaft from",
          "azimuth 35°, elevation 25°. Every page has a white background (`page.background`), like the",
          "paper's.", ""]
    for fig in ALL:
        L += [f"## {fig.label}", ""]
        png, svg = link(f"{fig.stem}.png"), link(f"{fig.stem}.svg")
        img = f'<img src="{png}" width="480" alt="{fig.label}">'
        regen = f"`python samples/make_gallery.py --only {fig.key}`"
        if fig.key in COMMITTED_SVG:
            img = f'<a href="{svg}">{img}</a>'
            vector = f"SVG: [{fig.stem}.svg]({svg})."
        else:
            vector = f"SVG: not committed (1 MB or more); {regen} writes `{svg}`."
        if fig is GRID:
            rows = []
            for row in GRID_ROWS:
                used, ov = resolve(row, {"shading.color": [1.0, 1.0, 1.0]}.items(), GRID.optional, warn=note)
                st = apply_overrides(load_style(used), ov)
                rows.append(f"{'top' if row == GRID_ROWS[0] else 'bottom'} row: style `{used}`"
                            + (f" (**fallback** for `{row}`)" if used != row else "") + f": {describe(st, skip=('color',))}")
            colours = ", ".join(f"{n} {_val(c)}" for n, c in SPHERES)
            cells = [f"**{fig.label}**: {fig.text}", *rows,
                     f"k_d per sphere (`overrides={{\"shading.color\": [r, g, b]}}`), left to right: {colours}",
                     f"Each sphere is its own render of `{models_rel}/sphere.ply` (view front); the SVG nests "
                     "the fourteen SVGs, the PNG pastes their PNGs.",
                     vector, f"Regenerate: {regen}"]
        else:
            used, ov = resolve(fig.style, fig.overrides, fig.optional, warn=note)
            st = apply_overrides(load_style(used), ov)
            extra = "".join(f", `{k}` = {_val(v)}" for k, v in fig.overrides)
            cells = [f"**{fig.label}**: {fig.text}",
                     f"Style `{used}`" + (f" (**fallback**: `{fig.style}` does not exist yet)" if used != fig.style
                                          else "") + (f", overrides{extra[1:]}" if extra else "") + ".",
                     f"Parameters: {describe(st)}.", vector,
                     f"Regenerate: {regen}, or alone: `{_cli(fig, used, ov, f'{models_rel}/{fig.model}.ply')}`"]
        L += ["<table><tr><td>" + img + "</td><td>", "", "<br>\n".join(cells), "", "</td></tr></table>", ""]
    technical = os.path.relpath(HERE / "technical" / "README.md", readme.parent) if inside else None
    L += ["## Technical drawings", "",
          "Hidden-line drawings of a CAD part, with the style `hidden-lines` (white faces, solid",
          "visible edges, dashed hidden edges under them, as ISO 128 drawings are made). This script",
          "does not make them: " + (f"[technical/]({technical})" if technical else "`samples/technical/`")
          + " shows them, with their commands and what was checked.",
          "The part is `featuretype.STL` from the `models/` folder of the trimesh repository (MIT",
          "licence). The isometric view:",
          "",
          "    vecillus render featuretype.STL -o featuretype_hidden.svg --style hidden-lines --set 'page.background=[1,1,1]'",
          ""]
    if notes:
        L += ["## Notes", "", *[f"- {n.replace('make_gallery: warning: ', '')}" for n in dict.fromkeys(notes)], ""]
    return "\n".join(L).rstrip() + "\n"


# ---------------------------------------------------------------------------------------------


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=GALLERY, help="gallery folder (default samples/gallery)")
    ap.add_argument("--readme", type=Path, help="the page (default samples/README.md, or OUT/README.md with --out)")
    ap.add_argument("--quick", action="store_true", help="200x150 pages and coarse models, for tests")
    ap.add_argument("--only", action="append", metavar="FIG", help="render only this figure, e.g. fig07 (repeatable)")
    ap.add_argument("-j", "--jobs", type=int, default=min(4, os.cpu_count() or 1), help="worker processes")
    a = ap.parse_args(argv)
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    readme = (a.readme or (README if out == GALLERY.resolve() else out / "README.md")).resolve()
    size, tile = ("200x150", (48, 48)) if a.quick else ("800x600", (160, 160))
    keys = {f.key for f in ALL}
    only = set(a.only or keys)
    if only - keys:
        ap.error(f"unknown figure {sorted(only - keys)}; figures: {', '.join(f.key for f in ALL)}")
    try:
        import oxipng  # noqa: F401  (used by the workers: fail here, once, with the fix)
    except ImportError:
        raise SystemExit("make_gallery: pyoxipng is missing; pip install -e '.[gallery]'") from None
    # warnings once, in figure order
    for fig in ALL:
        if fig.key in only:
            for style in (GRID_ROWS if fig is GRID else (fig.style,)):
                resolve(style, fig.overrides, fig.optional)
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(max(1, a.jobs)) as pool:
        jobs = [pool.submit(render_figure, f, out, size, a.quick) for f in FIGURES if f.key in only]
        tiles = []
        if GRID.key in only:
            tiles = [pool.submit(render_sphere, r, c, f"{tile[0]}x{tile[1]}", a.quick, tmp)
                     for r in range(len(GRID_ROWS)) for c in range(len(SPHERES))]
        for j in jobs:
            print(f"{out.name}/{j.result()}.svg, .png")
        if tiles:
            compose_grid({(r, c): (s, p) for r, c, s, p in (t.result() for t in tiles)}, tile, out)
            print(f"{out.name}/{GRID.stem}.svg, .png")
    text = page(out, readme, a.quick)
    vecillus.export.write_atomic(readme, text.encode("utf-8"))
    print(readme)


if __name__ == "__main__":
    main()
