#!/usr/bin/env python3
"""Before and after: one commit of vecillus against the working tree, beside matplotlib, in one run.

    git worktree add /tmp/before REV
    python3 benchmarks/before_after.py /tmp/before [--no-million]

Each cell is a fresh process timing render + SVG save in-process (imports left out), with its
peak RSS: "before" imports vecillus from the given checkout (PYTHONPATH), "after" from this one,
matplotlib is Poly3DCollection saved as SVG with the same view (azimuth 30, elevation 25,
800x600). Meshes: the CAD STL files and benchmarks/models.py's torus and drilled plate at 100k
faces, and the torus at 1M (vecillus only). Prints a Markdown table.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
MESHES = [f"load_cad('{n}')" for n in ("angle_block", "busted", "counter.unitsmm", "featuretype", "idler_riser",
                                       "plate_holes")] + ["torus(100000)", "plate_with_holes(100000)"]
MILLION = ["torus(1000000)"]


def job(which, mesh):
    """One cell, in this process: prints {"t": seconds, "mb": peak MB}."""
    import resource
    sys.path.insert(0, str(HERE))
    import models as M  # noqa: F401  (the meshes are named as M.<generator>(...))
    v, f = eval("M." + mesh)
    if which == "mpl":
        import matplotlib
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        t = time.perf_counter()
        fig = plt.figure(figsize=(8, 6), dpi=100)
        ax = fig.add_subplot(projection="3d", proj_type="ortho")
        ax.add_collection3d(Poly3DCollection(v[f], facecolor="0.7", edgecolor="none"))
        lo, hi = v.min(0), v.max(0)
        ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
        ax.view_init(elev=25, azim=30 - 90)
        ax.set_axis_off()
        fig.savefig(os.devnull, format="svg")
    else:
        import vecillus
        t = time.perf_counter()
        ill = vecillus.render((v, f), azimuth=30, elevation=25)
        ill.save(str(Path(os.environ.get("TMPDIR", "/tmp")) / f"before_after_{os.getpid()}.svg"))
    dt = time.perf_counter() - t
    print(json.dumps({"t": dt, "mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024, "faces": len(f)}))


def cell(which, mesh, before):
    env = dict(os.environ)
    if which == "before":
        env["PYTHONPATH"] = before
    else:
        env.pop("PYTHONPATH", None)
    r = subprocess.run([sys.executable, __file__, "--job", which, mesh], capture_output=True, text=True, env=env,
                       timeout=900)
    try:
        return json.loads(r.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        return {"t": float("nan"), "mb": 0, "faces": 0}


def main(argv):
    if argv[:1] == ["--job"]:
        return job(argv[1], argv[2])
    if not argv or not (Path(argv[0]) / "vecillus" / "__init__.py").is_file():
        # (else "before" would import whatever vecillus is installed, and compare it with itself)
        sys.exit(f"usage: {Path(__file__).name} CHECKOUT [--no-million]: CHECKOUT is a checkout of "
                 "vecillus to compare against (git worktree add /tmp/before REV)")
    before = str(Path(argv[0]).resolve())
    meshes = MESHES + ([] if "--no-million" in argv else MILLION)
    print("| mesh | faces | before | after | matplotlib | mpl ÷ before | mpl ÷ after |")
    print("|---|---|---|---|---|---|---|")
    for m in meshes:
        o, n = cell("before", m, before), cell("after", m, before)
        p = cell("mpl", m, before) if m not in MILLION else {"t": float("nan")}
        print(f"| {m} | {n['faces']} | {o['t']:.2f} s, {o['mb']} MB | {n['t']:.2f} s, {n['mb']} MB | {p['t']:.2f} s | "
              f"{p['t'] / o['t']:.2f} | {p['t'] / n['t']:.2f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
