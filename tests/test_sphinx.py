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
    assert build_main(["-q", "-b", "html", str(src), str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    [line] = [ln for ln in err.splitlines() if "degenerate" in ln]
    assert "index.rst:6:" in line and "WARNING: vecillus: " in line and "t.obj" in line, err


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
