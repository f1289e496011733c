#!/usr/bin/env python3
"""Speed against error (issues 4 and 9): vecillus (exact visibility), matplotlib's
Poly3DCollection and polyhedral, on the same meshes and the same camera, in one run.

    pip install matplotlib polyhedral          # benchmark-only; a missing one is skipped
    pip install -e '.[test]'                   # the error measures reuse tests/ helpers
    python benchmarks/speed_vs_error.py [--set all|smooth|cad] [--sizes 1000,10000,...]
        [--models a,b] [--timeout S] [--out DIR] [--quick] [--list]

Writes to benchmarks/results/ (or --out DIR): speed_vs_error.md (a Markdown table per job, then
growth exponents per family and the CAD set against matplotlib), speed_vs_error.png (time
against error, log scales) and speed_vs_faces.png (time against faces, log-log, one line per
family); the plots need matplotlib.

Meshes (benchmarks/models.py: seeded, deterministic, numpy/trimesh only; `--list` shows a run's
jobs), in two sets:
  smooth  a UV sphere, a torus, two interlocking tori (a Hopf link) and a dense organic blob (a
          cube-sphere displaced by seeded Gaussian bumps and dents), at about each of --sizes
          faces (default 1k, 10k, 100k, 1M).
  cad     the STL files in ../shared/models/cad/ beside the repository (angle_block, busted,
          counter.unitsmm, featuretype, idler_riser, plate_holes: copied unchanged from the
          models/ folder of the public trimesh repository, github.com/mikedh/trimesh, MIT);
          a plate with drilled holes (our own annulus triangulation, extruded; long slivers
          seen through holes) at 10k, 100k and 1M faces; a 2,000-sided capped cylinder (side
          quads as two long thin triangles, caps as fans of slivers); 250, 500, 1,000 and 4,000
          open triangles and 250 and 1,000 thin closed boxes stacked over one spot with seeded
          jitter, both seen from the top; an open, scan-like bowl of 80k faces (noisy, bumpy,
          ragged rim and drop-out holes: inside and outside both show). An explicit --sizes
          replaces the plate's and the bowl's face counts too (the file meshes, the cylinder
          and the stacks keep theirs).
Camera: azimuth 30, elevation 25 (the stacks: the top view, azimuth 0, elevation 90, looking
down -Z), orthographic, page 800x600 px.

Renderers (each job in its own forked process with a time limit, default 300 s; a job whose
first run is under 2 s is run 5 times, the renderers of a mesh in turn, and the median run
is reported: --repeat, --repeat-under):
  vecillus MODE  every entry of MODES: exact, the only visibility mode (fast mode, a depth
                 sort, was removed: issue 9); a mode whose keyword `render` rejects with
                 TypeError (an older vecillus) is skipped with a note.
                 Times: ill.stats["seconds"] per stage, plus `ill.save(...svg)`.
  matplotlib     Poly3DCollection (depth-sorted polygons) in an orthographic 3D axes with the
                 same view angles (matplotlib azim = our azimuth - 90), saved as SVG.
  polyhedral     Solid.from_polyhedron + render() (exact hidden-line removal, line work only).

Errors, against the independent reference in tests/support/reference.py:
  face-id err    the face-id SVG (vecillus: the same fragments written with face_ids=True;
                 matplotlib: the same figure with flat colours = face index + 1, antialiasing
                 off) rasterised by cairosvg at the page size, against the reference z-buffer;
                 a pixel is wrong only if its id is none of the reference ids in its 3x3
                 neighbourhood; fraction of covered pixels.
  mask err       the same for the covered region alone (object vs background).
  frag err       vecillus only: its fragments point-sampled at pixel centres (no SVG; were
                 two to overlap, the nearest by its depth would show), the same rule; isolates visibility from the SVG's coordinate rounding, which
                 dominates once faces are smaller than a pixel.
  line P / R     visible-line precision and recall within 1.5 px of the reference's visible
                 feature-edge samples (line_metrics of tests/support/compare.py; samples every
                 0.25 px, or sparser where that would exceed MAX_EDGE_SAMPLES); R* re-checks the samples
                 we miss with an exact point-in-triangle depth test against every triangle
                 (the reference finds occluders only among the triangles its z-buffer shows
                 near a sample, so behind sub-pixel faces it calls hidden samples visible).
Matplotlib's camera is its own (its axes box, its zoom); we read where it put every vertex
(ax.get_proj() then ax.transData), fit the affine map model -> page by least squares (exact
for an orthographic view: the residual is reported, ~1e-10 px), and build from it, plus a depth
row along the view direction, the mvp the reference z-buffer renders with. Polyhedral draws on
paper coordinates (u, v) = (p.U, p.V); they are mapped to our page by the same kind of exact fit.

Peak memory: each job runs in a child forked from a per-renderer "zygote" process that has
imported only that renderer (so the import footprint counts, as in a fresh process); the child
reads its own ru_maxrss right after the timed part (the untimed error-measurement outputs come
after). Jobs run one at a time.

Growth: per family and renderer, k = log(t_b / t_a) / log(n_b / n_a) between consecutive sizes
(t ~ faces^k; a job that hit the time limit counts as the limit: a lower bound), with the step
from the 100k- to the 1M-face mesh in a column of its own. mpl ÷ exact: matplotlib's total time
over vecillus exact's on the same mesh (above 1: vecillus is faster).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import pickle
import platform
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"
AZIMUTH, ELEVATION = 30.0, 25.0
W, H = 800, 600
SIZE = f"{W}x{H}"
# name -> keyword arguments for vecillus.render
MODES = {"exact": {}}
COMPETITORS = ("matplotlib", "polyhedral")
CREASE_DEG = 30.0  # the reference's and vecillus's default crease angle (polyhedral: 20)
MAX_EDGE_SAMPLES = 4_000_000  # the reference's feature-edge samples: ~0.4 kB each at its peak


# ============================================================================ models

sys.path.insert(0, str(HERE))
import models as M  # noqa: E402  (benchmarks/models.py: the generators, shared with tests/)

TOP = (0.0, 90.0)  # the "top" view: camera above, looking down -Z


@dataclasses.dataclass(frozen=True)
class Family:
    """One kind of mesh. make(size) -> (vertices, faces); sizes in the family's own unit."""
    name: str
    set: str  # "smooth" or "cad"
    make: object
    sizes: tuple  # default sizes; () = the smooth set's --sizes
    unit: str = "faces"  # what a size counts: faces (then --sizes applies), or sides/triangles/plates/file
    view: tuple = (AZIMUTH, ELEVATION)
    estimate: object = None  # size -> about how many faces (ordering the jobs)

    def faces_about(self, size):
        return self.estimate(size) if self.estimate else size


def _cad_family(name):
    path = M.cad_path(name)
    est = path.stat().st_size // 50 if path.exists() else 0  # binary STL: 50 bytes a face
    return Family(f"{name}.STL", "cad", lambda _size, _n=name: M.load_cad(_n), (0,), "file",
                  estimate=lambda _size, _e=est: _e)


