"""Cameras: view and projection matrices, named views, and fitting the model to the page.

Conventions (docs/architecture.md): world up +Z; view space x right, y up, looking down -z; OpenGL clip
space; NDC (-1,-1) is the page's bottom-left. The camera sits in direction
d = (sin az cos el, -cos az cos el, sin el) from the model's centre, so azimuth 0 is `front`
(camera on -Y) and positive azimuth turns it toward +X.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass

import numpy as np

from vecillus.errors import VecillusError, option_name, option_source

# Named views as (azimuth, elevation) in degrees.
#  iso: the true isometric, camera toward (1, -1, 1): elevation atan(1/sqrt 2) = 35.264 deg.
#  dimetric: the DIN ISO 5456-3 / ISO 128-30 dimetric (axis scales 1 : 1 : 1/2, receding axis
#    at 42 deg, horizontal at 7 deg): elevation asin(1/3) = 19.471 deg, azimuth 20.705 deg.
#  trimetric: a common engineering trimetric with all three axis scales different
#    (0.90 : 0.66 : 0.87 for X, Y, Z): azimuth 30 deg, elevation 30 deg.
VIEWS = {
    "front": (0.0, 0.0),
    "right": (90.0, 0.0),
    "back": (180.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
    "iso": (45.0, math.degrees(math.atan(1 / math.sqrt(2)))),
    "dimetric": (math.degrees(math.atan(1 / math.sqrt(7))), math.degrees(math.asin(1 / 3))),
    "trimetric": (30.0, 30.0),
}

# Y-up models are turned into Z-up ones: (x, y, z) -> (x, -z, y).
_Y_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)

_UNITS = {"px": 1.0, "pt": 96.0 / 72.0, "mm": 96.0 / 25.4, "cm": 96.0 / 2.54, "in": 96.0}


@dataclass(frozen=True)
class Page:
    width: float  # SVG user units (CSS px)
    height: float
    unit: str = "px"  # the unit the size was given in, for the SVG width/height attributes

    def attr(self, value_px):
        v = value_px / _UNITS[self.unit]
        return f"{v:.6g}{'' if self.unit == 'px' else self.unit}"


def parse_size(text):
    """'800x600', '120mmx90mm', '300ptx200pt' -> Page."""
    if isinstance(text, Page):
        return text
    if isinstance(text, (tuple, list)) and len(text) == 2:
        text = f"{text[0]}x{text[1]}"
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*(px|pt|mm|cm|in)?\s*x\s*([0-9]*\.?[0-9]+)\s*(px|pt|mm|cm|in)?\s*",
                     str(text))
    if not m:
        raise VecillusError(source_of("size", text), "page size must look like 800x600, 120mmx90mm or 300ptx200pt")
    w, uw, h, uh = m.groups()
    unit = uw or uh or "px"
    if (uw or unit) != (uh or unit):
        raise VecillusError(source_of("size", text), "both page dimensions must use the same unit")
    W, H = float(w) * _UNITS[unit], float(h) * _UNITS[unit]
    if not (W >= 1 and H >= 1) or W > 1e6 or H > 1e6:
        raise VecillusError(source_of("size", text), "page must be between 1 and 1e6 px on each side")
    return Page(W, H, unit)


@dataclass(frozen=True)
class Camera:
    view: np.ndarray  # 4x4 world -> view (includes the up-axis change)
    proj: np.ndarray  # 4x4 view -> clip, already fitted to the page
    width: float
    height: float
    perspective: bool
    eye: np.ndarray  # camera position in world (loaded mesh) coordinates

    @property
    def mvp(self):
        return self.proj @ self.view

    def to_json(self):
        return {"mvp": [[float(x) for x in row] for row in self.mvp],
                "width": float(self.width), "height": float(self.height)}


# The camera's ranges: one rule for the CLI, the API, scene files, manifests and Sphinx.
FOV_MIN = 1e-3  # degrees; narrower puts the fitted camera farther than DISTANCE_MAX
FOV_MAX = 180.0  # degrees, exclusive
# Bounding radii. Beyond this a perspective picture differs from the orthographic one by
# under 2e-6 of the model (0.002 px on an 800 px page), while depths seen from there differ
# by under 2e-6 of their value: the precision the depth tests need would be gone (at 1e8
# visibility goes wrong, and at 1e16 near and far are the same float).
DISTANCE_MAX = 1e6

_RULES = {
    "azimuth": "azimuth must be a finite number of degrees",
    "elevation": "elevation must be within [-90, 90] degrees",
    "perspective": f"field of view must be at least {FOV_MIN:g} and less than {FOV_MAX:g} degrees",
    "distance": f"camera distance must be a positive number of bounding radii, at most {DISTANCE_MAX:g} "
                "(from farther, a perspective looks orthographic: leave the perspective out)",
}


def _shown(value, limit=40):
    """`value` as text for a message, cut to `limit` characters."""
    text = str(value) if isinstance(value, (str, numbers.Number)) else repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def source_of(key, value):
    """How a camera setting is named in messages, as the front end spells it: `--azimuth abc`
    on the command line, `azimuth='abc'` in Python (errors.option_source)."""
    return option_source(key, value, _shown(value))


def camera_number(key, value, source=None, prefix=""):
    """The float value of camera setting `key` (azimuth, elevation, perspective, distance).

    One rule for every front end: a real number (or numeric text) within the key's range;
    anything else, a bool, a complex number or a list included, is a VecillusError(source,
    prefix + problem). Scene files pass their own source and a prefix naming the key.
    """
    source = source_of(key, value) if source is None else source
    v = None
    if isinstance(value, (numbers.Real, str)) and not isinstance(value, bool):
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            v = None
    ok = v is not None and math.isfinite(v)
    if ok and key == "elevation":
        ok = abs(v) <= 90
    elif ok and key == "perspective":
        ok = FOV_MIN <= v < FOV_MAX
    elif ok and key == "distance":
        ok = 0 < v <= DISTANCE_MAX
    if not ok:
        raise VecillusError(source, prefix + _RULES[key])
    return v


def view_angles(view="iso", azimuth=None, elevation=None):
    if view is None:
        view = "iso"
    if not isinstance(view, str) or view not in VIEWS:
        raise VecillusError(source_of("view", view), "unknown view (allowed: " + ", ".join(VIEWS) + ")")
    az, el = VIEWS[view]
    if azimuth is not None:
        az = camera_number("azimuth", azimuth)
    if elevation is not None:
        el = camera_number("elevation", elevation)
    return az, el


def look_matrix(az_deg, el_deg):
    """Rotation rows (right, up, toward-camera) for the given angles, Z up."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    r = np.array([math.cos(az), math.sin(az), 0.0])
    u = np.cross(d, r)
    return np.stack([r, u / np.linalg.norm(u), d])


