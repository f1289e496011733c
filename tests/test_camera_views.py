"""View conventions, read back from the camera matrix (docs/architecture.md "Conventions", CONTRACT.md).

clip = mvp @ [x, y, z, 1]; NDC = clip.xyz / clip.w; page_x = (x+1)/2*W, page_y = (1-y)/2*H.
For an orthographic camera the rows of mvp[:3, :3] are the world directions of page-right,
page-up and away-from-the-camera (NDC z grows with distance), each scaled; so a named view's
axes can be read straight off the matrix.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import shapely
import trimesh

import vecillus

S3 = np.sqrt(3.0)
X, Y, Z = np.eye(3)


def model():
    """An off-centre box, so the matrix must carry the model's position too."""
    box = trimesh.creation.box(extents=(2.0, 3.0, 4.0))
    box.apply_translation((5.0, -3.0, 1.0))
    return box


def render(mesh=None, **kw):
    kw.setdefault("size", "800x600")
    return vecillus.render(model() if mesh is None else mesh, **kw)


def mvp_of(ill):
    m = np.asarray(ill.mvp, dtype=float)
    assert m.shape == (4, 4) and np.all(np.isfinite(m))
    return m


def clip(mvp, pts):
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    return np.c_[pts, np.ones(len(pts))] @ mvp.T


def ndc(mvp, pts):
    c = clip(mvp, pts)
    return c[:, :3] / c[:, 3:4]


def page(mvp, pts, w, h):
    n = ndc(mvp, pts)
    return np.c_[(n[:, 0] + 1) / 2 * w, (1 - n[:, 1]) / 2 * h]


def axes(mvp):
    """(right, up, toward-camera) world unit vectors of an orthographic mvp."""
    assert np.allclose(mvp[3, :3], 0, atol=1e-12), f"not orthographic: w row {mvp[3]}"
    m = mvp[:3, :3]
    right, up, away = (row / np.linalg.norm(row) for row in m)
    return right, up, -away


def assert_dir(actual, expected, what):
    expected = np.asarray(expected, dtype=float)
    expected = expected / np.linalg.norm(expected)
    assert np.allclose(actual, expected, atol=1e-6), f"{what}: got {np.round(actual, 6)}, want {np.round(expected, 6)}"


def check_rigid_ortho(ill):
    """No skew, and the same scale across and up the page (circles stay circles)."""
    mvp = mvp_of(ill)
    right, up, toward = axes(mvp)
    assert abs(right @ up) < 1e-9 and abs(right @ toward) < 1e-9 and abs(up @ toward) < 1e-9
    assert np.allclose(np.cross(right, up), toward, atol=1e-9), "view frame must be right-handed"
    sx = np.linalg.norm(mvp[0, :3]) * ill.width / 2
    sy = np.linalg.norm(mvp[1, :3]) * ill.height / 2
    assert sx == pytest.approx(sy, rel=1e-9), "page scale differs between x and y"
    return right, up, toward


# ---------------------------------------------------------------- named views

# view: (toward the camera, page right, page up); None = not fixed by the conventions
NAMED = {
    "front": (-Y, X, Z),
    "back": (Y, -X, Z),
    "right": (X, Y, Z),
    "left": (-X, -Y, Z),
    "top": (Z, X, Y),
    "bottom": (-Z, None, None),
    "iso": ((1, -1, 1), (1, 1, 0), (-1, 1, 2)),
}


@pytest.mark.parametrize("view", list(NAMED))
def test_named_view_axes(view):
    ill = render(view=view)
    right, up, toward = check_rigid_ortho(ill)
    want_toward, want_right, want_up = NAMED[view]
    assert_dir(toward, want_toward, f"{view}: direction toward the camera")
    if want_right is not None:
        assert_dir(right, want_right, f"{view}: page right")
        assert_dir(up, want_up, f"{view}: page up")


def test_front_by_points():
    """front: camera on -Y looking toward +Y; +X page right, +Z page up."""
    ill = render(view="front")
    mvp = mvp_of(ill)
    c = model().bounds.mean(axis=0)
    n0, nx, ny, nz = ndc(mvp, [c, c + X, c + Y, c + Z])
    assert ny[2] > n0[2], "a point with larger y must be farther (larger NDC z)"
    assert ny[:2] == pytest.approx(n0[:2], abs=1e-9), "depth must not move a point on the page"
    p0, px, py, pz = page(mvp, [c, c + X, c + Y, c + Z], ill.width, ill.height)
    assert px[0] > p0[0] and px[1] == pytest.approx(p0[1], abs=1e-9), "+X must go to page right"
    assert pz[1] < p0[1] and pz[0] == pytest.approx(p0[0], abs=1e-9), "+Z must go up the page (smaller SVG y)"


