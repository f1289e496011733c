"""Sphinx extension: `.. vecillus:: part.stl` renders a figure while the docs are built.

    extensions = ["vecillus.sphinx"]

    .. vecillus:: parts/bushing.stl      (or a scene .yaml; relative to the document)
       :style: gooch                     (a bundled name or a .yaml path, as the mesh)
       :view: iso
       :size: 120mmx90mm
       :caption: The flanged bushing.
       :alt: Isometric drawing of the bushing

Also `:azimuth:`, `:elevation:` and `:perspective:` (degrees). HTML builders get an SVG,
LaTeX builders a PDF, others a PNG. The rendered file is stored under a name that is the
figure's `vecillus.build.figure_key` (the same hash as batch builds: mesh bytes, scene and
style texts, settings, version) in `vecillus_cache_dir` (default: `<doctreedir>/vecillus`,
outside the source tree; for a plain `sphinx-build` that is inside the output folder), and
handed to Sphinx as an ordinary image, so Sphinx copies it to `_images/` (HTML) or beside
the .tex (LaTeX). A figure whose key is already there is not rendered again. The mesh, scene
and style files are noted as dependencies, so editing one re-reads the documents using it.

Paths are taken as Sphinx takes its own: relative to the document, or, starting with `/`,
relative to the source folder (for the mesh or scene and for `:style:` alike). Documentation
sources are not trusted: every file a figure reads (the mesh or scene, the style, a scene's
part meshes and style) must lie inside the source folder, symlinks resolved, or inside a
folder listed in `vecillus_allowed_paths` in conf.py (default `[]`; relative entries are
relative to the folder of conf.py, as for Sphinx's own path settings). A figure that names a
file elsewhere is reported as an error at its line and left out; the build goes on.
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


def _float(text):
    return float(directives.unchanged_required(text))


class VecillusDirective(Directive):
    required_arguments = 1
    optional_arguments = 0
    final_argument_whitespace = True
    has_content = False
    option_spec = {
        "style": directives.unchanged_required,
        # the camera and page options, from the render spec's table (checked by vecillus.spec)
        **{k: _float if FIELD[k].kind == "number" else directives.unchanged_required
           for k in ("view", "size", "azimuth", "elevation", "perspective")},
        "caption": directives.unchanged,
        "alt": directives.unchanged,
    }

    def run(self):
        from vecillus.build import figure_key, figure_spec, render_figure
        from vecillus.confine import PathNotAllowed, check_path
        from vecillus.scenefile import input_files, is_scene, load_scene_file, resolve_style

        env = self.state.document.settings.env
        _, source = env.relfn2path(self.arguments[0], env.docname)
        doc_dir = Path(env.doc2path(env.docname)).parent
        allowed = env.vecillus_allowed
        fmt = env.vecillus_format
        env.vecillus_read_format = fmt
        env.vecillus_docs.add(env.docname)
        spec = {"name": self.arguments[0], "mesh": None, "scene": None, "format": fmt,
                "set": {}, "size": self.options.get("size")}
        spec["scene" if is_scene(source) else "mesh"] = source
        for k in ("view", "azimuth", "elevation", "perspective"):
            spec[k] = self.options.get(k)
        try:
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
            target = cache / f"{key}.{fmt}"
            if not target.exists():
                cache.mkdir(parents=True, exist_ok=True)
                with front_end("sphinx"):  # messages name the directive's options (:view:)
                    ill = render_figure(spec, allowed)
                ill.save(target)  # atomic: parallel readers never see a partial file
                for w in ill.warnings:  # a mesh's flaws, at the directive's line
                    logger.warning(f"vecillus: {w}", location=(env.docname, self.lineno))
        except PathNotAllowed as e:
            return [self.state.document.reporter.error(
                f"vecillus: {e} (conf.py's vecillus_allowed_paths can add folders)", line=self.lineno)]
        except VecillusError as e:
            return [self.state.document.reporter.error(f"vecillus: {e}", line=self.lineno)]

        image = nodes.image(uri=os.path.relpath(target, doc_dir).replace(os.sep, "/"),
                            alt=self.options.get("alt", self.options.get("caption") or Path(source).stem))
        self.add_name(image)
        caption = self.options.get("caption")
        if not caption:
            return [image]
        figure = nodes.figure("", image)
        text_nodes, messages = self.state.inline_text(caption, self.lineno)
        figure += nodes.caption(caption, "", *text_nodes)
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