FAMILIES = {f.name: f for f in [
    Family("sphere", "smooth", M.sphere, ()),
    Family("torus", "smooth", M.torus, ()),
    Family("two_tori", "smooth", M.two_tori, ()),
    Family("blob", "smooth", M.blob, ()),
    *[_cad_family(name) for name in M.CAD_FILES],
    Family("drilled_plate", "cad", M.plate_with_holes, (10_000, 100_000, 1_000_000)),
    Family("capped_cylinder", "cad", M.capped_cylinder, (2000,), "sides", estimate=lambda s: 4 * s),
    Family("stacked_triangles", "cad", M.stacked_triangles, (250, 500, 1000, 4000), "triangles",
           view=TOP),
    Family("stacked_plates", "cad", M.stacked_plates, (250, 1000), "plates", view=TOP,
           estimate=lambda s: 12 * s),
    Family("scan_shell", "cad", M.scan_shell, (80_000,)),
]}
SETS = {"smooth": [k for k, f in FAMILIES.items() if f.set == "smooth"],
        "cad": [k for k, f in FAMILIES.items() if f.set == "cad"]}
SETS["all"] = SETS["smooth"] + SETS["cad"]
DEFAULT_SIZES = (1000, 10_000, 100_000, 1_000_000)


# ============================================================================ camera

def view_basis(az_deg=AZIMUTH, el_deg=ELEVATION):
    """(right, up, toward-camera) unit vectors, Z up (camera.py's conventions)."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    r = np.array([math.cos(az), math.sin(az), 0.0])
    u = np.cross(d, r)
    return r, u / np.linalg.norm(u), d


def bench_mvp(v, view=(AZIMUTH, ELEVATION)):
    """vecillus's own camera for this mesh (the mvp `render` would report)."""
    from vecillus.camera import make_camera
    from vecillus.spec import parse_page
    return np.asarray(make_camera(v, parse_page(SIZE), azimuth=view[0], elevation=view[1]).mvp)


def page_of(v, mvp):
    clip = np.c_[v, np.ones(len(v))] @ np.asarray(mvp).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) * 0.5 * W, (1 - ndc[:, 1]) * 0.5 * H]


def fit_affine(src, dst):
    """Least-squares affine map src (N,k) -> dst (N,2); returns (2, k+1) and max residual."""
    X = np.c_[src, np.ones(len(src))]
    A, *_ = np.linalg.lstsq(X, dst, rcond=None)
    return A.T, float(np.abs(X @ A - dst).max())


def mvp_from_page_map(A, v, view=(AZIMUTH, ELEVATION)):
    """An orthographic mvp whose page mapping is the affine A (2x4: model -> page) and whose
    depth runs along our view direction (nearer = smaller), z within [-1, 1] over the model."""
    _, _, d = view_basis(*view)
    c = (v.min(0) + v.max(0)) / 2
    R = max(float(np.linalg.norm(v - c, axis=1).max()), 1e-300) * 1.01
    e3 = np.array([0.0, 0.0, 0.0, 1.0])
    row_z = np.r_[-d / R, d @ c / R]
    return np.stack([2.0 / W * A[0] - e3, -2.0 / H * A[1] + e3, row_z, e3])


# ============================================================================ jobs (children)

def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def job_vecillus(job):
    import vecillus
    kw = dict(azimuth=job["view"][0], elevation=job["view"][1], size=SIZE, **job["mode_kw"])
    out = Path(job["dir"])
    t0 = time.perf_counter()
    try:
        ill = vecillus.render(job["ply"], **kw)
    except TypeError as e:
        if any(k in str(e) for k in job["mode_kw"]):
            return {"skipped": f"render() rejects {job['mode_kw']} ({e})"}
        raise
    t1 = time.perf_counter()
    ill.save(out / "out.svg")
    t2 = time.perf_counter()
    res = {"rss_mb": _rss_mb(), "total": t2 - t0, "bytes": (out / "out.svg").stat().st_size}
    stages = {k: float(s) for k, s in dict(ill.stats.get("seconds", {})).items()}
    stages["svg"] = t2 - t1
    res["stages"] = stages
    res["unclocked"] = (t1 - t0) - sum(v for k, v in stages.items() if k != "svg")
    # untimed: the same fragments as a face-id SVG, the lines and the camera
    try:
        fid = dataclasses.replace(ill, face_ids=True).to_svg()  # composes its own Drawing
        res["face_id_source"] = "same fragments, face_ids=True"
    except Exception:  # the Illustration changed shape: render the face ids
        fid = vecillus.render(job["ply"], face_ids=True, **kw).to_svg()
        res["face_id_source"] = "render(face_ids=True)"
    (out / "ids.svg").write_text(fid)
    with open(out / "lines.pkl", "wb") as fh:
        pickle.dump({k: list(v) for k, v in ill.lines.items()}, fh)
    with open(out / "fragments.pkl", "wb") as fh:
        pickle.dump((list(ill.fragments.geometry), np.asarray(ill.fragments.face),
                     np.asarray(getattr(ill.fragments, "depth", np.zeros(len(ill.fragments.face))))), fh)
    res["mvp"] = np.asarray(ill.mvp).tolist()
    res["stats"] = {k: v for k, v in ill.stats.items() if k != "seconds"}
    return res


def _mpl_figure(v, view):
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(W / 72.0, H / 72.0), dpi=72)
    ax = fig.add_axes([0, 0, 1, 1], projection="3d")
    ax.set_proj_type("ortho")
    ax.view_init(elev=view[1], azim=view[0] - 90.0, roll=0)
    lo, hi = v.min(0), v.max(0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-12 * (hi - lo).max()), zoom=1.0)
    ax.set_axis_off()
    ax.margins(0)
    return fig, ax


def job_matplotlib(job):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d import proj3d
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    data = np.load(job["npz"])
    v, f = data["v"], data["f"]
    out = Path(job["dir"])
    t0 = time.perf_counter()
    fig, ax = _mpl_figure(v, job["view"])
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    r, u, d = view_basis(*job["view"])
    light = (r + u) / np.linalg.norm(r + u)
    lam = np.abs(n @ light) * 0.7 + 0.3  # flat two-sided Lambert, grey
    colors = np.c_[np.repeat(lam[:, None] * 0.75, 3, axis=1), np.ones(len(f))]
    coll = Poly3DCollection(tri, facecolors=colors, edgecolors="none", linewidths=0)
    coll.set_clip_on(False)  # the 3D axes box would crop a wide model
    ax.add_collection3d(coll)
    fig.savefig(out / "out.svg", format="svg", transparent=True)
    t1 = time.perf_counter()
    res = {"rss_mb": _rss_mb(), "total": t1 - t0, "bytes": (out / "out.svg").stat().st_size,
           "stages": {}}
    plt.close(fig)
    # untimed: the face-id figure, and where matplotlib put every vertex on the page
    fig, ax = _mpl_figure(v, job["view"])
    code = np.arange(1, len(f) + 1)
    ids = np.c_[(code >> 16) & 255, (code >> 8) & 255, code & 255] / 255.0
    coll = Poly3DCollection(tri, facecolors=np.c_[ids, np.ones(len(f))], edgecolors="none",
                            linewidths=0, antialiased=False)
    coll.set_clip_on(False)
    ax.add_collection3d(coll)
    fig.savefig(out / "ids.svg", format="svg", transparent=True)
    xs, ys, _ = proj3d.proj_transform(v[:, 0], v[:, 1], v[:, 2], ax.get_proj())
    disp = ax.transData.transform(np.c_[xs, ys])
    np.save(out / "page.npy", np.c_[disp[:, 0], H - disp[:, 1]])
    plt.close(fig)
    return res


