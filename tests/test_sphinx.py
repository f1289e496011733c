"""The Sphinx extension (README "Sphinx"): `.. vecillus::` renders figures at build time.

Builds a small project in a temporary folder with `sphinx.cmd.build.build_main` (HTML, then
LaTeX sharing the doctrees, as `make html latexpdf` does; LaTeX is not compiled) and checks
that each figure is rendered, copied into the build and referenced (SVG for HTML, PDF for
LaTeX), that a rebuild from scratch renders nothing again (cache hit: the render counter and
the cached file's mtime), and that editing a mesh re-renders exactly its figure.
"""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import trimesh

pytest.importorskip("sphinx")
from sphinx.cmd.build import build_main  # noqa: E402

import vecillus.build as vbuild  # noqa: E402
from tests.support.helpers import ASSEMBLY, readme_block





INDEX = """\
Figures
=======

.. vecillus:: models/ball.ply
   :view: front
   :size: 200x150
   :style: styles/flat.yaml
   :caption: A *ball*, front view.
   :alt: Drawing of a ball

.. toctree::

   sub/page
"""

PAGE = """\
Sub page
========

.. vecillus:: ../models/pair.yaml
   :view: iso
   :size: 240x160
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    d = tmp_path_factory.mktemp("sphinx")
    src = d / "src"
    (src / "models").mkdir(parents=True)
    (src / "styles").mkdir()
    (src / "sub").mkdir()
    ball = trimesh.creation.icosphere(subdivisions=1)
    (src / "models" / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    (src / "models" / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box()))
    (src / "models" / "pair.yaml").write_text(
        "parts:\n  - {mesh: box.stl}\n  - {mesh: ball.ply, translate: [0, 0, 1]}\n")
    (src / "styles" / "flat.yaml").write_text("shading: {model: constant}\n")
    (src / "conf.py").write_text('project = "t"\n' + readme_block('extensions = ["vecillus.sphinx"]'))
    (src / "index.rst").write_text(INDEX)
    (src / "sub" / "page.rst").write_text(PAGE)
    return d


def sphinx(project, builder, *extra):
    return build_main(["-q", "-W", "-b", builder, "-d", str(project / "doctrees"), *extra,
                       str(project / "src"), str(project / builder)])


def images(html):
    return re.findall(r'<img[^>]*src="([^"]+)"', html)


class Renders:
    """How many figures the directive rendered (it renders through vecillus.build.render_figure)."""
    n = 0


@pytest.fixture
def renders(monkeypatch):
    count = Renders()
    real = vbuild.render_figure

    def counting(*args, **kwargs):
        count.n += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(vbuild, "render_figure", counting)
    return count


def test_html_then_cache_hit_then_latex(project, renders):
    start = renders.n
    assert sphinx(project, "html") == 0
    assert renders.n - start == 2
    out = project / "html"
    index, page = (out / "index.html").read_text(), (out / "sub" / "page.html").read_text()
    [src1], [src2] = images(index), images(page)
    assert src1.startswith("_images/") and src1.endswith(".svg")
    assert src2.startswith("../_images/") and src2.endswith(".svg")
    for html, src in ((out / "index.html", src1), (out / "sub" / "page.html", src2)):
        img = (html.parent / src).resolve()
        assert img.exists()
        assert ET.parse(img).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    assert 'alt="Drawing of a ball"' in index
    assert "<figcaption>" in index and "<em>ball</em>" in index
    assert (out / src1).read_text().count('width="200"') == 1  # :size: 200x150

    # the rendered files are cached outside the source tree, named by the input hash
    cache = project / "doctrees" / "vecillus"
    cached = {p.name: p.stat().st_mtime_ns for p in cache.iterdir()}
    assert Path(src1).name in cached and Path(src2).name in cached
    assert not list((project / "src").rglob("*.svg"))

    # a fresh environment (every document read again): nothing is rendered again
    assert sphinx(project, "html", "-E") == 0
    assert renders.n - start == 2
    assert {p.name: p.stat().st_mtime_ns for p in cache.iterdir()} == cached
    assert images((out / "index.html").read_text()) == [src1]

    # LaTeX (sharing the doctrees read for HTML): PDF images beside the .tex
    assert sphinx(project, "latex") == 0
    assert renders.n - start == 4
    tex = (project / "latex" / "t.tex").read_text()
    pdfs = re.findall(r"\\sphinxincludegraphics(?:\[[^\]]*\])?\{\{([^}]+)\}\.pdf\}", tex)
    assert len(pdfs) == 2, tex
    for name in pdfs:
        assert (project / "latex" / f"{name}.pdf").read_bytes().startswith(b"%PDF")
    assert "A \\sphinxstyleemphasis{ball}, front view." in tex

    # and back to HTML: the SVGs are still cached
    assert sphinx(project, "html") == 0
    assert renders.n - start == 4
    assert images((out / "index.html").read_text()) == [src1]


def test_editing_a_mesh_rerenders_its_figures(project, renders):
    assert sphinx(project, "html") == 0
    before = renders.n
    out = project / "html"
    old_index, old_page = images((out / "index.html").read_text()), images((out / "sub" / "page.html").read_text())
    box = trimesh.creation.box(extents=[1, 2, 0.5])
    (project / "src" / "models" / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(box))
    assert sphinx(project, "html") == 0  # incremental: the scene's mesh is a dependency
    assert renders.n - before == 1
    assert images((out / "index.html").read_text()) == old_index
    new_page = images((out / "sub" / "page.html").read_text())
    assert new_page != old_page and (out / "sub" / new_page[0]).resolve().exists()


def test_a_bad_figure_is_a_warning_not_a_crash(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\n')
    (src / "index.rst").write_text("T\n=\n\n.. vecillus:: nowhere.stl\n\n.. vecillus:: x.stl\n   :view: sideways\n")
    shutil.copy(ASSEMBLY / "plate.stl", src / "x.stl")
    assert build_main(["-q", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "nowhere.stl" in err and "mesh file not found" in err
    assert "sideways" in err
    assert (tmp_path / "out" / "index.html").exists()


def test_mesh_warnings_are_logged_at_the_directive(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\n')
    # a tetrahedron and one degenerate face (two equal corners): dropped, with a warning
    (src / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                               "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\nf 1 2 2\n")
    (src / "index.rst").write_text("T\n=\n\nText.\n\n.. vecillus:: t.obj\n   :size: 80x60\n")
    # -N: no colour codes in the log, whatever the environment says about the terminal
    assert build_main(["-q", "-N", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    [line] = [ln for ln in err.splitlines() if "degenerate" in ln]
    assert "index.rst:6:" in line and "WARNING: vecillus: " in line and "t.obj" in line, err
    assert line.endswith("[vecillus.mesh]"), line
    # read again (-E), the figure now from the cache: the same warning, so -W fails again
    assert build_main(["-q", "-N", "-E", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    assert [ln for ln in capsys.readouterr().err.splitlines() if "degenerate" in ln] == [line]
    assert build_main(["-q", "-N", "-W", "-E", "-b", "html", str(src), str(tmp_path / "out")]) != 0
    capsys.readouterr()
    # and its type silences it
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\nsuppress_warnings = ["vecillus.mesh"]\n')
    assert build_main(["-q", "-N", "-W", "-E", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    assert "degenerate" not in capsys.readouterr().err


def test_readme_directive_example(tmp_path):
    src = tmp_path / "src"
    (src / "models").mkdir(parents=True)
    shutil.copy(ASSEMBLY / "pulley.ply", src / "models" / "pulley.ply")
    (src / "conf.py").write_text(readme_block('extensions = ["vecillus.sphinx"]'))
    rst = readme_block(".. vecillus:: models/pulley.ply")
    (src / "index.rst").write_text("Pulley\n======\n\n" + rst)
    assert build_main(["-q", "-W", "-b", "html", str(src), str(tmp_path / "html")]) == 0
    html = (tmp_path / "html" / "index.html").read_text()
    [img] = images(html)
    assert (tmp_path / "html" / img).exists()
    assert "The pulley, dimetric view." in html and 'alt="Dimetric drawing of a V-groove pulley"' in html


def test_readme_options_example(tmp_path):
    import vecillus
    src = tmp_path / "src"
    (src / "models").mkdir(parents=True)
    shutil.copy(ASSEMBLY / "pulley.ply", src / "models" / "pulley.ply")
    (src / "conf.py").write_text('numfig = True\nextensions = ["vecillus.sphinx"]\n')
    rst = readme_block("The pulley is drawn in :numref:`fig-pulley`.")
    (src / "index.rst").write_text("Pulley\n======\n\n" + rst)
    assert build_main(["-q", "-W", "-b", "html", str(src), str(tmp_path / "html")]) == 0
    html = (tmp_path / "html" / "index.html").read_text()
    assert '<span class="std std-numref">Fig. 1</span>' in html
    assert 'class="align-center" id="fig-pulley"' in html
    [img] = re.findall(r'<img[^>]*class="drawing"[^>]*style="width: 60%;"[^>]*>', html)
    [svg] = re.findall(r'src="([^"]+)"', img)
    assert (tmp_path / "html" / svg).read_text() == vecillus.render(
        src / "models" / "pulley.ply", view="front", up="z",
        overrides={"lines.silhouette_width": 3, "shading.b": 0.55}).to_svg()


# ------------------------------------------------------------------ the directive's options

OPTIONS = """\
Options
=======

