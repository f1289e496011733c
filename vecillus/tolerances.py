"""The numeric tolerances of the pipeline, each named once with the reason for its value.

Every cut-off the geometry uses lives here, so that a reader sees what each one is for and a
change shows in one place. Units are given with each: *px* are page units (SVG user units,
1/96 in), *relative* values are fractions of the quantity named (the scene's depth range,
its diagonal, ...). The modules import these by name; changing one changes output bytes.
"""

from __future__ import annotations

from typing import Final

# --- guards against dividing by zero ----------------------------------------------------

# Floor for a range, length or sum that divides: keeps 0 / 0 out, and is far below any real
# value (the smallest normal float64 is 2.2e-308), so it never changes one that is not zero.
TINY: Final = 1e-300

# Beyond this a depth-plane coefficient counts as edge-on (its plane is not finite in any
# useful sense); a product of two such values would overflow float64 (1.8e308).
HUGE: Final = 1e300

# --- the overlay grid and depth ties ----------------------------------------------------

# px: the snap-rounding grid of every overlay (1/2^24 px, about 6e-8 px). Overlays with a
# fixed precision model are robust (no topology errors, no slivers of noise), and the grid is
# far below what any output can show.
GRID: Final = 2.0 ** -24

# Relative to the scene's depth range: depths closer than this tie (the lower face index is in
# front). Far above the rounding of plane evaluations (~1e-15), far below any real separation
# (a shell 1e-9 of the model thick seen in perspective differs by ~3e-10 in depth).
DEPTH_EPS: Final = 1e-11

# px: two triangles are apart on the page if one lies outside an edge line of the other to
# within this much times the line's scale; pieces that thin are dropped anyway.
SEPARATION_PX: Final = 1e-9

# px: how far a corner of a clipped overlap may stray from the true overlap's (the clipping
# rounds at ~1e-13 px on pages of thousands of px): occlusion layers (layers.py) order two
# faces only where one is in front by more than 2 eps plus this times the slope of their
# depth difference, so no point of the true overlap can be on the wrong side.
CLIP_SLACK_PX: Final = 1e-6

# --- occlusion culling and flat panels (cull.py, panels.py) -----------------------------

# px: the z-pyramid's touch tests are widened by this much, so rounding never loses a cell.
CELL_DELTA: Final = 1e-7

# Relative: a sheet member's orientation on the page (the sign of its area, which the sheets'
# winding counts add up) is trusted where twice its area exceeds this times the product of two
# of its edges (float64 rounds that cross product at ~1e-16 of it); thinner triangles are left
# out of sheets.
SHEET_SINE: Final = 1e-9

# Relative to the depth range over the page: neighbours join one panel where their planes
# agree to this (a planar CAD face cut into slivers is one panel; float32 rounding of its
# corners, ~1e-7 relative, gives disagreements of 1e-12 to 1e-10).
PLANE_TOL: Final = 1e-9

# Relative to the depth range: a panel is flat (occludes as its reference plane) if its
# triangles' planes stray from that plane by at most this anywhere on the page.
FLAT: Final = 1e-9

# Relative: a panel's member areas may exceed its union's by this much (rounding) and still
# count as not overlapping one another.
OVERLAP_TOL: Final = 1e-9

# px^2: absolute slack on that area comparison, for panels whose area is near zero.
OVERLAP_AREA_PX2: Final = 1e-12

# Relative to the depth range over the page: planes are rounded to bins this coarse to ask
# cheaply whether any three triangles may share one (only a hint: it errs toward yes).
PLANE_BIN: Final = 1e-6

# --- feature lines (lines.py) -----------------------------------------------------------

# Relative to the scene's diagonal: a vertex this near an edge's line lies on it, and a face
# whose corners are this near another face's plane lies in it (float32 files, as most STL
# exports are, round coordinates to 6e-8 of their size; on an 800 px page this is 1e-3 px).
COINCIDE: Final = 1e-6

# Relative: the collinear-edge sweep widens its span by this, so that the last interval's
# end still maps below the next bin's integer.
SWEEP_WIDEN: Final = 1e-9

# Segment parameter: an interval end in the sweep is held this far below 1, so it stays in
# its own bin.
SWEEP_END: Final = 1e-12

# px: visible line pieces and intersection lines shorter than this are dropped (no output
# shows them, and they would only add zero-length subpaths).
MIN_LINE_PX: Final = 1e-6

# px: hidden intervals of a segment shorter than this on the page are ignored (rounding in
# the interval ends, not real occlusion).
MIN_HIDDEN_PX: Final = 1e-9

# px: an edge of a visible fragment lies along a feature segment of its face where both its
# ends are this near the segment's line (fragments are snapped to GRID, so an edge of the
# face's own is within GRID / sqrt(2) of it); nearer than this, two points along a segment are
# one.
ON_EDGE_PX: Final = 4 * GRID

# px: the boxes of segments and of a layer cover's edges are widened by this when the pairs
# that may cross are sought, so a crossing on a box's side is still found.
COVER_PAD_PX: Final = 1e-6

# Edge parameter: a crossing this far past an edge's end still cuts a segment behind a
# layer's cover. Segment pieces are kept or dropped by their midpoints, so a cut too many only
# splits a piece in two (joined again after), and one too few could keep a hidden piece.
CUT_SLACK: Final = 1e-9

# Sine of the angle: a cover's edge this near the direction of a segment cuts it at both its
# ends' projections (an edge along the segment), for the same reason as CUT_SLACK.
ALONG_SINE: Final = 1e-6

# --- loading meshes (scene.py) ----------------------------------------------------------

