"""Equations 1-3 and the two-light form against values worked out by hand."""

import numpy as np
import pytest

from vecillus.paint import tone_ramp
from vecillus.shading import gooch_colors, phong_colors, specular, tone_parameter, two_light_colors
from vecillus.style import Shading, load_style

FIG7 = Shading(color=(1.0, 0.0, 0.0), b=0.4, y=0.4, alpha=0.2, beta=0.6)


def test_tone_parameter_ends_and_middle():
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0.6, 0.8, 0]])
    t = tone_parameter(n, (1.0, 0.0, 0.0))
    assert t == pytest.approx([1.0, 0.0, 0.5, 0.8])


def test_gooch_red_object_by_hand():
    # k_cool = (0,0,.4) + .2 (1,0,0) = (.2, 0, .4); k_warm = (.4,.4,0) + .6 (1,0,0) = (1, .4, 0)
    c = gooch_colors(np.array([1.0, 0.0, 0.25]), FIG7)
    assert c[0] == pytest.approx([1.0, 0.4, 0.0])  # facing the light: warm
    assert c[1] == pytest.approx([0.2, 0.0, 0.4])  # facing away: cool
    # t = .25: .25 (1, .4, 0) + .75 (.2, 0, .4) = (.4, .1, .3)
    assert c[2] == pytest.approx([0.4, 0.1, 0.3])


def test_warm_faces_the_light_not_as_printed():
    # Equation 2 as printed would give k_cool where l.n = 1; Section 4.4: warm faces the light,
    # in the formula and in the ramp the renderer paints with
    n = np.array([[0.7071, 0.7071, 0.0]])
    t = tone_parameter(n, (1.0, 1.0, 0.0))
    for c in (gooch_colors(t, FIG7)[0], tone_ramp(FIG7)(t)[0]):
        assert c[0] > c[2]  # red/yellow dominates blue
        assert c == pytest.approx([1.0, 0.4, 0.0], abs=1e-4)


def test_phong_equation_1():
    s = Shading(model="phong", color=(0.5, 0.5, 0.5), ambient=0.1)
    n = np.array([[1.0, 0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0.5, 0.8660254, 0]])
    c = phong_colors(n, (1.0, 0, 0), s)
    # k_d k_a + k_d max(0, l.n): .05 + .5, .05, .05, .05 + .25
    assert c[:, 0] == pytest.approx([0.55, 0.05, 0.05, 0.30])
    # and the ramp the renderer paints with, at s = (1 + l.n)/2
    assert tone_ramp(s)(tone_parameter(n, (1.0, 0, 0)))[:, 0] == pytest.approx([0.55, 0.05, 0.05, 0.30])


def test_specular_half_vector():
    st = load_style("gooch").highlight
    l = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    h = (l + [0, 0, 1]) / np.linalg.norm(l + [0, 0, 1])
    s = specular(np.array([h, [0, 0, 1.0]]), np.array([[0, 0, 1.0]] * 2), (1, 1, 0), st)
    assert s[0] == pytest.approx(st.strength)
    assert s[1] == pytest.approx(st.strength * float(h[2]) ** st.exponent)


def _random_normals(n, seed=1):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_two_light_form_equals_exact_model_where_nothing_clamps():
    n = _random_normals(2000)
    for s in (FIG7, load_style("gooch").shading, load_style("gooch-fig8").shading):
        exact = gooch_colors(tone_parameter(n, (1, 1, 0)), s)
        approx = two_light_colors(n, (1, 1, 0), s)
        inside = ((exact > 0) & (exact < 1)).all(axis=1)
        assert inside.mean() > 0.5
        assert np.abs(approx[inside] - exact[inside]).max() < 1e-12
