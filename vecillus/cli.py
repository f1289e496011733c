"""Command line: a thin skin over the library. Bad input -> one line on stderr, exit 2."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Sequence

from vecillus.errors import VecillusError, front_end, warnings_kept
from vecillus.spec import FIELD, SCHEMAS, RenderSpec, cli_choices, cli_help
from vecillus.names import printable


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse would print the usage too)
        self.exit(2, f"vecillus: error: {printable(message)} (see 'vecillus --help')\n")


def _text(value):
    """A text option's value: an empty one is refused, never read as "not given"."""
    if not value.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return value


def _version():
    from vecillus import __version__
    return __version__


def _parser():
    p = _Parser(prog="vecillus", description="Exact vector technical illustrations of 3D meshes "
                                "(Gooch et al., SIGGRAPH 1998).")
    p.add_argument("--version", action="version", version=f"vecillus {_version()}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a mesh to SVG, PDF or PNG")
    r.add_argument("mesh", nargs="?", type=_text, help=cli_help("mesh"))
    r.add_argument("-o", "--output", type=_text, help="output file, .svg/.pdf/.png (default: MESH-STEM.svg)")
    r.add_argument("--style", type=_text, help=cli_help("style"))
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a style setting, e.g. --set shading.b=0.55 (repeatable)")
    _spec_options(r)
    r.add_argument("--face-ids", action="store_true", help=cli_help("face_ids"))
    r.add_argument("--camera-out", metavar="FILE.json", type=_text, help="write the camera as JSON (mvp, width, height; and all --camera-in needs to reuse it)")
    r.add_argument("-f", "--force", "--replace-read-only", dest="force", action="store_true",
                   help="replace output files that are read-only (refused otherwise, as cp does)")
    r.add_argument("-q", "--quiet", action="store_true", help="no warnings")
    sub.add_parser("styles", help="list the bundled styles")
    sc = sub.add_parser("schema", help="print the JSON Schema of style or scene files (for editors)")
    sc.add_argument("kind", choices=sorted(SCHEMAS), help="which files: style or scene")
    b = sub.add_parser("build", help="build the figures of a manifest (parallel, incremental)",
                       description="Render every figure of a YAML manifest; unchanged figures "
                       "are skipped (cache: .vecillus-cache.json beside the manifest).")
    b.add_argument("manifest", type=_text, help="manifest file (YAML) listing the figures")
    b.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                   help="parallel worker processes (default: the number of CPUs)")
    b.add_argument("--scheduler", metavar="tcp://HOST:PORT", type=_text,
                   help="build on this dask.distributed scheduler instead (needs vecillus[dask])")
    b.add_argument("--force", action="store_true",
                   help="rebuild every figure, even if up to date (read-only outputs are still refused)")
    b.add_argument("--replace-read-only", action="store_true",
                   help="replace output files that are read-only (refused otherwise, as cp does)")
    b.add_argument("-q", "--quiet", action="store_true", help="no warnings")
    return p


def _spec_options(r):
    """The camera, page and visibility options, from the spec's table (vecillus.spec.FIELDS).

    None is "not given": a scene file's own settings give way to exactly the options given."""
    for key in ("view", "azimuth", "elevation", "perspective", "distance", "up", "size",
                "drawing_scale", "units", "camera_in"):
        f = FIELD[key]
        kw = {"type": float} if f.kind == "number" else {"type": _text}
        choices = cli_choices(key)
        if choices:
            kw = {"choices": choices}
        if f.metavar:
            kw["metavar"] = f.metavar
        r.add_argument("--" + key.replace("_", "-"), help=cli_help(key), **kw)
    r.add_argument("--scale", type=float, help=cli_help("scale"))
    r.add_argument("--dpi", type=float, help=cli_help("dpi"))
    # exact is the only mode; the option is still accepted (checked) so old scripts keep working
    r.add_argument("--visibility", help=argparse.SUPPRESS)


