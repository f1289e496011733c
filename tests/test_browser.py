"""A browser draws our SVGs as cairosvg does (the PNG export's rasteriser).

Each figure is rendered with the library, inlined at (0, 0) in an HTML page with no margin,
screenshotted by headless Chromium at exactly the page size, and compared pixel by pixel with
the PNG that `Illustration.save` writes (composited on white, as the page is): mean absolute
difference below 2/255 and 99.5% of pixels within 24/255 (the two rasterisers anti-alias
edges differently, nothing more may differ). A figure compared with another figure must fail
the same test, so the tolerance is known to discriminate. `.ci/run` installs Chromium; on a
machine without it the test is skipped (and fails under CI).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

import vecillus

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
MEAN_TOL = 2 / 255
PIXEL_TOL = 24
SHARE_WITHIN = 0.995


def _need_chromium():
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run should have installed it)")
        pytest.skip("chromium is not installed (apt-get install chromium)")


def figures():
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=48, minor_sections=24)
    sphere = trimesh.creation.icosphere(subdivisions=3)
    box = trimesh.creation.box(extents=[2, 1.2, 0.8])
    return {
        "torus": vecillus.render(torus, style="gooch", view="iso", size="480x360"),
        "sphere": vecillus.render(sphere, style="phong", view="front", size="300x300"),
        "box": vecillus.render(box, style="lines", perspective=40, azimuth=30, elevation=25, size="400x260",
                               overrides={"page.background": [0.94, 0.96, 1.0], "lines.crease_angle": 20}),
    }


def screenshot(svg_text, width, height, d):
    d.mkdir(parents=True, exist_ok=True)
    svg = svg_text[svg_text.index("<svg"):]
    page = d / "page.html"
    page.write_text("<!DOCTYPE html><html><head><meta charset='utf-8'><style>"
                    "html,body{margin:0;padding:0;background:#fff;overflow:hidden}svg{display:block}"
                    f"</style></head><body>{svg}</body></html>", encoding="utf-8")
    png = d / "chromium.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={d / 'profile'}", "--hide-scrollbars", "--force-device-scale-factor=1",
           f"--window-size={width},{height}", f"--screenshot={png}", page.resolve().as_uri()]
    r = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    assert png.exists(), f"chromium wrote no screenshot (exit {r.returncode}):\n{r.stderr[-2000:]}"
    return np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


def cairo_png(ill, path):
    ill.save(path)
    im = Image.open(path).convert("RGBA")
    white = Image.new("RGBA", im.size, (255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(white, im).convert("RGB"), dtype=np.int16)


def difference(a, b):
    assert a.shape == b.shape, (a.shape, b.shape)
    d = np.abs(a - b)
    return float(d.mean()) / 255, float((d.max(axis=2) <= PIXEL_TOL).mean())


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    _need_chromium()
    root = tmp_path_factory.mktemp("browser")
    out = {}
    for name, ill in figures().items():
        w, h = int(round(ill.width)), int(round(ill.height))
        out[name] = (screenshot(ill.to_svg(), w, h, root / name), cairo_png(ill, root / f"{name}.png"))
    return out


@pytest.mark.parametrize("name", ["torus", "sphere", "box"])
def test_chromium_matches_cairosvg(shots, name):
    browser, cairo = shots[name]
    inked = (browser.min(axis=2) < 235).mean()
    assert inked > 0.1, f"the screenshot is (nearly) blank: {inked:.3f} of the pixels inked"
    mean, within = difference(browser, cairo)
    assert mean < MEAN_TOL and within >= SHARE_WITHIN, (
        f"{name}: mean |diff| {mean * 255:.2f}/255, {within:.4%} of pixels within {PIXEL_TOL}/255")


def test_the_comparison_discriminates(shots):
    # a different picture of the same size must fail: the torus shifted by 4 px
    browser, cairo = shots["torus"]
    shifted = np.full_like(cairo, 255)
    shifted[:, 4:] = cairo[:, :-4]
    mean, within = difference(browser, shifted)
    assert not (mean < MEAN_TOL and within >= SHARE_WITHIN), (mean, within)
