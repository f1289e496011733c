#!/usr/bin/env python3
"""Speed against error (issue 4): vecillus in every visibility mode, matplotlib's
Poly3DCollection and polyhedral, on the same meshes and the same camera, in one run.

    pip install matplotlib polyhedral          # benchmark-only; a missing one is skipped
    pip install -e '.[test]'                   # the error measures reuse tests/ helpers
    python benchmarks/speed_vs_error.py [--sizes 1000,10000,100000,1000000] [--quick]

Writes benchmarks/results/speed_vs_error.md (a Markdown table) and speed_vs_error.png (time
against error, log scales; needs matplotlib).

Models (seeded, built here with numpy/trimesh at about each face count): a UV sphere, a torus,
two interlocking tori (a Hopf link), a CAD-like plate with drilled holes (our own annulus
triangulation, extruded: no boolean or triangulation engine needed), and a dense organic blob
(a cube-sphere displaced by seeded Gaussian bumps and dents). Camera: azimuth 30, elevation
25, orthographic, page 800x600 px.

Renderers (each job in its own forked process with a time limit, default 300 s):
  vecillus MODE  every entry of MODES; a mode whose keyword `render` rejects with TypeError
                 (e.g. visibility="fast" before it exists) is skipped with a note.
                 Times: ill.stats["seconds"] per stage, plus `ill.save(...svg)`.
  matplotlib     Poly3DCollection (depth-sorted polygons) in an orthographic 3D axes with the
                 same view angles (matplotlib azim = our azimuth - 90), saved as SVG.
  polyhedral     Solid.from_polyhedron + render() (exact hidden-line removal, line work only).

Errors, against the independent reference in tests/reference.py:
  face-id err    the face-id SVG (vecillus: the same fragments written with face_ids=True;
                 matplotlib: the same figure with flat colours = face index + 1, antialiasing
                 off) rasterised by cairosvg at the page size, against the reference z-buffer;
                 a pixel is wrong only if its id is none of the reference ids in its 3x3
                 neighbourhood; fraction of covered pixels.
  mask err       the same for the covered region alone (object vs background).
  frag err       vecillus only: its fragments point-sampled at pixel centres (no SVG; where
                 fragments overlap, as in a depth-sorted mode, the nearest by its depth shows),
                 the same rule; isolates visibility from the SVG's coordinate rounding, which
                 dominates once faces are smaller than a pixel.
  line P / R     visible-line precision and recall within 1.5 px of the reference's visible
                 feature-edge samples (test_accuracy.line_metrics); R* re-checks the samples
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
MODES = {"exact": {}, "fast": {"visibility": "fast"}}
COMPETITORS = ("matplotlib", "polyhedral")
CREASE_DEG = 30.0  # the reference's and vecillus's default crease angle (polyhedral: 20)


# ============================================================================ models

def _merge(v, f, digits=9):
    """Merge coincident vertices (rounded to `digits` decimals); unused vertices dropped."""
    key = np.round(v, digits)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return v[first], inv.reshape(-1)[f]


def _orient_outward(v, f):
    """Flip all faces if the signed volume is negative (closed meshes built here)."""
    t = v[f]
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()
    return f if vol >= 0 else f[:, ::-1].copy()


def sphere(n):
    import trimesh
    best = None
    k = max(3, int(round(math.sqrt(n / 7.5))))
    for a in range(max(3, k - 3), k + 4):
        m = trimesh.creation.uv_sphere(radius=1.0, count=[a, 2 * a])
        if best is None or abs(len(m.faces) - n) < abs(len(best.faces) - n):
            best = m
    return np.asarray(best.vertices, np.float64), np.asarray(best.faces, np.int64)


def _torus(n, minor):
    import trimesh
    a = max(3, int(round(math.sqrt(n / 2 * 3))))
    b = max(3, int(round(n / 2 / a)))
    m = trimesh.creation.torus(1.0, minor, major_sections=a, minor_sections=b)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def torus(n):
    return _torus(n, 0.35)


def two_tori(n):
    """A Hopf link: centre lines 1 apart, tubes 0.25 thick, no contact."""
    v, f = _torus(n // 2, 0.25)
    c, s = 0.0, 1.0  # rotate the second by 90 degrees about x, then shift by +x
    v2 = np.stack([v[:, 0] + 1.0, c * v[:, 1] - s * v[:, 2], s * v[:, 1] + c * v[:, 2]], axis=1)
    return np.concatenate([v, v2]), np.concatenate([f, f + len(v)])


def plate_with_holes(n):
    """A plate of gx x gy unit cells, each drilled with a round hole (two hole sizes).

    Each cell's top is the annulus between its square and its circle, triangulated by joining
    the circle's m points to the square's points on the same rays (m a multiple of 8, so the
    square's corners are among them); the top is copied to the bottom, and every boundary edge
    of the top (the outer rim and the holes) is extruded into a wall. Watertight.
    """
    gy = max(1, int(round(1.5 * (n / 1000) ** 0.25)))
    gx = 2 * gy
    m = max(16, int(round(n / (6 * gx * gy) / 8)) * 8)
    th = 2 * np.pi * np.arange(m) / m
    cs, sn = np.cos(th), np.sin(th)
    ring_sq = np.stack([cs, sn], 1) * (0.5 / np.maximum(np.abs(cs), np.abs(sn)))[:, None]
    pts, tris = [], []
    for i in range(gx):
        for j in range(gy):
            c = np.array([i + 0.5, j + 0.5])
            r = 0.32 if (i + j) % 2 == 0 else 0.2
            base = sum(len(p) for p in pts)
            pts.append(np.concatenate([c + ring_sq, c + r * np.stack([cs, sn], 1)]))
            k = np.arange(m)
            k1 = (k + 1) % m
            s0, s1, c0, c1 = base + k, base + k1, base + m + k, base + m + k1
            tris.append(np.concatenate([np.stack([s0, s1, c1], 1), np.stack([s0, c1, c0], 1)]))
    p2 = np.concatenate(pts)
    t2 = np.concatenate(tris)
    p2, t2 = _merge(np.concatenate([p2, np.zeros((len(p2), 1))], 1), t2)
    p2 = p2[:, :2]
    e = p2[t2]
    if ((e[:, 1, 0] - e[:, 0, 0]) * (e[:, 2, 1] - e[:, 0, 1])
            - (e[:, 2, 0] - e[:, 0, 0]) * (e[:, 1, 1] - e[:, 0, 1])).mean() < 0:
        t2 = t2[:, ::-1]  # counter-clockwise from above
    thick = 0.3
    nv = len(p2)
    v = np.concatenate([np.c_[p2, np.full(nv, thick)], np.c_[p2, np.zeros(nv)]])
    # directed boundary edges of the top: those whose reverse is not an edge
    a = t2.reshape(-1)
    b = t2[:, [1, 2, 0]].reshape(-1)
    key = a.astype(np.int64) * nv + b
    rev = b.astype(np.int64) * nv + a
    bd = ~np.isin(key, rev)
    a, b = a[bd], b[bd]
    walls = np.concatenate([np.stack([b, a, a + nv], 1), np.stack([b, a + nv, b + nv], 1)])
    f = np.concatenate([t2, t2[:, ::-1] + nv, walls])
    return v, _orient_outward(v, f)


def blob(n, seed=1998):
    """A cube-sphere displaced radially by seeded Gaussian bumps and dents."""
    k = max(2, int(round(math.sqrt(n / 12))))
    s = np.linspace(-1, 1, k + 1)
    gu, gv = np.meshgrid(s, s, indexing="ij")
    gu, gv = gu.ravel(), gv.ravel()
    one = np.ones_like(gu)
    faces_pts = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.empty((len(gu), 3))
            p[:, axis] = sign
            p[:, (axis + 1) % 3] = gu * (one if sign > 0 else -one)
            p[:, (axis + 2) % 3] = gv
            faces_pts.append(p)
    idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    quad_f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    v = np.concatenate(faces_pts)
    f = np.concatenate([quad_f + i * len(gu) for i in range(6)])
    v, f = _merge(v, f)
    d = v / np.linalg.norm(v, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(24, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    amp = rng.uniform(-0.22, 0.35, 24)
    width = rng.uniform(0.02, 0.2, 24)
    r = 1.0 + (amp * np.exp(-(1.0 - d @ c.T) / width)).sum(axis=1)
    r += 0.04 * np.sin(9 * d[:, 0] + 2) * np.sin(7 * d[:, 1] + 1) * np.sin(8 * d[:, 2])
    v = d * r[:, None]
    return v, _orient_outward(v, f)


MODELS = {"sphere": sphere, "torus": torus, "two_tori": two_tori, "plate_holes": plate_with_holes,
          "blob": blob}


# ============================================================================ camera

def view_basis(az_deg=AZIMUTH, el_deg=ELEVATION):
    """(right, up, toward-camera) unit vectors, Z up (DESIGN.md conventions)."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    r = np.array([math.cos(az), math.sin(az), 0.0])
    u = np.cross(d, r)
    return r, u / np.linalg.norm(u), d


def bench_mvp(v):
    """vecillus's own camera for this mesh (the mvp `render` would report)."""
    from vecillus.camera import make_camera, parse_size
    return np.asarray(make_camera(v, parse_size(SIZE), azimuth=AZIMUTH, elevation=ELEVATION).mvp)


def page_of(v, mvp):
    clip = np.c_[v, np.ones(len(v))] @ np.asarray(mvp).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) * 0.5 * W, (1 - ndc[:, 1]) * 0.5 * H]


