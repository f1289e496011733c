"""Sections: the model cut by a plane, closed parts capped, caps hatched and outlined.

`cut` runs on the loaded Scene before the camera: every face on the kept side of the plane
a x + b y + c z + d = 0 (world coordinates, after the part transforms) stays, the faces the
plane crosses are split along it, and the rest are dropped. The kept side is where
a x + b y + c z + d <= 0: the normal (a, b, c) points at the part taken away. A closed part
that the plane cuts gets a cap: the region its cut edges enclose in the plane (even-odd, so
a hollow part's cap has its holes), triangulated by shapely's constrained Delaunay on those
very vertices and wound like the part, so the part is closed again and the rest of the
pipeline (back faces, exact visibility, feature lines) treats the cap as any face. An open
part is cut without a cap: it stays two-sided and shows its inside.

After visibility, `section_lines` gives two line kinds: "section", the cap outline (the cut
edges), through hidden-line removal like the feature lines; and "hatch", 45 degree lines on
the page clipped to exactly the visible fragments of each part's cap, so they stay inside it
in every renderer. Neighbouring caps get different hatching (greedy colouring: the other
direction, then half the spacing).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from vecillus.errors import VecillusError, quote
from vecillus.geom import distinct, is_in, rows_norm
from vecillus.lines import _page_segments, _piece_ends, _visible_pieces, chain_by_part
from vecillus.records import frozen
from vecillus.scene import Scene, _closed_parts, edge_keys, merge_vertices
from vecillus.tolerances import DEGENERATE, MIN_LINE_PX, SECTION_SNAP
from vecillus.visibility import depth_eps, depth_planes

if TYPE_CHECKING:
    from vecillus.geom import Floats, Ints

# the line kinds a section adds, in painting order (over the feature lines)
LINE_KINDS = ("hatch", "section")
# the hatch variants neighbouring caps take in turn: (angle in degrees on the page, spacing factor)
HATCHES = ((45.0, 1.0), (135.0, 1.0), (45.0, 0.5), (135.0, 0.5), (45.0, 1.5), (135.0, 1.5))


@frozen
class Plane:
    """The plane a x + b y + c z + d = 0 (world coordinates); the kept side is <= 0."""
    a: float
    b: float
    c: float
    d: float

    @property
    def normal(self) -> Floats:
        """The unit normal (a, b, c) / |(a, b, c)|, pointing at the side taken away."""
        n = np.array([self.a, self.b, self.c], dtype=np.float64)
        return n / np.linalg.norm(n)

    def distance(self, points: Floats) -> Floats:
        """The signed distance of each point (N, 3) from the plane, negative on the kept side."""
        n = np.array([self.a, self.b, self.c], dtype=np.float64)
        out: Floats = (points @ n + self.d) / np.linalg.norm(n)
        return out


def parse_plane(value: Any, source: Any, key: str = "section.plane") -> Plane:
    """A Plane from [a, b, c, d] (finite numbers, (a, b, c) not zero), else a VecillusError
    naming `source` and `key`."""
    ok = isinstance(value, (list, tuple)) and len(value) == 4 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if ok:
        scale = max(abs(float(v)) for v in value[:3])
        ok = 0 < scale and all(math.isfinite(float(v) / scale) for v in value)
    if not ok:
        raise VecillusError(source, f"{quote(key)} must be [a, b, c, d], finite numbers with (a, b, c) "
                            f"not zero, for the plane a x + b y + c z + d = 0, got {quote(value)}")
    scale = max(abs(float(v)) for v in value[:3])  # scaled so that |(a, b, c)| neither overflows nor vanishes
    return Plane(*(float(v) / scale for v in value))


@frozen
class Cut:
    """What `cut` made, for `section_lines`: the cap faces (ordinals of the cut Scene) and
    the cap outline as vertex pairs with the two faces that share each (which never hide it)."""
    plane: Plane
    cap_faces: Ints  # (C,) face ordinals of the caps
    cap_part: Ints  # (C,) their parts
    outline: Ints  # (E, 2) vertex indices of the cut edges of capped parts
    outline_faces: Ints  # (E, 2) the kept face and the cap face on either side (-1: none found)
    outline_part: Ints  # (E,)
    cap_area: dict[int, float]  # per capped part, the cap's area (world units squared)


def cut(scene: Scene, plane: Plane) -> tuple[Scene, Cut]:
    """The Scene cut by `plane` (the side <= 0 kept) with its closed parts capped, and the Cut.

    Vertices within SECTION_SNAP of the scene's diagonal from the plane count as on it, so no
    split leaves a sliver. A split face keeps its input face index; cap faces get indices
    after the file's (n_loaded, n_loaded + 1, ...). Faces stay in part order."""
    V, F, P = scene.vertices, scene.faces, scene.part
    used = V[distinct(F)]
    diag = float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))
    s = plane.distance(V)
    s[np.abs(s) <= SECTION_SNAP * diag] = 0.0
    sf = s[F]
    keep_whole = (sf <= 0).all(axis=1)
    split = ~keep_whole & (sf < 0).any(axis=1)
    vid = scene.vertex_id
    # the cut points, one per merged edge of a part (both faces of the edge get the same point)
    i_s, c_s = np.nonzero(np.repeat(split[:, None], 3, axis=1))
    fa = F[i_s, c_s]
    fb = F[i_s, (c_s + 1) % 3]
    crosses = ((s[fa] < 0) & (s[fb] > 0)) | ((s[fa] > 0) & (s[fb] < 0))
    fi, ea, eb = i_s[crosses], fa[crosses], fb[crosses]
    lo_first = (vid[ea] < vid[eb]) | ((vid[ea] == vid[eb]) & (ea < eb))
    u = np.where(lo_first, ea, eb)
    w = np.where(lo_first, eb, ea)
    keys = edge_keys(P[fi], vid[u], vid[w], len(V))
    ukeys, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    ua, ub = u[first], w[first]
    t = s[ua] / (s[ua] - s[ub])
    new_pts = V[ua] + t[:, None] * (V[ub] - V[ua])
    V2 = np.concatenate([V, new_pts])
    point_of = {}  # (face, corner) of the edge's start -> new vertex
    for k, (face, c) in enumerate(zip(fi.tolist(), c_s[crosses].tolist())):
        point_of[(face, c)] = len(V) + int(inv[k])
    pieces, piece_face = _split_faces(F, sf, np.nonzero(split)[0], point_of)
    faces = np.concatenate([F[keep_whole], pieces])
    parent = np.concatenate([np.nonzero(keep_whole)[0], piece_face])
    s2 = np.concatenate([s, np.zeros(len(new_pts))])
    tri = V2[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    good = area2 > 2 * DEGENERATE * diag * diag
    faces, parent = faces[good], parent[good]
    part = P[parent]
    shell = _shells(vid, F, P)[parent]
    flip = scene.flip[parent]
    face_index = scene.face_index[parent]
    vid2 = merge_vertices(V2, diag)
    caps, cap_part, cap_shell, cap_flip, V2, areas = _caps(V2, vid2, s2, faces, part, shell, scene.closed,
                                                           scene.flip, P, plane)
    n_caps = len(caps)
    s2 = np.concatenate([s2, np.zeros(len(V2) - len(s2))])  # points a triangulation added lie on the plane
    if n_caps:
        vid2 = merge_vertices(V2, diag)
    all_faces = np.concatenate([faces, caps]) if n_caps else faces
    all_part = np.concatenate([part, cap_part])
    all_shell = np.concatenate([shell, cap_shell])
    all_flip = np.concatenate([flip, cap_flip])
    all_index = np.concatenate([face_index, scene.n_loaded + np.arange(n_caps)])
    is_cap = np.concatenate([np.zeros(len(faces), dtype=bool), np.ones(n_caps, dtype=bool)])
    order = np.argsort(all_part, kind="stable")
    all_faces, all_part, all_shell, all_flip, all_index, is_cap = (
        x[order] for x in (all_faces, all_part, all_shell, all_flip, all_index, is_cap))
    if len(all_faces) == 0:
        raise VecillusError(scene.source, "the section plane keeps nothing of the model: every face is "
                            "on its far side (a x + b y + c z + d > 0)")
    # closed again: every shell of the part (shells that touch may share an edge between them)
    n_shells = int(all_shell.max(initial=-1)) + 1
    shell_closed = _closed_parts(vid2[all_faces], all_shell, n_shells)
    open_parts = distinct(all_part[~shell_closed[all_shell]])
    closed = scene.closed.copy()
    closed[open_parts] = False
    cut_scene = replace(scene, vertices=V2, faces=all_faces, face_index=all_index, part=all_part, closed=closed,
                        flip=all_flip, vertex_id=vid2)
    cap_faces = np.nonzero(is_cap)[0]
    outline, outline_faces, outline_part = _outline(cut_scene, cap_faces, s2)
    return cut_scene, Cut(plane=plane, cap_faces=cap_faces, cap_part=all_part[cap_faces], outline=outline,
                          outline_faces=outline_faces, outline_part=outline_part, cap_area=areas)


def _split_faces(F: Ints, sf: Floats, idx: Ints, point_of: dict[tuple[int, int], int]) -> tuple[Ints, Ints]:
    """The kept pieces of the faces `idx` the plane crosses, as triangles wound like their
    face (a fan over the kept polygon: its corners on the kept side or on the plane, and the
    cut points of its crossing edges, in the face's order), and the face of each piece."""
    out: list[list[int]] = []
    owner: list[int] = []
    for f in idx.tolist():  # (a Python loop over the cut faces only: they lie along one curve)
        poly: list[int] = []
        for c in range(3):
            if sf[f, c] <= 0:
                poly.append(int(F[f, c]))
            nxt = (c + 1) % 3
            if (sf[f, c] < 0 < sf[f, nxt]) or (sf[f, c] > 0 > sf[f, nxt]):
                poly.append(point_of[(f, c)])
        for k in range(1, len(poly) - 1):
            out.append([poly[0], poly[k], poly[k + 1]])
            owner.append(f)
    return np.asarray(out, dtype=np.int64).reshape(-1, 3), np.asarray(owner, dtype=np.int64)


def _basis(n: Floats) -> tuple[Floats, Floats]:
    """Two unit vectors e1, e2 spanning the plane with normal n, e1 x e2 = n."""
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(helper, n)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _boundary_in_plane(vid: Ints, s: Floats, faces: Ints, part: Ints) -> tuple[Ints, Ints, Ints]:
    """The half-edges (a, b, face) of `faces` no face of the same shell (`part`: a shell
    label per face) has reversed (vertex ids merged) whose ends both lie on the plane: the
    cut edges, as the kept faces run them. (Per shell: where two shells of a part touch in
    the plane, a washer on a shank, each one's cut edges are its own.)"""
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(len(faces)), 3)
    p = np.repeat(part, 3)
    on = (s[a] == 0) & (s[b] == 0)
    key = edge_keys(p, vid[a], vid[b], len(vid))
    rev = edge_keys(p, vid[b], vid[a], len(vid))
    alone = ~is_in(rev, key)
    m = on & alone
    return a[m], b[m], face[m]


