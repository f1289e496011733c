"""Acceptance tests: vecillus's exact visibility checked against an independent z-buffer.

Every case renders a mesh made here with trimesh, through the CLI (`--face-ids`, the camera
written with `--camera-out`) and through the Python API (lines, fragments), and compares with
tests/support/reference.py, which knows only the contract (tests/CONTRACT.md) and the conventions of
docs/architecture.md.

  face ids   the --face-ids SVG rasterised by cairosvg (crispEdges: no anti-aliasing), the
             colour decoded to a face index, compared with the reference z-buffer built from
             the JSON mvp.  A pixel is wrong only if our id is none of the reference ids in its
             3x3 neighbourhood (background counts as an id).  Wrong < 0.5 % of covered pixels.
  lines      precision (our line length within 1.5 px of a visible reference sample) and
             recall (visible reference samples within 1.5 px of our lines) both >= 0.99.
  fragments  pairwise overlap of fragments of different faces < 1e-9 of the page area; the
             fragments, rasterised at pixel centres, cover the reference region and carry the
             reference face ids (same 3x3 rule, < 0.5 %).
  seams      anti-aliased renders of a smooth sphere and a cube without lines show no pixel on
             a shared edge that is lighter or darker than both faces beside it; the same
             detector does find seams once the seam-closing strokes are stripped.

Numbers are printed (run with -s to see them) as `METRIC <case> <name> <value>`.
"""

from __future__ import annotations

import json
import os
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh

from tests.support import reference as R
from tests.support import bench
from tests.support.compare import (decode_face_ids, fragment_overlap_area, id_disagreement,
                                   line_metrics, load_ref_mesh, rasterize_fragments, svg_to_rgba)
from tests.support.helpers import CAD_MODELS, cli_in_fork

pytestmark = pytest.mark.slow

SIZE = (400, 400)
FACE_ID_MAX_WRONG = 0.005
LINE_MIN_PRECISION = 0.99
LINE_MIN_RECALL = 0.99
OVERLAP_MAX_FRACTION = 1e-9
SEAM_THRESHOLD = 8.0  # /255, in some channel

METRICS: dict = {}


def metric(case, name, value):
    METRICS.setdefault(case, {})[name] = value
    print(f"METRIC {case} {name} {value}")


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    out = os.environ.get("VECILLUS_ACCEPTANCE_REPORT")
    if out:
        Path(out).write_text(json.dumps(METRICS, indent=1, default=float))
    if METRICS:
        print("\nacceptance metrics:")
        for case, vals in METRICS.items():
            print("  " + case + ": " + ", ".join(
                f"{k}={v:.5g}" if isinstance(v, float) else f"{k}={v}" for k, v in vals.items()))


# ----------------------------------------------------------------------------- meshes

def _torus(minor=0.3):
    return trimesh.creation.torus(1.0, minor)


def _two_tori():
    """Two linked tori (a Hopf link): centre lines 1 apart, tubes 0.25 thick, no contact."""
    a = trimesh.creation.torus(1.0, 0.25)
    b = trimesh.creation.torus(1.0, 0.25)
    b.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    b.apply_translation([1.0, 0.0, 0.0])
    return a, b


