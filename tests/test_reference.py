"""Sanity tests of the independent reference (tests/support/reference.py) and of the decoding path the
acceptance tests rely on (cairosvg crispEdges -> face ids).  None of these use vecillus."""

from __future__ import annotations


import numpy as np
import pytest
import shapely
import trimesh

from tests.support import reference as R
from tests.support.compare import decode_face_ids, id_disagreement, svg_to_rgba

W = H = 400


def look_at(eye_dir, up=(0.0, 0.0, 1.0)):
    """View matrix for a camera looking from direction eye_dir at the origin (x right, y up,
    looking down -z)."""
    f = -np.asarray(eye_dir, dtype=float)
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = s, u, -f
    return V


def ortho(scale, near=-10.0, far=10.0):
    P = np.eye(4)
    P[0, 0] = P[1, 1] = scale
    P[2, 2] = -2.0 / (far - near)
    P[2, 3] = -(far + near) / (far - near)
    return P


def perspective(fov_deg, near, far):
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    P = np.zeros((4, 4))
    P[0, 0] = P[1, 1] = f
    P[2, 2] = (far + near) / (near - far)
    P[2, 3] = 2 * far * near / (near - far)
    P[3, 2] = -1.0
    return P


def translate(t):
    T = np.eye(4)
    T[:3, 3] = t
    return T


FRONT = (0.0, -1.0, 0.0)
ISO = (1.0, -1.0, 1.0)


def test_single_triangle_pixels_match_area_and_exact_inside_test():
    ndc = np.array([[-0.71, -0.53, 0.0], [0.62, -0.31, 0.0], [-0.12, 0.77, 0.0]])
    ids, depth = R.zbuffer(ndc, [[0, 1, 2]], np.eye(4), W, H)
    page = R.ndc_to_page(ndc[:, :2], W, H)
    tri = shapely.Polygon(page)
    count = int((ids == 0).sum())
    perimeter = tri.length
    assert abs(count - tri.area) <= 0.5 * perimeter, (count, tri.area, perimeter)
    # every pixel centre strictly inside is drawn, none clearly outside is
    cy, cx = np.mgrid[0:H, 0:W] + 0.5
    inside = shapely.contains_xy(tri.buffer(-1e-6), cx, cy)
    outside = ~shapely.contains_xy(tri.buffer(1e-6), cx, cy)
    assert (ids[inside] == 0).all()
    assert (ids[outside] == -1).all()
    assert np.allclose(depth[ids == 0], 0.0)
    assert set(np.unique(ids)) == {-1, 0}


def test_cube_front_view_covers_expected_square():
    box = trimesh.creation.box(extents=(2, 2, 2))
    mvp = ortho(0.5) @ look_at(FRONT)
    ids, depth = R.zbuffer(box.vertices, box.faces, mvp, W, H)
    # the cube spans NDC [-0.5, 0.5] -> page [100, 300]: 200 x 200 pixel centres
    expect = np.zeros((H, W), dtype=bool)
    expect[100:300, 100:300] = True
    assert ((ids >= 0) == expect).all()
    front_faces = np.nonzero(box.face_normals[:, 1] < -0.5)[0]
    assert set(np.unique(ids[expect])) <= set(front_faces.tolist())
    # culling changes nothing for a closed mesh seen from outside
    ids2, _ = R.zbuffer(box.vertices, box.faces, mvp, W, H, two_sided=True)
    assert (ids2 == ids).all()
    # nearer is smaller: with the far faces only, the depth is larger
    back = np.nonzero(box.face_normals[:, 1] > 0.5)[0]
    _, dback = R.zbuffer(box.vertices, box.faces[back], mvp, W, H, two_sided=True)
    assert (dback[expect] > depth[expect]).all()


def test_back_faces_culled_only_for_closed_meshes():
    # a single clockwise (back-facing) triangle: an open mesh is two-sided, so it is drawn
    ndc = np.array([[-0.5, -0.5, 0.0], [0.0, 0.5, 0.0], [0.5, -0.5, 0.0]])
    ids, _ = R.zbuffer(ndc, [[0, 1, 2]], np.eye(4), W, H)
    assert (ids == 0).sum() > 1000
    ids, _ = R.zbuffer(ndc, [[0, 1, 2]], np.eye(4), W, H, two_sided=False)
    assert (ids == 0).sum() == 0
    # a closed box is detected as closed; the same box with a face missing is not
    box = trimesh.creation.box()
    assert R.is_closed(box.vertices, box.faces)
    assert not R.is_closed(box.vertices, box.faces[2:])
    # an STL-like box (unmerged vertices) is still closed
    tri = box.vertices[box.faces].reshape(-1, 3)
    assert R.is_closed(tri, np.arange(len(tri)).reshape(-1, 3))


