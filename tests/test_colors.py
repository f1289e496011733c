"""Colours are read as CSS reads them, wherever a colour is read: styles, --set, scenes, materials."""

from __future__ import annotations

import pytest

import vecillus
from vecillus.errors import VecillusError
from vecillus.style import Material, parse_color

SAME_RED = ["#ff0000", "#FF0000", "#f00", "red", "Red", " red ", "rgb(255, 0, 0)", "rgb(100%, 0%, 0%)",
            "hsl(0, 100%, 50%)", [1.0, 0.0, 0.0], (1, 0, 0)]


@pytest.mark.parametrize("text", SAME_RED, ids=str)
def test_every_spelling_of_red_is_red(text):
    assert parse_color(text) == (1.0, 0.0, 0.0)


def test_named_colours_are_the_css_ones():
    assert parse_color("steelblue") == pytest.approx((70 / 255, 130 / 255, 180 / 255))
    assert parse_color("navy") == pytest.approx((0.0, 0.0, 128 / 255))
    assert parse_color("#abc") == parse_color("#aabbcc")


@pytest.mark.parametrize("text", ["reddish", "#12345", "#ggg", "", "transparent", "currentColor",
                                  "rgba(0, 0, 0, 0.5)", "#" + "f" * 100, [1.5, 0, 0], [0, 0], "none"])
def test_what_is_not_an_opaque_colour_is_refused(text):
    assert parse_color(text) is None


def test_a_named_colour_reaches_the_figure_from_an_override():
    ill = vecillus.render((([0, 0, 0], [1, 0, 0], [0, 1, 0]), [[0, 1, 2]]), view="top",
                          overrides=["lines.color=red", "page.background=#fff"])
    svg = ill.to_svg()
    assert 'stroke="#ff0000"' in svg and 'fill="#ffffff"' in svg


def test_a_material_takes_a_named_colour_and_a_bad_one_is_named():
    assert Material(color="navy").color == parse_color("#000080")
    with pytest.raises(VecillusError, match="CSS name"):
        Material(color="navyish")
