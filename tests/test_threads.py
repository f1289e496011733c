"""The render's large calls on several threads (vecillus.threads): the same bytes as on one,
blocks that depend on the rows only, and what the pool must never do."""

import os
import subprocess
import sys
import threading

import numpy as np
import pytest
import shapely

import vecillus
from vecillus import threads
from vecillus.errors import VecillusError

from benchmarks import models as M


@pytest.fixture
def restore_threads():
    yield
    threads.set_threads(None)


@pytest.fixture(scope="module")
def plate():
    return M.plate_with_holes(10_000)


def _render(mesh, n):
    threads.set_threads(n)
    return vecillus.render(mesh, azimuth=30, elevation=25, size="800x600")


def test_a_render_on_three_threads_is_the_one_on_one_to_the_byte(plate, monkeypatch, restore_threads):
    """With every call cut down to small blocks, so that most calls run on the pool's threads."""
    monkeypatch.setattr(threads, "MIN_COST", 200)
    ran_on = set()
    run = threads._Job.run

    def spy(job):
        ran_on.add(threading.current_thread().name)
        return run(job)
    monkeypatch.setattr(threads._Job, "run", spy)
    one = _render(plate, 1)
    assert ran_on <= {"MainThread"}  # one thread: nothing goes to the pool
    ran_on.clear()
    three = _render(plate, 3)
    assert len(ran_on - {"MainThread"}) >= 2 and all(n.startswith("vecillus") for n in ran_on - {"MainThread"}), ran_on
    assert three.to_svg() == one.to_svg()
    assert len(three.fragments.geometry) == len(one.fragments.geometry)


def test_blocks_follow_the_cost_of_the_rows_not_the_threads(restore_threads, monkeypatch):
    cost = np.r_[np.ones(1000), np.full(10, 1000.0), np.ones(1000)]
    monkeypatch.setattr(threads, "MIN_COST", 100)
    cuts = {}
    for n in (1, 2, 5):
        threads.set_threads(n)
        cuts[n] = threads.blocks(cost)
    assert cuts[1] == cuts[2] == cuts[5]
    got = cuts[1]
    assert got[0].start == 0 and got[-1].stop == len(cost)
    assert all(a.stop == b.start for a, b in zip(got, got[1:]))  # every row once, in order
    share = [cost[s].sum() / cost.sum() for s in got]
    assert len(got) == threads.BLOCKS and max(share) < 2.5 / threads.BLOCKS
    monkeypatch.setattr(threads, "MIN_COST", cost.sum() + 1)
    assert threads.blocks(cost) == [slice(0, len(cost))]


def test_rows_cuts_only_the_arguments_as_long_as_the_first(restore_threads, monkeypatch):
    monkeypatch.setattr(threads, "MIN_COST", 10)
    threads.set_threads(2)
    rng = np.random.default_rng(3)
    a = shapely.points(rng.random((500, 2)))
    box = shapely.box(0.2, 0.2, 0.7, 0.7)  # one geometry for every row
    assert np.array_equal(threads.rows(shapely.within, a, box), shapely.within(a, box))
    pad = np.full((300, 3), None, dtype=object)
    pad[:, 0] = shapely.box(0, 0, 1, 1)
    pad[::2, 1] = shapely.box(1, 0, 2, 1)
    u = threads.rows(shapely.coverage_union_all, pad, axis=1)
    assert np.all(shapely.equals(u, shapely.coverage_union_all(pad, axis=1)))
    none = np.full((0, 3), None, dtype=object)  # no rows (a render with nothing to union)
    assert threads.rows(shapely.coverage_union_all, none, axis=1).shape == (0,)


def test_a_query_in_blocks_gives_the_pairs_of_one_query_in_its_order(restore_threads, monkeypatch):
    monkeypatch.setattr(threads, "MIN_COST", 10)
    threads.set_threads(2)
    rng = np.random.default_rng(4)
    c = rng.random((2000, 1, 2)) * 100 + rng.random((2000, 3, 2)) * 4
    polys = shapely.polygons(c)
    tree = shapely.STRtree(polys)
    i, j = threads.query(shapely.STRtree(polys), polys)
    ri, rj = tree.query(polys)
    assert np.array_equal(i, ri) and np.array_equal(j, rj)


def test_a_caller_that_stops_early_leaves_the_rest_undone(restore_threads):
    threads.set_threads(2)
    started = []

    def task(k):
        def run():
            started.append(k)
            return k
        return run
    for k in threads.each([task(k) for k in range(50)]):
        if k == 3:
            break
    assert len(started) <= 3 + 1 + 2, started  # what was under way, no more


