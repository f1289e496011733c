"""Time each pipeline stage on icospheres and tori of about 1k, 10k and 100k faces.

    python benchmarks/bench_stages.py [--sizes 1000,10000,100000] [--repeat 3]

Stages: load (reading a binary PLY from disk into a Scene), project, shade, visibility,
lines, and write (SVG text, then the file). Prints a Markdown table of the best of
`--repeat` runs, in seconds.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

import vecillus
from vecillus.camera import make_camera, parse_size
from vecillus.illustration import Fills, Illustration
from vecillus.lines import visible_lines
from vecillus.projection import project
from vecillus.scene import load_scene
from vecillus.shading import shade
from vecillus.style import load_style
from vecillus.visibility import compute_fragments


def icosphere(n):
    sub = max(0, round(math.log(n / 20, 4)))
    return trimesh.creation.icosphere(subdivisions=sub)


def torus(n):
    a = max(3, int(round(math.sqrt(n / 2 * 3))))
    b = max(3, int(round(n / 2 / a)))
    return trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=a, minor_sections=b)


def run_once(path, out):
    t = {}
    c = time.perf_counter

    s = c(); scene = load_scene(path); t["load"] = c() - s
    style = load_style("gooch")
    page = parse_size("800x600")
    cam = make_camera(scene.vertices, page, azimuth=20, elevation=30)
    s = c(); proj = project(scene, cam); t["project"] = c() - s
    s = c()
    normals = np.where(proj.front[:, None], proj.normals, -proj.normals)
    colors = shade(normals, proj.view_dirs, style)
    t["shade"] = c() - s
    s = c(); frags = compute_fragments(proj, vecillus.AREA_EPS * page.width * page.height); t["visibility"] = c() - s
    s = c(); lines = visible_lines(scene, proj, style.lines.crease_angle); t["lines"] = c() - s
    ill = Illustration(fragments=Fills(frags.geometry, scene.face_index[frags.face], colors[frags.face], frags.depth),
                       lines=lines, camera=cam, page=page, style=style)
    s = c(); ill.save(out); t["write"] = c() - s
    t["total"] = sum(t.values())
    return t, len(frags.geometry), out.stat().st_size


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    stages = ["load", "project", "shade", "visibility", "lines", "write", "total"]
    print("| model | faces | " + " | ".join(stages) + " | fragments | SVG kB |")
    print("|---" * (len(stages) + 4) + "|")
    with tempfile.TemporaryDirectory() as d:
        for name, make in [("icosphere", icosphere), ("torus", torus)]:
            for n in sizes:
                mesh = make(n)
                path = Path(d) / f"{name}-{n}.ply"
                path.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary"))
                best = None
                for _ in range(args.repeat):
                    t, nfrag, size = run_once(path, Path(d) / "out.svg")
                    best = t if best is None else {k: min(best[k], t[k]) for k in t}
                cells = " | ".join(f"{best[k]:.3f}" for k in stages)
                print(f"| {name} | {len(mesh.faces)} | {cells} | {nfrag} | {size / 1000:.0f} |", flush=True)


if __name__ == "__main__":
    main()
