"""Sphinx extension: `.. vecillus:: part.stl` renders a figure while the docs are built.

    extensions = ["vecillus.sphinx"]

    .. vecillus:: parts/bushing.stl      (or a scene .yaml; relative to the document)
       :style: gooch                     (a bundled name or a .yaml path, as the mesh)
       :view: iso
       :size: 120mmx90mm
       :caption: The flanged bushing.
       :name: fig-bushing                (a target: :numref:`fig-bushing`)
       :alt: Isometric drawing of the bushing

Also `:azimuth:`, `:elevation:` and `:perspective:` (degrees), `:up:` (z or y) and `:set:`
(style overrides, SECTION.KEY=VALUE, one a line), checked by the render spec's table
(vecillus.spec) as every front end's are. `:align:`, `:width:`, `:alt:`, `:class:`,
`:name:` and `:caption:` place the picture as docutils' `figure` and sphinx.ext.graphviz's
directive do: with a caption the result is a figure node (numbered with `numfig`, reached
by `:numref:` through `:name:`, aligned by `:align:`), the image inside it carrying the
width, alt text and classes; without one it is a bare image with all of them.

HTML builders get an SVG, LaTeX builders a PDF, others a PNG. The rendered file is stored
under a name that is the figure's `vecillus.build.figure_key` (the same hash as batch
builds: mesh bytes, scene and style texts, settings, version) in `vecillus_cache_dir`
(default: `<doctreedir>/vecillus`, outside the source tree; for a plain `sphinx-build` that
is inside the output folder), and handed to Sphinx as an ordinary image, so Sphinx copies it
to `_images/` (HTML) or beside the .tex (LaTeX). A figure whose key is already there is not
rendered again. The mesh, scene and style files are noted as dependencies, so editing one
re-reads the documents using it.

A mesh's warnings (dropped faces, a camera inside a part) go to Sphinx's log at the
directive's line, as `WARNING: vecillus: ...` of type `vecillus.mesh` (so
`suppress_warnings = ["vecillus.mesh"]` silences them); they are kept beside the cached
file and reported again when a later build takes the figure from the cache, so that `-W`
fails every build of a flawed figure, not only the first. Errors (a bad option, a missing
file) are reported at the directive's line and the figure is left out; the build goes on.

Paths are taken as Sphinx takes its own: relative to the document, or, starting with `/`,
relative to the source folder (for the mesh or scene and for `:style:` alike). Documentation
sources are not trusted: every file a figure reads (the mesh or scene, the style, a scene's
part meshes and style) must lie inside the source folder, symlinks resolved, or inside a
folder listed in `vecillus_allowed_paths` in conf.py (default `[]`; relative entries are
relative to the folder of conf.py, as for Sphinx's own path settings). A figure that names a
file elsewhere is reported as an error at its line and left out; the build goes on.

The extension is safe for parallel reading and writing (`sphinx-build -j N`): it keeps no
module state; what it notes per build lives in the environment and is merged from the
reading processes (`env-merge-info`), and cached files are written atomically under names
that are their content's hash, so two processes rendering one figure write the same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

from sphinx.util import logging

from docutils import nodes
from docutils.parsers.rst import Directive, directives

from vecillus.errors import VecillusError, front_end
from vecillus.spec import FIELD

logger = logging.getLogger(__name__)


def _format_for(builder):
    types = getattr(builder, "supported_image_types", ())
    if "image/svg+xml" in types:
        return "svg"
    if "application/pdf" in types:
        return "pdf"
    return "png"


def _float(text: str) -> float:
    return float(directives.unchanged_required(text))


def _align(text: str) -> str:
    """left, center or right: the horizontal alignments of docutils' figure and graphviz."""
    return str(directives.choice(text, ("left", "center", "right")))


