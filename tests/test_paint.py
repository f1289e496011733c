"""Issue 3 formulas: the stripe function, exact gradients, the metal axis, the two-light sum."""

import io

import cairosvg
import numpy as np
import pytest
import trimesh
from PIL import Image

import vecillus
from vecillus.compose import affine_on_page, gradient_stops
from vecillus.models import Ramp, metal_axis, metal_ramp, stripe_intensities
from vecillus.style import Metal, Shading, Style, load_style

from tests.support import reference as R
from tests.support.oracle import gooch_colors, tone_parameter, two_light_colors


def test_stripe_function_by_hand():
    st = Style(metal=Metal(stripes=4, seed=3, low=0.0, high=0.5))
    I = stripe_intensities(st.metal)
    assert I.shape == (4,) and (I >= 0).all() and (I <= 0.5).all()
    assert np.array_equal(I, stripe_intensities(st.metal))  # same seed, same stripes
    # light's own s = 0.6: centres are .125 .375 .625 .875, so stripe 2 (0.625) is white
    ramp = metal_ramp(st, 0.6)
    assert ramp.knots.tolist() == [0.125, 0.375, 0.625, 0.875]
    expect = I.copy()
    expect[2] = 1.0
    assert ramp.colors[:, 0] == pytest.approx(expect)
    # linear between centres: halfway between stripes 1 and 2
    assert ramp(0.5)[0] == pytest.approx((expect[1] + 1.0) / 2)
    # constant beyond the outer centres
    assert ramp(0.0)[0] == pytest.approx(expect[0])
    assert ramp(1.0)[0] == pytest.approx(expect[3])


def test_twenty_stripes_by_default_and_in_range():
    st = load_style("metal")
    assert st.metal.stripes == 20
    I = stripe_intensities(st.metal)
    assert len(I) == 20 and I.min() >= 0.0 and I.max() <= 0.5
    assert len(np.unique(I)) == 20


def test_gradient_stops_cover_the_ramp():
    ramp = Ramp(np.array([0.0, 0.5, 1.0]), np.array([[0, 0, 0], [1, 0, 0], [1, 1, 1.0]]))
    offsets, colors = gradient_stops(ramp, 0.25, 0.75)
    assert offsets == pytest.approx([0.0, 0.5, 1.0])
    assert colors == pytest.approx(np.array([[0.5, 0, 0], [1, 0, 0], [1, 0.5, 0.5]]))


def test_affine_on_page_reproduces_corner_values():
    P = np.array([[[0.0, 0], [10, 0], [0, 10]], [[3, 4], [8, 1], [5, 9]]])
    S = np.array([[0.2, 0.7, 0.4], [0.9, 0.1, 0.5]])
    ok, A, B, smin, smax = affine_on_page(P, S)
    assert ok.all()
    for k in range(2):
        d = B[k] - A[k]
        off = ((P[k] - A[k]) @ d) / (d @ d)
        assert smin[k] + off * (smax[k] - smin[k]) == pytest.approx(S[k])


def _rgba(svg, w, h):
    return np.asarray(Image.open(io.BytesIO(cairosvg.svg2png(bytestring=svg.encode(), output_width=w,
                                                            output_height=h))).convert("RGBA")).astype(float)


