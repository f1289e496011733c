"""Every YAML the library reads is bounded and strict (issue 10: items 1 and 7, and two smaller ones).

Style, scene and manifest files and `--set` values all go through one loader, which refuses

- documents nested too deep (100,000 levels used to raise RecursionError with 3,000 lines of
  traceback),
- documents whose aliases expand them past a size limit ("alias bombs": a 522-byte scene used to
  exhaust the memory when its error message quoted the value), and files past a byte limit,
- keys given twice in one mapping (the last one used to win silently), and integers no number
  setting can take (they used to raise OverflowError or ValueError);

and reads exponent floats such as 1e6 as numbers (they used to be strings). Messages that quote a
user value shorten it. The CLI cases run concurrently in one module fixture, each in a fork of
the test process that runs the CLI's main as `python -m vecillus` does, under a memory limit
(so that a regression fails the test rather than the machine) and a timeout; each checks the
contract: exit 2, one line `vecillus: error: <source>: <problem>`, no traceback, the existing
output untouched.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import pytest
import trimesh
import yaml

from tests.support.helpers import cli_in_fork, describe, snapshot

DEEP = 100_000
MEMORY_LIMIT = 2 * 1024 ** 3  # bytes of address space for each CLI run
TIMEOUT = 60
ORIGINAL = b"<!-- original svg, must survive -->\n"


def _nested(levels):
    return "[" * levels + "]" * levels


def _bomb(levels=8, width=9, inline=False):
    """A list whose aliases expand to width**levels zeros: x0 = [0]*w, x(k) = [x(k-1)]*w."""
    items = ["&x0 [" + ", ".join(["0"] * width) + "]"]
    for k in range(1, levels):
        items.append(f"&x{k} [" + ", ".join([f"*x{k - 1}"] * width) + "]")
    return "[" + ", ".join(items) + "]"


def _merge_bomb(levels, width=9):
    """Mappings whose merge keys (`<<`) expand to width**levels entries."""
    lines = ["a0: &a0 {" + ", ".join(f"k{i}: {i}" for i in range(width)) + "}"]
    for k in range(1, levels + 1):
        lines.append(f"a{k}: &a{k} {{<<: [" + ", ".join([f"*a{k - 1}"] * width) + "]}")
    return "\n".join(lines) + "\n"


def _box(d):
    trimesh.creation.box().export(d / "box.stl")
    return "box.stl"


# ---------------------------------------------------------------- CLI cases


@dataclass
class Case:
    id: str
    setup: object  # callable(dir) -> CLI args (after "vecillus")
    names: tuple  # substrings the error line must contain
    result: object = field(default=None, repr=False)
    before: dict = field(default=None, repr=False)


def _render(d, *extra):
    return ["render", _box(d), "-o", "out.svg", *extra]


def _style(d, text):
    (d / "style.yaml").write_text(text)
    return _render(d, "--style", "style.yaml")


def _scene(d, tail):
    _box(d)
    (d / "scene.yaml").write_text("parts:\n  - mesh: box.stl\n" + tail)
    return ["render", "scene.yaml", "-o", "out.svg"]


def _manifest(d, text):
    _box(d)
    (d / "figures.yaml").write_text(text)
    return ["build", "figures.yaml"]


FIGURE = "figures:\n  - name: a\n    mesh: box.stl\n    outputs: [out.svg]\n"
BOMB_SCENE = "    material:\n      type: matte\n      color: " + _bomb() + "\n"

CASES = [
    # item 1: deep nesting, in each kind of YAML
    Case("deep-style", lambda d: _style(d, "shading: " + _nested(DEEP) + "\n"), ("style.yaml", "64 levels")),
    Case("deep-scene", lambda d: _scene(d, "camera: " + _nested(DEEP) + "\n"), ("scene.yaml", "64 levels")),
    Case("deep-manifest", lambda d: _manifest(d, "figures: " + _nested(DEEP) + "\n"), ("figures.yaml", "64 levels")),
    # (an argument is at most 128 KB)
    Case("deep-set", lambda d: _render(d, "--set", "shading.color=" + _nested(30_000)), ("--set shading.color", "64 levels")),
    Case("deep-scene-set", lambda d: _scene(d, "style:\n  set:\n    shading.color: " + _nested(DEEP) + "\n"),
         ("scene.yaml", "64 levels")),
    # item 7: alias bombs, refused before anything expands them
    Case("bomb-scene", lambda d: _scene(d, BOMB_SCENE), ("scene.yaml", "line 5", "1,000,000")),
    Case("bomb-set", lambda d: _render(d, "--set", "shading.color=" + _bomb()), ("--set shading.color", "1,000,000")),
    Case("bomb-style", lambda d: _style(d, "shading:\n  color: " + _bomb() + "\n"), ("style.yaml", "1,000,000")),
    Case("bomb-manifest", lambda d: _manifest(d, FIGURE + "    azimuth: " + _bomb() + "\n"),
         ("figures.yaml", "1,000,000")),
    Case("merge-bomb-style", lambda d: _style(d, _merge_bomb(6)), ("style.yaml", "1,000,000")),
    Case("alias-cycle", lambda d: _style(d, "shading:\n  color: &a [*a, *a, *a]\n"), ("style.yaml", "alias")),
    # item 7 (a): a bomb under the size limit is quoted short
    Case("small-bomb-set", lambda d: _render(d, "--set", "shading.color=" + _bomb(levels=5)),
         ("--set shading.color", "[r, g, b]", "...")),
    Case("small-bomb-scene", lambda d: _scene(d, "    material:\n      type: matte\n      color: "
                                                 + _bomb(levels=6) + "\n"), ("scene.yaml", "color", "...")),
    # size: a file past the byte limit is refused before it is parsed; a device is not read whole
    Case("huge-style", lambda d: _style(d, "# padding\n" * 220_000 + "shading: {b: 0.5}\n"),
         ("style.yaml", "larger than")),
    Case("endless-style", lambda d: _render(d, "--style", "/dev/zero"), ("/dev/zero", "larger than")),
    # duplicate keys, naming the key and its line
    Case("dup-style", lambda d: _style(d, "shading:\n  b: 0.5\nhighlight:\n  enabled: true\nshading:\n  y: 0.3\n"),
         ("style.yaml", "line 5", "duplicate key 'shading'", "line 1")),
    Case("dup-scene", lambda d: _scene(d, "camera:\n  view: front\n  azimuth: 10\n  view: top\n"),
         ("scene.yaml", "line 6", "duplicate key 'view'")),
    Case("dup-manifest", lambda d: _manifest(d, FIGURE + "    outputs: [b.svg]\n"),
         ("figures.yaml", "line 5", "duplicate key 'outputs'")),
    Case("dup-set", lambda d: _render(d, "--set", "shading.color={a: 1, a: 2}"),
         ("--set shading.color", "duplicate key 'a'")),
    # integers too large for a number (OverflowError, and ValueError past 4300 digits)
    Case("huge-int-set", lambda d: _render(d, "--set", "shading.b=1" + "0" * 400), ("--set shading.b", "too large")),
    Case("huge-int-digits-set", lambda d: _render(d, "--set", "shading.b=1" + "0" * 5000),
         ("--set shading.b", "too large")),
    Case("huge-int-style", lambda d: _style(d, "shading:\n  b: 0x" + "f" * 300 + "\n"), ("style.yaml", "too large")),
]


def _run(args, cwd):
    """`vecillus ARGS` in a fork of this process (tests/support/helpers.cli_in_fork), under the
    memory limit and the timeout (killed past it: exit -9)."""
    return cli_in_fork(args, cwd, timeout=TIMEOUT, address_space=MEMORY_LIMIT)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    for case in CASES:
        d = tmp_path_factory.mktemp(case.id)
        case.dir = d
        case.args = case.setup(d)
        (d / "out.svg").write_bytes(ORIGINAL)
        case.before = snapshot(d)
    with ThreadPoolExecutor(2) as pool:
        futures = [pool.submit(_run, case.args, case.dir) for case in CASES]
        for case, f in zip(CASES, futures):
            case.result = f.result()
    return {case.id: case for case in CASES}


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("case_id", [c.id for c in CASES])
def test_cli_refuses_bad_yaml_in_one_line(results, case_id):
    case = results[case_id]
    r = case.result
    err = r.stderr
    shown = describe(replace(r, stdout=r.stdout[:2000], stderr=err[:2000]))
    assert len(err.encode()) < 1000, f"{len(err.encode())} bytes on stderr" + shown
    assert r.returncode == 2, shown
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("vecillus: error: "), shown
    assert "Traceback" not in err, shown
    for name in case.names:
        assert name in lines[0], f"{name!r} not in the error line" + shown
    assert snapshot(case.dir) == case.before, "a file was written or changed" + shown


@pytest.mark.slow
@pytest.mark.cli
def test_bombs_fail_fast(results):
    """Refused before anything expands them: a second or two, as for any one-line error."""
    slow = {c.id: round(c.result.seconds, 1) for c in results.values() if "bomb" in c.id and c.result.seconds > 20}
    assert not slow, slow


@pytest.mark.cli
def test_exponent_float_on_the_command_line(tmp_path):
    """`--set page.min_area=1e6` used to fail with "got '1e6'"."""
    _box(tmp_path)
    r = _run(["render", "box.stl", "-o", "x.svg", "--set", "page.min_area=1e6",
               "--set", "shading.b=4E-1", "--set", "metal.stripes=2e1"], tmp_path)
    assert r.returncode == 0, describe(r)
    assert (tmp_path / "x.svg").stat().st_size > 0


# ---------------------------------------------------------------- the library, in process


def test_api_deep_style_file(tmp_path):
    from vecillus import VecillusError
    from vecillus.style import load_style
    p = tmp_path / "deep.yaml"
    p.write_text("shading: " + _nested(DEEP) + "\n")
    with pytest.raises(VecillusError, match="64 levels"):
        load_style(p)


def test_api_deep_manifest_and_scene(tmp_path):
    from vecillus import VecillusError
    from vecillus.build import load_manifest
    from vecillus.scenefile import load_scene_file
    (tmp_path / "m.yaml").write_text("figures:\n  - " + _nested(DEEP) + "\n")
    (tmp_path / "s.yaml").write_text("parts:\n" + "  - mesh: box.stl\n    rotate: " + _nested(DEEP) + "\n")
    with pytest.raises(VecillusError, match="64 levels"):
        load_manifest(tmp_path / "m.yaml")
    with pytest.raises(VecillusError, match="64 levels"):
        load_scene_file(tmp_path / "s.yaml")


def test_api_depth_counts_aliases(tmp_path):
    """Aliases can nest a document deeper than its text: 20 levels each, used four times."""
    from vecillus import VecillusError
    from vecillus.style import load_style
    text = "a: &a " + _nested(20) + "\n"
    text += "b: &b " + "[" * 20 + "*a" + "]" * 20 + "\n"
    text += "c: &c " + "[" * 20 + "*b" + "]" * 20 + "\n"
    text += "shading: {color: " + "[" * 20 + "*c" + "]" * 20 + "}\n"
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(VecillusError, match="64 levels"):
        load_style(p)


def test_api_scene_alias_bomb_is_refused_without_expanding(tmp_path):
    from vecillus import VecillusError
    from vecillus.scenefile import load_scene_file
    p = tmp_path / "bomb.yaml"
    p.write_text("parts:\n  - mesh: box.stl\n" + BOMB_SCENE)
    assert p.stat().st_size < 600
    t = time.monotonic()
    with pytest.raises(VecillusError, match="1,000,000") as e:
        load_scene_file(p)
    assert time.monotonic() - t < 5
    assert len(str(e.value)) < 200


def test_api_merge_bomb_is_refused(tmp_path):
    """Merge keys copy entries: `<<: [*a, *a, ...]` nine times over is exponential too."""
    from vecillus import VecillusError
    from vecillus.style import load_style
    p = tmp_path / "m.yaml"
    p.write_text(_merge_bomb(6))
    t = time.monotonic()
    with pytest.raises(VecillusError, match="1,000,000"):
        load_style(p)
    assert time.monotonic() - t < 5


def test_api_messages_quote_values_short(tmp_path):
    """A bomb under the limit (531,441 zeros) reaches validation; the message shows 80 characters."""
    from vecillus import VecillusError
    from vecillus.scenefile import load_scene_file
    from vecillus.style import apply_overrides, load_style
    p = tmp_path / "s.yaml"
    p.write_text("parts:\n  - mesh: box.stl\n    material: {type: matte, color: " + _bomb(levels=6) + "}\n")
    with pytest.raises(VecillusError, match="color") as e:
        load_scene_file(p)
    assert len(str(e.value)) < 300, len(str(e.value))
    for overrides in ({"shading.color": [[0] * 9] * 100_000}, ["shading.b=" + "x" * 100_000],
                      {"shading.b": {"k": "v" * 100_000}}):
        with pytest.raises(VecillusError) as e:
            apply_overrides(load_style("gooch"), overrides)
        assert len(str(e.value)) < 300, len(str(e.value))


def test_quote_is_bounded():
    from vecillus.errors import quote
    bomb = [0]
    for _ in range(40):  # 9**40 items, if anything walked them all
        bomb = [bomb] * 9
    t = time.monotonic()
    for value in (bomb, "x" * 10_000_000, 10 ** 5000, {i: [i] * 1000 for i in range(1000)}, b"\0" * 10 ** 6):
        assert len(quote(value)) <= 80
    assert time.monotonic() - t < 1
    assert quote("gooch") == "'gooch'" and quote(0.5) == "0.5" and quote([1, 2, 3]) == "[1, 2, 3]"


def test_api_duplicate_keys(tmp_path):
    from vecillus import VecillusError
    from vecillus.build import load_manifest
    from vecillus.scenefile import load_scene_file
    from vecillus.style import apply_overrides, load_style
    (tmp_path / "st.yaml").write_text("shading:\n  b: 0.5\n  b: 0.6\n")
    with pytest.raises(VecillusError, match=r"line 3: duplicate key 'b' \(first at line 2\)"):
        load_style(tmp_path / "st.yaml")
    (tmp_path / "sc.yaml").write_text("parts:\n  - {mesh: box.stl, name: a, name: b}\n")
    with pytest.raises(VecillusError, match="line 2: duplicate key 'name'"):
        load_scene_file(tmp_path / "sc.yaml")
    (tmp_path / "m.yaml").write_text(FIGURE + "figures: []\n")
    with pytest.raises(VecillusError, match="line 5: duplicate key 'figures'"):
        load_manifest(tmp_path / "m.yaml")
    with pytest.raises(VecillusError, match="duplicate key 'x'"):
        apply_overrides(load_style("gooch"), ["light.direction={x: 1, x: 2}"])


def test_merge_keys_still_override(tmp_path):
    """`<<: *base` then a key of its own is not a duplicate: the own key wins, as YAML says."""
    from vecillus.style import load_style
    p = tmp_path / "s.yaml"
    p.write_text("shading: &base {b: 0.1, y: 0.2}\nhighlight: {enabled: false}\n")
    assert load_style(p).shading.b == 0.1
    from vecillus.yamlfile import Loader
    data = yaml.load("base: &b {x: 1, y: 2}\nover: {<<: *b, x: 3}\n", Loader=Loader)
    assert data["over"] == {"x": 3, "y": 2}
    # a mapping merged (and so filled in) before the constructor reaches it, deeper down
    data = yaml.load("a: &a {x: 1}\nd: {e: {f: &b {<<: *a, x: 2}}}\nc: {<<: *b}\n", Loader=Loader)
    assert data["d"]["e"]["f"] == data["c"] == {"x": 2}


def test_exponent_floats_everywhere(tmp_path):
    from vecillus.build import load_manifest
    from vecillus.scenefile import load_scene_file
    from vecillus.style import apply_overrides, load_style
    from vecillus.yamlfile import Loader
    p = tmp_path / "s.yaml"
    p.write_text("shading: {b: 4e-1, y: 5E-1}\nhighlight: {exponent: 1e2}\nmetal: {stripes: 3e1}\n")
    st = load_style(p)
    assert (st.shading.b, st.shading.y, st.highlight.exponent, st.metal.stripes) == (0.4, 0.5, 100.0, 30)
    assert apply_overrides(st, ["page.min_area=1e6"]).page.min_area == 1e6
    (tmp_path / "sc.yaml").write_text("parts:\n  - {mesh: box.stl, scale: 2e0}\n"
                                      "camera: {perspective: 3e1, distance: 1e1}\n")
    sc = load_scene_file(tmp_path / "sc.yaml")
    assert sc.camera == {"perspective": 30.0, "distance": 10.0} and sc.parts[0].matrix[0][0] == 2.0
    (tmp_path / "m.yaml").write_text(FIGURE + "    azimuth: 3e1\n")
    assert load_manifest(tmp_path / "m.yaml")[0]["azimuth"] == 30.0
    values = yaml.load("[1e6, 1.0e+20, -2E-3, 1.0e20, +1e3, .5, -.5, 1.5, 1_000.5, .inf, 1, -3, 0x10, 010, "
                       "1_000, 1e, e6, 1e6x, 1.2.3]", Loader=Loader)
    assert values[:10] == [1e6, 1e20, -2e-3, 1e20, 1e3, 0.5, -0.5, 1.5, 1000.5, float("inf")]
    assert all(type(v) is float for v in values[:10])
    assert values[10:15] == [1, -3, 16, 8, 1000] and all(type(v) is int for v in values[10:15])
    assert values[15:] == ["1e", "e6", "1e6x", "1.2.3"]


def test_bundled_styles_read_the_same():
    """The new loader reads every bundled style as PyYAML's safe loader does."""
    from vecillus.style import styles_dir
    from vecillus.yamlfile import Loader
    for p in sorted(styles_dir().glob("*.yaml")):
        text = p.read_text(encoding="utf-8")
        assert yaml.load(text, Loader=Loader) == yaml.safe_load(text), p.name


