"""The shading models: the registry, and every model's ramp against the paper's equations.

The equations in their direct form are the oracle (tests/support/oracle.py); they are checked
here against values worked out by hand, and every registered model's ramp is held to them.
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

import vecillus
from vecillus import VecillusError
from vecillus import models
from vecillus.models import MODELS, Part, Ramp, builder, model_names
from vecillus.style import Material, Metal, Shading, Style, apply_overrides, load_style

from tests.support.oracle import (constant_colors, gooch_colors, metal_colors, phong_colors, specular,
                                  tone_parameter, two_light_colors)

FIG7 = Shading(color=(1.0, 0.0, 0.0), b=0.4, y=0.4, alpha=0.2, beta=0.6)
HOT = Shading(color=(1.0, 1.0, 1.0), b=0.4, y=0.6, alpha=0.2, beta=0.6)  # k_warm = (1.2, 1.2, .6)
TEAL = Shading(color=(0.1, 0.7, 0.6), b=0.55, y=0.3, alpha=0.5, beta=0.9, ambient=0.3)
LIGHT = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)


def _random_normals(n, seed=1):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _matte(name, shading, normals, light=LIGHT):
    """The scalar and ramp model `name` builds for faces whose corners all have `normals`."""
    sh = dataclasses.replace(shading, model=name)
    part = Part(style=Style(shading=sh), material=None, light=np.asarray(light, dtype=np.float64),
                normals=np.repeat(normals[:, None, :], 3, axis=1), mesh=None, view_rotation=np.eye(3))
    return builder(name)(part)


# the oracle against hand values

def test_tone_parameter_ends_and_middle():
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0.6, 0.8, 0]])
    t = tone_parameter(n, (1.0, 0.0, 0.0))
    assert t == pytest.approx([1.0, 0.0, 0.5, 0.8])


def test_gooch_red_object_by_hand():
    # k_cool = (0,0,.4) + .2 (1,0,0) = (.2, 0, .4); k_warm = (.4,.4,0) + .6 (1,0,0) = (1, .4, 0)
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0], [-0.5, 0.8660254, 0]])  # t = 1, 0, .25
    want = [[1.0, 0.4, 0.0], [0.2, 0.0, 0.4], [0.4, 0.1, 0.3]]  # .25 (1, .4, 0) + .75 (.2, 0, .4)
    assert gooch_colors(np.array([1.0, 0.0, 0.25]), FIG7) == pytest.approx(np.array(want))
    s, ramp = _matte("gooch", FIG7, n, light=(1.0, 0, 0))
    assert ramp(s[:, 0]) == pytest.approx(np.array(want))


def test_warm_faces_the_light_not_as_printed():
    # Equation 2 as printed would give k_cool where l.n = 1; Section 4.4: warm faces the light,
    # in the formula and in the ramp the renderer paints with
    n = np.array([[0.7071, 0.7071, 0.0]])
    s, ramp = _matte("gooch", FIG7, n)
    for c in (gooch_colors(tone_parameter(n, LIGHT), FIG7)[0], ramp(s[:, 0])[0]):
        assert c[0] > c[2]  # red/yellow dominates blue
        assert c == pytest.approx([1.0, 0.4, 0.0], abs=1e-4)


def test_phong_equation_1():
    sh = Shading(color=(0.5, 0.5, 0.5), ambient=0.1)
    n = np.array([[1.0, 0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0.5, 0.8660254, 0]])
    # k_d k_a + k_d max(0, l.n): .05 + .5, .05, .05, .05 + .25
    assert phong_colors(n, (1.0, 0, 0), sh)[:, 0] == pytest.approx([0.55, 0.05, 0.05, 0.30])
    s, ramp = _matte("phong", sh, n, light=(1.0, 0, 0))
    assert ramp(s[:, 0])[:, 0] == pytest.approx([0.55, 0.05, 0.05, 0.30])


def test_specular_half_vector():
    st = load_style("gooch").highlight
    h = (LIGHT + [0, 0, 1]) / np.linalg.norm(LIGHT + [0, 0, 1])
    s = specular(np.array([h, [0, 0, 1.0]]), np.array([[0, 0, 1.0]] * 2), (1, 1, 0), st)
    assert s[0] == pytest.approx(st.strength)
    assert s[1] == pytest.approx(st.strength * float(h[2]) ** st.exponent)


def test_two_light_form_equals_exact_model_where_nothing_clamps():
    n = _random_normals(2000)
    for s in (FIG7, load_style("gooch").shading, load_style("gooch-fig8").shading):
        exact = gooch_colors(tone_parameter(n, (1, 1, 0)), s)
        approx = two_light_colors(n, (1, 1, 0), s)
        inside = ((exact > 0) & (exact < 1)).all(axis=1)
        assert inside.mean() > 0.5
        assert np.abs(approx[inside] - exact[inside]).max() < 1e-12


# every model's ramp against the oracle

ORACLE = {
    "gooch": lambda n, sh: np.clip(gooch_colors(tone_parameter(n, LIGHT), sh), 0, 1),
    "phong": lambda n, sh: np.clip(phong_colors(n, LIGHT, sh), 0, 1),
    "two-light": lambda n, sh: two_light_colors(n, LIGHT, sh),
    "constant": lambda n, sh: np.clip(constant_colors(n, sh), 0, 1),
}


@pytest.mark.parametrize("shading", [FIG7, HOT, TEAL, Shading()], ids=["fig7", "clamping", "teal", "default"])
@pytest.mark.parametrize("name", sorted(ORACLE))
def test_matte_ramp_equals_the_equation(name, shading):
    n = _random_normals(3000, seed=7)
    s, ramp = _matte(name, shading, n)
    assert s.shape == (len(n), 3) and (s == s[:, :1]).all()  # flat: one scalar per face
    assert np.abs(ramp(s[:, 0]) - ORACLE[name](n, shading)).max() < 1e-12
    assert isinstance(ramp, Ramp) and (np.diff(ramp.knots) > 0).all()
    assert ramp.knots.min() >= 0 and ramp.knots.max() <= 1 and (0 <= ramp.colors).all() and (ramp.colors <= 1).all()


def test_clamped_ramp_adds_knots_where_a_channel_saturates():
    # k_cool.r = .2, k_warm.r = 1.2: red reaches 1 at t = .8, a knot, so a gradient is exact
    _, ramp = _matte("gooch", HOT, _random_normals(3))
    assert np.isclose(ramp.knots, 0.8).any()
    t = np.linspace(0, 1, 101)
    assert np.abs(ramp(t) - np.clip(gooch_colors(t, HOT), 0, 1)).max() < 1e-12


def test_metal_ramp_equals_the_stripe_function_on_a_cylinder():
    """Section 4.3 with a given axis: the builder's scalar and ramp give the oracle's stripes
    at every corner, seen through a rotated camera."""
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=48)
    c, s_ = np.cos(0.4), np.sin(0.4)
    R = np.array([[1.0, 0, 0], [0, c, -s_], [0, s_, c]]) @ np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]])
    mesh = SimpleNamespace(faces=np.asarray(cyl.faces), vertices=np.asarray(cyl.vertices, dtype=np.float64),
                           vertex_id=np.arange(len(cyl.vertices)), part=np.zeros(len(cyl.faces), dtype=np.int64))
    m = Metal(stripes=12, seed=5, low=0.1, high=0.6, axis=(0.0, 0.0, 1.0))
    style = Style(shading=Shading(model="metal"), metal=m)
    normals = np.asarray(cyl.face_normals) @ R.T  # view space
    s, ramp = builder("metal")(Part(style=style, material=None, light=LIGHT,
                                    normals=np.repeat(normals[:, None, :], 3, axis=1), mesh=mesh, view_rotation=R))
    across = np.cross(R @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])  # across the axis, on the page
    want = metal_colors(normals, across, LIGHT, m)
    assert np.abs(ramp(s[:, 0]) - want).max() < 1e-12
    assert len(np.unique(want[:, 0])) > 20  # the stripes vary across the part
    # a material's axis takes precedence over the style's
    s2, _ = builder("metal")(Part(style=style, material=Material(axis=(1.0, 0.0, 0.0)), light=LIGHT,
                                  normals=np.repeat(normals[:, None, :], 3, axis=1), mesh=mesh, view_rotation=R))
    assert np.abs(s2 - s).max() > 0.1


# the registry

def test_the_style_accepts_exactly_the_registered_models():
    assert model_names() == tuple(MODELS) == ("gooch", "phong", "two-light", "metal", "constant")
    assert dataclasses.fields(Shading)[0].metadata["options"] == model_names()
    for name in model_names():
        assert apply_overrides(load_style("gooch"), [f"shading.model={name}"]).shading.model == name


def test_an_unknown_model_is_an_error_listing_the_registered_ones():
    known = ", ".join(MODELS)
    with pytest.raises(VecillusError) as e:
        apply_overrides(load_style("gooch"), ["shading.model=toon"])
    assert str(e.value) == f"overrides shading.model: 'shading.model' must be one of {known}, got 'toon'"
    with pytest.raises(VecillusError) as e:
        Material(model="toon")
    assert str(e.value) == f"Material: 'model' must be None or one of {known}, got 'toon'"
    with pytest.raises(KeyError) as e:
        builder("toon")
    assert known in str(e.value) and "'toon'" in str(e.value)
    with pytest.raises(ValueError, match="twice"):
        models.register("gooch")(models.gooch)


@pytest.mark.parametrize("name", model_names())
def test_every_registered_model_renders(name):
    over = {"shading.model": name, "shading.smooth": False, "lines.enabled": False, "highlight.enabled": False}
    mesh = trimesh.creation.icosphere(subdivisions=1)
    ill = vecillus.render(mesh, size="200x200", overrides=over)
    col = ill.fragments.color
    assert len(col) > 20 and (col >= 0).all() and (col <= 1).all()
    assert 'id="fills"' in ill.to_svg()
    assert len(np.unique(col.round(6), axis=0)) > (0 if name == "constant" else 5)
    if name in ORACLE:
        # flat shading paints each fragment the model's colour at its face's view-space normal
        n = mesh.face_normals[ill.fragments.face] @ ill.camera.view[:3, :3].T
        assert np.abs(col - ORACLE[name](n, load_style("gooch").shading)).max() < 1e-9


def test_paint_looks_the_model_up_in_the_registry(monkeypatch):
    calls = []

    def red(part):
        calls.append(len(part.normals))
        return np.zeros(part.normals.shape[:2]), Ramp(np.array([0.0, 1.0]), np.array([[1.0, 0, 0], [1.0, 0, 0]]))

    monkeypatch.setitem(MODELS, "constant", red)
    over = {"shading.model": "constant", "lines.enabled": False, "highlight.enabled": False}
    ill = vecillus.render(trimesh.creation.box(), size="100x100", overrides=over)
    assert calls and (ill.fragments.color == [1.0, 0, 0]).all()


def _thin_one(stops, tol):
    """thin_stops for one gradient, stop by stop: the greedy rule written out."""
    n = len(stops)
    offs = np.linspace(0.0, 1.0, n)
    keep, last = [0], 0
    for k in range(1, n - 1):
        u = (offs[last + 1:k + 1] - offs[last]) / (offs[k + 1] - offs[last])
        interp = stops[last] + u[:, None] * (stops[k + 1] - stops[last])
        if np.abs(interp - stops[last + 1:k + 1]).max() > tol:
            keep.append(k)
            last = k
    return keep + [n - 1]


def test_thin_stops_keeps_what_the_greedy_rule_keeps():
    """The vectorised thinning of highlight gradients against the rule applied to one
    gradient at a time: smooth ramps, noise of every size, and narrow bumps."""
    from vecillus.compose import thin_stops
    rng = np.random.default_rng(5)
    m = 3000
    t = np.linspace(0, 1, 12)[None, :, None]
    stops = (rng.random((m, 1, 3)) + rng.normal(size=(m, 1, 3)) * 0.1 * t
             + rng.normal(size=(m, 12, 3)) * 10 ** rng.uniform(-5, -1, (m, 1, 1))
             + (rng.random((m, 1, 1)) < 0.3) * np.exp(-((t - rng.random((m, 1, 1))) / 0.1) ** 2) * 0.3)
    keep = thin_stops(stops, 0.5 / 255)
    got = [np.flatnonzero(row).tolist() for row in keep]
    assert got == [_thin_one(s, 0.5 / 255) for s in stops]
    assert 2 < np.mean([len(g) for g in got]) < 11  # (both easy and hard gradients are in)