def test_near_plane_clipping_of_a_ground_plane():
    # camera 1 above a ground plane z=0 looking along +y; the plane runs from behind the
    # camera to y = 4.  Without clipping, the vertices behind the eye would project wildly.
    v = np.array([[-10, -10, 0], [10, -10, 0], [10, 4, 0], [-10, 4, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    V = look_at((0.0, -1.0, 0.0)) @ translate((0.0, 0.0, -1.0))
    mvp = perspective(90.0, 0.1, 100.0) @ V
    ids, depth = R.zbuffer(v, f, mvp, W, H)
    # the far edge (depth 4, 1 below the eye) is at NDC y = -1/4 -> page y = 250
    expect = np.zeros((H, W), dtype=bool)
    expect[250:, :] = True
    assert ((ids >= 0) == expect).all()
    assert (depth[expect] >= -1.0).all() and (depth[expect] <= 1.0).all()


def test_feature_edges_of_cube_and_open_box():
    box = trimesh.creation.box(extents=(2, 2, 2))
    mvp = ortho(0.3) @ look_at(ISO)
    fe = R.feature_edges(box.vertices, box.faces, mvp)
    assert fe.crease.sum() == 12
    assert fe.boundary.sum() == 0
    assert fe.silhouette.sum() == 6
    assert fe.any.sum() == 12  # the face diagonals are no features
    n = box.face_normals
    keep = ~((n[:, 2] > 0.5) | (n[:, 1] < -0.5))
    fe = R.feature_edges(box.vertices, box.faces[keep], mvp)
    assert fe.boundary.sum() == 6


def test_visibility_of_cube_edges_in_iso_view():
    box = trimesh.creation.box(extents=(2, 2, 2))
    mvp = ortho(0.3) @ look_at(ISO)
    s = R.visible_edge_samples(box.vertices, box.faces, mvp, W, H)
    back = np.array([-1.0, 1.0, -1.0])  # the corner facing away from the camera
    hidden_edge = np.isclose(s.edges.a, back).all(1) | np.isclose(s.edges.b, back).all(1)
    for e in np.nonzero(s.edges.any)[0]:
        vis = s.visible[s.edge == e].mean()
        if hidden_edge[e]:
            assert vis < 0.05, (e, vis)
        else:
            assert vis > 0.97, (e, vis)


def test_visibility_of_an_edge_behind_an_occluder():
    # a long flat strip (open, so its edges are boundaries) behind a narrow upright strip
    back = np.array([[-0.8, -0.2, 0.5], [0.8, -0.2, 0.5], [0.8, 0.2, 0.5], [-0.8, 0.2, 0.5]])
    front = np.array([[-0.2, -0.5, -0.5], [0.2, -0.5, -0.5], [0.2, 0.5, -0.5],
                      [-0.2, 0.5, -0.5]])
    v = np.concatenate([back, front])
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    s = R.visible_edge_samples(v, f, np.eye(4), W, H)
    hidden = s.xy[~s.visible]
    # hidden: the back strip's long edges where the front strip covers them, x in (160, 240)
    assert len(hidden) > 0
    assert hidden[:, 0].min() > 160 - 0.5 and hidden[:, 0].max() < 240 + 0.5
    assert np.allclose(np.sort(np.unique(np.round(hidden[:, 1], 6))), [160.0, 240.0])
    top = np.isclose(s.xy[:, 1], 160.0)
    mid = top & (s.xy[:, 0] > 161) & (s.xy[:, 0] < 239)
    assert not s.visible[mid].any()
    assert s.visible[top & ((s.xy[:, 0] < 159) | (s.xy[:, 0] > 241))].all()
    # the front strip's outline is visible all along
    fx = (np.isclose(s.xy[:, 0], 160.0) | np.isclose(s.xy[:, 0], 240.0)) & ~top
    assert s.visible[fx & ~np.isclose(s.xy[:, 1], 240.0)].all()


def test_cairosvg_crisp_edges_agree_with_reference_rasteriser():
    """The decoding path of the acceptance tests: an SVG of many small triangles filled with
    #RRGGBB = index + 1 and crispEdges, rasterised by cairosvg, against the reference."""
    rng = np.random.default_rng(1)
    n = 24
    gx, gy = np.meshgrid(np.linspace(-0.9, 0.9, n + 1), np.linspace(-0.9, 0.9, n + 1))
    jit = rng.uniform(-0.3, 0.3, size=gx.shape + (2,)) * (1.8 / n)
    jit[[0, -1], :, :] = 0
    jit[:, [0, -1], :] = 0
    pts = np.stack([gx + jit[..., 0], gy + jit[..., 1], np.zeros_like(gx)], -1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    faces = faces[rng.permutation(len(faces))]  # ids unrelated to position
    ref, _ = R.zbuffer(pts, faces, np.eye(4), W, H)
    page = R.ndc_to_page(pts[:, :2], W, H)
    paths = []
    for i, t in enumerate(faces):
        (x0, y0), (x1, y1), (x2, y2) = page[t]
        code = i + 1
        paths.append(f'<path d="M{x0:.6f},{y0:.6f} L{x1:.6f},{y1:.6f} L{x2:.6f},{y2:.6f} Z" '
                     f'fill="#{code:06x}"/>')
    svg = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           f'viewBox="0 0 {W} {H}" shape-rendering="crispEdges"><g>{"".join(paths)}</g></svg>')
    ours = decode_face_ids(svg_to_rgba(svg, W, H))
    frac, n_wrong, n_cov, _ = id_disagreement(ours, ref)
    covered = (ours >= 0) | (ref >= 0)
    exact = np.mean(ours[covered] == ref[covered])
    assert n_cov > 0.7 * W * H
    assert frac == 0.0, (n_wrong, n_cov)
    assert exact > 0.99, exact


@pytest.mark.parametrize("two_sided", [None, True])
def test_torus_zbuffer_is_fast_and_consistent(two_sided):
    import time

    m = trimesh.creation.torus(1.0, 0.3, major_sections=128, minor_sections=80)  # 20480 faces
    mvp = ortho(0.6) @ look_at((0.34, -0.94, 0.58))
    t = time.perf_counter()
    ids, depth = R.zbuffer(m.vertices, m.faces, mvp, W, H, two_sided=two_sided)
    assert time.perf_counter() - t < 10.0
    # culling the back faces of a closed torus does not change what is seen
    ids_all, depth_all = R.zbuffer(m.vertices, m.faces, mvp, W, H, two_sided=True)
    assert ((ids >= 0) == (ids_all >= 0)).all()
    assert np.allclose(depth[ids >= 0], depth_all[ids >= 0])


def _ray_cast_faces(vertices, faces, eye, dirs):
    """Nearest face hit by each ray (Moller-Trumbore, two-sided), -1 for none."""
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(dirs[:, None, :], e2[None])  # (R,F,3)
    det = np.einsum("fk,rfk->rf", e1, p)
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    s = eye[None, :] - a  # (F,3)
    u = np.einsum("fk,rfk->rf", s, p) / det
    q = np.cross(s, e1)  # (F,3)
    v = np.einsum("rk,fk->rf", dirs, q) / det
    t = np.einsum("fk,fk->f", e2, q)[None, :] / det
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    t = np.where(hit, t, np.inf)
    best = t.argmin(axis=1)
    return np.where(np.isfinite(t.min(axis=1)), best, -1)


@pytest.mark.parametrize("mesh_name", ["open_box_inside", "torus"])
def test_perspective_zbuffer_agrees_with_ray_casting(mesh_name):
    """Perspective, including faces that cross the near plane, against ray casting."""
    if mesh_name == "torus":
        m = trimesh.creation.torus(1.0, 0.3)
        eye = np.array([2.2, -2.0, 1.6])
    else:
        box = trimesh.creation.box(extents=(2.0, 2.0, 1.4))
        n = box.face_normals
        m = trimesh.Trimesh(box.vertices, box.faces[~((n[:, 2] > 0.5) | (n[:, 1] < -0.5))])
        eye = np.array([0.73, -0.73, 0.73])  # above the rim, inside the bounding box
    V = look_at(eye) @ translate(-eye)
    mvp = perspective(50.0, 1e-3, 20.0) @ V
    raster = R.rasterize(m.vertices, m.faces, mvp, W, H)
    clip = R.to_clip(m.vertices, mvp)
    d = (clip[:, 2] + clip[:, 3])[m.faces]
    if mesh_name != "torus":
        assert ((d < 0).any(1) & (d >= 0).any(1)).any(), "no face crosses the near plane"
    rng = np.random.default_rng(7)
    rc = rng.integers(0, W, size=(600, 2))
    x = (rc[:, 1] + 0.5) / W * 2 - 1
    y = 1 - (rc[:, 0] + 0.5) / H * 2
    inv = np.linalg.inv(mvp)
    far = np.stack([x, y, np.full_like(x, 0.5), np.ones_like(x)], 1) @ inv.T
    far = far[:, :3] / far[:, 3:]
    dirs = far - eye
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hit = _ray_cast_faces(m.vertices, m.faces, eye, dirs)
    got = raster.face[rc[:, 0], rc[:, 1]]
    nb = R.neighbourhood_ids(raster.face.astype(np.int64), 1)[rc[:, 0], rc[:, 1]]
    assert (nb == hit[:, None]).any(axis=1).all()
    assert np.mean(got == hit) > 0.98
    assert (hit >= 0).mean() > 0.3
