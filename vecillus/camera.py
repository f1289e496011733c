"""Cameras: view and projection matrices, named views, and fitting the model to the page.

Conventions (docs/architecture.md): world up +Z; view space x right, y up, looking down -z; OpenGL clip
space; NDC (-1,-1) is the page's bottom-left. The camera sits in direction
d = (sin az cos el, -cos az cos el, sin el) from the model's centre, so azimuth 0 is `front`
(camera on -Y) and positive azimuth turns it toward +X.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vecillus.errors import VecillusError
from vecillus.tolerances import DEPTH_SPAN, NEAR_FLOOR, TINY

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


def view_angles(view="iso", azimuth=None, elevation=None):
    """(azimuth, elevation) in degrees: the named view's, each replaced by the one given."""
    az, el = VIEWS[view]
    return (az if azimuth is None else float(azimuth)), (el if elevation is None else float(elevation))


def look_matrix(az_deg, el_deg):
    """Rotation rows (right, up, toward-camera) for the given angles, Z up."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    r = np.array([math.cos(az), math.sin(az), 0.0])
    u = np.cross(d, r)
    return np.stack([r, u / np.linalg.norm(u), d])


def make_camera(vertices: np.ndarray, page: Page, view: str = "iso", azimuth: float | None = None,
                elevation: float | None = None, perspective: float | None = None, distance: float | None = None,
                up: str = "z", margin: float = 0.05) -> Camera:
    """A camera looking at `vertices` (the mesh's own coordinates) that fits them on the page.

    The settings are those of a checked `vecillus.spec.RenderSpec` (its ranges keep the
    projection's depth precision; a distance comes with a perspective)."""
    az, el = view_angles(view, azimuth, elevation)
    basis = np.eye(4) if up == "z" else _Y_UP
    pts = vertices @ basis[:3, :3].T
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, TINY)
    R = look_matrix(az, el)
    if perspective is not None:
        half = math.radians(perspective) / 2
        dist = radius / math.sin(half) if distance is None else distance * radius
    else:
        dist = 2.0 * radius
    eye = centre + dist * R[2]
    V = np.eye(4)
    V[:3, :3] = R
    V[:3, 3] = -R @ eye
    V = V @ basis
    far = dist + 1.01 * radius
    if perspective is not None:
        near = max(dist - 1.01 * radius, NEAR_FLOOR * radius)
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
    if not (np.isfinite(P).all() and 0 <= near < far and far - near > DEPTH_SPAN * far):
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
        ext = np.maximum(hi - lo, TINY)
        k = min(W * (1 - 2 * margin) / ext[0], H * (1 - 2 * margin) / ext[1])
        xc, yc = (lo + hi) / 2
    a, b = 2 * k / W, 2 * k / H
    return np.array([[a, 0, 0, -a * xc], [0, b, 0, -b * yc], [0, 0, 1, 0], [0, 0, 0, 1]])