def test_limits_are_settings(tmp_path, monkeypatch):
    """The three limits are module settings that a program can change."""
    from vecillus import VecillusError, yamlfile
    from vecillus.style import load_style
    p = tmp_path / "s.yaml"
    p.write_text("shading: {color: [0.1, 0.2, 0.3]}\n")
    load_style(p)
    for name, value, message in (("MAX_DEPTH", 2, "2 levels"), ("MAX_NODES", 5, "5 values"),
                                 ("MAX_BYTES", 10, "larger than 10 bytes")):
        with monkeypatch.context() as m:
            m.setattr(yamlfile, name, value)
            with pytest.raises(VecillusError, match=message):
                load_style(p)


def test_a_bundled_style_is_read_once_per_version_of_its_file(tmp_path, monkeypatch):
    """Bundled styles are cached (a batch reads each once), keyed by the file's time and size:
    an edited file is read again."""
    import os
    import shutil

    from vecillus import style as S

    shutil.copy(S.styles_dir() / "gooch.yaml", tmp_path / "gooch.yaml")
    monkeypatch.setattr(S, "styles_dir", lambda: tmp_path)
    first = S.load_style("gooch")
    assert S.load_style("gooch") is first
    text = (tmp_path / "gooch.yaml").read_text(encoding="utf-8")
    (tmp_path / "gooch.yaml").write_text(text.replace("  b: 0.4", "  b: 0.3"), encoding="utf-8")
    st = os.stat(tmp_path / "gooch.yaml")
    os.utime(tmp_path / "gooch.yaml", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    edited = S.load_style("gooch")
    assert first.shading.b == 0.4 and edited.shading.b == 0.3