# Relative area below which a face counts as degenerate: area <= DEGENERATE * diag**2.
DEGENERATE: Final = 1e-14

# Relative to the scene's scale: vertices equal after quantising to this are merged (one
# vertex of a mesh written twice, or rounded differently in two parts).
MERGE_QUANTUM: Final = 1e-9

# Coordinates the pipeline computes with: it forms products of up to four of them (squared
# lengths of cross products), summed over many faces; within 1e50 even sixth powers (1e300)
# stay below float64's 1.8e308, and a model spanning at least 1e-50 keeps its fourth powers
# above the smallest normal number (2.2e-308). Past these, overflow or underflow would make
# the drawing wrong, so such coordinates are refused.
COORD_LIMIT: Final = 1e50
MIN_EXTENT: Final = 1e-50

# --- shading and its gradients (paint.py, models.py, compose.py) -----------------------

# px^2: a 2x2 solve on the page (a triangle's edge vectors) is singular below this
# determinant (twice the triangle's area): such a triangle is a sliver far below a pixel, and
# its gradient would be rounding noise. Both solves in compose (affine_on_page for the tone's
# gradient, _affine_grads for the highlight's) cut off here.
SOLVE_DET: Final = 1e-12

# Intensity: a highlight weaker than half a step of 8-bit colour cannot change a pixel.
INVISIBLE_INTENSITY: Final = 0.5 / 255

# Colour: a highlight gradient's thinned stop list reproduces every dropped stop this closely
# (half a step of 8-bit colour, below what the output's own rounding shows).
STOP_TOLERANCE: Final = 0.5 / 255

# A corner value range below this counts as constant: no gradient is drawn across it.
FLAT_SPAN: Final = 1e-6

# Cosine: two corner normals within the smoothing angle still count as within it when
# rounding puts their dot product this far below the angle's cosine.
COS_SLACK: Final = 1e-12

# Unit vectors: a cross product shorter than this means the two are parallel (a streak axis
# along the view, the light along the axis), and a fallback direction is used instead.
PARALLEL: Final = 1e-6

# Ridge added to the 3x3 normal equations of the per-vertex shape-operator fit, so a vertex
# with too few independent edges still gives a (flat) answer instead of a singular solve.
FIT_RIDGE: Final = 1e-12

# Relative to the largest curvature: a vertex whose curvatures are all below this is flat,
# and one whose two principal curvatures differ by less than UMBILIC of their size is
# umbilic; neither has a streak direction of its own.
FLAT_CURVATURE: Final = 1e-9
UMBILIC: Final = 1e-3

# Tone scalar: the central-difference step with which the blended highlight's luminance is
# differentiated (its colour is smooth in the scalar; the step is far above rounding).
DIFF_STEP: Final = 1e-4

# px per unit scalar: a luminance gradient shorter than this has no direction of its own, and
# the highlight gradient runs along the highlight's own gradient (or along x).
WEAK_GRADIENT: Final = 1e-12

# px^2: a highlight piece (a face cut by its subdivision) smaller than this is dropped.
MIN_PIECE_PX2: Final = 1e-9

# Relative to the page's area: visible pieces smaller than this are dropped (far below a
# pixel on any page vecillus accepts).
AREA_EPS: Final = 1e-12

# --- the camera (camera.py) -------------------------------------------------------------

# Relative to the bounding radius: a perspective camera inside the model keeps its near plane
# at least this far out, so depth keeps its precision (faces nearer are clipped).
NEAR_FLOOR: Final = 1e-3

# Relative to the far distance: near and far closer than this leave no depth precision, and
# the camera is refused.
DEPTH_SPAN: Final = 1e-9

# --- callouts (callouts.py) --------------------------------------------------------------

# Relative to the scene's depth range (NDC z): a label's 3D anchor this close behind the
# visible surface over it counts as on that surface (visible). A point typed from a CAD model
# is a little off the tessellated surface; a point behind another part is far more than this.
ANCHOR_DEPTH: Final = 1e-3

# Relative to the page diagonal: the repair pass swaps two labels only when the leaders get
# shorter by more than this, so rounding never swaps back and forth.
SWAP_GAIN: Final = 1e-9

# A section (vecillus.section): vertices closer to the cutting plane than this fraction of
# the scene's diagonal count as on it, so that no split leaves a sliver face thinner than
# the snap rounding the rest of the pipeline works at.
SECTION_SNAP: Final = 1e-9

# x the assembly's diagonal: parts of one mesh file whose centres lie this close along an
# exploded view's axis are one group (a pattern of bolts) and move together; a model's own
# rounding (1e-16 of it) is far below, a part placed apart on purpose far above.
EXPLODE_LEVEL: Final = 1e-6

# Relative to the size of the coordinates: points a clip keeps this close to the point before
# them are one point. A clip line through a polygon's corner makes crossings within ~1e-13 of
# it; dropped, they leave room for the polygon's real vertices (clip.py). Far above rounding,
# far below the overlay grid at any page size.
REPEAT: Final = 1e-12

# Relative to the square of a ring's coordinates: turns (cross products of two edges) smaller
# than this count as straight when a hole is tested for being convex (panels.py); a ring that
# turns both ways beyond it is not convex.
STRAIGHT_TURN: Final = 1e-12

# Unit-normal components: face normals at one vertex that agree to this (per component) are one
# class when corner normals are averaged across creases (paint.py), the crease test made once
# per class. Far below any crease angle (1e-9 rad), far above the rounding of a flat face's
# normals (1e-16).
NORMAL_CLASS: Final = 1e-9