def _spec(args):
    """The RenderSpec of `vecillus render`'s options (the values given; their messages name --view)."""
    return RenderSpec.of(
        rules=False, mesh=args.mesh, style=args.style, view=args.view, size=args.size,
        perspective=args.perspective, azimuth=args.azimuth, elevation=args.elevation,
        distance=args.distance, up=args.up, overrides=args.set or None,
        face_ids=args.face_ids or None, visibility=args.visibility, scale=args.scale,
        drawing_scale=args.drawing_scale, units=args.units, camera_in=args.camera_in, dpi=args.dpi)


def _render(args):
    progress = None
    if not args.quiet and sys.stderr.isatty():  # one progress line, if the render takes a while
        from vecillus.progress import Progress
        progress = Progress(sys.stderr)
    try:
        return _render_with(args, progress)
    finally:
        if progress is not None:
            progress.close()  # erased: nothing is left before an error or the next prompt


def _render_with(args, progress):
    import vecillus
    from vecillus import export

    spec = _spec(args)
    mesh = args.mesh
    out = args.output or (Path(mesh).stem if mesh else "demo") + ".svg"
    out, _ = export.check_output_path(out, args.force, "--force")
    cam_out = None
    if args.camera_out:
        cam_out = Path(args.camera_out)
        if cam_out.suffix.lower() != ".json":
            raise VecillusError(cam_out, "camera file must end in .json")
        export.check_target(cam_out, args.force, "--force")
    suffix = out.suffix.lower()
    if progress is not None:
        progress.expect("svg", *([suffix[1:]] if suffix != ".svg" else []))
    from vecillus import scenefile
    with warnings_kept():  # printed below, once each, as `vecillus: warning:` lines
        if scenefile.is_scene(mesh):  # a scene file: parts, transforms, materials (README "Scene files")
            ill = scenefile.render_scene(mesh, spec, progress=progress)
        else:
            spec.check_rules()
            ill = vecillus.render(spec, progress=progress)
    if not args.quiet:
        if progress is not None and ill.warnings:
            progress.clear()
        for w in ill.warnings:
            print(f"vecillus: warning: {w}", file=sys.stderr)
    png = suffix == ".png"
    scale, dpi = ill.png_resolution(spec.scale if "scale" in spec.given else None)
    if png:
        export.check_png_size(out, ill.width, ill.height, scale)
    svg = _stage(progress, "svg", ill.to_svg, scale if png else 1.0)
    if suffix == ".svg":
        data = export.encode(svg, suffix, scale)
    else:
        data = _stage(progress, suffix[1:], export.encode, svg, suffix, scale, dpi if png else None)
    files = [(out, data)]
    if cam_out:
        files.append((cam_out, (json.dumps(ill.camera.to_json(), indent=1) + "\n").encode()))
    export.write_all(files, args.force, "--force")  # all of them or none
    return 0


def _stage(progress, name, fn, *args):
    if progress is None:
        return fn(*args)
    progress.start(name)
    out = fn(*args)
    progress.end(name)
    return out


def _build(args):
    from vecillus.build import run  # only here: a render need not import it (start-up)
    return run(args)


def _schema(args):
    print(json.dumps(SCHEMAS[args.kind](), indent=2))
    return 0


def _styles(_args):
    from vecillus.style import available_styles
    for name, desc in available_styles():
        print(f"{name:28s} {desc}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; exit 0 (1: a build with failed figures), 2 for bad input, and
    128 + N for signal N (SIGINT 130, SIGTERM 143, SIGHUP 129) after cleaning up."""
    from vecillus.interrupt import handle_signals, exit_code, signal_name
    if not sys.warnoptions:  # stderr carries vecillus's own lines only (`python -W ...` still shows them)
        warnings.simplefilter("ignore")
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0)
    try:
        with handle_signals(), front_end("cli"):
            return {"render": _render, "styles": _styles, "schema": _schema, "build": _build}[args.command](args)
    except VecillusError as e:
        print(f"vecillus: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # also vecillus.interrupt.Interrupted (SIGTERM, SIGHUP)
        code = exit_code(e)
        print(f"vecillus: interrupted ({signal_name(code - 128)})", file=sys.stderr)
        return code
    except MemoryError:
        print("vecillus: error: out of memory", file=sys.stderr)
        return 2
