"""Bad input, beyond tests/test_cli_errors.py: broken files of every kind, impossible cameras
and pages, broken styles -- and the Python API's (vertices, faces) door.

Each CLI case runs `vecillus render ...` in its own folder, in a fork of the test process
that runs the CLI's main as `python -m vecillus` does (tests/support/helpers.cli_in_fork: no
interpreter start-up per case; tests/test_cli_errors.py keeps a few real subprocesses), and
must end the way the contract says: exactly one stderr line starting `vecillus: error: ` that
names the file or setting, exit code 2, no traceback, the output file that existed before
byte-for-byte untouched (and nothing left beside it), within 10 s of wall time and without
huge memory (peak RSS of the child, from os.wait4, under 1 GiB; the child also runs under an
8 GiB address-space limit so that a runaway allocation cannot take the machine down).
The cases run two at a time from one module fixture.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import trimesh

import vecillus
from tests.support.helpers import Run, cli_in_fork, snapshot

pytestmark = [pytest.mark.slow, pytest.mark.cli]

TIME_LIMIT_S = 10.0
RSS_LIMIT_KB = 1024 * 1024  # 1 GiB
AS_LIMIT_BYTES = 8 * 1024 ** 3


def run_cli(args, cwd, timeout=TIME_LIMIT_S):
    """Run the CLI in a fork of this process: wall time, peak RSS (os.wait4 of the child) and
    output, under the address-space limit."""
    return cli_in_fork(args, cwd, timeout=timeout, address_space=AS_LIMIT_BYTES)


# ---------------------------------------------------------------- input files

def _box():
    return trimesh.creation.box()


def _box_obj(d: Path):
    b = _box()
    lines = [f"v {x} {y} {z}" for x, y, z in b.vertices]
    lines += ["f " + " ".join(str(i + 1) for i in t) for t in b.faces]
    (d / "box.obj").write_text("\n".join(lines) + "\n")
    return "box.obj"


def _ply_bytes(encoding="binary", faces=None):
    b = _box()
    m = trimesh.Trimesh(b.vertices, b.faces if faces is None else faces, process=False, validate=False)
    return trimesh.exchange.ply.export_ply(m, encoding=encoding)


def _glb_bytes():
    return _box().export(file_type="glb")


def _write(d, name, data):
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    return [name]


def _truncated_ply(d):
    b = _ply_bytes()
    return _write(d, "trunc.ply", b[: len(b) - 60])  # the last faces are missing


def _truncated_ply_header(d):
    b = _ply_bytes()
    end = b.index(b"end_header\n")
    return _write(d, "header.ply", b[: end - 20])  # cut inside the header


def _truncated_ply_body(d):
    b = _ply_bytes()
    end = b.index(b"end_header\n") + len(b"end_header\n")
    return _write(d, "body.ply", b[: end + 30])  # two and a half vertices of eight


def _truncated_glb(d):
    b = _glb_bytes()
    return _write(d, "half.glb", b[: len(b) // 2])


def _truncated_glb_header(d):
    return _write(d, "head.glb", _glb_bytes()[:10])


def _garbage(name):
    def setup(d):
        rng = np.random.default_rng(sum(map(ord, name)))
        return _write(d, name, rng.bytes(3000))
    return setup


def _glb_lying_length(d):
    rng = np.random.default_rng(9)
    data = b"glTF" + (2).to_bytes(4, "little") + (10 ** 9).to_bytes(4, "little") + rng.bytes(100)
    return _write(d, "liar.glb", data)


def _off_short(d):
    return _write(d, "short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n")  # 3 vertices promised, 2 given


def _stl_named_ply(d):
    return _write(d, "really_stl.ply", _box().export(file_type="stl"))


def _obj_named_glb(d):
    _box_obj(d)
    (d / "box.glb").write_bytes((d / "box.obj").read_bytes())
    return ["box.glb"]


def _ply_oob(encoding):
    def setup(d):
        f = _box().faces.copy()
        f[3, 1] = 99
        return _write(d, f"oob_{encoding}.ply", _ply_bytes(encoding, f))
    return setup


def _mesh_and(*extra):
    def setup(d):
        return [_box_obj(d), *extra]
    return setup


def _style(name, text):
    def setup(d):
        (d / name).write_bytes(text if isinstance(text, bytes) else text.encode())
        return [_box_obj(d), "--style", name]
    return setup


def _style_dir(d):
    (d / "folder.yaml").mkdir()
    return [_box_obj(d), "--style", "folder.yaml"]


def _alias_bomb():
    """A 'billion laughs' YAML: nine levels of nine aliases, 9^9 leaves once expanded."""
    lines = ["description:", "  - &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for k in range(1, 9):
        lines.append(f"  - &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


@dataclass
class Case:
    id: str
    setup: object  # callable(dir) -> CLI args after "render"
    names: tuple = ()  # substrings the error line must contain
    out: str = "out.svg"  # pre-created output, relative to the case folder
    dir: Path = field(default=None, repr=False)
    args: list = field(default=None, repr=False)
    before: dict = field(default=None, repr=False)
    result: Run = field(default=None, repr=False)


CASES = [
    # broken files
    Case("truncated-binary-ply", _truncated_ply, ("trunc.ply",)),
    Case("truncated-ply-header", _truncated_ply_header, ("header.ply",), out="out.png"),
    Case("truncated-ply-body", _truncated_ply_body, ("body.ply",)),
    Case("truncated-glb", _truncated_glb, ("half.glb",), out="out.pdf"),
    Case("truncated-glb-header", _truncated_glb_header, ("head.glb",)),
    Case("garbage-obj", _garbage("noise.obj"), ("noise.obj",)),
    Case("garbage-off", _garbage("noise.off"), ("noise.off",)),
    Case("garbage-glb", _garbage("noise.glb"), ("noise.glb",), out="out.png"),
    Case("glb-lying-chunk-length", _glb_lying_length, ("liar.glb",)),
    Case("off-fewer-vertices-than-promised", _off_short, ("short.off",)),
    Case("stl-renamed-ply", _stl_named_ply, ("really_stl.ply",)),
    Case("obj-renamed-glb", _obj_named_glb, ("box.glb",)),
    Case("ply-binary-face-index-out-of-range", _ply_oob("binary"), ("oob_binary.ply", "99")),
    Case("ply-ascii-face-index-out-of-range", _ply_oob("ascii"), ("oob_ascii.ply", "99")),
    # impossible cameras
    Case("elevation-91", _mesh_and("--elevation", "91"), ("--elevation", "91")),
    Case("elevation-minus-91", _mesh_and("--elevation", "-91"), ("--elevation",)),
    Case("elevation-nan", _mesh_and("--elevation", "nan"), ("--elevation",)),
    Case("azimuth-inf", _mesh_and("--azimuth", "inf"), ("--azimuth",)),
    Case("perspective-0", _mesh_and("--perspective", "0"), ("--perspective",)),
    Case("perspective-180", _mesh_and("--perspective", "180"), ("--perspective",), out="out.png"),
    Case("perspective-negative", _mesh_and("--perspective", "-30"), ("--perspective",)),
    Case("perspective-nan", _mesh_and("--perspective", "nan"), ("--perspective",)),
    Case("distance-negative", _mesh_and("--perspective", "50", "--distance", "-1"), ("--distance",)),
    Case("distance-zero", _mesh_and("--perspective", "50", "--distance", "0"), ("--distance",)),
    Case("distance-inf", _mesh_and("--perspective", "50", "--distance", "inf"), ("--distance",)),
    Case("distance-without-perspective", _mesh_and("--distance", "2"), ("--distance", "--perspective")),
    Case("up-axis-x", _mesh_and("--up", "x"), ("--up",)),
    Case("up-axis-zero", _mesh_and("--up", "0"), ("--up",)),
    # impossible pages
    Case("size-0x0", _mesh_and("--size", "0x0"), ("0x0",)),
    Case("size-huge", _mesh_and("--size", "1000000000x10"), ("1000000000x10",)),
    Case("size-huge-png", _mesh_and("--size", "1000000x1000000", "-o", "out.png"),
         ("1000000x1000000",), out="out.png"),
    # broken styles
    Case("style-yaml-list", _style("list.yaml", "- shading\n- lines\n"), ("list.yaml",)),
    Case("style-section-not-mapping", _style("scalar.yaml", "shading: 5\n"), ("scalar.yaml", "shading")),
    Case("style-not-utf8", _style("latin.yaml", b"\xff\xfe\x00 shading: {b: 0.5}\n"), ("latin.yaml",)),
    Case("style-tab-indent", _style("tabs.yaml", "shading:\n  b: 0.5\n\ty: 0.3\n"), ("tabs.yaml",)),
    Case("style-is-a-directory", _style_dir, ("folder.yaml",)),
    Case("style-alias-bomb", _style("bomb.yaml", _alias_bomb()), ("bomb.yaml",)),
    Case("style-colour-wrong-length", _style("colour.yaml", "lines:\n  color: [1, 0]\n"),
         ("colour.yaml", "lines.color")),
    Case("style-nan", _style("nan.yaml", "shading:\n  b: .nan\n"), ("nan.yaml", "shading.b")),
    Case("style-key-mistyped-yaml", _style("typo.yaml", "shading:\n  bb: 0.5\n"), ("typo.yaml", "shading.bb")),
    Case("set-key-mistyped", _mesh_and("--set", "shading.bb=0.5"), ("shading.bb",)),
    Case("set-section-mistyped", _mesh_and("--set", "shadng.b=0.5"), ("shadng",)),
    Case("set-without-value", _mesh_and("--set", "shading.b"), ("shading.b",)),
    Case("set-colour-wrong-length", _mesh_and("--set", "lines.color=[1, 0]"), ("lines.color",)),
]



@pytest.fixture(scope="module")
def results(run_error_cases):
    """Every case in its own folder, all run a few at a time."""
    return run_error_cases(CASES, run_cli, workers=2)


def _describe(case):
    r = case.result
    return (f"\n$ cd {case.dir} && vecillus {' '.join(map(str, case.args))}\nexit {r.returncode}, "
            f"{r.seconds:.1f} s, peak RSS {r.maxrss_kb / 1024:.0f} MiB{', TIMED OUT' if r.timed_out else ''}"
            f"\n--- stderr ---\n{r.stderr[-3000:]}--- stdout ---\n{r.stdout[-1000:]}")


@pytest.mark.parametrize("case_id", [c.id for c in CASES])
def test_clean_error(results, case_id):
    case = results[case_id]
    r = case.result
    info = _describe(case)
    assert not r.timed_out, f"did not finish within {TIME_LIMIT_S} s" + info
    assert r.seconds < TIME_LIMIT_S, info
    assert r.maxrss_kb < RSS_LIMIT_KB, f"peak memory {r.maxrss_kb / 1024:.0f} MiB" + info
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, info
    assert r.returncode == 2, info
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, "stderr must be exactly one line" + info
    assert lines[0].startswith("vecillus: error: "), info
    for name in case.names:
        assert name in lines[0], f"the error line must name {name!r}" + info
    after = snapshot(case.dir)
    assert after.keys() == case.before.keys(), f"files changed: {sorted(after.keys() ^ case.before.keys())}" + info
    assert after == case.before, "an input or the existing output was modified" + info


# ---------------------------------------------------------------- Python API

V4 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)


@pytest.mark.parametrize("faces, what", [
    (np.array([[0, 1, 2], [1, 2, 7]]), "7"),  # vertex 7 of 4
    (np.array([[0, 1, 4]]), "4"),  # one past the end
    (np.array([[0, 1, 2], [0, -1, 2]]), "-1"),  # negative: not Python's "from the end"
    (np.array([[0, 1, 2], [0, 1, 2 ** 40]]), str(2 ** 40)),  # far beyond, no huge allocation
], ids=["beyond", "one-past-end", "negative", "huge"])
def test_api_faces_index_missing_vertices(faces, what):
    with pytest.raises(vecillus.VecillusError) as e:
        vecillus.render((V4, faces))
    assert what in str(e.value), str(e.value)
    assert "vert" in str(e.value), str(e.value)


@pytest.mark.parametrize("mesh", [
    (V4, np.array([[0.0, 1.0, 2.0]])),  # float indices
    (V4, np.array([[0, 1, 2, 3]])),  # quads
    (V4[:, :2], np.array([[0, 1, 2]])),  # 2D vertices
    (V4, np.array([0, 1, 2])),  # flat index list
    (np.array([["a", "b", "c"]] * 3), np.array([[0, 1, 2]])),  # not numbers
    (np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)),  # nothing at all
], ids=["float-faces", "quads", "2d-vertices", "flat-faces", "string-vertices", "empty"])
def test_api_malformed_arrays(mesh):
    with pytest.raises(vecillus.VecillusError):
        vecillus.render(mesh)


@pytest.mark.parametrize("kw, name", [
    (dict(elevation=91), "elevation"),
    (dict(azimuth=float("inf")), "azimuth"),
    (dict(perspective=0), "perspective"),
    (dict(perspective=180), "perspective"),
    (dict(perspective=50, distance=-1), "distance"),
    (dict(distance=2), "distance"),
    (dict(up="x"), "up"),
    (dict(size="0x0"), "size"),
    (dict(size="1000000000x10"), "size"),
    (dict(overrides=["shading.bb=0.5"]), "shading.bb"),
], ids=lambda x: str(x) if isinstance(x, str) else None)
def test_api_impossible_settings(kw, name):
    """The same checks through the Python API: a VecillusError naming the setting."""
    box = trimesh.creation.box()
    with pytest.raises(vecillus.VecillusError) as e:
        vecillus.render((box.vertices, box.faces), **kw)
    assert name in str(e.value), str(e.value)
