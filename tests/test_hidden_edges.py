"""A hidden edge lying exactly behind the shared edge of two front faces stays hidden.

On the page such an edge runs along the line both front faces share. Each face's edge line,
computed from its own corner order, is zero there only up to rounding, and the edge showed
through both (a whole hidden diagonal, in a top view of a square over a triangle). The
answer here is known without a reference: nothing behind the square may show inside it."""

import numpy as np
import pytest
import shapely

import vecillus

# a square (two triangles, diagonal (0,0)-(1,1)) at z = 1 over an open triangle at z = 0 whose
# edge runs under that diagonal
V = np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1], [0, 0, 0], [1, 1, 0], [1, 0, 0]], float)
F = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5]])


@pytest.mark.parametrize("azimuth", [0.0, 30.0, 45.0, 61.0, 90.0])
def test_an_edge_behind_the_shared_edge_of_two_front_faces_is_hidden(azimuth):
    ill = vecillus.render((V, F), azimuth=azimuth, elevation=90)
    square = shapely.union_all(ill.fragments.geometry[np.isin(ill.fragments.face, [0, 1])])
    assert square.area > 1e5
    inside = square.buffer(-0.5)  # the square's interior, away from its own outline
    shown = sum(shapely.length(shapely.intersection(line, inside)) for lines in ill.lines.values() for line in lines)
    assert shown == 0.0


def test_the_same_edge_shows_where_nothing_covers_it():
    # the square raised out of the way: the triangle's diagonal is in full view
    moved = V.copy()
    moved[:4, 0] += 3.0
    ill = vecillus.render((moved, F), azimuth=0, elevation=90)
    tri = shapely.union_all(ill.fragments.geometry[ill.fragments.face == 2])
    inner = tri.buffer(1.0).difference(tri.buffer(-1.0))  # the triangle's outline, 1 px either side
    drawn = sum(shapely.length(shapely.intersection(line, inner)) for lines in ill.lines.values() for line in lines)
    assert drawn > 0.99 * tri.length
