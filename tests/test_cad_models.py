"""The benchmark's mesh generators (benchmarks/models.py): deterministic, and what they claim.

The CAD set of benchmarks/speed_vs_error.py renders these beside the STL files of
../shared/models/cad/; the checks here are counts, open or closed (trimesh), and the shapes'
defining traits (fan slivers, stacking order, ragged open rim). Fast: small sizes only.
"""

import math

import numpy as np
import pytest
import trimesh

from tests.support import bench

M = bench.load("models")


def _mesh(v, f):
    return trimesh.Trimesh(v, f, process=True)


def _closed(v, f):
    m = _mesh(v, f)
    return m.is_watertight and m.is_winding_consistent and m.volume > 0


GENERATORS = [
    (M.capped_cylinder, 200),
    (M.stacked_triangles, 50),
    (M.stacked_plates, 20),
    (M.scan_shell, 5000),
    (M.plate_with_holes, 3000),
    (M.blob, 3000),
]


@pytest.mark.parametrize("gen,size", GENERATORS, ids=[g.__name__ for g, _ in GENERATORS])
def test_deterministic(gen, size):
    v1, f1 = gen(size)
    v2, f2 = gen(size)
    assert v1.dtype == np.float64 and f1.dtype == np.int64
    assert v1.shape[1] == 3 and f1.shape[1] == 3
    assert np.array_equal(v1, v2) and np.array_equal(f1, f2)
    assert f1.min() >= 0 and f1.max() < len(v1)


@pytest.mark.parametrize("gen,size", [(M.stacked_triangles, 50), (M.stacked_plates, 20), (M.scan_shell, 5000)])
def test_seed_matters(gen, size):
    assert np.array_equal(gen(size, seed=3)[0], gen(size, seed=3)[0])
    assert not np.array_equal(gen(size, seed=3)[0], gen(size, seed=4)[0])


def test_capped_cylinder():
    sides = 400
    v, f = M.capped_cylinder(sides)
    assert len(f) == 4 * sides and len(v) == 2 * sides + 2
    assert _closed(v, f)
    polygon = 0.5 * sides * math.sin(2 * math.pi / sides) * 1.0 ** 2
    assert _mesh(v, f).volume == pytest.approx(polygon * 2.0, rel=1e-9)
    # the caps are fans from their centres: 2 * sides faces use a centre vertex
    centres = (f == 2 * sides) | (f == 2 * sides + 1)
    assert centres.any(axis=1).sum() == 2 * sides
    # the side triangles are long and thin (the point of this mesh)
    t = v[f[~centres.any(axis=1)]]
    e = np.linalg.norm(t - t[:, [1, 2, 0]], axis=2)
    assert np.all(e.max(1) / e.min(1) > 100)


def test_capped_cylinder_default_is_2000_sided():
    v, f = M.capped_cylinder()
    assert len(f) == 8000 and _closed(v, f)


def test_stacked_triangles():
    n = 60
    v, f = M.stacked_triangles(n, seed=1)
    assert len(f) == n and len(v) == 3 * n
    m = _mesh(v, f)
    assert not m.is_watertight
    assert len(m.split(only_watertight=False)) == n  # no two triangles touch
    z = v[f][:, :, 2]
    assert np.all(z.max(1) == z.min(1))  # each lies flat
    assert np.all(np.diff(z[:, 0]) > 0)  # at increasing heights
    c = v[f].mean(axis=1)[:, :2]
    assert np.abs(c).max() < 0.05  # over one spot, jittered a little


def test_stacked_plates():
    n = 25
    v, f = M.stacked_plates(n, seed=2)
    assert len(f) == 12 * n and len(v) == 8 * n
    assert _closed(v, f)
    bodies = _mesh(v, f).split(only_watertight=True)
    assert len(bodies) == n
    z = v[:, 2].reshape(n, 8)
    assert np.all(z[1:].min(1) > z[:-1].max(1))  # gaps between the plates


