"""Start-up overhead of `vecillus render` (issue 9): what each figure of a batch pays.

    python benchmarks/startup.py [--runs 15] [--format svg] [--input stl] [--importtime]

Writes a one-triangle binary STL (or PLY, `--input ply`) to a temporary folder, then times,
alternately, `--runs` runs of `python -c pass` and of `python -m vecillus render one.stl -o x.svg` (the same
interpreter as this script; `--script` runs the `vecillus` found on PATH instead) and
prints both medians and their difference, the start-up overhead. With `--importtime` it
also lists the slowest top-level imports of one render (`python -X importtime`).
Wall-clock times are noisy: use the median of many runs, on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def one_triangle_stl(path):
    tri = struct.pack("<12f", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0)
    Path(path).write_bytes(b"\0" * 80 + struct.pack("<I", 1) + tri + b"\0\0")


def one_triangle_ply(path):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2)
    Path(path).write_bytes(head.encode() + body)


def timed(cmd, cwd):
    """(wall-clock, CPU user+system) seconds of one run of `cmd`."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    t = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return t, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def slowest_imports(vecillus_args, cwd, n=12):
    """The top-level imports of one run (those nothing else imported first), slowest first."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "vecillus", *vecillus_args], cwd=cwd,
                       capture_output=True, text=True, check=True)
    rows = []
    for line in r.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit() and not parts[2].startswith("  "):
            rows.append((int(parts[1]) / 1e6, parts[2].strip()))
    return sorted(rows, reverse=True)[:n]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--format", default="svg", choices=["svg", "pdf", "png"])
    ap.add_argument("--input", default="stl", choices=["stl", "ply"], help="the one-triangle mesh's format")
    ap.add_argument("--script", action="store_true", help="time the `vecillus` on PATH, not python -m vecillus")
    ap.add_argument("--importtime", action="store_true", help="also list the slowest imports")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        mesh = f"one.{args.input}"
        (one_triangle_stl if args.input == "stl" else one_triangle_ply)(Path(d) / mesh)
        if args.script:
            exe = shutil.which("vecillus")
            if exe is None:
                sys.exit("no `vecillus` on PATH")
            render = [exe]
        else:
            render = [sys.executable, "-m", "vecillus"]
        vecillus_args = ["render", mesh, "-o", f"x.{args.format}"]
        render += vecillus_args
        bare = [sys.executable, "-c", "pass"]
        timed(render, d)  # warm the file cache
        t_bare, t_render = [], []
        for _ in range(args.runs):
            t_bare.append(timed(bare, d))
            t_render.append(timed(render, d))
        b = [statistics.median(t) for t in zip(*t_bare)]
        r = [statistics.median(t) for t in zip(*t_render)]
        print(f"python {sys.version.split()[0]} ({sys.executable}), {args.runs} runs each, medians:")
        print(f"  {'':48s} {'wall':>7s} {'cpu':>7s}")
        for label, (w, c) in ((" ".join(["python", *bare[1:]]), b),
                              (" ".join([os.path.basename(render[0]), *render[1:]]), r)):
            print(f"  {label:48s} {w:6.3f}s {c:6.3f}s")
        print(f"  {'start-up overhead (difference)':48s} {r[0] - b[0]:6.3f}s {r[1] - b[1]:6.3f}s")
        if os.environ.get("PYTHONDONTWRITEBYTECODE"):
            print("  (PYTHONDONTWRITEBYTECODE is set: modules without a cached .pyc are compiled on every\n"
                  "   run, about 0.1 s more than an installed package, whose .pyc pip writes)")
        if args.importtime:
            print("slowest top-level imports of one render (cumulative):")
            for s, name in slowest_imports(vecillus_args, d):
                print(f"  {s:6.3f} s  {name}")


if __name__ == "__main__":
    main()