def _overrides(text: str) -> list[str]:
    """`:set:` lines, SECTION.KEY=VALUE each (docutils refuses a repeated option, so several
    overrides are given one a line); checked as style overrides when the figure is rendered."""
    lines = [ln.strip() for ln in directives.unchanged_required(text).splitlines()]
    return [ln for ln in lines if ln]


# The render spec's options, from its table (vecillus.spec checks their values and names
# them `:view:` in messages): numbers are read as numbers, the others as given.
_SPEC_OPTIONS = ("view", "size", "azimuth", "elevation", "perspective", "up")
_CAMERA_OPTIONS = ("view", "azimuth", "elevation", "perspective", "up")
_NOTES = ".warnings.json"  # beside a cached figure: its mesh warnings, reported on a cache hit


class VecillusDirective(Directive):
    required_arguments = 1
    optional_arguments = 0
    final_argument_whitespace = True
    has_content = False
    option_spec = {
        "style": directives.unchanged_required,
        **{k: _float if FIELD[k].kind == "number" else directives.unchanged_required
           for k in _SPEC_OPTIONS},
        "set": _overrides,
        # how the picture is placed, as docutils' figure and sphinx.ext.graphviz take them
        "caption": directives.unchanged,
        "alt": directives.unchanged,
        "name": directives.unchanged,
        "align": _align,
        "width": directives.length_or_percentage_or_unitless,
        "class": directives.class_option,
    }

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        _, source = env.relfn2path(self.arguments[0], env.docname)
        doc_dir = Path(env.doc2path(env.docname)).parent
        env.vecillus_read_format = env.vecillus_format
        env.vecillus_docs.add(env.docname)
        try:
            target = self._figure(env, source, doc_dir)
        except VecillusError as e:
            from vecillus.confine import PathNotAllowed
            hint = " (conf.py's vecillus_allowed_paths can add folders)" if isinstance(e, PathNotAllowed) else ""
            return [self.state.document.reporter.error(f"vecillus: {e}{hint}", line=self.lineno)]
        return self._nodes(target, doc_dir, Path(source).stem)

    def _figure(self, env, source: str, doc_dir: Path) -> Path:
        """The cached file of this figure, rendered first if it is not there; its mesh
        warnings logged at the directive's line."""
        import json

        from vecillus import export
        from vecillus.build import figure_key, figure_spec, render_figure
        from vecillus.confine import check_path
        from vecillus.scenefile import input_files, is_scene, load_scene_file, resolve_style

        allowed = env.vecillus_allowed
        fmt = env.vecillus_format
        spec = {"name": self.arguments[0], "mesh": None, "scene": None, "format": fmt,
                "set": self.options.get("set") or [], "size": self.options.get("size")}
        spec["scene" if is_scene(source) else "mesh"] = source
        for k in _CAMERA_OPTIONS:
            spec[k] = self.options.get(k)
        with front_end("sphinx"):  # messages name the directive's options (:view:)
            figure_spec(spec)  # a bad option is reported before any file is read
        check_path(source, allowed)
        style = self.options.get("style")
        if style is not None and style.startswith(("/", "\\")):  # "/x": in the source folder
            style = env.relfn2path(style, env.docname)[1]
        spec["style"] = None if style is None else resolve_style(style, doc_dir, allowed)
        deps = [Path(source)]
        if spec["scene"]:
            deps += input_files(load_scene_file(source, allowed))
        if spec["style"] and Path(spec["style"]).is_absolute():
            deps.append(Path(spec["style"]))
        for d in deps:
            env.note_dependency(str(d))
        key = figure_key(spec, allowed)
        cache = Path(env.vecillus_cache_dir)
        target, notes = cache / f"{key}.{fmt}", cache / f"{key}{_NOTES}"
        if target.exists() and notes.exists():
            warnings = json.loads(notes.read_text(encoding="utf-8"))
        else:
            cache.mkdir(parents=True, exist_ok=True)
            with front_end("sphinx"):  # messages name the directive's options (:view:)
                ill = render_figure(spec, allowed)
                data = ill.encoded(target)
            warnings = [str(w) for w in ill.warnings]
            # both at once, atomically: parallel readers never see a partial file
            export.write_all([(notes, json.dumps(warnings).encode()), (target, data)], force=True)
        for w in warnings:  # a mesh's flaws, at the directive's line
            logger.warning(f"vecillus: {w}", location=(env.docname, self.lineno),
                           type="vecillus", subtype="mesh")
        return target

    def _nodes(self, target: Path, doc_dir: Path, stem: str) -> list[nodes.Node]:
        """The image, or with a caption the figure holding it, as docutils' figure and
        sphinx.ext.graphviz make them: the name and the alignment on the outermost node,
        the width, alt text and classes on the image."""
        caption = self.options.get("caption")
        image = nodes.image(uri=os.path.relpath(target, doc_dir).replace(os.sep, "/"),
                            alt=self.options.get("alt", caption or stem))
        image.source, image.line = self.state_machine.get_source_and_line(self.lineno)
        if "width" in self.options:
            image["width"] = self.options["width"]
        image["classes"] += self.options.get("class", [])
        if not caption:
            if "align" in self.options:
                image["align"] = self.options["align"]
            self.add_name(image)
            return [image]
        figure = nodes.figure("", image)
        figure.source, figure.line = image.source, image.line
        if "align" in self.options:
            figure["align"] = self.options["align"]
        text_nodes, messages = self.state.inline_text(caption, self.lineno)
        figure += nodes.caption(caption, "", *text_nodes)
        self.add_name(figure)
        return [figure, *messages]