def _open_box():
    """A 2x2x2 box without its top (+z) and front (-y) walls: from iso you look inside."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 1.4))
    n = box.face_normals
    keep = ~((n[:, 2] > 0.5) | (n[:, 1] < -0.5))
    return trimesh.Trimesh(box.vertices, box.faces[keep], process=False)


def _bowl():
    """The lower half of an icosphere: open, seen from above its inside shows."""
    s = trimesh.creation.icosphere(subdivisions=3)
    keep = s.triangles_center[:, 2] < 0
    m = trimesh.Trimesh(s.vertices, s.faces[keep], process=False)
    m.remove_unreferenced_vertices()
    return m


def write_mesh(name, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if name == "torus":
        p = folder / "torus.stl"
        _torus().export(p)
    elif name == "two_tori_stl":
        p = folder / "two_tori.stl"
        trimesh.util.concatenate(list(_two_tori())).export(p)
    elif name == "two_tori_glb":
        p = folder / "two_tori.glb"
        a, b = _two_tori()
        sc = trimesh.Scene()
        sc.add_geometry(a, geom_name="ring_a", node_name="ring_a")
        sc.add_geometry(b, geom_name="ring_b", node_name="ring_b")
        sc.export(p)
    elif name == "cube":
        p = folder / "cube.stl"
        trimesh.creation.box(extents=(2.0, 2.0, 2.0)).export(p)
    elif name == "open_box":
        p = folder / "open_box.ply"
        _open_box().export(p)
    elif name == "bowl":
        p = folder / "bowl.ply"
        _bowl().export(p)
    elif name == "sphere":
        p = folder / "sphere.ply"
        trimesh.creation.icosphere(subdivisions=3).export(p)
    elif name in CAD_FILES:  # real CAD exports: slivers, fans, hidden interiors
        p = CAD_MODELS / f"{name}.STL"
    elif name == "drilled_plate":
        p = folder / "drilled_plate.stl"
        trimesh.Trimesh(*bench.load("models").plate_with_holes(12000), process=False).export(p)
    elif name == "scan_shell":
        p = folder / "scan_shell.ply"
        trimesh.Trimesh(*bench.load("models").scan_shell(40000), process=False).export(p)
    elif name == "stacked_plates":
        p = folder / "stacked_plates.stl"
        _stacked_plates(80).export(p)
    elif name == "stacked_triangles":
        p = folder / "stacked_triangles.stl"
        _stacked_triangles(300).export(p)
    else:
        raise KeyError(name)
    return p


def _stacked_triangles(n, seed=5):
    """n open triangles over one spot at increasing heights, each shifted and turned a little."""
    rng = np.random.default_rng(seed)
    base = np.array([[-1.0, -0.8, 0.0], [1.0, -0.8, 0.0], [0.0, 1.0, 0.0]])
    v = []
    for k in range(n):
        a = rng.uniform(-0.1, 0.1)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        v.append(base @ R.T + [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.01 * k])
    return trimesh.Trimesh(np.concatenate(v), np.arange(3 * n).reshape(-1, 3), process=False)


def _stacked_plates(n, seed=3):
    """n thin boxes stacked with gaps, each shifted and turned a little (seeded)."""
    rng = np.random.default_rng(seed)
    parts = []
    for k in range(n):
        b = trimesh.creation.box(extents=(1.6, 1.0, 0.02))
        T = trimesh.transformations.rotation_matrix(rng.uniform(-0.05, 0.05), [0, 0, 1])
        T[:3, 3] = [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.04 * k]
        b.apply_transform(T)
        parts.append(b)
    return trimesh.util.concatenate(parts)


OPEN_CASES = {"open_box_iso", "bowl_el40", "open_box_persp50_d08"}  # must show inner (back-facing) faces
NEAR_CASES = {"open_box_persp50_d08"}  # must have faces crossing the near plane

# case -> (mesh, camera arguments shared by the CLI and the API)
CASES = {
    "torus_az20_el30": ("torus", dict(azimuth=20, elevation=30)),
    "two_tori_stl": ("two_tori_stl", dict(azimuth=20, elevation=30)),
    "two_tori_glb": ("two_tori_glb", dict(azimuth=-30, elevation=25)),
    "cube_iso": ("cube", dict(view="iso")),
    "open_box_iso": ("open_box", dict(view="iso")),
    "bowl_el40": ("bowl", dict(azimuth=20, elevation=40)),
    "torus_persp50": ("torus", dict(azimuth=20, elevation=30, perspective=50)),
    "torus_persp50_d08": ("torus", dict(azimuth=20, elevation=30, perspective=50, distance=0.8)),
    # the camera just above the open box's rim, inside its bounding sphere: the right wall
    # and its rim run from in front of the eye to behind it, so they cross the near plane
    "open_box_persp50_d08": ("open_box", dict(view="iso", perspective=50, distance=0.8)),
    # CAD exports: flat panels of slivers occlude as tiles (featuretype), and the z-pyramid
    # culls the hidden insides of the counter's holes; a deep stack is culled before any pair
    "featuretype_cad": ("featuretype", dict(azimuth=30, elevation=25)),
    "counter_cad": ("counter.unitsmm", dict(azimuth=30, elevation=25)),
    # the walls of a drilled plate's round holes, seen down the holes: clipped by the holes'
    # edges in numpy (panels.seen_through_holes)
    "drilled_plate": ("drilled_plate", dict(azimuth=30, elevation=25)),
    # an open scan-like bowl, both sides drawn: its far side behind its near side is culled
    # by the z-pyramid's sheets (cull.py), and what shows through the rim and holes is exact
    "scan_shell": ("scan_shell", dict(azimuth=30, elevation=25)),
    "stacked_plates_top": ("stacked_plates", dict(azimuth=10, elevation=70)),
    # seen along the stack, the same plates and a stack of open triangles fall into depth
    # layers, resolved front to back by halving (layers.py)
    "stacked_plates_layered": ("stacked_plates", dict(view="top")),
    "stacked_triangles_layered": ("stacked_triangles", dict(view="top")),
    # seen at a slant, the depth ranges overlap and there is no cut; the pairs' depth order
    # makes occlusion layers (layers.py), resolved front to back by halving as well
    "stacked_triangles_slant": ("stacked_triangles", dict(azimuth=30, elevation=25)),
}
CAD_FILES = {"featuretype", "counter.unitsmm"}


def cli_args(cam: dict):
    out = []
    for k in ("view", "azimuth", "elevation", "perspective", "distance"):
        if k in cam:
            out += [f"--{k}", str(cam[k])]
    return out


def size_str():
    return f"{SIZE[0]}x{SIZE[1]}"


# ----------------------------------------------------------------------------- helpers

def run_cli(args, cwd):
    """`vecillus render ARGS`, run as `python -m vecillus` runs it, in a fork of this process
    (tests/support/helpers.cli_in_fork: the checkout's package, no interpreter start-up)."""
    args = ["render", *map(str, args)]
    r = cli_in_fork(args, cwd, timeout=600)
    assert r.returncode == 0, f"vecillus {' '.join(args)} -> exit {r.returncode}\n{r.stderr}"
    return r


# ----------------------------------------------------------------------------- case fixture

class Case:
    """Lazily renders one case once per module (CLI face ids, API illustration, references)."""

    def __init__(self, name, folder: Path):
        self.name = name
        self.mesh_name, self.cam = CASES[name]
        self.folder = folder / name
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = write_mesh(self.mesh_name, self.folder)
        self.vertices, self.faces = load_ref_mesh(self.path)
        self._cache = {}

    def _get(self, key, fn):
        if key not in self._cache:
            self._cache[key] = fn()
        return self._cache[key]

    # CLI --face-ids
    def _cli(self):
        W, H = SIZE
        run_cli([self.path, "--face-ids", "--camera-out", "cam.json", "-o", "ids.svg",
                 "--size", size_str(), *cli_args(self.cam)], cwd=self.folder)
        cam = json.loads((self.folder / "cam.json").read_text())
        assert int(round(cam["width"])) == W and int(round(cam["height"])) == H, cam
        svg = (self.folder / "ids.svg").read_bytes()
        rgba = svg_to_rgba(svg, W, H)
        return dict(mvp=np.asarray(cam["mvp"], dtype=np.float64).reshape(4, 4),
                    ids=decode_face_ids(rgba), svg=svg)

    @property
    def cli(self):
        return self._get("cli", self._cli)

    def ref_raster(self, mvp):
        key = ("raster", np.asarray(mvp, dtype=np.float64).tobytes())
        return self._get(key, lambda: R.rasterize(self.vertices, self.faces, mvp, *SIZE))

    def ref_samples(self, mvp):
        key = ("samples", np.asarray(mvp, dtype=np.float64).tobytes())
        return self._get(key, lambda: R.visible_edge_samples(
            self.vertices, self.faces, mvp, *SIZE, raster=self.ref_raster(mvp)))

    # Python API (default style: gooch, lines on)
    def _api(self):
        import vecillus

        return vecillus.render(str(self.path), size=size_str(), **self.cam)

    @property
    def api(self):
        return self._get("api", self._api)


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    folder = tmp_path_factory.mktemp("acceptance")
    made = {}

    def get(name):
        if name not in made:
            made[name] = Case(name, folder)
        return made[name]

    return get


CASE_NAMES = list(CASES)


# ----------------------------------------------------------------------------- face ids

@pytest.mark.cli
@pytest.mark.parametrize("name", CASE_NAMES)
def test_face_ids_match_reference(cases, name):
    c = cases(name)
    cli = c.cli
    ref = c.ref_raster(cli["mvp"])
    ours = cli["ids"]
    assert ours.max() < len(c.faces), f"{name}: decoded id {ours.max()} >= {len(c.faces)} faces"
    frac, n_wrong, n_cov, _ = id_disagreement(ours, ref.face)
    exact = float(np.mean(ours[(ours >= 0) | (ref.face >= 0)]
                          == ref.face[(ours >= 0) | (ref.face >= 0)])) if n_cov else 1.0
    metric(name, "face_id_wrong_fraction", float(frac))
    metric(name, "face_id_wrong_pixels", n_wrong)
    metric(name, "covered_pixels", n_cov)
    metric(name, "face_id_exact_agreement", exact)
    assert n_cov > 1000, f"{name}: only {n_cov} covered pixels; is the object on the page?"
    # the case exercises what it is meant to
    clip = R.to_clip(c.vertices, cli["mvp"])
    d = (clip[:, 2] + clip[:, 3])[c.faces]
    crossing = int(((d < 0).any(axis=1) & (d >= 0).any(axis=1)).sum())
    front = R.homogeneous_facing(clip, c.faces) > 0
    back_px = int(((ref.face >= 0) & ~front[np.maximum(ref.face, 0)]).sum())
    metric(name, "faces_crossing_near_plane", crossing)
    metric(name, "back_facing_pixels", back_px)
    if name in NEAR_CASES:
        assert crossing > 0, f"{name}: no face crosses the near plane of the camera written"
    if name in OPEN_CASES:
        assert back_px > 1000, f"{name}: the inside of the open mesh hardly shows ({back_px} px)"
    assert frac < FACE_ID_MAX_WRONG, (
        f"{name}: {n_wrong} of {n_cov} covered pixels ({100 * frac:.3f} %) disagree with the "
        f"reference z-buffer (limit {100 * FACE_ID_MAX_WRONG} %); ours covers "
        f"{int((ours >= 0).sum())} px, the reference {int((ref.face >= 0).sum())} px")


# ----------------------------------------------------------------------------- lines

# the reference's visible-edge samples misjudge edges seen past sub-pixel slivers (it looks for
# occluders only among the faces its z-buffer shows near a sample), which real CAD exports are
# full of (and so is the drilled plate, its top a fan of slivers round each hole): there the
# benchmark re-checks the missed samples exactly (its R* column)
LINE_CASES = [n for n in CASE_NAMES if CASES[n][0] not in CAD_FILES | {"drilled_plate"}]


@pytest.mark.parametrize("name", LINE_CASES)
def test_lines_match_reference(cases, name):
    c = cases(name)
    ill = c.api
    W, H = int(round(ill.width)), int(round(ill.height))
    assert (W, H) == SIZE
    samples = c.ref_samples(ill.mvp)
    ref_pts = samples.points(visible=True)
    precision, recall, length = line_metrics(ill.lines, ref_pts, W, H)
    kinds = {k: len(v) for k, v in ill.lines.items()}
    metric(name, "line_precision", precision)
    metric(name, "line_recall", recall)
    metric(name, "line_length_px", length)
    metric(name, "ref_visible_samples", int(len(ref_pts)))
    metric(name, "ref_hidden_samples", int(len(samples.points(visible=False))))
    metric(name, "line_kinds", kinds)
    assert len(ref_pts) > 100, f"{name}: reference has only {len(ref_pts)} visible samples"
    assert precision >= LINE_MIN_PRECISION, (
        f"{name}: line precision {precision:.4f} < {LINE_MIN_PRECISION} "
        f"(recall {recall:.4f}, our length {length:.0f} px, kinds {kinds})")
    assert recall >= LINE_MIN_RECALL, (
        f"{name}: line recall {recall:.4f} < {LINE_MIN_RECALL} "
        f"(precision {precision:.4f}, our length {length:.0f} px, kinds {kinds})")


# ----------------------------------------------------------------------------- fragments

@pytest.mark.parametrize("name", CASE_NAMES)
def test_fragments_do_not_overlap(cases, name):
    c = cases(name)
    ill = c.api
    geoms = np.asarray(ill.fragments.geometry, dtype=object)
    face = np.asarray(ill.fragments.face)
    assert len(geoms) == len(face)
    area, n_invalid, n_pairs = fragment_overlap_area(geoms, face)
    page = float(ill.width) * float(ill.height)
    metric(name, "fragments", int(len(geoms)))
    metric(name, "overlap_area_fraction", area / page)
    metric(name, "invalid_fragments", n_invalid)
    assert area < OVERLAP_MAX_FRACTION * page, (
        f"{name}: fragments of different faces overlap by {area:.3g} px^2 in total "
        f"({area / page:.3g} of the page, limit {OVERLAP_MAX_FRACTION}); {n_pairs} candidate "
        f"pairs, {n_invalid} invalid polygons")


@pytest.mark.parametrize("name", CASE_NAMES)
def test_fragments_cover_reference(cases, name):
    c = cases(name)
    ill = c.api
    W, H = SIZE
    ref = c.ref_raster(ill.mvp)
    img = rasterize_fragments(np.asarray(ill.fragments.geometry, dtype=object),
                              ill.fragments.face, W, H)
    # covered region (union of fragments) vs the reference mask, 3x3 rule on the mask
    frac_mask, n_mask, n_cov, _ = id_disagreement(np.where(img >= 0, 0, -1),
                                                  np.where(ref.face >= 0, 0, -1))
    # and the face each fragment carries
    frac_ids, n_ids, _, _ = id_disagreement(img, ref.face)
    metric(name, "union_wrong_fraction", float(frac_mask))
    metric(name, "fragment_face_wrong_fraction", float(frac_ids))
    assert frac_mask < FACE_ID_MAX_WRONG, (
        f"{name}: union of fragments differs from the reference covered region on {n_mask} of "
        f"{n_cov} px ({100 * frac_mask:.3f} %); union {int((img >= 0).sum())} px, reference "
        f"{int((ref.face >= 0).sum())} px")
    assert frac_ids < FACE_ID_MAX_WRONG, (
        f"{name}: fragment face ids disagree with the reference on {n_ids} px "
        f"({100 * frac_ids:.3f} %)")


# ----------------------------------------------------------------------------- seams

def composite_channels(rgba: np.ndarray) -> np.ndarray:
    """(H,W,4) float: RGB composited over black, plus alpha, 0..255.  A gap between two
    fills lets the backdrop through and so shows in alpha (and darkens RGB)."""
    a = rgba[..., 3:4].astype(np.float64) / 255.0
    rgb = rgba[..., :3].astype(np.float64) * a
    return np.concatenate([rgb, a * 255.0], axis=-1)


def find_seams(rgba: np.ndarray, face: np.ndarray, threshold=SEAM_THRESHOLD, window=3):
    """Pixels on a shared edge noticeably lighter or darker than both faces beside it.

    Candidates: pixels whose 3x3 neighbourhood in the face-id image holds exactly two faces
    and no background.  Each face's colour is a least-squares plane (per channel) through
    its interior pixels (3x3 all that face) within a (2*window+1)^2 window, evaluated at the
    candidate -- local and linear, so that a face's own gradient does not count as a seam --
    or their median where too few pixels fit, or of all its interior pixels where the window
    has none.  Returns (seam mask, number of candidates)."""
    col = composite_channels(rgba)
    H, W = face.shape
    nb = R.neighbourhood_ids(face.astype(np.int64), 1, fill=-1)
    has_bg = (nb < 0).any(axis=-1)
    lo = nb.min(axis=-1)
    hi = nb.max(axis=-1)
    two = ~has_bg & (lo != hi) & ((nb == lo[..., None]) | (nb == hi[..., None])).all(axis=-1)
    interior = ~has_bg & (lo == hi)
    seam = np.zeros((H, W), dtype=bool)
    rr, cc = np.nonzero(two)
    if len(rr) == 0:
        return seam, 0

    # global medians of interior pixels per face (fallback)
    int_face = np.where(interior, face, -1)
    fi = int_face[interior]
    ci = col[interior]
    glob = {}
    if len(fi):
        order = np.argsort(fi, kind="stable")
        fs, cs = fi[order], ci[order]
        ufs, starts = np.unique(fs, return_index=True)
        for f, part in zip(ufs, np.split(cs, starts[1:])):
            glob[int(f)] = np.median(part, axis=0)

    pad_face = np.full((H + 2 * window, W + 2 * window), -1, dtype=np.int64)
    pad_face[window:window + H, window:window + W] = int_face
    pad_col = np.zeros((H + 2 * window, W + 2 * window, col.shape[-1]))
    pad_col[window:window + H, window:window + W] = col
    offs = [(dr, dc) for dr in range(-window, window + 1) for dc in range(-window, window + 1)]
    nf = np.stack([pad_face[rr + window + dr, cc + window + dc] for dr, dc in offs], axis=1)
    ncol = np.stack([pad_col[rr + window + dr, cc + window + dc] for dr, dc in offs], axis=1)
    fa, fb = lo[rr, cc], hi[rr, cc]

    def local(fx):
        m = nf == fx[:, None]
        vals = np.where(m[..., None], ncol, np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(vals, axis=1)
        missing = ~m.any(axis=1)
        for k in np.nonzero(missing)[0]:
            g = glob.get(int(fx[k]))
            med[k] = g if g is not None else np.nan
        # where the face is shaded with a gradient its colour is not locally constant:
        # fit a plane per channel to its interior pixels in the window and evaluate it at
        # the candidate (falls back to the median with too few pixels for a fit)
        dr = np.array([o[0] for o in offs], dtype=float)
        dc = np.array([o[1] for o in offs], dtype=float)
        X = np.stack([np.ones_like(dr), dr, dc], axis=1)  # (n_off, 3)
        w = m.astype(float)
        XtX = np.einsum("kn,ni,nj->kij", w, X, X)
        Xty = np.einsum("kn,ni,knc->kic", w, X, np.where(m[..., None], ncol, 0.0))
        fit = m.sum(axis=1) >= 6
        fit &= np.abs(np.linalg.det(np.where(fit[:, None, None], XtX, np.eye(3)))) > 1e-6
        if fit.any():
            coef = np.linalg.solve(XtX[fit], Xty[fit])
            med[fit] = coef[:, 0, :]
        return med

    ca, cb = local(fa), local(fb)
    judged = np.isfinite(ca).all(axis=1) & np.isfinite(cb).all(axis=1)
    c = col[rr, cc]
    lo_c = np.minimum(ca, cb) - threshold
    hi_c = np.maximum(ca, cb) + threshold
    bad = judged & ((c < lo_c) | (c > hi_c)).any(axis=1)
    seam[rr[bad], cc[bad]] = True
    return seam, int(judged.sum())


_SVG_NS = "http://www.w3.org/2000/svg"


def strip_fill_strokes(svg_text: str):
    """Remove the seam-closing strokes from the fill layer: stroke* attributes and style
    declarations on <g id="fills"> and everything in it, stroke rules in <style> sheets that
    target fills, and an explicit stroke="none".  Returns (new svg text, number of changes)."""
    ET.register_namespace("", _SVG_NS)
    ET.register_namespace("xlink", "http://www.w3.org/1999/xlink")
    root = ET.fromstring(svg_text)
    changes = 0
    stroke_decl = re.compile(r"\s*stroke[-a-z]*\s*:\s*[^;]*;?")
    fills = [el for el in root.iter() if el.get("id") == "fills"
             or "fills" in (el.get("class") or "").split()]
    for g in fills:
        for el in g.iter():
            for k in list(el.attrib):
                if k.startswith("stroke"):
                    if k == "stroke" and el.attrib[k] == "none":
                        continue
                    del el.attrib[k]
                    changes += 1
            st = el.get("style")
            if st and "stroke" in st:
                new = stroke_decl.sub("", st)
                if new != st:
                    el.set("style", new)
                    changes += 1
            el.set("stroke", "none")
    for el in root.iter(f"{{{_SVG_NS}}}style"):
        if el.text and "stroke" in el.text:
            new = re.sub(r"stroke[-a-z]*\s*:\s*[^;}]*;?", "", el.text)
            if new != el.text:
                el.text = new
                changes += 1
    return ET.tostring(root, encoding="unicode"), changes


def fragments_svg(ill) -> str:
    """Our own plain SVG of the fragments: flat colour, no strokes (seams expected)."""
    W, H = int(round(ill.width)), int(round(ill.height))
    out = [f'<svg xmlns="{_SVG_NS}" width="{W}" height="{H}" viewBox="0 0 {W} {H}">']
    for g, rgb in zip(ill.fragments.geometry, np.asarray(ill.fragments.color)):
        d = []
        for poly in shapely.get_parts(np.array([g], dtype=object)):
            if poly.geom_type != "Polygon":
                continue
            for ring in [poly.exterior, *poly.interiors]:
                xy = np.asarray(ring.coords)
                d.append("M" + " L".join(f"{x:.4f},{y:.4f}" for x, y in xy) + " Z")
        h = "".join(f"{int(round(255 * min(max(v, 0.0), 1.0))):02x}" for v in rgb)
        out.append(f'<path d="{" ".join(d)}" fill="#{h}" fill-rule="evenodd"/>')
    out.append("</svg>")
    return "\n".join(out)


SEAM_CASES = {"sphere": ("sphere", dict(view="iso")), "cube": ("cube", dict(view="iso"))}


@pytest.fixture(scope="module")
def seam_renders(tmp_path_factory):
    import vecillus

    folder = tmp_path_factory.mktemp("seams")
    made = {}

    def get(name):
        if name not in made:
            mesh, cam = SEAM_CASES[name]
            path = write_mesh(mesh, folder / name)
            ill = vecillus.render(str(path), size=size_str(),
                                  overrides={"lines.enabled": False}, **cam)
            v, f = load_ref_mesh(path)
            face = R.zbuffer(v, f, ill.mvp, *SIZE)[0]
            made[name] = (ill, face)
        return made[name]

    return get


@pytest.mark.parametrize("name", list(SEAM_CASES))
def test_no_seams(seam_renders, name):
    ill, face = seam_renders(name)
    svg = ill.to_svg()
    assert not any(ill.lines.values()), "lines.enabled=false still drew lines"
    rgba = svg_to_rgba(svg, *SIZE)
    seam, judged = find_seams(rgba, face)
    metric(f"seams_{name}", "candidates", judged)
    metric(f"seams_{name}", "seam_pixels", int(seam.sum()))
    assert judged > 100, f"{name}: only {judged} edge pixels could be judged"
    if seam.any():
        r, c = np.nonzero(seam)
        pytest.fail(f"{name}: {int(seam.sum())} seam pixels of {judged} shared-edge pixels, "
                    f"e.g. at (x, y) = {list(zip(c[:5].tolist(), r[:5].tolist()))}")


@pytest.mark.parametrize("name", list(SEAM_CASES))
def test_seam_detector_finds_seams_without_strokes(seam_renders, name):
    """The detector can fail: our own unstroked SVG of the same fragments has seams, and so
    does the library's SVG once its seam-closing strokes are stripped."""
    ill, face = seam_renders(name)
    plain = svg_to_rgba(fragments_svg(ill), *SIZE)
    seam_plain, judged = find_seams(plain, face)
    metric(f"seams_{name}", "seam_pixels_plain_svg", int(seam_plain.sum()))
    assert seam_plain.sum() > 20, (
        f"{name}: the detector found only {int(seam_plain.sum())} seam pixels in an unstroked "
        f"SVG of the fragments ({judged} judged)")

    stripped, changes = strip_fill_strokes(ill.to_svg())
    metric(f"seams_{name}", "strokes_stripped", changes)
    if changes == 0:
        pytest.skip(f"{name}: the library's fill layer has no strokes to strip "
                    "(it closes seams another way); the unstroked-SVG check above passed")
    seam_stripped, judged = find_seams(svg_to_rgba(stripped, *SIZE), face)
    metric(f"seams_{name}", "seam_pixels_stripped", int(seam_stripped.sum()))
    assert seam_stripped.sum() > 20, (
        f"{name}: stripping {changes} stroke settings from the fills left only "
        f"{int(seam_stripped.sum())} seam pixels ({judged} judged)")
