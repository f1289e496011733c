#!/usr/bin/env python3
"""Digests of the bytes vecillus writes, to show that a refactoring leaves every output unchanged.

    python3 benchmarks/output_digests.py > after.json
    PYTHONPATH=/tmp/before python3 benchmarks/output_digests.py > before.json
    python3 benchmarks/output_digests.py --compare before.json after.json

The cases: every bundled style on the bundled models (samples/models/), on the benchmark meshes
at 10k faces (benchmarks/models.py: sphere, torus, two tori, blob, drilled plate, open scan) and
on two CAD files; the assembly scene in every style, from the command line; PDF and PNG of a
few; a face-id render; and the gallery's quick previews (samples/make_gallery.py --quick). Each
case is rendered in a worker process and reported as the SHA-256 of its bytes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
STYLES = sorted(p.stem for p in (REPO / "styles").glob("*.yaml"))
MODELS = ["sample:claw", "sample:shaft", "sample:sphere", "sphere(10000)", "torus(10000)",
          "two_tori(10000)", "blob(10000)", "plate_with_holes(10000)", "scan_shell(10000)",
          "load_cad('featuretype')", "load_cad('angle_block')"]
EXTRA = [("torus(10000)", "gooch", ".pdf"), ("torus(10000)", "gooch", ".png"),
         ("sample:claw", "metal", ".png"), ("plate_with_holes(10000)", "lines", ".pdf")]


def _mesh(name):
    if name.startswith("sample:"):
        return str(REPO / "samples" / "models" / (name[7:] + ".ply"))
    sys.path.insert(0, str(HERE))
    import models as M  # noqa: F401  (the meshes are named as M.<generator>(...))
    return eval("M." + name)


def _render(case):
    import vecillus
    kind, mesh, style, suffix = case
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / ("out" + suffix)
        if kind == "scene":
            cmd = [sys.executable, "-m", "vecillus", "render", str(REPO / "samples" / "assembly" / "scene.yaml"),
                   "--style", style, "-o", str(out), "-q"]
            # (run in the temporary folder: `-m` puts the working folder first on the path, and a
            # checkout there would shadow the vecillus this script measures)
            subprocess.run(cmd, check=True, cwd=tmp, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        else:
            ill = vecillus.render(_mesh(mesh), style=style, face_ids=(kind == "ids"))
            ill.save(out)
        return f"{kind} {mesh} {style} {suffix}", hashlib.sha256(out.read_bytes()).hexdigest()


def _gallery():
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(REPO / "samples" / "make_gallery.py"), "--quick", "--out", tmp],
                       check=True, stdout=subprocess.DEVNULL)
        return {f"gallery {p.name}": hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(Path(tmp).iterdir()) if p.suffix in (".svg", ".png")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--no-gallery", action="store_true")
    args = ap.parse_args()
    if args.compare:
        a, b = (json.loads(Path(p).read_text()) for p in args.compare)
        changed = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
        missing = sorted(a.keys() ^ b.keys())
        for k in changed:
            print("changed:", k)
        for k in missing:
            print("only in one:", k)
        print(f"{len(a.keys() & b.keys()) - len(changed)} equal, {len(changed)} changed, {len(missing)} unpaired")
        return 1 if changed or missing else 0
    cases = [("mesh", m, s, ".svg") for m in MODELS for s in STYLES]
    cases += [("scene", "assembly", s, ".svg") for s in STYLES]
    cases += [("mesh", m, s, x) for m, s, x in EXTRA] + [("ids", "torus(10000)", "gooch", ".svg")]
    with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
        digests = dict(pool.map(_render, cases))
    if not args.no_gallery:
        digests.update(_gallery())
    print(json.dumps(digests, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