def job_polyhedral(job):
    import polyhedral
    import polyhedral.core
    import shapely
    polyhedral.core.CREASE_DEG = CREASE_DEG  # same feature edges as the reference
    data = np.load(job["npz"])
    v, f = data["v"], data["f"]
    c = (v.min(0) + v.max(0)) / 2
    scale = 100.0 / max(float(np.linalg.norm(v - c, axis=1).max()), 1e-300)  # ~100 mm radius
    vm = (v - c) * scale
    r, u, d = view_basis(*job["view"])
    out = Path(job["dir"])
    t0 = time.perf_counter()
    solid = polyhedral.Solid.from_polyhedron(vm.tolist(), f.tolist())
    t1 = time.perf_counter()
    view = polyhedral.View("bench", tuple(r), tuple(u), tuple(-d))
    rr = polyhedral.render([solid], view, style=polyhedral.Linework(hidden=False))
    t2 = time.perf_counter()
    res = {"rss_mb": _rss_mb(), "total": t2 - t0,
           "stages": {"from_polyhedron": t1 - t0, "render": t2 - t1}}
    # paper (u, v) = (p.U, p.V) -> our page, fitted exactly on the vertices
    uv = np.c_[vm @ r, vm @ u]
    A, resid = fit_affine(uv, page_of(v, np.asarray(job["mvp"])))
    lines = []
    for g in rr.visible:
        xy = shapely.get_coordinates(g)
        lines.append(shapely.LineString(np.c_[xy, np.ones(len(xy))] @ A.T))
    res["fit_residual_px"] = resid
    with open(out / "lines.pkl", "wb") as fh:
        pickle.dump({"visible": lines}, fh)
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">']
    for g in lines:
        xy = shapely.get_coordinates(g)
        svg.append('<path fill="none" stroke="#000" d="M' + " ".join(f"{x:.2f},{y:.2f}" for x, y in xy) + '"/>')
    svg.append("</svg>\n")
    (out / "out.svg").write_text("\n".join(svg))
    res["bytes"] = (out / "out.svg").stat().st_size
    return res


JOBS = {"vecillus": job_vecillus, "matplotlib": job_matplotlib, "polyhedral": job_polyhedral}
PRELOAD = {"vecillus": ["vecillus", "shapely", "trimesh", "svgwrite", "cairosvg"],
           "matplotlib": ["matplotlib", "matplotlib.pyplot", "mpl_toolkits.mplot3d"],
           "polyhedral": ["polyhedral", "shapely"]}


