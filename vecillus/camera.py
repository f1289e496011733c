"""Cameras: view and projection matrices, named views, and fitting the model to the page.

Conventions (docs/architecture.md): world up +Z; view space x right, y up, looking down -z; OpenGL clip
space; NDC (-1,-1) is the page's bottom-left. The camera sits in direction
d = (sin az cos el, -cos az cos el, sin el) from the model's centre, so azimuth 0 is `front`
(camera on -Y) and positive azimuth turns it toward +X.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vecillus.errors import VecillusError
from vecillus.records import frozen
from vecillus.style import LENGTH_UNITS, Length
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

_UNITS = LENGTH_UNITS  # a page's units: px per unit (the style's lengths have the same)
# The units a model's coordinates may be in, for a drawing scale: px per model unit at 1:1.
MODEL_UNITS = {"mm": _UNITS["mm"], "cm": _UNITS["cm"], "m": 100 * _UNITS["cm"], "in": _UNITS["in"],
               "pt": _UNITS["pt"], "px": 1.0}


@frozen
class Page:
    """The page: its width and height in SVG user units (CSS px), and the unit they were given in."""
    width: float  # SVG user units (CSS px)
    height: float
    unit: str = "px"  # the unit the size was given in, for the SVG width/height attributes

    def attr(self, value_px: float) -> str:
        v = value_px / _UNITS[self.unit]
        return f"{v:.6g}{'' if self.unit == 'px' else self.unit}"


@frozen
class Camera:
    """A camera fitted to a page: world -> view -> clip matrices, the page size, perspective or
    orthographic, and the eye's position in the loaded mesh's coordinates."""
    view: np.ndarray  # 4x4 world -> view (includes the up-axis change)
    proj: np.ndarray  # 4x4 view -> clip, already fitted to the page
    width: float
    height: float
    perspective: bool
    eye: np.ndarray  # camera position in world (loaded mesh) coordinates
    unit: str = "px"  # the unit the page was given in

    @property
    def mvp(self):
        return self.proj @ self.view

    def to_json(self) -> dict[str, Any]:
        """The camera file `--camera-out` writes. `mvp`, `width` and `height` are the contract
        (tests/CONTRACT.md); `view`, `proj`, `eye`, `perspective` and `unit` are what
        `camera_from_json` needs to give back this camera exactly (JSON floats round-trip)."""
        def rows(m: np.ndarray) -> list[list[float]]:
            return [[float(x) for x in row] for row in m]
        return {"mvp": rows(self.mvp), "width": float(self.width), "height": float(self.height),
                "unit": self.unit, "perspective": bool(self.perspective), "view": rows(self.view),
                "proj": rows(self.proj), "eye": [float(x) for x in self.eye]}

    @property
    def page(self) -> Page:
        """The page this camera was fitted to."""
        return Page(self.width, self.height, self.unit)


CAMERA_FILE_MAX = 64 * 1024  # bytes: a camera file is about 1 kB


def camera_from_json(data: Any, source: Any) -> Camera:
    """The camera a `Camera.to_json` mapping describes; VecillusError naming `source` if not."""
    def bad(problem: str) -> VecillusError:
        return VecillusError(source, f"not a vecillus camera file: {problem}")
    if not isinstance(data, dict):
        raise bad("it must be a JSON object")
    missing = [k for k in ("view", "proj", "width", "height") if k not in data]
    if missing:
        old = " (written by an older vecillus: write it again with --camera-out)" if "mvp" in data else ""
        raise bad("it has no " + ", ".join(f"'{k}'" for k in missing) + old)

    def matrix(key: str, shape: tuple[int, ...]) -> np.ndarray:
        try:
            m = np.array(data[key], dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            m = np.zeros(0)
        if m.shape != shape or not np.isfinite(m).all():
            raise bad(f"'{key}' must be {'x'.join(map(str, shape))} finite numbers")
        return m
    view, proj = matrix("view", (4, 4)), matrix("proj", (4, 4))
    size = []
    for key in ("width", "height"):
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (1 <= v <= 1e6):
            raise bad(f"'{key}' must be a number of px from 1 to 1e6")
        size.append(float(v))
    unit = data.get("unit", "px")
    if unit not in _UNITS:
        raise bad("'unit' must be one of " + ", ".join(_UNITS))
    perspective = data.get("perspective", bool(proj[3, 2] != 0))
    if not isinstance(perspective, bool) or perspective != bool(proj[3, 2] != 0):
        raise bad("'perspective' must be true or false, as 'proj' is")
    eye = matrix("eye", (3,)) if "eye" in data else _eye_of(view)
    return Camera(view=view, proj=proj, width=size[0], height=size[1], perspective=perspective,
                  eye=eye, unit=unit)


def _eye_of(view: np.ndarray) -> np.ndarray:
    """The camera position of a view matrix (its inverse applied to the origin)."""
    inv = np.linalg.inv(view)
    return np.asarray(inv[:3, 3], dtype=np.float64)


def load_camera(path: Any) -> Camera:
    """The camera of a `--camera-out` file; one VecillusError naming the file if it is not one."""
    import json
    from pathlib import Path
    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(CAMERA_FILE_MAX + 1)
    except FileNotFoundError:
        raise VecillusError(p, "camera file not found") from None
    except IsADirectoryError:
        raise VecillusError(p, "camera file is a directory") from None
    except OSError as e:
        raise VecillusError(p, f"cannot read camera file: {e.strerror or e}") from None
    if len(raw) > CAMERA_FILE_MAX:
        raise VecillusError(p, f"not a vecillus camera file: larger than {CAMERA_FILE_MAX // 1024} kB")
    try:
        data = json.loads(raw.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise VecillusError(p, f"not a vecillus camera file: not JSON ({str(e).splitlines()[0][:80]})") from None
    return camera_from_json(data, p)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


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
                up: str = "z", margin: Any = 0.05, drawing_scale: float | None = None,
                units: str = "mm") -> Camera:
    """A camera looking at `vertices` (the mesh's own coordinates) that fits them on the page.

    The settings are those of a checked `vecillus.spec.RenderSpec` (its ranges keep the
    projection's depth precision; a distance comes with a perspective). `margin`: a
    fraction of each page side or a `vecillus.style.Length`. `drawing_scale` (orthographic
    only, as the spec checks): instead of fitting, one model unit (`units`, a MODEL_UNITS
    key) is `drawing_scale` times its length on the page, the model centred."""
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
    ppu = None if drawing_scale is None else drawing_scale * MODEL_UNITS[units]
    P = _fit(P @ V, vertices, page, margin, inside=perspective is not None and dist <= 1.01 * radius,
             per_ndc=None if ppu is None else ppu * radius) @ P
    _check_depth_range(P, near, far)
    return Camera(view=V, proj=P, width=page.width, height=page.height,
                  perspective=perspective is not None, eye=eye @ basis[:3, :3], unit=page.unit)


def _check_depth_range(P, near, far):
    """The projection must resolve depth: near < far, apart by more than rounding, and every
    entry finite. The camera ranges guarantee it for any model the loader accepts; this is the
    net under them (a model whose size over- or underflows the products of near and far)."""
    if not (np.isfinite(P).all() and 0 <= near < far and far - near > DEPTH_SPAN * far):
        raise VecillusError("camera", "the model's size and the camera distance leave no depth "
                            "precision (the projection is degenerate): scale the model or move the camera")


def _fit(mv, vertices, page, margin, inside, per_ndc=None):
    """An NDC-space scale and shift that fits the projected model into the page margins, or
    (`per_ndc`: page px per NDC unit, a drawing scale) that centres it at that scale."""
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
        if per_ndc is not None:
            k = per_ndc
        elif isinstance(margin, Length):
            room_w, room_h = W - 2 * margin.px, H - 2 * margin.px
            if room_w <= 0 or room_h <= 0:
                raise VecillusError("style", f"'page.margin' ({margin.text}) leaves no room on a "
                                    f"{page.attr(W)} x {page.attr(H)} page")
            k = min(room_w / ext[0], room_h / ext[1])
        else:  # a fraction of the page (this exact expression: the same bytes as before)
            k = min(W * (1 - 2 * margin) / ext[0], H * (1 - 2 * margin) / ext[1])
        xc, yc = (lo + hi) / 2
    a, b = 2 * k / W, 2 * k / H
    return np.array([[a, 0, 0, -a * xc], [0, b, 0, -b * yc], [0, 0, 1, 0], [0, 0, 0, 1]])