def test_a_task_that_raises_raises_in_the_caller_and_a_task_of_the_pool_runs_its_own(restore_threads):
    threads.set_threads(2)

    def bad():
        raise ValueError("no")
    with pytest.raises(ValueError, match="no"):
        threads.run([lambda: 1, bad, lambda: 3])
    # tasks that start tasks: the inner ones run on their own thread, so a full pool cannot
    # wait on itself
    inner = threads.run([lambda: threads.run([lambda: threading.current_thread().name] * 3)] * 4)
    assert all(len(set(names)) == 1 for names in inner)
    assert threads.aside(bad) is not None  # started, raising only when its result is asked for
    with pytest.raises(ValueError):
        threads.aside(bad)()


def test_the_thread_count_comes_from_the_environment_and_a_bad_one_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv(threads.ENV, "3")
    assert threads.threads() == 3
    monkeypatch.setenv(threads.ENV, "0")
    with pytest.raises(VecillusError, match="at least 1"):
        threads.threads()
    with pytest.raises(VecillusError):
        threads.set_threads(0)
    with pytest.raises(VecillusError, match="VECILLUS_THREADS"):  # whatever the mesh's size
        vecillus.render(([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), size="200x150")
    out = tmp_path / "t.svg"
    env = dict(os.environ, **{threads.ENV: "many"})
    r = subprocess.run([sys.executable, "-m", "vecillus", "render", "-o", str(out)], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.count("\n") == 1 and "VECILLUS_THREADS='many'" in r.stderr, r.stderr


def test_a_forked_child_makes_its_own_pool(restore_threads):
    threads.set_threads(2)
    assert threads.run([lambda: 1, lambda: 2]) == [1, 2]  # the parent's pool exists
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the parent's threads are not in the child: a new pool, or it would hang
        try:
            ok = threads.run([lambda: 5, lambda: 6]) == [5, 6]
            os.write(w, b"ok" if ok else b"no")
        finally:
            os._exit(0)
    os.close(w)
    got = os.read(r, 2)
    os.waitpid(pid, 0)
    assert got == b"ok"


def _grid_triangles(n, holes):
    """An n x n grid of unit squares, two triangles each, less the squares in `holes`."""
    tri = []
    for y in range(n):
        for x in range(n):
            if (x, y) not in holes:
                tri += [[(x, y), (x + 1, y), (x + 1, y + 1)], [(x, y), (x + 1, y + 1), (x, y + 1)]]
    return shapely.polygons(np.array(tri, dtype=float))


def test_a_large_group_is_the_union_of_its_strips_unions(monkeypatch, restore_threads):
    from vecillus.geom import grouped_union
    monkeypatch.setattr("vecillus.geom.BIG_GROUP", 500)
    threads.set_threads(2)
    rng = np.random.default_rng(5)
    # holes apart from one another (holes that meet at a corner leave GEOS 3.13's coverage
    # union invalid, the direct one included)
    holes = {(3 * int(x) + 1, 3 * int(y) + 1) for x, y in rng.integers(0, 13, (60, 2))}
    tris = _grid_triangles(40, holes)
    small = _grid_triangles(5, set())
    geoms = np.concatenate([tris, small])
    groups = np.r_[np.zeros(len(tris), dtype=int), np.ones(len(small), dtype=int)]
    ids, u = grouped_union(geoms, groups, coverage=True, repair="union")
    direct = shapely.coverage_union_all(tris)
    assert list(ids) == [0, 1] and shapely.is_valid(u[0])
    assert shapely.equals(u[0], direct)
    assert shapely.get_num_coordinates(u[0]) == shapely.get_num_coordinates(direct)
    assert shapely.get_num_interior_rings(u[0]) == shapely.get_num_interior_rings(direct) > 0
    assert shapely.equals(u[1], shapely.box(0, 0, 5, 5))
    # faces that overlap the grid and meet it mid-edge (not a coverage: GEOS's coverage union
    # raises on them): the group is still unioned in full
    bad = np.concatenate([tris, shapely.polygons(np.array([[(40, 0), (41, 0), (40, 0.5)], [(40, 0.5), (41, 0), (40, 1)]], dtype=float)),
                          shapely.polygons(np.array([[(40, 0), (40, 1), (39.9, 0.5)]], dtype=float))])
    _, v = grouped_union(bad, np.zeros(len(bad), dtype=int), coverage=True, repair="union")
    assert shapely.is_valid(v[0]) and shapely.equals(v[0], shapely.union_all(bad))