def zygote_main(renderer):
    """Import one renderer, then fork a child per job read from stdin (JSON lines)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        for mod in PRELOAD[renderer]:
            importlib.import_module(mod)
    except Exception as e:
        print(json.dumps({"ready": False, "error": f"{type(e).__name__}: {e}"}), flush=True)
        return
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        job = json.loads(line)
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:
            code = 0
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                res = JOBS[renderer](job)
                Path(job["result"]).write_text(json.dumps(res))
            except BaseException:
                Path(job["result"] + ".err").write_text(traceback.format_exc())
                code = 1
            os._exit(code)
        timed_out = False
        while True:
            wpid, status, ru = os.wait4(pid, os.WNOHANG)
            if wpid:
                break
            if time.perf_counter() - t0 > job["timeout"]:
                os.kill(pid, signal.SIGKILL)
                wpid, status, ru = os.wait4(pid, 0)
                timed_out = True
                break
            time.sleep(0.01)
        print(json.dumps({"timed_out": timed_out, "exit": os.waitstatus_to_exitcode(status),
                          "wall": time.perf_counter() - t0, "maxrss_mb": ru.ru_maxrss / 1024.0}),
              flush=True)


class Zygote:
    def __init__(self, renderer):
        self.p = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--zygote", renderer],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                  cwd=str(REPO))
        hello = json.loads(self.p.stdout.readline() or '{"ready": false, "error": "no answer"}')
        self.ready, self.error = hello.get("ready", False), hello.get("error")

    def run(self, job):
        self.p.stdin.write(json.dumps(job) + "\n")
        self.p.stdin.flush()
        reply = json.loads(self.p.stdout.readline())
        res = {}
        if Path(job["result"]).exists():
            res = json.loads(Path(job["result"]).read_text())
        elif Path(job["result"] + ".err").exists():
            res = {"error": Path(job["result"] + ".err").read_text().strip().splitlines()[-1]}
        res["_reply"] = reply
        return res

    def close(self):
        try:
            self.p.stdin.close()
            self.p.wait(timeout=10)
        except Exception:
            self.p.kill()


# ============================================================================ error measures

def sample_fragments(geoms, face, depth=None, budget=4_000_000):
    """Face ids of fragments point-sampled at pixel centres, (H, W), -1 where none: where
    fragments overlap, the nearest (smallest depth, then lower index) shows. Fragments are taken
    nearest first, in runs whose bounding boxes cover at most `budget` pixels, and each run is
    tested only at the pixels no nearer fragment took."""
    import shapely
    geoms = np.asarray(geoms, dtype=object)
    img = np.full((H, W), -1, dtype=np.int64)
    n = len(geoms)
    if n:
        d = np.zeros(n) if depth is None else np.asarray(depth, np.float64)
        order = np.lexsort((np.arange(n), d))
        face = np.asarray(face)[order]
        geoms = geoms[order]
        b = shapely.bounds(geoms)  # pixel centre c + 0.5 within [minx, maxx], likewise rows
        c0 = np.clip(np.ceil(b[:, 0] - 0.5), 0, W).astype(np.int64)
        c1 = np.clip(np.floor(b[:, 2] - 0.5) + 1, 0, W).astype(np.int64)
        r0 = np.clip(np.ceil(b[:, 1] - 0.5), 0, H).astype(np.int64)
        r1 = np.clip(np.floor(b[:, 3] - 0.5) + 1, 0, H).astype(np.int64)
        cum = np.cumsum(np.maximum(c1 - c0, 0) * np.maximum(r1 - r0, 0))
        s0 = 0
        while s0 < n:
            base = cum[s0 - 1] if s0 else 0
            s1 = max(int(np.searchsorted(cum, base + budget, side="right")), s0 + 1)
            R0, R1 = int(r0[s0:s1].min()), int(r1[s0:s1].max())
            C0, C1 = int(c0[s0:s1].min()), int(c1[s0:s1].max())
            if R1 > R0 and C1 > C0:
                sub = img[R0:R1, C0:C1]  # a view: written through
                rr, cc = np.nonzero(sub < 0)
                if len(rr):
                    pts = shapely.points(cc + C0 + 0.5, rr + R0 + 0.5)
                    pi, gi = shapely.STRtree(geoms[s0:s1]).query(pts, predicate="intersects")
                    o = np.lexsort((gi, pi))
                    pi, gi = pi[o], gi[o]
                    first = np.r_[True, pi[1:] != pi[:-1]] if len(pi) else np.zeros(0, bool)
                    sub[rr[pi[first]], cc[pi[first]]] = face[s0 + gi[first]]
            s0 = s1
    return img


class Measures:
    """The reference z-buffer and visible-edge samples per (mesh, mvp), and our comparisons."""

    def __init__(self):
        if str(REPO) not in sys.path:
            sys.path.insert(0, str(REPO))  # the tests' reference and comparisons: tests/support/
        from tests.support import compare, reference
        self.R, self.A = reference, compare
        self._cache = {}

    def _ref(self, key, v, f, mvp):
        k = (key, np.asarray(mvp, np.float64).tobytes())
        if k not in self._cache:
            self._cache = {kk: vv for kk, vv in self._cache.items() if kk[0] == key}  # bound memory
            raster = self.R.rasterize(v, f, mvp, W, H)
            self._cache[k] = {"raster": raster, "samples": None, "step": None}
        return self._cache[k]

    def step_note(self, key, mvp):
        """A note when the reference sampled the edges more sparsely than every 0.25 px."""
        c = self._cache.get((key, np.asarray(mvp, np.float64).tobytes()), {})
        st = c.get("step")
        return f"reference edge samples every {st:.2f} px" if st and st > 0.25 else ""

    def face_ids(self, key, v, f, mvp, svg_bytes):
        ref = self._ref(key, v, f, mvp)["raster"].face
        svg = svg_bytes.decode("utf-8") if isinstance(svg_bytes, bytes) else svg_bytes
        if "crispEdges" not in svg[:2000]:  # matplotlib: no anti-aliasing when measuring
            svg = svg.replace("<svg ", '<svg shape-rendering="crispEdges" ', 1)
        ours = self.A.decode_face_ids(self.A.svg_to_rgba(svg, W, H))
        frac = float(self.A.id_disagreement(ours, ref)[0])
        mask = float(self.A.id_disagreement(np.where(ours >= 0, 0, -1), np.where(ref >= 0, 0, -1))[0])
        return frac, mask

    def fragments(self, key, v, f, mvp, geoms, face, depth=None, budget=4_000_000):
        """Fragments point-sampled at pixel centres (no SVG, no rounding) against the reference
        (sample_fragments: a stack of page-sized faces costs about one page per run of
        fragments, not one page per face)."""
        ref = self._ref(key, v, f, mvp)["raster"].face
        return float(self.A.id_disagreement(sample_fragments(geoms, face, depth, budget), ref)[0])

    def edge_step(self, v, f, mvp, step=0.25):
        """The reference's spacing of feature-edge samples: 0.25 px, or wider so that there are
        at most MAX_EDGE_SAMPLES of them (its memory and time go with their number; stacks of
        page-sized faces would want tens of millions). Estimated from the edges' page lengths."""
        fe = self.R.feature_edges(v, f, mvp, CREASE_DEG)
        sel = np.nonzero(fe.any)[0]
        if not len(sel):
            return step
        pa, pb = (np.clip(page_of(x, mvp), [0, 0], [W, H]) for x in (fe.a[sel], fe.b[sel]))
        n = float((np.linalg.norm(pb - pa, axis=1) / step + 1).sum())
        return step * max(1.0, n / MAX_EDGE_SAMPLES)

    def lines(self, key, v, f, mvp, lines):
        """(precision, recall, recall with disputed samples re-checked)."""
        c = self._ref(key, v, f, mvp)
        if c["samples"] is None:
            c["step"] = self.edge_step(v, f, mvp)
            c["samples"] = self.R.visible_edge_samples(v, f, mvp, W, H, raster=c["raster"],
                                                       step=c["step"], crease_deg=CREASE_DEG)
        S = c["samples"]
        pts = S.points(visible=True)
        p, r, _ = self.A.line_metrics(lines, pts, W, H)
        if r >= 1.0:
            return p, r, r
        # The reference looks for a sample's occluder only among the triangles its z-buffer
        # shows in the 5x5 pixels around it; where faces are smaller than a pixel the real
        # occluder may show in none, and a hidden sample passes for visible. Re-check the
        # samples we do not cover against every triangle (exact point-in-triangle and depth).
        from scipy.spatial import cKDTree
        _, _, ours = self.A.resample_lines([g for k in lines for g in lines[k]])
        sel = np.nonzero(S.visible)[0]
        if len(ours):
            d, _ = cKDTree(ours).query(S.xy[sel], distance_upper_bound=3.0)
            missed = sel[d > 1.5]
        else:
            missed = sel
        hidden = self._exactly_hidden(S, c["raster"].tris, mvp, missed)
        r2 = 1.0 - (len(missed) - int(hidden.sum())) / max(len(sel) - int(hidden.sum()), 1)
        return p, r, r2

    def _exactly_hidden(self, S, tris, mvp, idx, rel_tol=1e-4):
        import shapely
        if len(idx) == 0 or tris.perspective:
            return np.zeros(len(idx), dtype=bool)
        xy = S.xy[idx]
        e = S.edge[idx]
        ca, cb = self.R.to_clip(S.edges.a[e], mvp), self.R.to_clip(S.edges.b[e], mvp)
        pa, pb = ca[:, :2] / ca[:, 3:4], cb[:, :2] / cb[:, 3:4]
        pa, pb = self.R.ndc_to_page(pa, W, H), self.R.ndc_to_page(pb, W, H)
        seg = pb - pa
        t = np.einsum("ij,ij->i", xy - pa, seg) / np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
        ze = (ca[:, 2] / ca[:, 3]) * (1 - t) + (cb[:, 2] / cb[:, 3]) * t
        P = tris.page
        lo, hi = P.min(1), P.max(1)
        tree = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        tol = rel_tol * max(float(np.ptp(tris.ndc_z)), 1e-12)
        hid = np.zeros(len(idx), dtype=bool)
        pts = shapely.points(xy)
        step = 1000  # samples per query: a sample over a stack of faces meets every one of them
        for k in range(0, len(idx), step):
            si, ti = tree.query(pts[k:k + step])
            si += k
            own = (S.edges.faces[e[si]] == tris.face[ti][:, None]).any(axis=1)
            si, ti = si[~own], ti[~own]
            x, y = xy[si, 0], xy[si, 1]
            (x0, y0), (x1, y1), (x2, y2) = P[ti, 0].T, P[ti, 1].T, P[ti, 2].T
            den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
            ok = den != 0
            den = np.where(ok, den, 1.0)
            l0 = ((y1 - y2) * (x - x2) + (x2 - x1) * (y - y2)) / den
            l1 = ((y2 - y0) * (x - x2) + (x0 - x2) * (y - y2)) / den
            l2 = 1 - l0 - l1
            inside = ok & (np.minimum(np.minimum(l0, l1), l2) >= -1e-9)
            Z = tris.ndc_z[ti]
            z = l0 * Z[:, 0] + l1 * Z[:, 1] + l2 * Z[:, 2]
            hid[si[inside & (z < ze[si] - tol)]] = True
        return hid


# ============================================================================ driver