def _caps(V: Floats, vid: Ints, s: Floats, faces: Ints, part: Ints, shell: Ints, closed: Any, part_flip: Ints,
          P_orig: Ints, plane: Plane) -> tuple[Ints, Ints, Ints, Any, Floats, dict[int, float]]:
    """Cap triangles for each shell of a closed part the plane cuts (one cap per shell: shells
    that touch, a washer under a bolt head, each keep their own cut edges, so each is closed
    again by its own cap): (faces (C, 3), part (C,), shell (C,), flip (C,), vertices (grown by
    any point the triangulation adds), area per capped part)."""
    n = plane.normal
    e1, e2 = _basis(n)
    a, b, face = _boundary_in_plane(vid, s, faces, shell)
    bp = shell[face]
    cap_shell: list[Ints] = []
    caps: list[Ints] = []
    cap_part: list[Ints] = []
    cap_flip: list[Any] = []
    areas: dict[int, float] = {}
    extra: list[Floats] = []
    n_v = len(V)
    flip_of_part = np.zeros(len(closed), dtype=bool)
    flip_of_part[P_orig[part_flip]] = True
    for key in distinct(bp).tolist():
        p = int(part[face][bp == key][0])
        if not closed[p]:
            continue
        m = bp == key
        pa_, pb_ = a[m], b[m]
        xy_a = np.stack([V[pa_] @ e1, V[pa_] @ e2], axis=1)
        xy_b = np.stack([V[pb_] @ e1, V[pb_] @ e2], axis=1)
        region = _region(xy_a, xy_b)
        if region.is_empty:
            continue
        areas[p] = areas.get(p, 0.0) + float(region.area)
        lookup: dict[tuple[float, float], int] = {}
        for xy, idx in ((xy_a, pa_), (xy_b, pb_)):
            for (x, y), i in zip(xy.tolist(), idx.tolist()):
                lookup.setdefault((x, y), int(i))
        tris = shapely.get_parts(shapely.constrained_delaunay_triangles(region))
        origin = n * float(-plane.d / np.linalg.norm([plane.a, plane.b, plane.c]))
        rows = []
        for t_ in tris:
            pts = np.asarray(t_.exterior.coords)[:3]
            ids = []
            for x, y in pts.tolist():
                i = lookup.get((x, y))
                if i is None:  # a point GEOS added (where loops touch): a new vertex in the plane
                    i = n_v + len(extra)
                    extra.append(origin + x * e1 + y * e2)
                    lookup[(x, y)] = i
                ids.append(i)
            ccw = _cross2(pts) > 0
            # wound like the part: its outward normal is +n (toward the part taken away)
            want_ccw = not flip_of_part[p]
            rows.append(ids if ccw == want_ccw else [ids[0], ids[2], ids[1]])
        caps.append(np.asarray(rows, dtype=np.int64).reshape(-1, 3))
        cap_part.append(np.full(len(rows), p, dtype=np.int64))
        cap_shell.append(np.full(len(rows), key, dtype=np.int64))
        cap_flip.append(np.full(len(rows), bool(flip_of_part[p])))
    if extra:
        V = np.concatenate([V, np.asarray(extra)])
    if not caps:
        none = np.zeros(0, dtype=np.int64)
        return np.zeros((0, 3), dtype=np.int64), none, none, np.zeros(0, dtype=bool), V, areas
    return np.concatenate(caps), np.concatenate(cap_part), np.concatenate(cap_shell), np.concatenate(cap_flip), V, areas


