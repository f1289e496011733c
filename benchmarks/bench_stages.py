"""Time each pipeline stage on icospheres and tori of about 1k, 10k and 100k faces.

    python benchmarks/bench_stages.py [--sizes 1000,10000,100000] [--repeat 3]

Stages, as `vecillus.render` times them: load (reading a binary PLY from disk into a
Scene), project, shade, visibility, lines; then write (SVG text and the file). Style
`gooch` (smooth gradients, highlights, lines), iso-like view (azimuth 20, elevation 30). Prints a Markdown table of the best of
`--repeat` runs, in seconds.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import trimesh

import vecillus


def icosphere(n):
    sub = max(0, round(math.log(n / 20, 4)))
    return trimesh.creation.icosphere(subdivisions=sub)


def torus(n):
    a = max(3, int(round(math.sqrt(n / 2 * 3))))
    b = max(3, int(round(n / 2 / a)))
    return trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=a, minor_sections=b)


def run_once(path, out):
    c = time.perf_counter
    ill = vecillus.render(str(path), style="gooch", azimuth=20, elevation=30, size="800x600")
    t = dict(ill.stats["seconds"])
    s = c(); ill.save(out); t["write"] = c() - s
    t["total"] = sum(t.values())
    return t, ill.stats["fragments"], out.stat().st_size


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