@dataclasses.dataclass
class Row:
    model: str
    faces: int
    renderer: str  # "vecillus exact", "matplotlib", ...
    stages: dict = dataclasses.field(default_factory=dict)
    total: float | None = None
    rss_mb: float | None = None
    bytes: int | None = None
    face_err: float | None = None
    frag_err: float | None = None
    mask_err: float | None = None
    line_p: float | None = None
    line_r: float | None = None
    line_r2: float | None = None
    note: str = ""
    seconds_shown: str = ""
    set: str = ""  # "smooth" or "cad"
    size: int = 0  # the size asked of the family's generator (its own unit)
    view: tuple = (AZIMUTH, ELEVATION)
    timed_out: bool = False
    runs: int = 1  # runs timed (the median shown)


def _repeat_short(short, runs):
    """Runs every short job (rows, zygotes and jobs of one mesh, each with its first result) until
    it has `runs` runs, the renderers in turn (A B A B ...), so that a drift of the machine's
    speed falls on both alike; then gives each row the total of its median run (and that run's
    stages), and the largest peak memory. One run of a job of some 50 ms is at the mercy of the
    machine's noise (on a shared 2-core machine single runs of one job were seen 2x apart); the
    outputs, and so the error columns, are the same bytes every run. A run that fails ends that
    job's repeats."""
    done = [[res] for _, _, _, res in short]
    for _ in range(runs - 1):
        for (row, zygote, job, _), got in zip(short, done):
            if got[-1] is None:
                continue
            res = zygote.run(job)
            reply = res.pop("_reply")
            ok = not reply["timed_out"] and reply["exit"] == 0 and "total" in res
            got.append(res if ok else None)
    for (row, _, _, _), got in zip(short, done):
        got = [r for r in got if r is not None]
        med = sorted(got, key=lambda r: r["total"])[(len(got) - 1) // 2]
        row.total, row.rss_mb, row.runs = med["total"], max(r["rss_mb"] for r in got), len(got)
        if row.stages:
            row.stages = med["stages"]


def _available(renderer):
    return importlib.util.find_spec(renderer) is not None


def _fmt(x, spec):
    return "–" if x is None else format(x, spec)


def _pct(x):
    if x is None:
        return "–"
    return "0" if x == 0 else f"{100 * x:.3g} %"


def _short(n):
    return f"{n / 1e6:.3g}M" if n >= 1e6 else f"{n / 1e3:.3g}k" if n >= 1e4 else str(n)


def _mpl_over_exact(rows):
    """(model, faces) -> matplotlib's total time / vecillus exact's, where both finished."""
    t = {(r.model, r.faces, r.renderer): r.total for r in rows if r.total is not None}
    return {(m, n): t[(m, n, "matplotlib")] / t[(m, n, "vecillus exact")]
            for (m, n, rend) in t if rend == "matplotlib" and (m, n, "vecillus exact") in t
            and t[(m, n, "vecillus exact")] > 0}


@dataclasses.dataclass(frozen=True)
class Step:
    """The growth from one size of a family to the next: faces a -> b, the time exponent (a
    lower bound where the larger job timed out), the sizes the family names them by, and the
    exponent of the output's bytes (None where a job wrote none)."""
    faces_a: int
    faces_b: int
    exponent: float
    lower_bound: bool
    size_a: int
    size_b: int
    output_exponent: float | None

    def shown(self):
        return f"{'> ' if self.lower_bound else ''}{self.exponent:.2f}"


def growth(rows, timeout):
    """{(model, renderer): [Step]} for consecutive sizes of one family: log(t_b / t_a) /
    log(n_b / n_a), and the same of the output's bytes. A job that timed out counts as taking
    the time limit, which makes the exponent a lower bound."""
    out = {}
    for r in rows:
        out.setdefault((r.model, r.renderer), []).append(r)
    res = {}
    for key, rs in out.items():
        pts = [(r.faces, r.total, False, r.size, r.bytes) for r in rs if r.total is not None]
        pts += [(r.faces, timeout, True, r.size, None) for r in rs if r.timed_out]
        pts.sort(key=lambda p: p[:4])
        steps = []
        for (na, ta, la, sa, ba), (nb, tb, lb, sb, bb) in zip(pts, pts[1:]):
            if la or nb <= na or ta <= 0:
                break
            grown = math.log(bb / ba) / math.log(nb / na) if ba and bb else None
            steps.append(Step(na, nb, math.log(tb / ta) / math.log(nb / na), lb, sa, sb, grown))
        if steps:
            res[key] = steps
    return res


def write_table(rows, stage_names, meta, path, timeout=300.0):
    ratio = _mpl_over_exact(rows)
    head = (["model", "faces", "renderer"] + stage_names
            + ["total s", "peak MB", "output kB", "face-id err", "frag err", "mask err", "line P",
               "line R", "line R*", "mpl ÷ exact", "note"])
    out = ["# Speed against error\n", meta, "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r.model, str(r.faces), r.renderer]
        cells += [_fmt(r.stages.get(s), ".3f") for s in stage_names]
        total = r.seconds_shown or _fmt(r.total, ".2f")
        rat = ratio.get((r.model, r.faces)) if r.renderer == "matplotlib" else None
        cells += [total, _fmt(r.rss_mb, ".0f"), _fmt(None if r.bytes is None else r.bytes / 1000, ".0f"),
                  _pct(r.face_err), _pct(r.frag_err), _pct(r.mask_err), _fmt(r.line_p, ".4f"),
                  _fmt(r.line_r, ".4f"), _fmt(r.line_r2, ".4f"), _fmt(rat, ".2f"), r.note]
        out.append("| " + " | ".join(cells) + " |")

    # growth with size, per generated family
    g = growth([r for r in rows if not r.model.endswith(".STL")], timeout)
    if g:
        out += ["", "## Growth with size", "",
                "Exponent k in t ~ faces^k between consecutive sizes of one family, "
                "log(t_b / t_a) / log(n_b / n_a) (1 = linear, 2 = quadratic); '>' where the "
                f"larger job hit the {timeout:g} s limit (taken as its time: a lower bound). "
                "*100k → 1M* is the step between the families' 100k- and 1M-face meshes; "
                "*output 100k → 1M* is the same exponent of the output's size (bytes) over that "
                "step: what shows, and must be written, grows as fast as that.", "",
                "| model | renderer | k per step | 100k → 1M | output 100k → 1M |", "|---|---|---|---|---|"]
        for (model, rend), steps in g.items():
            cells = "; ".join(f"{_short(st.faces_a)} → {_short(st.faces_b)}: {st.shown()}" for st in steps)
            big = [st for st in steps if (st.size_a, st.size_b) == (100_000, 1_000_000)]
            t_big, b_big = (big[0].shown(), _fmt(big[0].output_exponent, ".2f")) if big else ("–", "–")
            out.append(f"| {model} | {rend} | {cells} | {t_big} | {b_big} |")

    # the CAD set beside matplotlib
    cad = [r for r in rows if r.set == "cad"]
    if cad:
        out += ["", "## CAD set: vecillus against matplotlib", "",
                "*mpl ÷ exact* = matplotlib's total time / vecillus exact's (above 1: vecillus is "
                "faster); errors as in the table above.", "",
                "| model | faces | view | exact s | matplotlib s | mpl ÷ exact "
                "| face-id err exact | face-id err mpl | line P / R* exact |",
                "|---|---|---|---|---|---|---|---|---|"]
        by = {(r.model, r.faces, r.renderer): r for r in cad}
        names = list(FAMILIES)
        seen = sorted({(r.model, r.faces) for r in cad},
                      key=lambda mn: (names.index(mn[0]) if mn[0] in names else len(names), mn[1]))
        for m, n in seen:
            ex, mp = (by.get((m, n, k)) for k in ("vecillus exact", "matplotlib"))
            view = next(r.view for r in cad if (r.model, r.faces) == (m, n))
            vname = "top" if tuple(view) == TOP else f"{view[0]:g}/{view[1]:g}"

            def sec(x):
                return "–" if x is None else (x.seconds_shown or _fmt(x.total, ".2f"))

            lines = "–" if ex is None or ex.line_p is None else f"{ex.line_p:.4f} / {ex.line_r2:.4f}"
            out.append(f"| {m} | {n} | {vname} | {sec(ex)} | {sec(mp)} | "
                       f"{_fmt(ratio.get((m, n)), '.2f')} | {_pct(ex and ex.face_err)} | "
                       f"{_pct(mp and mp.face_err)} | {lines} |")
    path.write_text("\n".join(out) + "\n")


_FILLED = "osD^v<>ph*XP8"
_HOLLOW = "osD^<>v"


def _marker_styles(models):
    """model -> (marker, hollow): filled markers for generated meshes, hollow for the CAD files;
    fixed by the order of FAMILIES, so that a family looks the same in every run and plot."""
    styles, nf, nh = {}, 0, 0
    for m in list(FAMILIES) + [m for m in models if m not in FAMILIES]:
        if m.endswith(".STL"):
            styles[m] = (_HOLLOW[nh % len(_HOLLOW)], True)
            nh += 1
        else:
            styles[m] = (_FILLED[nf % len(_FILLED)], False)
            nf += 1
    return {m: styles[m] for m in models}


def _family_order(models):
    """The models in the order of FAMILIES (others after them)."""
    names = list(FAMILIES)
    return sorted(dict.fromkeys(models), key=lambda m: (names.index(m) if m in names else len(names), m))


def _family_colors(models):
    """model -> colour, fixed by the order of FAMILIES, generated families before the CAD files
    (those have hollow markers too): tab20's ten strong hues first, then its ten light ones."""
    import matplotlib.pyplot as plt
    cmap = plt.get_cmap("tab20")
    hues = [cmap(i) for i in range(0, 20, 2)] + [cmap(i) for i in range(1, 20, 2)]
    names = _family_order(list(FAMILIES) + list(models))
    names = [m for m in names if not m.endswith(".STL")] + [m for m in names if m.endswith(".STL")]
    return {m: hues[names.index(m) % len(hues)] for m in models}


def write_plot(rows, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "plot not written: matplotlib is not importable"
    floor = 1e-6
    colors = {}
    palette = ["#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e", "#8c564b"]
    models = _family_order(r.model for r in rows)
    styles = _marker_styles(models)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6))
    for ax, (label, fn) in zip(axes, [
            ("face-id mismatch (fraction of covered px)", lambda r: r.face_err),
            ("line error 1 - min(precision, recall*)",
             lambda r: None if r.line_p is None else 1 - min(r.line_p, r.line_r2))]):
        for r in rows:
            e = fn(r)
            if r.total is None or e is None or r.seconds_shown:
                continue
            c = colors.setdefault(r.renderer, palette[len(colors) % len(palette)])
            mk, hollow = styles[r.model]
            ax.scatter(r.total, max(e, floor), marker=mk, s=14 + 10 * math.log10(max(r.faces, 10)),
                       alpha=0.8, facecolors="none" if hollow else c,
                       edgecolors=c if hollow else "none", linewidths=1.0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(floor, color="#999", lw=0.8, ls="--")
        ax.text(ax.get_xlim()[0] if ax.has_data() else 1, floor * 1.15, " 0 (plotted at 1e-6)",
                fontsize=7, color="#666")
        ax.set_xlabel("total time, s (log)")
        ax.set_ylabel(label + " (log)")
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    handles = [plt.Line2D([], [], color=c, marker="o", ls="", label=k) for k, c in colors.items()]
    handles += [plt.Line2D([], [], color="#444", marker=mk, ls="", label=k,
                           markerfacecolor="none" if hollow else "#444")
                for k, (mk, hollow) in styles.items()]
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 7), fontsize=8, frameon=False)
    fig.suptitle("Speed against error (marker size ~ log faces; hollow markers: the CAD files)",
                 y=0.02, fontsize=9)
    nrow = math.ceil(len(handles) / 7)
    fig.tight_layout(rect=(0, 0.04, 1, 1 - 0.035 * nrow - 0.01))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return ""