def _builder_inited(app):
    env = app.env
    env.vecillus_format = _format_for(app.builder)
    cache = Path(app.config.vecillus_cache_dir or Path(app.doctreedir) / "vecillus")
    env.vecillus_cache_dir = str(cache if cache.is_absolute() else Path(app.confdir) / cache)
    env.vecillus_allowed = _allowed_folders(app)
    if not hasattr(env, "vecillus_docs"):
        env.vecillus_docs = set()


def _allowed_folders(app):
    """The folders figures may read: the source folder and those of `vecillus_allowed_paths`."""
    extra = app.config.vecillus_allowed_paths
    # a string is refused, not taken as a list of one-character folders ("/" would allow all)
    if not isinstance(extra, (list, tuple)) or not all(isinstance(p, (str, os.PathLike)) for p in extra):
        from sphinx.errors import ConfigError
        raise ConfigError(f"vecillus_allowed_paths must be a list of folders, e.g. ['../shared'], "
                          f"got {extra!r:.80}")
    return [os.path.realpath(app.srcdir)] + [os.path.realpath(Path(app.confdir) / Path(p).expanduser())
                                              for p in extra]


def _outdated(app, env, added, changed, removed):
    # A doctree read for another builder (`make html latexpdf` shares the doctrees) names
    # images in that builder's format: read the documents with figures again.
    if getattr(env, "vecillus_read_format", env.vecillus_format) != env.vecillus_format:
        return sorted(env.vecillus_docs - set(removed))
    return []


def _purge(app, env, docname):
    env.vecillus_docs.discard(docname)


def _merge(app, env, docnames, other):
    env.vecillus_docs |= set(getattr(other, "vecillus_docs", ())) & set(docnames)
    if getattr(other, "vecillus_read_format", None):
        env.vecillus_read_format = other.vecillus_read_format


def setup(app):
    import vecillus
    app.add_config_value("vecillus_cache_dir", None, "env")
    app.add_config_value("vecillus_allowed_paths", [], "env", types=(list, tuple))
    app.add_directive("vecillus", VecillusDirective)
    app.connect("builder-inited", _builder_inited)
    app.connect("env-get-outdated", _outdated)
    app.connect("env-purge-doc", _purge)
    app.connect("env-merge-info", _merge)
    return {"version": vecillus.__version__, "parallel_read_safe": True, "parallel_write_safe": True}
