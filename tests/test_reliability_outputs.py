"""Outputs survive failures, signals and stale caches (issue 10, items 6, 9, 10, 12-15, Dask).

The contract: a run that fails, is refused or is interrupted leaves every existing output as it
was and no temporary file; a read-only output is refused unless forced; output names up to
NAME_MAX bytes work; a build's cache knows what it wrote (paths and digests), reads a corrupt
cache as empty and survives one it cannot write; SIGINT/SIGTERM stop a build's workers and
exit with 128 + the signal after a summary line; a bad Dask scheduler address fails at once
with one line, and a lost scheduler gives one line per figure.

Cache behaviour is checked in process (`vecillus.build.build`, inline, fast); the CLI's own
contract (exit codes, one stderr line, signals) in runs started together by a module fixture
where they are independent: the signal cases in subprocesses, the others in forks of the test
process that run the CLI's main as `python -m vecillus` does (tests/support/helpers.cli_in_fork).
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import trimesh
import yaml

import vecillus
import vecillus.build as vbuild
from vecillus.errors import VecillusError
from tests.support.helpers import build_status, cli, cli_env, cli_in_fork, describe, snapshot

OLD = b"<!-- the old output, must survive -->\n"


def temps(folder):
    """Temporary or backup files a writer left anywhere below `folder`."""
    return sorted(p.name for p in Path(folder).rglob("*") if p.name.endswith((".tmp", ".bak")))


def one_error_line(r):
    lines = r.stderr.strip().splitlines()
    return len(lines) == 1 and lines[0].startswith("vecillus: error: ") and "Traceback" not in r.stderr


def box_stl(d, name="box.stl", extents=(2, 1, 1)):
    (Path(d) / name).write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=extents)))
    return name


def ball_ply(d, name="ball.ply", subdivisions=1):
    ball = trimesh.creation.icosphere(subdivisions=subdivisions)
    (Path(d) / name).write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    return name


def manifest(d, figures, name="figures.yaml", **top):
    (Path(d) / name).write_text(yaml.safe_dump({**top, "figures": figures}, sort_keys=False))
    return Path(d) / name


def run_build(m, **kw):
    out = io.StringIO()
    warnings = []
    counts = vbuild.build(m, jobs=1, stream=out, warn=warnings.append, **kw)
    st, _ = build_status(type("R", (), {"stdout": out.getvalue()})())
    return counts, st, out.getvalue(), warnings


# ---------------------------------------------------------------- CLI render cases, run together


def _camera_dir(d):  # item 9: the camera file cannot be written, so nothing is
    box_stl(d)
    (d / "cam.json").mkdir()
    (d / "fig.svg").write_bytes(OLD)
    return ["render", "box.stl", "-o", "fig.svg", "--camera-out", "cam.json"]


def _read_only(d):  # item 15
    box_stl(d)
    (d / "fig.svg").write_bytes(OLD)
    (d / "fig.svg").chmod(0o444)
    return ["render", "box.stl", "-o", "fig.svg", "--size", "200x150"]


def _read_only_forced(d):
    return [*_read_only(d), "--force"]


def _read_only_camera(d):  # a read-only camera file stops the drawing too
    box_stl(d)
    (d / "fig.svg").write_bytes(OLD)
    (d / "cam.json").write_bytes(OLD)
    (d / "cam.json").chmod(0o444)
    return ["render", "box.stl", "-o", "fig.svg", "--camera-out", "cam.json", "--size", "200x150"]


NAME_MAX = os.pathconf(".", "PC_NAME_MAX")


def _long_name(n):
    def setup(d):  # item 14: a name of n bytes, the temporary name must still fit
        box_stl(d)
        return ["render", "box.stl", "-o", "é" * ((n - 4) // 2) + "x" * ((n - 4) % 2) + ".png",
                "--size", "200x150", "--camera-out", "c" * (n - 5) + ".json"]
    return setup


# a driver that sends the signal to its own process while the writer renames the files
# into place: the latest point at which an interruption can strike
_DRIVER = textwrap.dedent("""
    import os, signal, sys, time
    import vecillus.cli
    sig, args = int(sys.argv[1]), sys.argv[2:]
    real = os.replace
    def replace(src, dst, *a, **k):
        if str(dst).endswith("fig.svg"):
            os.kill(os.getpid(), sig)
            time.sleep(0.3)
        return real(src, dst, *a, **k)
    os.replace = replace
    sys.exit(vecillus.cli.main(args))