@pytest.mark.parametrize("n", [5000, 20000])
def test_scan_shell(n):
    v, f = M.scan_shell(n, seed=0)
    assert abs(len(f) - n) < 0.1 * n
    m = _mesh(v, f)
    assert not m.is_watertight and m.is_winding_consistent
    # open: a ragged rim and drop-out holes, so several boundary loops
    assert len(m.outline().entities) >= 3
    assert v[:, 2].max() < 0.4 and v[:, 2].min() < -0.9  # a bowl: the lower part of a sphere


def test_drilled_plate_closed():
    v, f = M.plate_with_holes(10_000)
    assert abs(len(f) - 10_000) < 0.2 * 10_000
    assert _closed(v, f)


def test_benchmark_sets():
    B = bench.load("speed_vs_error")
    cad = {name: B.FAMILIES[name] for name in B.SETS["cad"]}
    assert {f"{n}.STL" for n in M.CAD_FILES} <= set(cad)
    assert cad["drilled_plate"].sizes == (10_000, 100_000, 1_000_000)
    assert cad["capped_cylinder"].sizes == (2000,)
    assert cad["stacked_triangles"].sizes == (250, 500, 1000, 4000)
    assert cad["stacked_plates"].sizes == (250, 1000)
    assert cad["stacked_triangles"].view == cad["stacked_plates"].view == (0.0, 90.0)
    assert set(B.SETS["all"]) == set(B.SETS["smooth"]) | set(B.SETS["cad"])


def test_short_jobs_report_their_median_run_taken_in_turn():
    B = bench.load("speed_vs_error")
    calls = []

    class Fake:
        def __init__(self, name, totals, fail_at=None):
            self.name, self.totals, self.fail_at, self.n = name, list(totals), fail_at, 0

        def run(self, job):
            calls.append(self.name)
            self.n += 1
            if self.n == self.fail_at:
                return {"_reply": {"timed_out": False, "exit": 1}, "error": "boom"}
            t = self.totals.pop(0)
            return {"_reply": {"timed_out": False, "exit": 0}, "total": t, "stages": {"t": t}, "rss_mb": 100 + t}

    a = B.Row("m", 1, "vecillus exact", stages={"t": 0.3})
    b = B.Row("m", 1, "matplotlib")
    first = {"total": 0.3, "stages": {"t": 0.3}, "rss_mb": 100.3}
    B._repeat_short([(a, Fake("a", [0.1, 0.5, 0.2, 0.4]), {}, first),
                     (b, Fake("b", [0.1, 0.5, 0.2], fail_at=4), {}, dict(first, stages={}))], 5)
    assert calls == ["a", "b"] * 4  # in turn, four rounds; b's last run failed
    assert (a.total, a.stages, a.rss_mb, a.runs) == (0.3, {"t": 0.3}, 100.5, 5)
    assert (b.total, b.stages, b.runs) == (0.2, {}, 4)  # of 0.3 0.1 0.5 0.2, the lower middle


def test_sample_fragments_nearest_shows():
    import shapely
    B = bench.load("speed_vs_error")
    squares = [shapely.box(0, 0, 40, 30), shapely.box(10, 10, 50, 40), shapely.box(20, 0, 80, 60)]
    for budget in (4_000_000, 100):  # one run of fragments, and one fragment a run
        img = B.sample_fragments(squares, [7, 8, 9], depth=[0.5, 0.1, 0.9], budget=budget)
        assert img[5, 5] == 7 and img[15, 15] == 8 and img[5, 25] == 7
        assert img[50, 70] == 9 and img[35, 45] == 8 and img[100, 100] == -1
        same = B.sample_fragments(squares, [7, 8, 9], depth=[0.5, 0.5, 0.5], budget=budget)
        assert same[15, 15] == 7  # a tie: the lower index


def test_cad_files():
    if not M.CAD_DIR.is_dir():
        pytest.skip(f"no {M.CAD_DIR}")
    expect = {"angle_block": 704, "busted": 3878, "counter.unitsmm": 83750, "featuretype": 3476,
              "idler_riser": 1572, "plate_holes": 1252}
    assert set(expect) == set(M.CAD_FILES)
    for name, n in expect.items():
        v, f = M.load_cad(name)
        assert len(f) == n, name