def fit_affine(src, dst):
    """Least-squares affine map src (N,k) -> dst (N,2); returns (2, k+1) and max residual."""
    X = np.c_[src, np.ones(len(src))]
    A, *_ = np.linalg.lstsq(X, dst, rcond=None)
    return A.T, float(np.abs(X @ A - dst).max())


def mvp_from_page_map(A, v):
    """An orthographic mvp whose page mapping is the affine A (2x4: model -> page) and whose
    depth runs along our view direction (nearer = smaller), z within [-1, 1] over the model."""
    _, _, d = view_basis()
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
    kw = dict(azimuth=AZIMUTH, elevation=ELEVATION, size=SIZE, **job["mode_kw"])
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
        fid = dataclasses.replace(ill, face_ids=True).to_svg()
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


def _mpl_figure(v):
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(W / 72.0, H / 72.0), dpi=72)
    ax = fig.add_axes([0, 0, 1, 1], projection="3d")
    ax.set_proj_type("ortho")
    ax.view_init(elev=ELEVATION, azim=AZIMUTH - 90.0, roll=0)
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
    fig, ax = _mpl_figure(v)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    r, u, d = view_basis()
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
    fig, ax = _mpl_figure(v)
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
    r, u, d = view_basis()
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

class Measures:
    """The reference z-buffer and visible-edge samples per (mesh, mvp), and our comparisons."""

    def __init__(self):
        sys.path.insert(0, str(REPO / "tests"))
        import reference
        import test_accuracy
        self.R, self.A = reference, test_accuracy
        self._cache = {}

    def _ref(self, key, v, f, mvp):
        k = (key, np.asarray(mvp, np.float64).tobytes())
        if k not in self._cache:
            self._cache = {kk: vv for kk, vv in self._cache.items() if kk[0] == key}  # bound memory
            raster = self.R.rasterize(v, f, mvp, W, H)
            self._cache[k] = {"raster": raster, "samples": None}
        return self._cache[k]

    def face_ids(self, key, v, f, mvp, svg_bytes):
        ref = self._ref(key, v, f, mvp)["raster"].face
        svg = svg_bytes.decode("utf-8") if isinstance(svg_bytes, bytes) else svg_bytes
        if "crispEdges" not in svg[:2000]:  # matplotlib: no anti-aliasing when measuring
            svg = svg.replace("<svg ", '<svg shape-rendering="crispEdges" ', 1)
        ours = self.A.decode_face_ids(self.A.svg_to_rgba(svg, W, H))
        frac = float(self.A.id_disagreement(ours, ref)[0])
        mask = float(self.A.id_disagreement(np.where(ours >= 0, 0, -1), np.where(ref >= 0, 0, -1))[0])
        return frac, mask

    def fragments(self, key, v, f, mvp, geoms, face, depth=None):
        """Fragments point-sampled at pixel centres (no SVG, no rounding) against the reference.
        Where fragments overlap (a depth-sorted mode draws whole faces), the nearest shows."""
        import shapely
        ref = self._ref(key, v, f, mvp)["raster"].face
        geoms = np.asarray(geoms, dtype=object)
        img = np.full(W * H, -1, dtype=np.int64)
        if len(geoms):
            cy, cx = np.mgrid[0:H, 0:W]
            pts = shapely.points(cx.ravel() + 0.5, cy.ravel() + 0.5)
            pi, gi = shapely.STRtree(geoms).query(pts, predicate="intersects")
            d = np.zeros(len(gi)) if depth is None else np.asarray(depth, np.float64)[gi]
            o = np.lexsort((gi, d, pi))
            pi, gi = pi[o], gi[o]
            first = np.r_[True, pi[1:] != pi[:-1]]
            img[pi[first]] = np.asarray(face)[gi[first]]
        return float(self.A.id_disagreement(img.reshape(H, W), ref)[0])

    def lines(self, key, v, f, mvp, lines):
        """(precision, recall, recall with disputed samples re-checked)."""
        c = self._ref(key, v, f, mvp)
        if c["samples"] is None:
            c["samples"] = self.R.visible_edge_samples(v, f, mvp, W, H, raster=c["raster"],
                                                       crease_deg=CREASE_DEG)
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
        si, ti = tree.query(shapely.points(xy))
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
        tol = rel_tol * max(float(np.ptp(tris.ndc_z)), 1e-12)
        hid = np.zeros(len(idx), dtype=bool)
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