def _shells(vid: Ints, faces: Ints, part: Ints) -> Ints:
    """A label per face: its shell, the faces of its part joined to it across shared edges
    (merged vertex ids; shells that only touch at a vertex, a washer's centre on a shank's,
    stay apart)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    m = vid[faces]
    a = m.reshape(-1)
    b = m[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(len(faces)), 3)
    key = edge_keys(np.repeat(part, 3), np.minimum(a, b), np.maximum(a, b), int(vid.max(initial=0)) + 1)
    order = np.argsort(key, kind="stable")
    ks, fs = key[order], face[order]
    same = ks[1:] == ks[:-1]
    graph = coo_matrix((np.ones(int(same.sum())), (fs[:-1][same], fs[1:][same])), shape=(len(faces), len(faces)))
    label: Ints = connected_components(graph, directed=False)[1]
    return label


def _cross2(pts: Floats) -> float:
    """Twice the signed area of the triangle pts (3, 2): positive when counter-clockwise."""
    (x0, y0), (x1, y1), (x2, y2) = pts.tolist()
    return float((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))


def _region(xy_a: Floats, xy_b: Floats) -> Any:
    """The region the segments xy_a -> xy_b enclose by the even-odd rule: the faces of their
    arrangement (shapely.polygonize) nested inside an even number of others."""
    segs = shapely.linestrings(np.stack([xy_a, xy_b], axis=1))
    faces = list(shapely.get_parts(shapely.polygonize(segs)))
    if not faces:
        return shapely.Polygon()
    outer = [shapely.Polygon(f.exterior) for f in faces]
    solid = []
    for k, f in enumerate(faces):
        inside = f.representative_point()
        depth = sum(1 for j, o in enumerate(outer) if j != k and o.contains(inside))
        if depth % 2 == 0:
            solid.append(f)
    return shapely.union_all(solid) if solid else shapely.Polygon()


def _outline(scene: Scene, cap_faces: Ints, s: Floats) -> tuple[Ints, Ints, Ints]:
    """The cut edges of the capped parts (one per merged edge, as the kept face runs it), with
    the kept face and the cap face that share it."""
    if len(cap_faces) == 0:
        z = np.zeros((0, 2), dtype=np.int64)
        return z, z, np.zeros(0, dtype=np.int64)
    is_cap = np.zeros(len(scene.faces), dtype=bool)
    is_cap[cap_faces] = True
    F, vid, P = scene.faces, scene.vertex_id, scene.part
    a = F.reshape(-1)
    b = F[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(len(F)), 3)
    p = np.repeat(P, 3)
    key = edge_keys(p, vid[a], vid[b], len(vid))
    cap_h = is_cap[face]
    side = ~cap_h & (s[a] == 0) & (s[b] == 0)
    ck, cf = key[cap_h], face[cap_h]
    order = np.argsort(ck, kind="stable")
    ck, cf = ck[order], cf[order]
    rev = edge_keys(p[side], vid[b[side]], vid[a[side]], len(vid))
    pos = np.clip(np.searchsorted(ck, rev), 0, max(len(ck) - 1, 0))
    hit = (ck[pos] == rev) if len(ck) else np.zeros(len(rev), dtype=bool)
    seg = np.stack([a[side][hit], b[side][hit]], axis=1)
    own = np.stack([face[side][hit], cf[pos][hit]], axis=1)
    return seg, own, p[side][hit]


# ------------------------------------------------------------------ lines on the page


def section_lines(scene: Scene, projected: Any, frags: Any, the_cut: Cut, style: Any,
                  line_parts: dict[str, list[int]] | None = None) -> dict[str, list[Any]]:
    """{"section": the visible pieces of the cap outline, "hatch": the hatch lines of every
    cap, clipped to its visible fragments} (page LineStrings). Given `line_parts`, each
    line's part is recorded in it under its kind."""
    out: dict[str, list[Any]] = {"hatch": [], "section": []}
    owners: dict[str, list[int]] = {"hatch": [], "section": []}
    if len(the_cut.outline):
        q0, q1, seg_part = visible_segments(scene, projected, frags, the_cut.outline, the_cut.outline_faces,
                                            the_cut.outline_part)
        out["section"], owners["section"] = chain_by_part(q0, q1, seg_part)
    regions = _cap_regions(frags, the_cut)
    variants = _hatch_variants(regions, float(style.section.hatch_spacing))
    for (p, region), (angle, factor) in zip(regions, variants):
        lines = hatch(region, angle, float(style.section.hatch_spacing) * factor)
        out["hatch"] += lines
        owners["hatch"] += [p] * len(lines)
    if line_parts is not None:
        line_parts.update(owners)
    return out


