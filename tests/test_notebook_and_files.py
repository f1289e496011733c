"""An Illustration in a notebook and written to file objects (README "Python").

Notebook: `_repr_mimebundle_` gives exactly one picture, the SVG while its text is at most
`Illustration.svg_repr_limit` bytes and a PNG (decoded here, one pixel a px) past it;
`_repr_svg_` and `_repr_png_` make the same choice, so that IPython, which also calls every
`_repr_*_` the bundle left out, still sends one image; the text form is one short line.
Files: `save(fileobj, format=...)` writes the same bytes a path of that format gets, and the
ways to get it wrong are refused with one clear message.
"""

from __future__ import annotations

import io

import cairocffi
import pytest
import trimesh

import vecillus
from vecillus import Illustration, VecillusError

SVG, PNG = "image/svg+xml", "image/png"


@pytest.fixture(scope="module")
def ill():
    box = trimesh.creation.box(extents=[1, 2, 3])
    return vecillus.render((box.vertices, box.faces), size="160x120", view="iso")


def png_size(data):
    surface = cairocffi.ImageSurface.create_from_png(io.BytesIO(data))
    return surface.get_width(), surface.get_height()


def one_image(ill):
    """What a front end gets by each protocol: the bundle, and the two `_repr_*_` methods."""
    singles = {k: v for k, v in ((SVG, ill._repr_svg_()), (PNG, ill._repr_png_())) if v is not None}
    return ill._repr_mimebundle_(), singles


def test_default_cap_is_2_mb():
    assert Illustration.svg_repr_limit == 2_000_000


def test_svg_up_to_the_cap_png_past_it(ill, monkeypatch):
    svg = ill.to_svg()
    n = len(svg.encode("utf-8"))
    assert one_image(ill) == ({SVG: svg}, {SVG: svg})  # a small figure, under the default cap

    monkeypatch.setattr(Illustration, "svg_repr_limit", n)  # exactly at the cap: still SVG
    assert one_image(ill) == ({SVG: svg}, {SVG: svg})

    monkeypatch.setattr(Illustration, "svg_repr_limit", n - 1)  # one byte over: PNG
    bundle, singles = one_image(ill)
    assert list(bundle) == [PNG] and singles == bundle
    png = bundle[PNG]
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and png_size(png) == (160, 120)
    assert png == ill.encoded(format="png")


def test_include_and_exclude(ill, monkeypatch):
    assert list(ill._repr_mimebundle_(exclude=[SVG])) == [PNG]  # small, but SVG refused
    assert list(ill._repr_mimebundle_(include={PNG})) == [PNG]
    assert ill._repr_mimebundle_(include=[SVG, PNG], exclude=[SVG, PNG]) == {}
    monkeypatch.setattr(Illustration, "svg_repr_limit", 0)
    assert list(ill._repr_mimebundle_()) == [PNG]
    assert ill._repr_mimebundle_(include=[SVG, "text/plain"]) == {SVG: ill.to_svg()}  # PNG not wanted


def test_no_png_for_a_page_cairo_cannot_draw(monkeypatch):
    box = trimesh.creation.box()
    big = vecillus.render((box.vertices, box.faces), size="40000x30", overrides=["lines.enabled=false"])
    monkeypatch.setattr(Illustration, "svg_repr_limit", 0)
    assert list(big._repr_mimebundle_()) == [SVG] and big._repr_png_() is None


def test_repr_is_one_short_line(ill):
    text = repr(ill)
    assert text == f"<Illustration 160x120 px: {len(ill.fragments.geometry)} fragments, " \
                   f"{sum(len(v) for v in ill.lines.values())} lines, 0 warnings>"


# ------------------------------------------------------------------ save(fileobj, format=...)

@pytest.mark.parametrize("fmt", ["svg", "pdf", "png", "PDF", ".png"])
def test_save_to_bytesio_gives_the_bytes_of_a_path(ill, tmp_path, fmt):
    suffix = fmt.lower().lstrip(".")
    path = ill.save(tmp_path / f"a.{suffix}")
    buf = io.BytesIO()
    assert ill.save(buf, format=fmt) is buf
    assert buf.getvalue() == path.read_bytes() == ill.encoded(format=fmt) == ill.encoded(path)


def test_save_to_an_open_file_at_its_position(ill, tmp_path):
    target = tmp_path / "out.bin"
    with open(target, "wb") as f:
        f.write(b"head")
        ill.save(f, format="png", scale=2)
        assert not f.closed
    data = target.read_bytes()
    assert data[:4] == b"head" and png_size(data[4:]) == (320, 240)


def test_save_to_a_raw_file_writes_everything(ill, tmp_path):
    target = tmp_path / "raw.pdf"
    with open(target, "wb", buffering=0) as f:
        ill.save(f, format="pdf")
    assert target.read_bytes() == ill.encoded(format="pdf")


def test_a_path_keeps_its_format(ill, tmp_path):
    assert ill.save(tmp_path / "a.svg", format="svg").read_text() == ill.to_svg()
    with pytest.raises(VecillusError, match=r"b\.svg: format='png' does not match the extension '\.svg'"):
        ill.save(tmp_path / "b.svg", format="png")
    assert not (tmp_path / "b.svg").exists()


@pytest.mark.parametrize("target, kwargs, message", [
    (io.BytesIO(), {}, r"^file object: a file object needs format='svg', 'pdf' or 'png'"),
    (io.BytesIO(), {"format": "gif"}, r"^format='gif': unknown format \(use 'svg', 'pdf' or 'png'\)$"),
    (io.StringIO(), {"format": "svg"}, r"^file object: the file object is open for text"),
    (42, {"format": "svg"}, r"save\(\) takes a path or a binary file object, not int"),
])
def test_file_object_mistakes(ill, target, kwargs, message):
    with pytest.raises(VecillusError, match=message):
        ill.save(target, **kwargs)
    if isinstance(target, io.IOBase):
        assert target.getvalue() in (b"", "")  # nothing written


def test_encoded_needs_a_path_or_format(ill):
    with pytest.raises(VecillusError, match=r"give a path or format="):
        ill.encoded()
    assert ill.encoded(format="svg") == ill.to_svg().encode("utf-8")


def test_readme_example(ill, tmp_path, monkeypatch):
    from tests.support.helpers import readme_block
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(Illustration, "svg_repr_limit", Illustration.svg_repr_limit)  # restored after
    space = {"ill": ill, "vecillus": vecillus}
    exec(readme_block("import io"), space)
    assert png_size(space["buf"].getvalue()) == (320, 240)
    assert (tmp_path / "part.pdf").read_bytes() == ill.encoded(format="pdf")
    assert space["svg_bytes"] == ill.to_svg().encode("utf-8")
    assert Illustration.svg_repr_limit == 10_000_000