def make_camera(vertices, page, view="iso", azimuth=None, elevation=None, perspective=None,
                distance=None, up="z", margin=0.05):
    """A camera looking at `vertices` (the mesh's own coordinates) that fits them on the page."""
    if not isinstance(up, str) or up not in ("z", "y"):
        raise VecillusError(source_of("up", up), "up axis must be z or y")
    az, el = view_angles(view, azimuth, elevation)
    basis = np.eye(4) if up == "z" else _Y_UP
    pts = vertices @ basis[:3, :3].T
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-300)
    R = look_matrix(az, el)
    if perspective is not None:
        half = math.radians(camera_number("perspective", perspective)) / 2
        dist = radius / math.sin(half) if distance is None else camera_number("distance", distance) * radius
    else:
        if distance is not None:
            raise VecillusError(source_of("distance", distance),
                              f"{option_name('distance')} needs {option_name('perspective')}")
        dist = 2.0 * radius
    eye = centre + dist * R[2]
    V = np.eye(4)
    V[:3, :3] = R
    V[:3, 3] = -R @ eye
    V = V @ basis
    far = dist + 1.01 * radius
    if perspective is not None:
        near = max(dist - 1.01 * radius, 1e-3 * radius)
        f = 1.0 / math.tan(half)
        P = np.array([[f, 0, 0, 0], [0, f, 0, 0],
                      [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                      [0, 0, -1, 0]])
    else:
        near = dist - 1.01 * radius
        P = np.array([[1 / radius, 0, 0, 0], [0, 1 / radius, 0, 0],
                      [0, 0, -2 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]])
    _check_depth_range(P, near, far)
    P = _fit(P @ V, vertices, page, margin, inside=perspective is not None and dist <= 1.01 * radius) @ P
    _check_depth_range(P, near, far)
    return Camera(view=V, proj=P, width=page.width, height=page.height,
                  perspective=perspective is not None, eye=eye @ basis[:3, :3])


def _check_depth_range(P, near, far):
    """The projection must resolve depth: near < far, apart by more than rounding, and every
    entry finite. The camera ranges guarantee it for any model the loader accepts; this is the
    net under them (a model whose size over- or underflows the products of near and far)."""
    if not (np.isfinite(P).all() and 0 <= near < far and far - near > 1e-9 * far):
        raise VecillusError("camera", "the model's size and the camera distance leave no depth "
                            "precision (the projection is degenerate): scale the model or move the camera")


def _fit(mv, vertices, page, margin, inside):
    """An NDC-space scale and shift that fits the projected model into the page margins."""
    W, H = page.width, page.height
    clip = vertices @ mv[:3, :3].T + mv[:3, 3]
    w = vertices @ mv[3, :3] + mv[3, 3]
    front = (clip[:, 2] >= -w) & (w > 0)
    if inside or not front.any():
        # Camera inside the model: no fit; the field of view spans the shorter page side.
        k = min(W, H) / 2
        xc = yc = 0.0
    else:
        ndc = clip[front, :2] / w[front, None]
        lo, hi = ndc.min(axis=0), ndc.max(axis=0)
        ext = np.maximum(hi - lo, 1e-300)
        k = min(W * (1 - 2 * margin) / ext[0], H * (1 - 2 * margin) / ext[1])
        xc, yc = (lo + hi) / 2
    a, b = 2 * k / W, 2 * k / H
    return np.array([[a, 0, 0, -a * xc], [0, b, 0, -b * yc], [0, 0, 1, 0], [0, 0, 0, 1]])