def test_rasterised_gradient_matches_per_pixel_tone_from_interpolated_normals():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    W = H = 300
    over = {"lines.enabled": False, "highlight.enabled": False, "shading.smooth": True}
    ill = vecillus.render(mesh, style="gooch", view="front", elevation=20, size=f"{W}x{H}", overrides=over)
    img = _rgba(ill.to_svg(), W, H)
    face, _ = R.zbuffer(mesh.vertices, mesh.faces, ill.mvp, W, H)
    # independent per-pixel tone: trimesh's angle-weighted vertex normals, interpolated
    # (not renormalised) with screen-space barycentrics, t = (1 + l.n)/2, Equations 2-3
    vn_view = mesh.vertex_normals @ ill.camera.view[:3, :3].T
    clip = np.c_[mesh.vertices, np.ones(len(mesh.vertices))] @ ill.mvp.T
    page = np.c_[(clip[:, 0] / clip[:, 3] + 1) / 2 * W, (1 - clip[:, 1] / clip[:, 3]) / 2 * H]
    rng = np.random.default_rng(0)
    inside = np.argwhere(face >= 0)
    # keep pixels whose 5x5 neighbourhood is one face: away from edges and the seam strokes
    nb = R.neighbourhood_ids(face.astype(np.int64), 2, fill=-1)
    interior = (nb == face[..., None]).all(axis=-1)
    pts = inside[interior[inside[:, 0], inside[:, 1]]]
    pts = pts[rng.choice(len(pts), size=min(400, len(pts)), replace=False)]
    st = load_style("gooch")
    worst = 0.0
    for r, c in pts:
        f = face[r, c]
        tri = page[mesh.faces[f]]
        p = np.array([c + 0.5, r + 0.5])
        T = np.array([tri[1] - tri[0], tri[2] - tri[0]]).T
        u, v = np.linalg.solve(T, p - tri[0])
        n = (1 - u - v) * vn_view[mesh.faces[f][0]] + u * vn_view[mesh.faces[f][1]] + v * vn_view[mesh.faces[f][2]]
        t = tone_parameter(n[None, :], st.light.direction)
        want = np.clip(gooch_colors(t, st.shading)[0], 0, 1) * 255
        got = img[r, c, :3]
        worst = max(worst, float(np.abs(got - want).max()))
    assert len(pts) > 100
    assert worst <= 2.0, f"worst channel difference {worst:.2f}/255"