def write_faces_plot(rows, path, timeout=300.0):
    """Time against faces (log-log), one panel per renderer, one line per mesh family."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "plot not written: matplotlib is not importable"
    renderers = [k for k in ("vecillus exact", "matplotlib")
                 if any(r.renderer == k and (r.total is not None or r.timed_out) for r in rows)]
    if not renderers:
        return "no timings to plot"
    models = _family_order(r.model for r in rows)
    styles = _marker_styles(models)
    color = _family_colors(models)
    fig, axes = plt.subplots(1, len(renderers), figsize=(5 * len(renderers) + 1, 5.5),
                             sharex=True, sharey=True, squeeze=False)
    axes = axes[0]
    for ax, rend in zip(axes, renderers):
        for m in models:
            rs = sorted((r for r in rows if r.model == m and r.renderer == rend), key=lambda r: r.faces)
            done = [(r.faces, r.total) for r in rs if r.total is not None]
            late = [(r.faces, timeout) for r in rs if r.timed_out]
            mk, hollow = styles[m]
            if done:
                x, y = zip(*done)
                ax.plot(x, y, color=color[m], marker=mk, ms=5, lw=1.2,
                        markerfacecolor="none" if hollow else color[m])
            if late:
                if done:
                    ax.plot([done[-1][0], late[0][0]], [done[-1][1], late[0][1]], color=color[m],
                            lw=1.0, ls=":")
                ax.plot(*zip(*late), color=color[m], marker=mk, ms=7, ls="", markerfacecolor="none")
        ax.axhline(timeout, color="#999", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(rend, fontsize=10)
        ax.set_xlabel("faces (log)")
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    axes[0].set_ylabel("total time, s (log)")
    axes[0].text(axes[0].get_xlim()[0], timeout * 1.08, f" time limit {timeout:g} s (hollow, dotted: timed out)",
                 fontsize=7, color="#666")
    handles = [plt.Line2D([], [], color=color[m], marker=styles[m][0], label=m,
                          markerfacecolor="none" if styles[m][1] else color[m]) for m in models]
    fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)
    fig.suptitle("Time against faces, one line per mesh family", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / (5 * len(renderers) + 1), 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return ""


def _vecillus_origin():
    """Where vecillus came from, with the commit when it is this repository's working tree."""
    spec = importlib.util.find_spec("vecillus")
    where = Path(spec.origin).resolve().parent if spec and spec.origin else None
    if where is None:
        return "?"
    if REPO in where.parents:
        try:
            rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                                 text=True, timeout=10).stdout.strip()
            dirty = subprocess.run(["git", "status", "--porcelain", "vecillus"], cwd=REPO,
                                   capture_output=True, text=True, timeout=10).stdout.strip()
            return f"{where.relative_to(REPO)} at {rev}{' + uncommitted changes' if dirty else ''}"
        except (OSError, subprocess.SubprocessError):
            pass
    return str(where)


