"""The gallery (samples/make_gallery.py) regenerates byte-identically and is complete, and what
the repository keeps of it stays small.

Two quick runs (200x150 pages, coarse models: `--quick`) into two temporary folders must give
the same files with the same bytes (no committed file is read: both runs are fresh); every
figure gets its SVG and its PNG; every image the committed page samples/README.md links to
must be produced, and every image the regenerated page links to must exist. PNGs must be real
PNGs of the page size, SVGs parseable XML.

The repository (`git ls-files`) keeps every PNG but only the SVGs make_gallery.py names in
COMMITTED_SVG, its .gitignore ignores exactly the others, every link of samples/README.md and
of README.md into samples/ resolves to a committed file, and samples/ stays under 5 MB.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tests.support.helpers import ROOT
SCRIPT = ROOT / "samples" / "make_gallery.py"
PAGE = ROOT / "samples" / "README.md"
IMAGE = re.compile(r'(?:src|href)="([^"]+\.(?:png|svg))"')
# links in Markdown or HTML: [text](target), src="target", href="target"
LINK = re.compile(r'\]\(([^)\s]+)\)|(?:src|href)="([^"]+)"')
BUDGET = 5_000_000  # bytes that samples/ may commit in all


def _gallery_module():
    """samples/make_gallery.py imported (once) for its table of figures; nothing is rendered."""
    name = "make_gallery_under_test"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, SCRIPT)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the file runs
        spec.loader.exec_module(module)
    return sys.modules[name]


def _git(*args):
    r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode in (0, 1), f"git {' '.join(args)}: {r.stderr}"
    return r


@pytest.fixture(scope="module")
def committed():
    """The files the repository tracks, as paths relative to its root."""
    r = _git("ls-files", "-z")
    assert r.returncode == 0 and r.stdout, "tests/test_gallery.py needs a git checkout"
    return {p for p in r.stdout.split("\0") if p}


def _run(out):
    r = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out), "-j", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("gallery-a"), tmp_path_factory.mktemp("gallery-b")
    return a, _run(a), _run(b)


@pytest.mark.slow
@pytest.mark.cli
def test_two_runs_are_byte_identical(runs):
    _, first, second = runs
    assert sorted(first) == sorted(second)
    differ = [name for name in first if first[name] != second[name]]
    assert not differ, f"files differ between two runs: {differ}"
    stems = {f.stem for f in _gallery_module().ALL}
    assert len(stems) == 15
    made = {name for name in first if name != "README.md"}
    assert made == {f"{s}.{ext}" for s in stems for ext in ("svg", "png")}


@pytest.mark.slow
@pytest.mark.cli
def test_every_figure_of_the_committed_page_is_regenerated(runs):
    out, files, _ = runs
    assert PAGE.exists(), "samples/README.md is missing: run python samples/make_gallery.py"
    listed = sorted({Path(p).name for p in IMAGE.findall(PAGE.read_text(encoding="utf-8"))})
    assert listed, "samples/README.md links no images"
    assert any(n.startswith("fig09") for n in listed) and any(n.startswith("fig11d") for n in listed)
    missing = [n for n in listed if n not in files]
    assert not missing, f"figures on samples/README.md that make_gallery.py did not produce: {missing}"
    # and the committed gallery itself has them
    gone = [p for p in IMAGE.findall(PAGE.read_text(encoding="utf-8")) if not (PAGE.parent / p).exists()]
    assert not gone, f"samples/README.md links missing files: {gone}"


@pytest.mark.slow
@pytest.mark.cli
def test_regenerated_page_links_existing_images(runs):
    out, files, _ = runs
    text = files["README.md"].decode("utf-8")
    links = IMAGE.findall(text)
    assert len({Path(p).stem for p in links}) == 15  # Figures 3-8, 9, 10a-d, 11a-d
    for p in links:
        assert (out / p).is_file(), p
    for fig in ["Figure 3", "Figure 9", "Figure 10d", "Figure 11d"]:
        assert f"## {fig}" in text


@pytest.mark.slow
@pytest.mark.cli
def test_outputs_are_well_formed(runs):
    out, files, _ = runs
    from PIL import Image
    for name, data in files.items():
        if name.endswith(".png"):
            with Image.open(out / name) as im:
                expected = (7 * 48, 2 * 48) if name.startswith("fig09") else (200, 150)
                assert im.size == expected, name
        elif name.endswith(".svg"):
            root = ET.fromstring(data)
            assert root.tag.endswith("svg"), name
            if name.startswith("fig09"):
                assert len([e for e in root if e.tag.endswith("svg")]) == 14
                ids = [e.get("id") for e in root.iter() if e.get("id")]
                assert len(ids) == len(set(ids)), "duplicate ids in the composed Figure 9"


def _links(text, base):
    """Every local link of a page (no URL, no #anchor), as a path relative to the repository."""
    out = []
    for target in (a or b for a, b in LINK.findall(text)):
        target = target.split("#")[0]
        if target and not re.match(r"[a-z][a-z0-9+.-]*:", target):
            out.append((base / target).resolve().relative_to(ROOT).as_posix())
    return out


def test_links_into_samples_resolve_to_committed_files(committed):
    page = _links(PAGE.read_text(encoding="utf-8"), PAGE.parent)
    top = [p for p in _links((ROOT / "README.md").read_text(encoding="utf-8"), ROOT)
           if p.startswith("samples/")]
    assert len([p for p in page if p.startswith("samples/gallery/") and p.endswith(".png")]) == 15
    assert any(p.endswith(".svg") for p in page), "the page links no SVG at all"
    missing = sorted({p for p in page + top if p not in committed})
    assert not missing, f"links to files the repository does not commit: {missing}"


def test_committed_gallery_is_every_png_and_the_named_svgs(committed):
    mg = _gallery_module()
    assert mg.COMMITTED_SVG and set(mg.COMMITTED_SVG) <= {f.key for f in mg.ALL}
    gallery = {p for p in committed if p.startswith("samples/gallery/")} - {"samples/gallery/.gitignore"}
    want = {f"samples/gallery/{f.stem}.png" for f in mg.ALL}
    want |= {f"samples/gallery/{f.stem}.svg" for f in mg.ALL if f.key in mg.COMMITTED_SVG}
    assert gallery == want
    # a regeneration writes every SVG and PNG: the uncommitted ones must be ignored, the
    # committed ones not (checked against the patterns, not the index)
    names = [f"samples/gallery/{f.stem}.{ext}" for f in mg.ALL for ext in ("svg", "png")]
    ignored = set(_git("check-ignore", "--no-index", *names).stdout.split())
    assert ignored == set(names) - want


def test_committed_samples_stay_small(committed):
    sizes = {p: (ROOT / p).stat().st_size for p in committed if p.startswith("samples/")}
    total = sum(sizes.values())
    largest = sorted(sizes, key=sizes.get)[-3:]
    assert total < BUDGET, f"samples/ commits {total} bytes (largest: {largest})"