def test_right_and_top_by_points():
    c = model().bounds.mean(axis=0)
    mvp = mvp_of(render(view="right"))
    n0, nx = ndc(mvp, [c, c + X])
    assert nx[2] < n0[2], "right: camera on +X, so larger x is nearer"
    mvp = mvp_of(render(view="top"))
    n0, nz, ny = ndc(mvp, [c, c + Z, c + Y])
    assert nz[2] < n0[2], "top: camera on +Z, so larger z is nearer"
    assert ny[1] > n0[1], "top: +Y must go up the page"


@pytest.mark.parametrize("az, el", [(0, 0), (90, 0), (30, 20), (-60, -10), (135, 50)])
def test_azimuth_elevation(az, el):
    right, up, toward = check_rigid_ortho(render(azimuth=az, elevation=el))
    a, e = np.radians(az), np.radians(el)
    # azimuth 0 = front (camera on -Y), positive turns the camera toward +X; elevation up
    assert_dir(toward, (np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)), f"az={az} el={el}")
    assert abs(right @ Z) < 1e-9, "world up must stay vertical on the page"
    assert up @ Z > 0


def test_iso_is_azimuth_45_elevation_35():
    _, _, iso = axes(mvp_of(render(view="iso")))
    _, _, ae = axes(mvp_of(render(azimuth=45, elevation=np.degrees(np.arctan(1 / np.sqrt(2))))))
    assert_dir(iso, ae, "iso vs azimuth 45, elevation 35.264")


def _foreshortening(toward):
    # length on the page of a unit world axis, relative to full size
    return np.sqrt(1 - np.asarray(toward) ** 2)


@pytest.mark.parametrize("view, distinct", [("iso", 1), ("dimetric", 2), ("trimetric", 3)])
def test_axonometric_views(view, distinct):
    """iso: the three axes equally foreshortened; dimetric: two; trimetric: none."""
    right, up, toward = check_rigid_ortho(render(view=view))
    assert abs(right @ Z) < 1e-9 and up @ Z > 0, f"{view}: world up must stay vertical on the page"
    assert toward @ Z > 0, f"{view}: the camera is above"
    f = _foreshortening(toward)
    groups = len({round(v, 4) for v in f})
    assert groups == distinct, f"{view}: axis foreshortenings {np.round(f, 4)}"


def test_up_y():
    """A Y-up model: with --up y its +Y goes up the page in the front view."""
    ymodel = trimesh.creation.box(extents=(1.0, 4.0, 2.0))
    right, up, toward = check_rigid_ortho(render(ymodel, view="front", up="y"))
    assert_dir(up, Y, "--up y, front: page up")
    assert abs(toward @ Y) < 1e-9, "front view looks horizontally"
    right, up, toward = check_rigid_ortho(render(ymodel, view="iso", up="y"))
    assert abs(right @ Y) < 1e-9 and up @ Y > 0, "--up y, iso: +Y must stay vertical, pointing up"
    assert toward @ Y > 0, "--up y, iso: the camera is above"
    # and by default (+Z up) the same model's +Y points away from the viewer in front
    _, up_z, toward_z = axes(mvp_of(render(ymodel, view="front")))
    assert_dir(toward_z, -Y, "default up, front")


# ---------------------------------------------------------------- fit to the page


@pytest.mark.parametrize("view", ["iso", "front", "top"])
@pytest.mark.parametrize("size", ["800x600", "300x600"])
@pytest.mark.parametrize("perspective", [None, 40])
def test_model_fits_the_page(view, size, perspective):
    mesh = model()
    ill = render(mesh, view=view, size=size, perspective=perspective)
    w, h = ill.width, ill.height
    assert (w, h) == tuple(float(v) for v in size.split("x"))
    p = page(mvp_of(ill), mesh.vertices, w, h)
    gaps = np.array([[p[:, 0].min(), w - p[:, 0].max()], [p[:, 1].min(), h - p[:, 1].max()]])
    assert np.all(gaps >= -1e-6), f"model leaves the page: gaps (x lo/hi, y lo/hi) {gaps}"
    if perspective is None:
        # fitted: on at least one axis the model spans the page up to a small margin
        tight = [gaps[0].max() / w, gaps[1].max() / h]
        assert min(tight) <= 0.15, f"model does not fill the page: gaps {gaps} on {w}x{h}"
    # the drawing itself stays on the page
    union = shapely.union_all(ill.fragments.geometry)
    minx, miny, maxx, maxy = union.bounds
    assert minx >= -1e-6 and miny >= -1e-6 and maxx <= w + 1e-6 and maxy <= h + 1e-6