""")


def _signal_while_writing(sig):
    def setup(d):  # item 13
        box_stl(d)
        (d / "fig.svg").write_bytes(OLD)
        (d / "driver.py").write_text(_DRIVER)
        return ["driver", str(int(sig)), "render", "box.stl", "-o", "fig.svg", "--size", "200x150"]
    return setup


RENDER_CASES = {
    "camera_dir": _camera_dir,
    "read_only": _read_only,
    "read_only_forced": _read_only_forced,
    "read_only_camera": _read_only_camera,
    "name_255": _long_name(NAME_MAX),
    "name_242": _long_name(242),
    "sigterm_while_writing": _signal_while_writing(signal.SIGTERM),
    "sigint_while_writing": _signal_while_writing(signal.SIGINT),
}


def _default_signals():
    """In the child before it runs: SIGINT back to its default. A shell starts background jobs
    with SIGINT ignored, and a Python started so keeps ignoring it; the tests send it on
    purpose, whatever started the suite."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run(args, cwd):
    if args[0] == "driver":
        return subprocess.run([sys.executable, "driver.py", *args[1:]], cwd=cwd, stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=120, env=cli_env(),
                              preexec_fn=_default_signals)
    return cli_in_fork(args, cwd, timeout=120)


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    cases = {}
    for cid, setup in RENDER_CASES.items():
        d = tmp_path_factory.mktemp(cid)
        cases[cid] = (d, setup(d))
    with ThreadPoolExecutor(2) as pool:
        futures = {cid: pool.submit(_run, args, d) for cid, (d, args) in cases.items()}
        return {cid: (cases[cid][0], futures[cid].result()) for cid in cases}


@pytest.mark.cli
@pytest.mark.slow
def test_failed_camera_write_leaves_the_drawing_untouched(renders):
    d, r = renders["camera_dir"]
    assert r.returncode == 2 and one_error_line(r) and "cam.json" in r.stderr, describe(r)
    assert (d / "fig.svg").read_bytes() == OLD
    assert temps(d) == []


@pytest.mark.cli
@pytest.mark.slow
def test_read_only_output_is_refused(renders):
    d, r = renders["read_only"]
    assert r.returncode == 2 and one_error_line(r), describe(r)
    assert "fig.svg" in r.stderr and "read-only" in r.stderr and "--force" in r.stderr, describe(r)
    assert (d / "fig.svg").read_bytes() == OLD
    assert temps(d) == []


@pytest.mark.cli
@pytest.mark.slow
def test_force_replaces_a_read_only_output_and_keeps_its_mode(renders):
    d, r = renders["read_only_forced"]
    assert r.returncode == 0, describe(r)
    assert (d / "fig.svg").read_bytes().lstrip().startswith(b"<svg")
    assert (d / "fig.svg").stat().st_mode & 0o777 == 0o444
    assert temps(d) == []


