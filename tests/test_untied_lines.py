"""Lines read from the fragments of untied faces (lines._along_fragments), against the
segment-by-segment hidden-line pass over the same scene, and the tie test that decides which
faces are untied (visibility._maybe_tied).

A face is untied where no occluder lies within a depth tie of it over their overlap (or only
along a strip narrower than the overlay grid). Its edges then show exactly where its fragments
border them, and the lines read them there; every other segment goes through the full pass.
Both ways must give the same lines, on meshes whose faces hide each other in every way the
renderer meets: panels and holes, an open two-sided shell, a torus seen through its hole,
parts that pass through each other, and coplanar faces that overlap (tied: the full pass).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import vecillus
from benchmarks import models as M
from tests.support import compare
from vecillus import lines as LN
from vecillus import visibility
from vecillus.visibility import _maybe_tied, depth_planes


def _boxes_through_each_other():
    a = trimesh.creation.box(extents=(2.0, 1.0, 1.0))
    b = trimesh.creation.box(extents=(1.0, 2.0, 0.6))
    b.apply_translation((0.4, 0.2, 0.3))
    m = trimesh.util.concatenate([a, b])
    return np.asarray(m.vertices), np.asarray(m.faces)


def _torus_under_a_lid():
    """A torus seen from the top under a lid (a box whose faces are cut into panels) that hides
    it whole: the z-pyramid culls it."""
    lid = trimesh.creation.box(extents=(4.0, 4.0, 0.2)).subdivide().subdivide()
    lid.apply_translation((0.0, 0.0, 1.0))
    v, f = M.torus(3000)
    return np.concatenate([np.asarray(v), lid.vertices]), np.concatenate([np.asarray(f), lid.faces + len(v)])


def _coplanar_overlap():
    """Two open squares in one plane, overlapping, and a third above them."""
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    v = np.concatenate([sq, sq + [0.5, 0.3, 0.0], sq * 0.5 + [0.2, 0.2, 0.4]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return v, np.concatenate([f, f + 4, f + 8])


CASES = {
    "plate": (lambda: M.plate_with_holes(6000), dict(azimuth=30, elevation=25)),
    "scan": (lambda: M.scan_shell(6000), dict(azimuth=30, elevation=25)),
    "torus": (lambda: M.torus(3000), dict(azimuth=10, elevation=35)),
    "boxes": (_boxes_through_each_other, dict(azimuth=30, elevation=25)),
    "coplanar": (_coplanar_overlap, dict(azimuth=20, elevation=60)),
    "stacked_plates": (lambda: M.stacked_plates(40, seed=2), dict(view="top")),
    "lid": (_torus_under_a_lid, dict(view="top")),
}


def _render(make, view, full, monkeypatch):
    """A render; with `full`, every segment through the full pass (no face read as untied)."""
    with monkeypatch.context() as m:
        if full:
            m.setattr(LN, "_untied_segments", lambda projected, untied, n_seg, *a: np.zeros(n_seg, bool))
        v, f = make()
        return vecillus.render((v, f), size="800x600", **view)


def _read_and_full(name, monkeypatch):
    """(the render, the segments read from fragments, the render by the full pass)."""
    make, view = CASES[name]
    read = []
    real = LN._untied_segments
    monkeypatch.setattr(LN, "_untied_segments", lambda *a: read.append(real(*a)) or read[-1])
    got = _render(make, view, False, monkeypatch)
    want = _render(make, view, True, monkeypatch)
    return got, read[0], want


@pytest.mark.parametrize("name", sorted(CASES))
def test_lines_read_from_untied_fragments_are_the_full_passes_lines(name, monkeypatch):
    got, read, want = _read_and_full(name, monkeypatch)
    assert read.sum() > 0  # (some segments are read from fragments)
    if name == "coplanar":  # (the two coplanar squares are tied: their edges take the full pass)
        assert not read.all()
    assert compare.same_lines(got, want, gap_px=0.25) > 100.0  # (lines are drawn)


def test_faces_that_could_tie_in_depth_are_tied():
    """Coplanar overlapping faces tie; faces apart in depth by far more than eps do not; faces
    that cross steeply tie only along a line (a strip far narrower than GRID: untied), and
    faces that cross at a slope of 1e-9 per px tie over a strip 4 px wide (tied)."""
    base = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    tri = np.stack([base, base + 2.0])  # (the second's corners at x = 2, 12, 2)
    eps = 1e-9

    def tied(d1):
        depth = np.stack([np.full(3, 1.5), np.asarray(d1, float)])
        return _maybe_tied(tri, depth_planes(tri, depth), eps, np.array([0]), np.array([1]))

    x = np.array([2.0, 12.0, 2.0])
    assert tied([1.5, 1.5, 1.5]).all()  # coplanar
    assert not tied([2.5, 2.5, 2.5]).any()  # wholly behind
    assert not tied(1.5 + (x - 5.0)).any()  # through the other's plane, at a slope of 1 per px
    assert tied(1.5 + 1e-9 * (x - 5.0)).all()  # through it at a slope of 1e-9 per px


def test_faces_the_z_pyramid_culls_are_untied(monkeypatch):
    """A face the z-pyramid proves hidden has no fragment, and is untied: its edges are read
    as hidden (the full pass finds them hidden too), so the torus's silhouettes under the lid
    need no pass of their own."""
    monkeypatch.setattr(visibility, "_cull_pays", lambda *a: True)  # (below the size where it pays)
    culled = []
    real = visibility.hidden_by_cells
    monkeypatch.setattr(visibility, "hidden_by_cells", lambda *a, **k: culled.append(real(*a, **k)) or culled[-1])
    got, read, want = _read_and_full("lid", monkeypatch)
    assert culled and culled[0].sum() > 1000
    assert read.all()
    compare.same_lines(got, want, gap_px=0.25)