def write_ply(path, v, f):
    """Binary little-endian PLY with double coordinates (what the reference sees, bit for bit)."""
    v = np.ascontiguousarray(v, dtype="<f8")
    rec = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rec["n"] = 3
    rec["i"] = f
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
            "property double x\nproperty double y\nproperty double z\n"
            f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
    Path(path).write_bytes(head.encode() + v.tobytes() + rec.tobytes())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="set_", choices=list(SETS), default="all",
                    help="which meshes: the smooth set, the CAD set, or both (default)")
    ap.add_argument("--sizes", default=None,
                    help="face counts, comma separated, for every family sized by faces: the smooth "
                         "set (default 1000,10000,100000,1000000) and the CAD set's drilled plate "
                         "(default 10000,100000,1000000) and scan shell (default 80000)")
    ap.add_argument("--quick", action="store_true",
                    help="--sizes 1000,10000, the stacks at their smallest count, a 20 s time limit")
    ap.add_argument("--models", default="", help="only these families of the set, comma separated")
    ap.add_argument("--list", action="store_true", help="list the families of the set and exit")
    ap.add_argument("--modes", default=",".join(MODES), help="vecillus modes (of MODES; exact is the only one)")
    ap.add_argument("--competitors", default=",".join(COMPETITORS))
    ap.add_argument("--competitors-up-to", type=int, default=100_000,
                    help="run matplotlib and polyhedral only up to this many faces")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per job")
    ap.add_argument("--repeat", type=int, default=5,
                    help="runs of a job whose first run is shorter than --repeat-under; the median is shown")
    ap.add_argument("--repeat-under", type=float, default=2.0, help="seconds (default 2)")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--note", default="", help="a line added to the report (e.g. the commit measured)")
    ap.add_argument("--zygote", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.zygote:
        return zygote_main(args.zygote)
    if args.quick:
        args.sizes = "1000,10000"
        args.timeout = min(args.timeout, 20.0)
    sizes = None if args.sizes is None else [int(s) for s in args.sizes.split(",") if s]
    models = [m for m in args.models.split(",") if m] or SETS[args.set_]
    unknown = [m for m in models if m not in SETS[args.set_]]
    if unknown:
        sys.exit(f"not in --set {args.set_}: {', '.join(unknown)} (it has: {', '.join(SETS[args.set_])})")
    plan_jobs = []  # (family, size), smallest meshes first so that a family's time-outs come last
    for m in models:
        fam = FAMILIES[m]
        fam_sizes = sizes if sizes is not None and fam.unit == "faces" else fam.sizes or DEFAULT_SIZES
        if args.quick and fam.unit != "faces":
            fam_sizes = fam_sizes[:1]
        for size in fam_sizes:
            plan_jobs.append((fam, size))
    plan_jobs.sort(key=lambda j: j[0].faces_about(j[1]))
    if args.list:
        for fam, size in plan_jobs:
            unit = "" if fam.unit == "file" else f" {size} {fam.unit}"
            view = "top" if fam.view == TOP else f"azimuth {fam.view[0]:g}, elevation {fam.view[1]:g}"
            print(f"{fam.set:6s} {fam.name}{unit}: about {fam.faces_about(size)} faces; {view}")
        return
    modes = [m for m in args.modes.split(",") if m]
    competitors = [c for c in args.competitors.split(",") if c]
    outdir = Path(args.out)
    outdir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    notes = []
    zygotes = {"vecillus": Zygote("vecillus")}
    if not zygotes["vecillus"].ready:
        sys.exit(f"vecillus is not importable: {zygotes['vecillus'].error}")
    for c in competitors:
        if not _available(c):
            notes.append(f"- {c}: not importable (`pip install {c}`), skipped.")
            continue
        z = Zygote(c)
        if z.ready:
            zygotes[c] = z
        else:
            notes.append(f"- {c}: import failed ({z.error}), skipped.")
    measures = Measures()
    rows, timed_out_at, skipped_modes = [], {}, {}
    tmp = Path(tempfile.mkdtemp(prefix="vecillus-bench-"))

    def job_dir(*parts):
        d = tmp.joinpath(*parts)
        d.mkdir(parents=True, exist_ok=True)
        return d

    for fam, n in plan_jobs:
        model = fam.name
        try:
            v, f = fam.make(n)
        except OSError as e:  # a CAD file that is not there
            notes.append(f"- {model}: not run ({e}).")
            print(f"    {model}: not run ({e})", flush=True)
            continue
        key = f"{model}-{n}"
        d = job_dir(key)
        write_ply(d / "mesh.ply", v, f)
        np.savez(d / "mesh.npz", v=v, f=f)
        mvp = bench_mvp(v, fam.view)
        print(f"[{time.perf_counter() - started:7.1f} s] {model}: {len(f)} faces", flush=True)
        plan = [("vecillus", m) for m in modes] + [(c, None) for c in competitors if c in zygotes]
        short = []  # (row, zygote, job, first result) of the jobs to run again
        for renderer, mode in plan:
            name = renderer if mode is None else f"{renderer} {mode}"
            row = Row(model, len(f), name, set=fam.set, size=n, view=tuple(fam.view))
            rows.append(row)
            if mode is not None and mode in skipped_modes:
                row.note = skipped_modes[mode]
                continue
            if mode is None and fam.faces_about(n) > args.competitors_up_to:
                row.note = f"not run (over --competitors-up-to {args.competitors_up_to})"
                continue
            if (name, model) in timed_out_at:
                row.seconds_shown = f"> {args.timeout:.0f} s"
                row.note = f"not run: timed out at {timed_out_at[(name, model)]} faces"
                continue
            jd = job_dir(key, name.replace(" ", "_"))
            job = {"ply": str(d / "mesh.ply"), "npz": str(d / "mesh.npz"), "dir": str(jd),
                   "result": str(jd / "result.json"), "timeout": args.timeout,
                   "mode_kw": MODES.get(mode, {}), "mvp": mvp.tolist(), "view": list(fam.view)}
            res = zygotes[renderer].run(job)
            reply = res.pop("_reply")
            if reply["timed_out"]:
                row.seconds_shown = f"> {args.timeout:.0f} s"
                row.note = "timed out"
                row.timed_out = True
                timed_out_at[(name, model)] = len(f)
                print(f"    {name}: timed out", flush=True)
                continue
            if "skipped" in res:
                skipped_modes[mode] = f"skipped: {res['skipped']}"
                row.note = skipped_modes[mode]
                print(f"    {name}: {row.note}", flush=True)
                continue
            if "error" in res or reply["exit"] != 0:
                row.note = f"failed: {res.get('error', 'exit ' + str(reply['exit']))}"
                print(f"    {name}: {row.note}", flush=True)
                continue
            row.stages, row.total, row.rss_mb, row.bytes = res["stages"], res["total"], res["rss_mb"], res["bytes"]
            if res["total"] < args.repeat_under:
                short.append((row, zygotes[renderer], job, res))
            if renderer == "vecillus":
                ill_mvp = np.asarray(res["mvp"])
                row.face_err, row.mask_err = measures.face_ids(key, v, f, ill_mvp, (jd / "ids.svg").read_bytes())
                with open(jd / "fragments.pkl", "rb") as fh:
                    row.frag_err = measures.fragments(key, v, f, ill_mvp, *pickle.load(fh))
                with open(jd / "lines.pkl", "rb") as fh:
                    row.line_p, row.line_r, row.line_r2 = measures.lines(key, v, f, ill_mvp, pickle.load(fh))
                notes_row = [measures.step_note(key, ill_mvp)]
                if not np.allclose(ill_mvp, mvp, rtol=1e-9, atol=1e-12):
                    notes_row.append("camera differs from make_camera's")
                row.note = "; ".join(x for x in notes_row if x)
            elif renderer == "matplotlib":
                page = np.load(jd / "page.npy")
                A, resid = fit_affine(v, page)
                mvp_mpl = mvp_from_page_map(A, v, fam.view)
                row.face_err, row.mask_err = measures.face_ids(key, v, f, mvp_mpl,
                                                               (jd / "ids.svg").read_bytes())
                kern = np.cross(A[0, :3], A[1, :3])
                ang = math.degrees(math.acos(min(1.0, abs(kern @ view_basis(*fam.view)[2]) / np.linalg.norm(kern))))
                row.note = f"camera fit residual {resid:.1e} px, view axis off by {ang:.1e} deg; no feature lines"
            elif renderer == "polyhedral":
                with open(jd / "lines.pkl", "rb") as fh:
                    row.line_p, row.line_r, row.line_r2 = measures.lines(key, v, f, mvp, pickle.load(fh))
                s = res["stages"]
                row.note = (f"from_polyhedron {s['from_polyhedron']:.2f} s + render {s['render']:.2f} s; "
                            f"lines only (SVG written by the benchmark); fit residual {res['fit_residual_px']:.1e} px")
                if measures.step_note(key, mvp):
                    row.note += "; " + measures.step_note(key, mvp)
                row.stages = {}
            print(f"    {name}: {row.total:.2f} s, {row.rss_mb:.0f} MB, face-id err {_pct(row.face_err)} "
                  f"(fragments {_pct(row.frag_err)}), lines P {_fmt(row.line_p, '.4f')} "
                  f"R {_fmt(row.line_r, '.4f')} R* {_fmt(row.line_r2, '.4f')}", flush=True)
        if short and args.repeat > 1:
            _repeat_short(short, args.repeat)
            print("    median run: " + ", ".join(f"{r.renderer} {r.total:.2f} s (of {r.runs})" for r, _, _, _ in short),
                  flush=True)
    for z in zygotes.values():
        z.close()

    stage_names = []
    for r in rows:
        if r.renderer.startswith("vecillus"):
            for s in r.stages:
                if s not in stage_names:
                    stage_names.append(s)
    versions = []
    for mod in ("vecillus", "matplotlib", "polyhedral", "numpy", "shapely", "cairosvg"):
        try:
            versions.append(f"{mod} {importlib.import_module(mod).__version__}")
        except Exception:
            versions.append(f"{mod} (not importable)")
    meta = "\n".join([
        *([args.note, ""] if args.note else []),
        f"vecillus imported from `{_vecillus_origin()}`.",
        "",
        f"`python benchmarks/speed_vs_error.py {shlex.join(argv if argv is not None else sys.argv[1:])}` "
        f"on {platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        + ", ".join(versions) + ".",
        "",
        f"Camera: azimuth {AZIMUTH:g}, elevation {ELEVATION:g}, orthographic, page {SIZE} px; the "
        "stacked triangles and plates from the top (azimuth 0, elevation 90: looking down, along -Z). "
        f"Time limit {args.timeout:g} s per job. Stage columns are vecillus's `ill.stats['seconds']` "
        "plus `svg` = `ill.save(out.svg)`; *total* is wall time from the call to the written file "
        "(matplotlib: figure + `savefig(svg)`; polyhedral: `Solid.from_polyhedron` + `render`). "
        f"A job whose first run took under {args.repeat_under:g} s is run {args.repeat} times in all, "
        "each in a new forked process, the renderers of one mesh in turn, and the run of median "
        "total is shown. "
        "Peak MB is the job process's ru_maxrss after the timed part (imports included). "
        "Errors against tests/support/reference.py (a point-sampled z-buffer): *face-id err* = wrong "
        "fraction of covered pixels of the face-id SVG rasterised by cairosvg, under the "
        "3x3-neighbourhood rule; *frag err* (vecillus) = the same for the fragments themselves, "
        "point-sampled at pixel centres (no SVG, no coordinate rounding); *mask err* = object vs "
        "background only; *line P / R* = visible-line precision / recall at 1.5 px; *line R\\** = "
        "recall after re-checking the reference samples we do not cover against every triangle "
        "(exact point-in-triangle and depth test): the reference looks for a sample's occluder only "
        "among the triangles its z-buffer shows within 2 px, so behind faces smaller than a pixel "
        "it calls hidden samples visible. With 100k faces and more most faces are smaller than a "
        "pixel here, the 3x3 rule no longer forgives a boundary moved by rounding (the neighbours "
        "are other faces), and *face-id err* measures the SVG's 0.01 px coordinates and cairo's "
        "sampling rather than visibility: compare *frag err*. matplotlib's error is measured with "
        "the reference rendered through matplotlib's own camera (fitted exactly from the vertex "
        "positions it reports); it draws no feature lines. polyhedral draws lines only "
        f"(crease angle set to {CREASE_DEG:g} deg to match).",
        "",
        "Meshes (benchmarks/models.py, seeded): the smooth set is a UV sphere, a torus, two "
        "interlocking tori and an organic blob; the CAD set is the STL files of "
        "../shared/models/cad/ (copied unchanged from the models/ folder of the public trimesh "
        "repository, MIT: angle_block, busted, counter.unitsmm, featuretype, idler_riser, "
        "plate_holes), a drilled plate, a 2,000-sided capped cylinder (side quads as two long "
        "thin triangles, caps as fans of slivers), N open triangles and N thin closed boxes "
        "stacked over one spot with seeded jitter, and an open, scan-like bowl (a noisy, bumpy "
        "lower part of a sphere with a ragged rim and holes: inside and outside both show). "
        "*mpl ÷ exact* = matplotlib's total time / vecillus exact's on the same mesh. The "
        f"reference samples feature edges every 0.25 px, or sparser where that would make over "
        f"{MAX_EDGE_SAMPLES:,} samples (the stacks; noted per row).",
        *([""] + notes if notes else []),
        "",
        f"Run took {time.perf_counter() - started:.0f} s.",
    ])
    write_table(rows, stage_names, meta, outdir / "speed_vs_error.md", args.timeout)
    wrote = [outdir / "speed_vs_error.md"]
    for name, note in [("speed_vs_error.png", write_plot(rows, outdir / "speed_vs_error.png")),
                       ("speed_vs_faces.png", write_faces_plot(rows, outdir / "speed_vs_faces.png", args.timeout))]:
        wrote.append(f"{outdir / name}" if not note else f"no {name} ({note})")
    print("wrote " + ", ".join(map(str, wrote)))
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
