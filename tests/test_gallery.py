"""The gallery (samples/make_gallery.py) regenerates byte-identically and is complete.

Two quick runs (200x150 pages, coarse models: `--quick`) into two temporary folders must give
the same files with the same bytes; every image the committed page samples/README.md links to
must be produced, and every image the regenerated page links to must exist. PNGs must be real
PNGs of the page size, SVGs parseable XML.
"""

from __future__ import annotations

import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "samples" / "make_gallery.py"
PAGE = ROOT / "samples" / "README.md"
IMAGE = re.compile(r'(?:src|href)="([^"]+\.(?:png|svg))"')


def _run(out):
    r = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out), "-j", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("gallery-a"), tmp_path_factory.mktemp("gallery-b")
    return a, _run(a), _run(b)


def test_two_runs_are_byte_identical(runs):
    _, first, second = runs
    assert sorted(first) == sorted(second)
    differ = [name for name in first if first[name] != second[name]]
    assert not differ, f"files differ between two runs: {differ}"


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


def test_regenerated_page_links_existing_images(runs):
    out, files, _ = runs
    text = files["README.md"].decode("utf-8")
    links = IMAGE.findall(text)
    assert len({Path(p).stem for p in links}) == 15  # Figures 3-8, 9, 10a-d, 11a-d
    for p in links:
        assert (out / p).is_file(), p
    for fig in ["Figure 3", "Figure 9", "Figure 10d", "Figure 11d"]:
        assert f"## {fig}" in text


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
