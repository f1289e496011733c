"""Builds on a dask.distributed cluster (README "Dask"): `vecillus build M --scheduler ADDR`.

The cluster is the README's own example, a real `LocalCluster` with worker processes, bound
to the loopback address only. The CLI runs in a subprocess and connects to it; the
scheduler's task stream shows that the figures were rendered by the cluster's workers. Cache and failure reporting are the
same as for local builds.
"""

from __future__ import annotations

import re
import shutil
import socket

import pytest
import trimesh
import yaml

distributed = pytest.importorskip("distributed")

from tests.support.helpers import ASSEMBLY, ROOT, build_status, cli, describe, readme_block

pytestmark = [pytest.mark.slow, pytest.mark.cli]








@pytest.fixture(scope="module")
def cluster():
    """The README's LocalCluster, run as written (loopback only)."""
    code = readme_block("from dask.distributed import LocalCluster")
    assert 'host="127.0.0.1"' in code
    ns = {}
    exec(compile(code.replace("print(", "(lambda *a: None)("), "README.md", "exec"), ns)
    c = ns["cluster"]
    assert c.scheduler_address.startswith("tcp://127.0.0.1:")
    client = distributed.Client(c)
    try:
        yield c, client
    finally:
        client.close()
        c.close()


def figure_tasks(stream):
    """{figure name: worker address} of the vecillus tasks a task stream recorded (key
    `vecillus-NAME-TOKEN`, build._run_dask)."""
    return {t["key"].rsplit("-", 1)[0][len("vecillus-"):]: t["worker"] for t in stream.data
            if isinstance(t["key"], str) and t["key"].startswith("vecillus-")}


def test_readme_build_runs_on_the_cluster(cluster, tmp_path):
    c, client = cluster
    for name in ("plate.stl", "shaft.ply", "bolt.stl"):
        shutil.copy(ASSEMBLY / name, tmp_path / name)
    (tmp_path / "scene.yaml").write_text(readme_block("# scene.yaml"))
    (tmp_path / "figures.yaml").write_text(readme_block("# figures.yaml"))
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    [line] = re.findall(r"^\s*(vecillus build figures\.yaml --scheduler tcp://\S+)$", text, re.M)
    args = line.split()[1:]
    args[args.index("--scheduler") + 1] = c.scheduler_address

    with distributed.get_task_stream(client) as stream:
        r = cli(args, tmp_path)
    assert r.returncode == 0, describe(r)
    assert build_status(r) == ({"assembly-iso": "built", "shaft-front": "built"}, "2 built, 0 skipped, 0 failed"), describe(r)
    ran = figure_tasks(stream)  # rendered by the cluster's workers, one task each
    assert sorted(ran) == ["assembly-iso", "shaft-front"], stream.data
    assert set(ran.values()) <= set(client.scheduler_info()["workers"])
    out = tmp_path / "figures"
    assert (out / "assembly-iso.pdf").read_bytes().startswith(b"%PDF")
    assert (out / "assembly-iso.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "shaft-front.svg").read_text().lstrip().startswith("<svg")

    # the same cache as local builds: nothing to do, nothing sent
    with distributed.get_task_stream(client) as stream:
        r = cli(args, tmp_path)
    assert build_status(r)[1] == "0 built, 2 skipped, 0 failed", describe(r)
    assert figure_tasks(stream) == {}
    r = cli(["build", "figures.yaml", "-j", "1"], tmp_path)
    assert build_status(r)[1] == "0 built, 2 skipped, 0 failed", describe(r)


def test_a_bad_figure_fails_alone_on_the_cluster(cluster, tmp_path):
    c, _ = cluster
    ball = trimesh.creation.icosphere(subdivisions=1)
    (tmp_path / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(ball, encoding="binary"))
    (tmp_path / "figures.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "good", "mesh": "ball.ply", "size": "200x150", "outputs": ["good.svg", "good.png"]},
        {"name": "bad", "mesh": "ball.ply", "set": {"lines.crease_angle": 500}, "outputs": ["bad.svg"]},
        {"name": "gone", "mesh": "gone.stl", "outputs": ["gone.svg"]},
    ]}))
    r = cli(["build", "figures.yaml", "--scheduler", c.scheduler_address], tmp_path)
    assert r.returncode == 1, describe(r)
    assert build_status(r) == ({"good": "built", "bad": "FAILED", "gone": "FAILED"}, "1 built, 0 skipped, 2 failed"), describe(r)
    assert "lines.crease_angle" in r.stdout and "gone.stl" in r.stdout
    assert (tmp_path / "good.png").exists() and not (tmp_path / "bad.svg").exists()
    assert "Traceback" not in r.stdout + r.stderr


def test_unreachable_scheduler_is_an_error(tmp_path):
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(trimesh.creation.icosphere(1), encoding="binary"))
    (tmp_path / "figures.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "a", "mesh": "ball.ply", "outputs": ["a.svg"]}]}))
    r = cli(["build", "figures.yaml", "--scheduler", f"tcp://127.0.0.1:{port}"], tmp_path,
            {"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}, timeout=60)
    assert r.returncode == 2, describe(r)
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"vecillus: error: --scheduler tcp://127.0.0.1:{port}: "), describe(r)
    assert not (tmp_path / "a.svg").exists()


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1", "http://127.0.0.1:8786"])
def test_malformed_scheduler_address(tmp_path, address):
    (tmp_path / "figures.yaml").write_text(yaml.safe_dump({"figures": [
        {"name": "a", "mesh": "ball.ply", "outputs": ["a.svg"]}]}))
    (tmp_path / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(trimesh.creation.icosphere(1), encoding="binary"))
    r = cli(["build", "figures.yaml", "--scheduler", address], tmp_path, timeout=60)
    assert r.returncode == 2, describe(r)
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "tcp://HOST:PORT" in r.stderr, describe(r)