def visible_segments(scene: Scene, projected: Any, frags: Any, seg: Ints, own: Ints,
                     seg_part: Ints) -> tuple[Floats, Floats, Ints]:
    """The visible pieces (page ends q0, q1 and each piece's part) of the edges `seg` (vertex
    pairs of the scene), found as the feature lines' are (vecillus.lines: clipped in clip
    space, then every triangle's hidden interval taken away); the faces `own` (E, 2, -1 for
    none) never hide their edge."""
    e = np.repeat(np.arange(len(seg)), 2)
    f = own.reshape(-1)
    ok = f >= 0
    got = _page_segments(projected, seg, np.asarray(seg_part, dtype=np.int64), e[ok], f[ok])
    if got is None:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    p0, p1, z0, z1, part, inc_e, inc_f = got
    tri, dep = projected.tri, projected.depth
    if len(tri) == 0:
        return p0, p1, part
    planes = depth_planes(tri, dep)
    eps = depth_eps(dep)
    vis, lo, hi = _visible_pieces(scene, projected, planes, eps, p0, p1, z0, z1, inc_e, inc_f, frags.layering)
    q0, q1 = _piece_ends(p0, p1, vis, lo, hi)
    long = rows_norm(q1 - q0) > MIN_LINE_PX
    return q0[long], q1[long], part[vis[long]]