def _available(renderer):
    return importlib.util.find_spec(renderer) is not None


def _fmt(x, spec):
    return "–" if x is None else format(x, spec)


def _pct(x):
    if x is None:
        return "–"
    return "0" if x == 0 else f"{100 * x:.3g} %"


def write_table(rows, stage_names, meta, path):
    head = (["model", "faces", "renderer"] + stage_names
            + ["total s", "peak MB", "output kB", "face-id err", "frag err", "mask err", "line P",
               "line R", "line R*", "note"])
    out = ["# Speed against error\n", meta, "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r.model, str(r.faces), r.renderer]
        cells += [_fmt(r.stages.get(s), ".3f") for s in stage_names]
        total = r.seconds_shown or _fmt(r.total, ".2f")
        cells += [total, _fmt(r.rss_mb, ".0f"), _fmt(None if r.bytes is None else r.bytes / 1000, ".0f"),
                  _pct(r.face_err), _pct(r.frag_err), _pct(r.mask_err), _fmt(r.line_p, ".4f"),
                  _fmt(r.line_r, ".4f"), _fmt(r.line_r2, ".4f"), r.note]
        out.append("| " + " | ".join(cells) + " |")
    path.write_text("\n".join(out) + "\n")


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
    markers = dict(zip(MODELS, "osD^v"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, (label, fn) in zip(axes, [
            ("face-id mismatch (fraction of covered px)", lambda r: r.face_err),
            ("line error 1 - min(precision, recall*)",
             lambda r: None if r.line_p is None else 1 - min(r.line_p, r.line_r2))]):
        for r in rows:
            e = fn(r)
            if r.total is None or e is None or r.seconds_shown:
                continue
            c = colors.setdefault(r.renderer, palette[len(colors) % len(palette)])
            ax.scatter(r.total, max(e, floor), color=c, marker=markers.get(r.model, "o"),
                       s=14 + 10 * math.log10(max(r.faces, 10)), alpha=0.8, edgecolors="none")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(floor, color="#999", lw=0.8, ls="--")
        ax.text(ax.get_xlim()[0] if ax.has_data() else 1, floor * 1.15, " 0 (plotted at 1e-6)",
                fontsize=7, color="#666")
        ax.set_xlabel("total time, s (log)")
        ax.set_ylabel(label + " (log)")
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    handles = [plt.Line2D([], [], color=c, marker="o", ls="", label=k) for k, c in colors.items()]
    handles += [plt.Line2D([], [], color="#444", marker=m, ls="", label=k) for k, m in markers.items()]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle("Speed against error (marker size ~ log faces)", y=0.02, fontsize=9)
    fig.tight_layout(rect=(0, 0.04, 1, 0.93))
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
    ap.add_argument("--sizes", default="1000,10000,100000,1000000", help="face counts, comma separated")
    ap.add_argument("--quick", action="store_true", help="1k and 10k faces only, short time limit")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--modes", default=",".join(MODES), help="vecillus visibility modes")
    ap.add_argument("--competitors", default=",".join(COMPETITORS))
    ap.add_argument("--competitors-up-to", type=int, default=100_000,
                    help="run matplotlib and polyhedral only up to this many faces")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per job")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--note", default="", help="a line added to the report (e.g. the commit measured)")
    ap.add_argument("--zygote", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.zygote:
        return zygote_main(args.zygote)
    if args.quick:
        args.sizes = "1000,10000"
        args.timeout = min(args.timeout, 20.0)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    models = [m for m in args.models.split(",") if m]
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

    for n in sizes:
        for model in models:
            v, f = MODELS[model](n)
            key = f"{model}-{n}"
            d = job_dir(key)
            write_ply(d / "mesh.ply", v, f)
            np.savez(d / "mesh.npz", v=v, f=f)
            mvp = bench_mvp(v)
            print(f"[{time.perf_counter() - started:7.1f} s] {model}: {len(f)} faces", flush=True)
            plan = [("vecillus", m) for m in modes] + [(c, None) for c in competitors if c in zygotes]
            for renderer, mode in plan:
                name = renderer if mode is None else f"{renderer} {mode}"
                row = Row(model, len(f), name)
                rows.append(row)
                if mode is not None and mode in skipped_modes:
                    row.note = skipped_modes[mode]
                    continue
                if mode is None and n > args.competitors_up_to:
                    row.note = f"not run (over --competitors-up-to {args.competitors_up_to})"
                    continue
                if (name, model) in timed_out_at:
                    row.seconds_shown = f"> {args.timeout:.0f} s"
                    row.note = f"not run: timed out at {timed_out_at[(name, model)]} faces"
                    continue
                jd = job_dir(key, name.replace(" ", "_"))
                job = {"ply": str(d / "mesh.ply"), "npz": str(d / "mesh.npz"), "dir": str(jd),
                       "result": str(jd / "result.json"), "timeout": args.timeout,
                       "mode_kw": MODES.get(mode, {}), "mvp": mvp.tolist()}
                res = zygotes[renderer].run(job)
                reply = res.pop("_reply")
                if reply["timed_out"]:
                    row.seconds_shown = f"> {args.timeout:.0f} s"
                    row.note = "timed out"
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
                if renderer == "vecillus":
                    ill_mvp = np.asarray(res["mvp"])
                    row.face_err, row.mask_err = measures.face_ids(key, v, f, ill_mvp, (jd / "ids.svg").read_bytes())
                    with open(jd / "fragments.pkl", "rb") as fh:
                        row.frag_err = measures.fragments(key, v, f, ill_mvp, *pickle.load(fh))
                    with open(jd / "lines.pkl", "rb") as fh:
                        row.line_p, row.line_r, row.line_r2 = measures.lines(key, v, f, ill_mvp, pickle.load(fh))
                    if not np.allclose(ill_mvp, mvp, rtol=1e-9, atol=1e-12):
                        row.note = "camera differs from make_camera's"
                elif renderer == "matplotlib":
                    page = np.load(jd / "page.npy")
                    A, resid = fit_affine(v, page)
                    mvp_mpl = mvp_from_page_map(A, v)
                    row.face_err, row.mask_err = measures.face_ids(key + "-mpl", v, f, mvp_mpl,
                                                                   (jd / "ids.svg").read_bytes())
                    kern = np.cross(A[0, :3], A[1, :3])
                    ang = math.degrees(math.acos(min(1.0, abs(kern @ view_basis()[2]) / np.linalg.norm(kern))))
                    row.note = f"camera fit residual {resid:.1e} px, view axis off by {ang:.1e} deg; no feature lines"
                elif renderer == "polyhedral":
                    with open(jd / "lines.pkl", "rb") as fh:
                        row.line_p, row.line_r, row.line_r2 = measures.lines(key, v, f, mvp, pickle.load(fh))
                    s = res["stages"]
                    row.note = (f"from_polyhedron {s['from_polyhedron']:.2f} s + render {s['render']:.2f} s; "
                                f"lines only (SVG written by the benchmark); fit residual {res['fit_residual_px']:.1e} px")
                    row.stages = {}
                print(f"    {name}: {row.total:.2f} s, {row.rss_mb:.0f} MB, face-id err {_pct(row.face_err)} "
                      f"(fragments {_pct(row.frag_err)}), lines P {_fmt(row.line_p, '.4f')} "
                      f"R {_fmt(row.line_r, '.4f')} R* {_fmt(row.line_r2, '.4f')}", flush=True)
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
        f"Camera: azimuth {AZIMUTH:g}, elevation {ELEVATION:g}, orthographic, page {SIZE} px. "
        f"Time limit {args.timeout:g} s per job. Stage columns are vecillus's `ill.stats['seconds']` "
        "plus `svg` = `ill.save(out.svg)`; *total* is wall time from the call to the written file "
        "(matplotlib: figure + `savefig(svg)`; polyhedral: `Solid.from_polyhedron` + `render`). "
        "Peak MB is the job process's ru_maxrss after the timed part (imports included). "
        "Errors against tests/reference.py (a point-sampled z-buffer): *face-id err* = wrong "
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
        *([""] + notes if notes else []),
        "",
        f"Run took {time.perf_counter() - started:.0f} s.",
    ])
    write_table(rows, stage_names, meta, outdir / "speed_vs_error.md")
    plot_note = write_plot(rows, outdir / "speed_vs_error.png")
    print(f"wrote {outdir / 'speed_vs_error.md'}" + (f" ({plot_note})" if plot_note else f" and {outdir / 'speed_vs_error.png'}"))
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