@pytest.mark.parametrize("seed", range(6))
def test_metal_axis_recovers_cylinder_axes(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    radius, height = rng.uniform(0.3, 2.0), rng.uniform(0.3, 3.0)  # includes squat, capped ones
    cyl = trimesh.creation.cylinder(radius=radius, height=height, sections=64)
    T = trimesh.geometry.align_vectors([0, 0, 1], axis)
    cyl.apply_transform(T)
    got = metal_axis(cyl.face_normals, cyl.area_faces)
    angle = np.degrees(np.arccos(min(1.0, abs(float(got @ axis)))))
    assert angle < 1.0


def _normals(n, seed=2):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_two_light_form_equals_exact_model_and_where_clamping_differs():
    n = _normals(4000)
    light = (1.0, 1.0, 0.0)
    ln = n @ (np.array(light) / np.sqrt(2))
    # with negative light colours (Section 4.4's assumption) the sum is the exact model
    s = load_style("gooch").shading
    exact = gooch_colors(tone_parameter(n, light), s)
    assert np.abs(two_light_colors(n, light, s) - exact).max() < 1e-12
    # where the frame buffer clamps (k_warm above 1), both saturate at 1: the unclamped
    # exact value exceeds the two-light sum by exactly the overflow
    hot = Shading(color=(1.0, 1.0, 1.0), b=0.4, y=0.6, alpha=0.2, beta=0.6)
    raw = gooch_colors(tone_parameter(n, light), hot)
    two = two_light_colors(n, light, hot)
    over = raw > 1
    assert over.any()
    assert np.allclose(raw[over] - two[over], raw[over] - 1.0)
    assert np.allclose(two[~over & (raw >= 0)], raw[~over & (raw >= 0)])
    # without negative light colours each light loses its negative channels: the result
    # differs exactly on the side that light shines on, by |negative part| * |l.n|
    kd = np.array(s.color)
    kc, kw = np.array([0, 0, s.b]) + s.alpha * kd, np.array([s.y, s.y, 0]) + s.beta * kd
    front, back = (kw - kc) / 2, (kc - kw) / 2
    pos = two_light_colors(n, light, s, negative_lights=False)
    lost = np.maximum(0, ln)[:, None] * np.maximum(0, -front) + np.maximum(0, -ln)[:, None] * np.maximum(0, -back)
    assert np.allclose(pos, np.clip(exact + lost, 0, 1))
    # here k_warm > k_cool in red and green (lost on the dark side), k_cool > k_warm in blue
    # (lost on the lit side), by up to half the difference
    diff = pos - exact
    assert diff[ln < 0][:, :2].max() > 0.1 and np.abs(diff[ln < 0][:, 2]).max() < 1e-12
    assert diff[ln > 0][:, 2].max() > 0.01 and np.abs(diff[ln > 0][:, :2]).max() < 1e-12


def test_vertex_streak_axes_follow_a_bent_tube():
    """On a torus (a tube bent round), the least-curvature direction at every vertex is the
    ring's tangent, and neighbouring vertices' axes agree in sign (no torn stripes)."""
    from vecillus.models import vertex_streak_axes
    from vecillus.scene import load_scene
    t = trimesh.creation.torus(1.0, 0.3, major_sections=96, minor_sections=32)
    sc = load_scene(t)
    tri = sc.vertices[sc.faces]
    wn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(wn, axis=1)
    n = wn / area[:, None]
    ax = vertex_streak_axes(sc, n, area, metal_axis(n, area))  # (F, 3, 3) per corner
    p = sc.vertices[sc.faces]  # corner positions
    tangent = np.stack([-p[..., 1], p[..., 0], np.zeros(p.shape[:2])], axis=-1)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    err = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ijk,ijk->ij", ax, tangent)), 0, 1)))
    assert np.percentile(err, 99) < 3.0
    # signs agree along every edge
    a, b = ax, np.roll(ax, -1, axis=1)
    assert (np.einsum("ijk,ijk->ij", a, b) > 0).all()


def test_corner_normals_match_a_corner_by_corner_average():
    """Each corner's normal is the angle-weighted mean of the face normals at its vertex that
    lie within the crease angle of its own face's: checked corner by corner, in plain Python,
    on a box (creases everywhere), a cylinder whose caps are fans of slivers round one vertex
    (classes of equal normals), and a bent strip whose faces meet just inside and just
    outside the angle."""
    from types import SimpleNamespace

    import trimesh

    from vecillus.paint import corner_normals

    meshes = [trimesh.creation.box(), trimesh.creation.cylinder(radius=1.0, height=1.0, sections=40)]
    # a strip folded at 29.9 and 30.1 degrees about two lines
    v = np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0],
                  [2, 0, np.tan(np.radians(29.9))], [2, 1, np.tan(np.radians(29.9))]], float)
    a = np.radians(29.9) + np.radians(30.1)
    v = np.vstack([v, [v[4] + [np.cos(a), 0, np.sin(a)], v[5] + [np.cos(a), 0, np.sin(a)]]])
    f = np.array([[0, 2, 1], [1, 2, 3], [2, 4, 3], [3, 4, 5], [4, 6, 5], [5, 6, 7]])
    meshes.append(trimesh.Trimesh(v, f, process=False))
    for m in meshes:
        V, F = np.asarray(m.vertices, float), np.asarray(m.faces)
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        scene = SimpleNamespace(faces=F, vertices=V, vertex_id=np.arange(len(V)), part=np.zeros(len(F), int))
        got = corner_normals(scene, n, 30.0)
        for fi in range(len(F)):
            for c in range(3):
                want = np.zeros(3)
                for gi in range(len(F)):
                    for d in range(3):
                        if F[gi, d] != F[fi, c] or n[fi] @ n[gi] < np.cos(np.radians(30.0)) - 1e-12:
                            continue
                        p, q, r = V[F[gi, d]], V[F[gi, (d + 1) % 3]], V[F[gi, (d + 2) % 3]]
                        e1, e2 = (q - p) / np.linalg.norm(q - p), (r - p) / np.linalg.norm(r - p)
                        want += np.arccos(np.clip(e1 @ e2, -1, 1)) * n[gi]
                want /= np.linalg.norm(want)
                assert np.abs(got[fi, c] - want).max() < 1e-9, (fi, c, got[fi, c], want)