def _cap_regions(frags: Any, the_cut: Cut) -> list[tuple[int, Any]]:
    """(part, the union of the visible fragments of its cap) for each capped part that shows."""
    is_cap = np.zeros(int(max(the_cut.cap_faces.max(initial=-1), frags.ordinal.max(initial=-1))) + 1, dtype=bool)
    part_of = np.full(len(is_cap), -1, dtype=np.int64)
    is_cap[the_cut.cap_faces] = True
    part_of[the_cut.cap_faces] = the_cut.cap_part
    m = is_cap[frags.ordinal]
    out = []
    for p in distinct(part_of[frags.ordinal[m]]).tolist():
        sel = m & (part_of[frags.ordinal] == p)
        region = shapely.union_all(np.asarray(frags.geometry, dtype=object)[sel])
        if not region.is_empty and region.area > 0:
            out.append((int(p), region))
    return out


def _hatch_variants(regions: list[tuple[int, Any]], spacing: float) -> list[tuple[float, float]]:
    """A hatch variant (HATCHES) per cap region: the first that no earlier region touching it
    (within one spacing on the page) has, so neighbouring caps are hatched differently."""
    chosen: list[int] = []
    for k, (_, region) in enumerate(regions):
        taken = {chosen[j] for j in range(k) if regions[j][1].distance(region) <= spacing}
        chosen.append(next(v for v in range(len(HATCHES)) if v not in taken) if len(taken) < len(HATCHES) else 0)
    return [HATCHES[v] for v in chosen]