@pytest.mark.cli
@pytest.mark.slow
def test_read_only_camera_file_is_refused_before_anything_is_written(renders):
    d, r = renders["read_only_camera"]
    assert r.returncode == 2 and one_error_line(r) and "cam.json" in r.stderr, describe(r)
    assert (d / "fig.svg").read_bytes() == OLD and (d / "cam.json").read_bytes() == OLD


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("cid", ["name_255", "name_242"])
def test_output_names_up_to_name_max_bytes(renders, cid):
    d, r = renders[cid]
    assert r.returncode == 0, describe(r)
    names = sorted(p.name for p in d.iterdir() if p.suffix in (".png", ".json"))
    n = NAME_MAX if cid == "name_255" else 242
    assert [len(os.fsencode(x)) for x in names] == [n, n], names
    png = next(p for p in d.iterdir() if p.suffix == ".png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert temps(d) == []


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("cid,code", [("sigterm_while_writing", 128 + signal.SIGTERM),
                                      ("sigint_while_writing", 128 + signal.SIGINT)])
def test_signal_during_the_write_leaves_no_temporary_file(renders, cid, code):
    d, r = renders[cid]
    assert r.returncode == code, describe(r)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, describe(r)
    assert (d / "fig.svg").read_bytes() == OLD
    assert temps(d) == []


def _cpu_seconds(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_signal_while_trimesh_runs_is_not_swallowed():
    """trimesh catches BaseException around its optional imports and in its readers: a
    SIGTERM that arrives there must still stop the run once trimesh returns (it used to be
    swallowed now and then, and the render ran to the end with exit 0)."""
    from vecillus.interrupt import Interrupted, handle_signals
    from vecillus.scene import quiet_trimesh
    reached = []
    with pytest.raises(Interrupted):
        with handle_signals():
            with quiet_trimesh():
                try:  # as trimesh does
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(0.05)  # (the handler runs here, in the main thread)
                except BaseException:
                    pass
                reached.append("after the signal, inside trimesh")
            reached.append("after trimesh returned")
    assert reached == ["after the signal, inside trimesh"]


@pytest.mark.cli
def test_sigterm_during_a_render_exits_143_cleanly(tmp_path):
    ball_ply(tmp_path, "big.ply", subdivisions=7)  # 330k faces: several seconds of work, on any machine
    (tmp_path / "out.svg").write_bytes(OLD)
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    p = subprocess.Popen([sys.executable, "-m", "vecillus", "render", "big.ply", "-o", "out.svg"], cwd=tmp_path,
                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        while p.poll() is None and _cpu_seconds(p.pid) < 1.5 and time.monotonic() < deadline:
            time.sleep(0.05)  # working: past the imports, into the render
        assert p.poll() is None, "the render ended before it could be interrupted"
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines() == ["vecillus: interrupted (SIGTERM)"], err
    assert (tmp_path / "out.svg").read_bytes() == OLD and temps(tmp_path) == []


# ---------------------------------------------------------------- the writer (API)


@pytest.fixture(scope="module")
def ill():
    return vecillus.render(trimesh.creation.box(), size="200x150")


def test_api_save_refuses_read_only_unless_forced(ill, tmp_path):
    p = tmp_path / "fig.svg"
    p.write_bytes(OLD)
    p.chmod(0o444)
    with pytest.raises(VecillusError, match="read-only"):
        ill.save(p)
    assert p.read_bytes() == OLD
    ill.save(p, force=True)
    assert p.read_bytes() == ill.to_svg().encode() and p.stat().st_mode & 0o777 == 0o444
    assert temps(tmp_path) == []


def test_api_save_interrupted_leaves_no_temporary_file(ill, tmp_path, monkeypatch):
    p = tmp_path / "fig.svg"
    p.write_bytes(OLD)

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ill.save(p)
    monkeypatch.undo()
    assert p.read_bytes() == OLD and temps(tmp_path) == []


def test_write_all_is_all_or_nothing(tmp_path, monkeypatch):
    from vecillus import export
    a, b, c = tmp_path / "a.svg", tmp_path / "b.svg", tmp_path / "c.svg"
    a.write_bytes(OLD)
    b.mkdir()
    with pytest.raises(VecillusError, match="directory"):
        export.write_all([(a, b"new"), (b, b"new")])
    assert a.read_bytes() == OLD
    b.rmdir()
    b.write_bytes(OLD)
    # the last rename fails: the files already renamed get their old contents back
    real = os.replace

    def replace(src, dst, *args, **kw):
        if Path(dst) == c:
            raise PermissionError(13, "Permission denied")
        return real(src, dst, *args, **kw)
    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(VecillusError, match="c.svg: cannot write"):
        export.write_all([(a, b"new a"), (b, b"new b"), (c, b"new c")])
    monkeypatch.undo()
    assert a.read_bytes() == OLD and b.read_bytes() == OLD and not c.exists()
    assert temps(tmp_path) == []
    assert export.write_all([(a, b"other")]) is None
    digests = export.write_all([(a, b"new a"), (c, b"new c")], digests=True)
    assert a.read_bytes() == b"new a" and c.read_bytes() == b"new c"
    import hashlib
    assert digests == {str(a): hashlib.sha256(b"new a").hexdigest(), str(c): hashlib.sha256(b"new c").hexdigest()}


# ---------------------------------------------------------------- builds: outputs and cache


@pytest.fixture
def project(tmp_path):
    box_stl(tmp_path)
    ball_ply(tmp_path)
    return tmp_path


def test_a_failed_figure_replaces_none_of_its_outputs(project):
    (project / "x.svg").write_bytes(OLD)
    m = manifest(project, [{"name": "huge", "mesh": "box.stl", "size": "1000000x1000000",
                            "outputs": ["x.svg", "x.png"]}])
    counts, st, _, _ = run_build(m)
    assert st == {"huge": "FAILED"} and counts["failed"] == 1
    assert (project / "x.svg").read_bytes() == OLD and not (project / "x.png").exists()
    assert temps(project) == []


@pytest.mark.parametrize("data", [
    b'{"format":1,"figures":{"A":"x"}}',
    b'{"format":2,"manifests":{"figures.yaml":{"A":"x"}}}',
    b'{"format":2,"manifests":{"figures.yaml":{"A":{"key":1,"outputs":[]}}}}',
    b'{"format":2,"manifests":{"figures.yaml":{"A":{"key":"k","outputs":{"a.svg":3}}}}}',
    b'{"format":2,"manifests":{"figures.yaml":[]}}',
    b'{"format":2,"manifests":"x"}',
    b'[1, 2]',
    b'"x"',
    b"[" * 100_000,
    b"\xff\xfe garbage",
], ids=lambda b: b[:40].decode("latin-1"))
def test_a_corrupt_cache_means_nothing_cached(project, data):
    m = manifest(project, [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": ["a.svg"]}])
    (project / vbuild.CACHE_NAME).write_bytes(data)
    counts, st, _, _ = run_build(m)
    assert st == {"A": "built"} and counts == {"built": 1, "skipped": 0, "failed": 0}
    counts, st, _, _ = run_build(m)  # the rewritten cache is good
    assert st == {"A": "skipped"}


def test_a_cache_path_that_is_a_directory_does_not_stop_the_build(project):
    (project / vbuild.CACHE_NAME).mkdir()
    m = manifest(project, [{"name": n, "mesh": "box.stl", "size": "200x150", "outputs": [f"{n}.svg"]}
                           for n in ("A", "B", "C")])
    counts, st, _, warnings = run_build(m)
    assert st == {"A": "built", "B": "built", "C": "built"}, st
    assert len(warnings) == 1 and vbuild.CACHE_NAME in warnings[0], warnings
    assert all((project / f"{n}.svg").exists() for n in "ABC")


def test_cache_knows_which_outputs_it_wrote(project):
    figs = [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": ["a.svg"]},
            {"name": "B", "mesh": "ball.ply", "size": "200x150", "outputs": ["b.svg"]}]
    m = manifest(project, figs)
    assert run_build(m)[1] == {"A": "built", "B": "built"}
    box_svg, ball_svg = (project / "a.svg").read_bytes(), (project / "b.svg").read_bytes()
    assert box_svg != ball_svg
    assert run_build(m)[1] == {"A": "skipped", "B": "skipped"}

    # swapped outputs: both rebuilt, each file shows its own figure
    figs[0]["outputs"], figs[1]["outputs"] = ["b.svg"], ["a.svg"]
    manifest(project, figs)
    assert run_build(m)[1] == {"A": "built", "B": "built"}
    assert (project / "b.svg").read_bytes() == box_svg and (project / "a.svg").read_bytes() == ball_svg

    # an output pointed at an existing, unrelated file
    (project / "other.svg").write_bytes(OLD)
    figs[0]["outputs"] = ["other.svg"]
    manifest(project, figs)
    assert run_build(m)[1] == {"A": "built", "B": "skipped"}
    assert (project / "other.svg").read_bytes() == box_svg

    # an output changed by hand since it was written
    (project / "a.svg").write_bytes(OLD)
    assert run_build(m)[1] == {"A": "skipped", "B": "built"}
    assert (project / "a.svg").read_bytes() == ball_svg

    # an output replaced by a directory of the same name is not up to date
    (project / "other.svg").unlink()
    (project / "other.svg").mkdir()
    counts, st, out, _ = run_build(m)
    assert st == {"A": "FAILED", "B": "skipped"} and "other.svg" in out, out


def test_two_manifests_in_one_folder_keep_their_own_cache(project):
    m1 = manifest(project, [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": ["one.svg"]}], "one.yaml")
    m2 = manifest(project, [{"name": "A", "mesh": "ball.ply", "size": "200x150", "outputs": ["two.svg"]}], "two.yaml")
    assert run_build(m1)[1] == {"A": "built"}
    assert run_build(m2)[1] == {"A": "built"}
    assert run_build(m1)[1] == {"A": "skipped"}
    assert run_build(m2)[1] == {"A": "skipped"}


def test_build_output_names_up_to_name_max(project):
    name = "b" * (NAME_MAX - 4) + ".svg"
    m = manifest(project, [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": [name]}])
    assert run_build(m)[1] == {"A": "built"}
    assert (project / name).exists() and temps(project) == []


def test_build_refuses_read_only_outputs_unless_told(project):
    (project / "a.svg").write_bytes(OLD)
    (project / "a.svg").chmod(0o444)
    m = manifest(project, [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": ["a.svg", "a.png"]}])
    counts, st, out, _ = run_build(m, force=True)  # --force rebuilds; it does not replace read-only files
    assert st == {"A": "FAILED"} and "read-only" in out and "--replace-read-only" in out, out
    assert (project / "a.svg").read_bytes() == OLD and not (project / "a.png").exists()
    counts, st, out, _ = run_build(m, replace_read_only=True)
    assert st == {"A": "built"}, out
    assert (project / "a.svg").read_bytes().lstrip().startswith(b"<svg")


@pytest.mark.cli
def test_build_cli_read_only_is_one_failed_line(project):
    (project / "a.svg").write_bytes(OLD)
    (project / "a.svg").chmod(0o444)
    manifest(project, [{"name": "A", "mesh": "box.stl", "size": "200x150", "outputs": ["a.svg"]}])
    r = cli(["build", "figures.yaml", "-j", "1"], project)
    assert r.returncode == 1 and build_status(r)[0] == {"A": "FAILED"}, describe(r)
    assert (project / "a.svg").read_bytes() == OLD
    r = cli(["build", "figures.yaml", "-j", "1", "--replace-read-only"], project)
    assert r.returncode == 0 and build_status(r)[0] == {"A": "built"}, describe(r)


# ---------------------------------------------------------------- builds: signals


def _children(pid):
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit()
                and _ppid(p.name) == pid]


def _ppid(pid):
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture(scope="module")
def slow_project(tmp_path_factory):
    d = tmp_path_factory.mktemp("slow")
    ball_ply(d, "ball.ply", subdivisions=4)
    box_stl(d)  # one quick figure first (the build is visibly working), then slow ones
    manifest(d, [{"name": "f0", "mesh": "box.stl", "size": "200x150", "outputs": ["f0.svg"]}]
             + [{"name": f"f{i}", "mesh": "ball.ply", "azimuth": 7 * i, "outputs": [f"f{i}.svg", f"f{i}.png"]}
                for i in range(1, 8)])
    return d


@pytest.mark.cli
@pytest.mark.slow
@pytest.mark.parametrize("sig,to_group", [(signal.SIGTERM, False), (signal.SIGINT, True)])
def test_a_signal_stops_the_build_and_its_workers(slow_project, tmp_path, sig, to_group):
    """SIGTERM to the build (kill PID), SIGINT to its process group (Ctrl-C): the workers are
    stopped, nothing is written afterwards, no temporary file is left, exit 128 + signal."""
    d = tmp_path / "p"
    d.mkdir()
    for f in slow_project.iterdir():
        (d / f.name).write_bytes(f.read_bytes())
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    p = subprocess.Popen([sys.executable, "-m", "vecillus", "build", "figures.yaml", "-j", "2"], cwd=d,
                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env, start_new_session=True, preexec_fn=_default_signals)
    workers = []
    try:
        first = p.stdout.readline()  # visibly working: one figure is done, the others are on the way
        assert first.startswith("built "), first + p.stderr.read()
        workers = _children(p.pid)
        assert len(workers) == 2, workers
        os.killpg(p.pid, sig) if to_group else p.send_signal(sig)
        rest, err = p.communicate(timeout=60)
        alive = [w for w in workers if _alive(w)]
    finally:
        for w in workers:  # never leave them behind, even when the test fails
            if _alive(w):  # our own children of a moment ago
                os.kill(w, signal.SIGKILL)
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + sig, (p.returncode, rest, err)
    assert alive == [], "orphaned workers"
    last = rest.strip().splitlines()[-1]
    name = signal.Signals(sig).name
    assert re.fullmatch(rf"\d built, 0 skipped, 0 failed, \d not built \(interrupted by {name}\)", last), rest
    assert "Traceback" not in err and err.strip().splitlines() == [f"vecillus: interrupted ({name})"], err
    assert temps(d) == []
    before = snapshot(d)
    time.sleep(1.0)
    assert snapshot(d) == before  # nothing goes on writing
    # the figures already built are kept in the cache
    built = [line.split()[1] for line in [first, *rest.splitlines()] if line.startswith("built ")]
    cache = json.loads((d / vbuild.CACHE_NAME).read_text())
    assert set(built) <= set(cache["manifests"]["figures.yaml"])


# ---------------------------------------------------------------- Dask scheduler addresses


@pytest.fixture(scope="module")
def dask_bad_addresses(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    ball_ply(d)
    manifest(d, [{"name": "a", "mesh": "ball.ply", "outputs": ["a.svg"]}])
    addresses = ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:0", "inproc://x", "ucx://127.0.0.1:8786"]

    def one(a):
        t0 = time.monotonic()
        return cli(["build", "figures.yaml", "--scheduler", a], d, timeout=90), time.monotonic() - t0
    with ThreadPoolExecutor(2) as pool:
        return d, dict(zip(addresses, pool.map(one, addresses)))


@pytest.mark.cli
@pytest.mark.parametrize("address", ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:0", "inproc://x",
                                     "ucx://127.0.0.1:8786"])
def test_bad_scheduler_address_fails_at_once_with_one_line(dask_bad_addresses, address):
    d, results = dask_bad_addresses
    r, seconds = results[address]
    assert r.returncode == 2 and one_error_line(r), describe(r)
    assert r.stderr.startswith(f"vecillus: error: --scheduler {address}: ") and "tcp://" in r.stderr
    assert r.stdout == "" and seconds < 15, (seconds, describe(r))
    assert not (d / "a.svg").exists()


@pytest.mark.cli
def test_refused_port_fails_fast(tmp_path):
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ball_ply(tmp_path)
    manifest(tmp_path, [{"name": "a", "mesh": "ball.ply", "outputs": ["a.svg"]}])
    t0 = time.monotonic()
    r = cli(["build", "figures.yaml", "--scheduler", f"tcp://127.0.0.1:{port}"], tmp_path, timeout=90)
    assert r.returncode == 2 and one_error_line(r), describe(r)
    assert time.monotonic() - t0 < 15


@pytest.mark.cli
@pytest.mark.slow
def test_lost_scheduler_is_one_line_per_figure(slow_project, tmp_path):
    pytest.importorskip("distributed")
    d = tmp_path / "p"
    d.mkdir()
    for f in slow_project.iterdir():
        (d / f.name).write_bytes(f.read_bytes())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    quiet = dict(stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=d)
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], **quiet)
    worker = build = None
    try:
        # the build refuses a port nobody listens on at once: wait until the scheduler is up
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline and sched.poll() is None, "the dask scheduler did not start"
                time.sleep(0.2)
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                                   "--no-dashboard", "--host", "127.0.0.1"], **quiet)
        build = subprocess.Popen([sys.executable, "-m", "vecillus", "build", "figures.yaml", "--scheduler", addr],
                                 cwd=d, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, env={**env, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "20s"})
        first = build.stdout.readline()  # the cluster is working
        assert first.startswith("built "), first + build.stderr.read()
        sched.kill()
        sched.wait()
        rest, err = build.communicate(timeout=90)
    finally:
        for proc in (build, worker, sched):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    assert build.returncode == 1, (rest, err)
    lines = rest.strip().splitlines()
    failed = [line for line in lines if line.startswith("FAILED ")]
    assert failed and all("lost the dask scheduler" in line for line in failed), rest
    assert lines[-1].endswith(f"{len(failed)} failed") and len(lines) == 7 + 1, rest  # 7 figures, the summary
    assert "Traceback" not in err and err.strip() == "", err
