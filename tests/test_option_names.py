"""Messages name an option as the front end that took it spells it: `view=` in Python,
`--view` on the command line, `:view:` in a Sphinx directive (errors.front_end)."""

import pytest

import vecillus
from vecillus import cli
from vecillus.errors import VecillusError, front_end

CASES = [  # (keyword, value, CLI arguments)
    ("view", "isometric", ["--view", "isometric"]),
    ("size", "8x", ["--size", "8x"]),
    ("elevation", 100, ["--elevation", "100"]),
    ("perspective", 1e-300, ["--perspective", "1e-300"]),
]


@pytest.mark.parametrize("key, value, argv", CASES)
def test_python_names_the_keyword(key, value, argv):
    with pytest.raises(VecillusError) as e:
        vecillus.render(**{key: value})
    assert e.value.source.startswith(f"{key}=") and "--" not in str(e.value)


@pytest.mark.parametrize("key, value, argv", CASES)
def test_the_command_line_names_the_option(key, value, argv, tmp_path, capsys):
    assert cli.main(["render", "-o", str(tmp_path / "x.svg"), *argv]) == 2
    assert capsys.readouterr().err.startswith(f"vecillus: error: --{key} ")


@pytest.mark.parametrize("key, value, argv", CASES)
def test_sphinx_names_the_directive_option(key, value, argv):
    with front_end("sphinx"), pytest.raises(VecillusError) as e:
        vecillus.render(**{key: value})
    assert e.value.source.startswith(f":{key}: ")


def test_overrides_and_their_rules_name_the_front_end(tmp_path, capsys):
    with pytest.raises(VecillusError, match=r"^overrides shading\.b: "):
        vecillus.render(overrides={"shading.b": 7})
    with pytest.raises(VecillusError, match=r"^overrides metal\.low, metal\.high: "):
        vecillus.render(style="metal", overrides={"metal.low": 0.9, "metal.high": 0.1})
    assert cli.main(["render", "-o", str(tmp_path / "x.svg"), "--set", "shading.b=7"]) == 2
    assert capsys.readouterr().err.startswith("vecillus: error: --set shading.b: ")
    assert cli.main(["render", "-o", str(tmp_path / "x.svg"), "--distance", "3"]) == 2
    assert capsys.readouterr().err.strip() == "vecillus: error: --distance 3.0: --distance needs --perspective"
    with pytest.raises(VecillusError, match=r"^distance=3: distance needs perspective$"):
        vecillus.render(distance=3)


def test_the_front_end_is_restored_after_an_error():
    with pytest.raises(VecillusError):
        with front_end("cli"):
            vecillus.render(view="isometric")
    with pytest.raises(VecillusError, match=r"^view='isometric'"):
        vecillus.render(view="isometric")