@pytest.mark.parametrize("view", ["iso", "right"])
def test_mvp_matches_the_drawing(view):
    """The fills of a convex box cover exactly the hull of its projected vertices."""
    mesh = model()
    ill = render(mesh, view=view)
    hull = shapely.MultiPoint(page(mvp_of(ill), mesh.vertices, ill.width, ill.height)).convex_hull
    union = shapely.union_all(ill.fragments.geometry)
    assert hull.area > 0
    assert union.symmetric_difference(hull).area < 0.005 * hull.area, \
        "drawn fills do not match the projection given by mvp (y flip? offset?)"


# ---------------------------------------------------------------- perspective


def _eye_distance(mvp, point):
    """Distance along the gaze from the eye to `point` (w is affine in it)."""
    g = mvp[3, :3]
    return float(clip(mvp, point)[0, 3] / np.linalg.norm(g))


def test_perspective_w_depends_on_depth():
    mesh = model()
    mvp = mvp_of(render(mesh, view="iso", perspective=40))
    assert np.linalg.norm(mvp[3, :3]) > 1e-9, "perspective: w must depend on position"
    c = clip(mvp, mesh.vertices)
    w = c[:, 3]
    assert np.all(w > 0), "the camera is outside the model by default"
    assert w.max() - w.min() > 1e-6 * abs(w).max()
    # w grows along the gaze, i.e. away from the camera at (1,-1,1)
    assert_dir(mvp[3, :3], -np.array([1, -1, 1]), "perspective iso: gaze")
    z = c[:, 2] / w
    assert z[np.argmax(w)] > z[np.argmin(w)], "farther must have larger NDC z"
    assert np.all(np.abs(z) <= 1 + 1e-9), "model must lie between near and far planes"


def test_perspective_distance():
    mesh = model()
    centre = mesh.bounds.mean(axis=0)
    radius = np.linalg.norm(mesh.extents) / 2
    mvp = mvp_of(render(mesh, view="iso", perspective=40, distance=3))
    assert _eye_distance(mvp, centre) == pytest.approx(3 * radius, rel=0.01)
    # default: the bounding sphere just fits the field of view (square page: no axis question)
    mvp = mvp_of(render(mesh, view="iso", perspective=40, size="600x600"))
    assert _eye_distance(mvp, centre) == pytest.approx(radius / np.sin(np.radians(20)), rel=0.02)


# ---------------------------------------------------------------- CLI --camera-out


def _cli(args, cwd):
    return subprocess.run([sys.executable, "-m", "vecillus", *args], cwd=cwd, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
@pytest.mark.cli
def test_camera_out_matches_api(tmp_path):
    mesh = model()
    mesh.export(tmp_path / "box.ply")
    runs = {
        "iso": ([], dict(view="iso")),
        "front": (["--view", "front", "--size", "300x500"], dict(view="front", size="300x500")),
        "persp": (["--perspective", "40", "--view", "right"], dict(view="right", perspective=40)),
    }
    with ThreadPoolExecutor(3) as pool:
        futures = {k: pool.submit(_cli, ["render", "box.ply", *a, "--camera-out", f"{k}.json", "-o", f"{k}.svg"],
                                  tmp_path) for k, (a, _) in runs.items()}
        results = {k: f.result() for k, f in futures.items()}
    for key, (_, kw) in runs.items():
        r = results[key]
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
        cam = json.loads((tmp_path / f"{key}.json").read_text())
        ill = render(trimesh.load(tmp_path / "box.ply", force="mesh", process=False), **kw)
        assert (cam["width"], cam["height"]) == pytest.approx((ill.width, ill.height))
        assert np.allclose(np.asarray(cam["mvp"], dtype=float), mvp_of(ill), rtol=1e-9, atol=1e-12), key