def hatch(region: Any, angle: float, spacing: float) -> list[Any]:
    """Parallel lines at `angle` degrees (counter-clockwise on the page, y up as seen: 45 rises
    to the right), `spacing` px apart, on a pattern fixed to the page origin, clipped to
    `region` (page px): LineStrings inside it."""
    if region.is_empty or spacing <= 0:
        return []
    t = math.radians(angle)
    d = np.array([math.cos(t), -math.sin(t)])  # along the lines (page y is down)
    nrm = np.array([-d[1], d[0]])  # across them
    x0, y0, x1, y1 = region.bounds
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    across, along = corners @ nrm, corners @ d
    k = np.arange(math.floor(across.min() / spacing), math.ceil(across.max() / spacing) + 1)
    c = k[:, None] * spacing * nrm
    a = c + (along.min() - 1.0) * d
    b = c + (along.max() + 1.0) * d
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    got = shapely.intersection(lines, region)
    parts = shapely.get_parts(got[~shapely.is_empty(got)])
    parts = parts[shapely.get_type_id(parts) == 1]
    return [g for g in parts if g.length > 0]


def line_width(style: Any, kind: str) -> float:
    """The stroke width (px) of a section line kind: the outline's or the hatch's."""
    return float(style.section.outline_width if kind == "section" else style.section.hatch_width)