See :numref:`fig-ball` and :numref:`fig-box`.

.. vecillus:: models/ball.ply
   :size: 120x90
   :caption: The *ball*.
   :name: fig-ball
   :align: right
   :width: 60%
   :alt: A shaded ball
   :class: wide framed

.. vecillus:: models/box.stl
   :size: 120x90
   :view: front
   :up: y
   :caption: The box, y up.
   :name: fig-box

.. vecillus:: models/box.stl
   :size: 120x90
   :view: front
   :name: bare-box
   :align: center
   :width: 200px
   :class: plain
   :set: shading.model=constant
      lines.enabled=false
"""


@pytest.fixture(scope="module")
def options_project(tmp_path_factory):
    """One project using every placing option, built to HTML and LaTeX (read once each)."""
    d = tmp_path_factory.mktemp("sphinx-options")
    src = d / "src"
    (src / "models").mkdir(parents=True)
    ball = trimesh.creation.icosphere(subdivisions=1)
    (src / "models" / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    (src / "models" / "box.stl").write_bytes(
        trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=[1, 2, 3])))
    (src / "conf.py").write_text('project = "t"\nnumfig = True\nextensions = ["vecillus.sphinx"]\n')
    (src / "index.rst").write_text(OPTIONS)
    for builder in ("html", "latex"):
        assert sphinx(d, builder) == 0
    return d


def _tag(html, name, ident):
    """The opening tag `<name ...>` whose id is `ident`."""
    [tag] = re.findall(rf'<{name}\b[^>]*\bid="{ident}"[^>]*>', html)
    return tag


def test_options_in_html(options_project):
    out = options_project / "html"
    html = (out / "index.html").read_text()
    # :name: on the figure (captioned) or the image (bare); :align: on the same node
    fig = _tag(html, "figure", "fig-ball")
    assert 'class="align-right"' in fig
    # (a width makes Sphinx link the image to its full-size file, as for `image`)
    [ball] = re.findall(r'<figure[^>]*id="fig-ball"[^>]*>\s*<a [^>]*>(<img[^>]*>)', html)
    assert 'alt="A shaded ball"' in ball and 'class="wide framed"' in ball
    assert 'style="width: 60%;"' in ball
    assert "The <em>ball</em>." in html
    # :caption: numbered, and :numref: reaches both figures through :name:
    assert re.search(r'<a class="reference internal" href="#fig-ball">'
                     r'<span class="std std-numref">Fig\. 1</span></a>', html), html
    assert re.search(r'href="#fig-box"><span class="std std-numref">Fig\. 2</span>', html)
    assert '<span class="caption-number">Fig. 2 </span>' in html
    bare = _tag(html, "img", "bare-box")
    assert 'class="align-center plain"' in bare and 'style="width: 200px;"' in bare
    assert 'alt="box"' in bare  # no :alt: and no caption: the mesh's name


def _rendered(html_dir, html, ident, tag):
    """The SVG text of the figure (tag "figure") or image (tag "img") with id `ident`."""
    pattern = (rf'<figure\b[^>]*\bid="{ident}"[^>]*>\s*<img[^>]*src="([^"]+)"' if tag == "figure"
               else rf'<img[^>]*id="{ident}"[^>]*src="([^"]+)"')
    [src] = re.findall(pattern, html)
    return (html_dir / src).read_text()


def test_up_and_set_render_as_python_does(options_project):
    import vecillus
    out = options_project / "html"
    html = (out / "index.html").read_text()
    box = options_project / "src" / "models" / "box.stl"
    up = _rendered(out, html, "fig-box", "figure")
    assert up == vecillus.render(box, view="front", up="y", size="120x90").to_svg()
    assert up != vecillus.render(box, view="front", size="120x90").to_svg()  # :up: changes the view
    bare = _rendered(out, html, "bare-box", "img")
    flat = vecillus.render(box, view="front", size="120x90",
                           overrides=["shading.model=constant", "lines.enabled=false"]).to_svg()
    assert bare == flat and "lines-silhouette" not in bare


def test_options_in_latex(options_project):
    tex = (options_project / "latex" / "t.tex").read_text()
    # the captioned figures: float, caption, label (:name:), widths, alignment
    assert re.search(r"\\begin\{wrapfigure\}\{r\}\{0\.60*\\linewidth\}.*?"
                     r"\\sphinxincludegraphics\[width=0\.60*\\linewidth\]"
                     r".*?\\caption\{The \\sphinxstyleemphasis\{ball\}\.\}"
                     r"\\label\{\\detokenize\{index:fig-ball\}\}.*?\\end\{wrapfigure\}", tex, re.S), tex
    assert re.search(r"\\begin\{figure\}\[htbp\]\s*\\centering.*?\\caption\{The box, y up\.\}"
                     r"\\label\{\\detokenize\{index:fig-box\}\}", tex, re.S), tex
    # :numref: as a reference to the label
    assert re.search(r"\\hyperref\[\\detokenize\{index:fig-ball\}\]\{Fig\.\\@ "
                     r"\\ref\{\\detokenize\{index:fig-ball\}\}\}", tex), tex
    # the bare image: centred and 200px wide (LaTeX has no target for an uncaptioned image)
    assert re.search(r"\\hspace\*\{\\fill\}\\sphinxincludegraphics\[width=200\\sphinxpxdimen\]"
                     r"\{\{[0-9a-f]{64}\}\.pdf\}\\hspace\*\{\\fill\}", tex), tex
    assert len(re.findall(r"\\sphinxincludegraphics(?:\[[^\]]*\])?\{\{[0-9a-f]{64}\}\.pdf\}", tex)) == 3


def test_bad_options_are_errors_at_their_line(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(ASSEMBLY / "plate.stl", src / "x.stl")
    (src / "conf.py").write_text('extensions = ["vecillus.sphinx"]\n')
    (src / "index.rst").write_text("T\n=\n\n.. vecillus:: x.stl\n   :up: x\n\n"
                                   ".. vecillus:: x.stl\n   :set: shading.nope=1\n\n"
                                   ".. vecillus:: x.stl\n   :align: middle\n")
    assert build_main(["-q", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert re.search(r"index\.rst:4: ERROR: vecillus: :up: x: up axis must be z or y", err), err
    assert re.search(r"index\.rst:7: ERROR: vecillus: :set: shading\.nope: ", err), err
    assert re.search(r'index\.rst:10: ERROR: .*option: "align"; value: .middle.', err, re.S), err
    assert "<img" not in (tmp_path / "out" / "index.html").read_text()  # all three left out


def test_parallel_read_and_write(tmp_path):
    """`-j 2` with more than five documents (Sphinx reads in parallel only then): every figure
    is there, and the documents with figures, noted in the reading processes, are read again
    for LaTeX (the env-merge-info handler), so LaTeX gets PDFs."""
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(ASSEMBLY / "plate.stl", src / "x.stl")
    (src / "conf.py").write_text('project = "t"\nextensions = ["vecillus.sphinx"]\n')
    pages = [f"p{i}" for i in range(6)]
    (src / "index.rst").write_text("T\n=\n\n.. toctree::\n\n" + "".join(f"   {p}\n" for p in pages))
    for i, p in enumerate(pages):
        body = f"\n.. vecillus:: x.stl\n   :size: 60x40\n   :azimuth: {10 * i}\n" if i % 2 else "\nText.\n"
        (src / f"{p}.rst").write_text(f"{p}\n==\n{body}")
    assert sphinx(tmp_path, "html", "-j", "2") == 0
    svgs = [images((tmp_path / "html" / f"{p}.html").read_text()) for p in pages]
    assert [len(s) for s in svgs] == [0, 1, 0, 1, 0, 1] and len({s[0] for s in svgs if s}) == 3
    for s in svgs:
        assert all(s.endswith(".svg") and (tmp_path / "html" / s).exists() for s in s)
    assert sphinx(tmp_path, "latex", "-j", "2") == 0
    tex = (tmp_path / "latex" / "t.tex").read_text()
    pdfs = re.findall(r"\\sphinxincludegraphics(?:\[[^\]]*\])?\{\{([0-9a-f]{64})\}\.pdf\}", tex)
    assert len(set(pdfs)) == 3 and all((tmp_path / "latex" / f"{n}.pdf").exists() for n in pdfs), tex
