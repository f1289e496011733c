"""Projection: the scene through the camera, as render triangles on the page.

Each kept face becomes one or more render triangles in page coordinates (SVG user units,
y down) with a depth per vertex, nearer = smaller. Depth is affine in page (x, y) across a
triangle (a projective map sends planes to planes): NDC z for orthographic cameras, -near/w
for perspective ones (1/w is affine in screen space and, unlike NDC z, keeps its precision
far from the camera). Faces that cross the near plane, or leave a guard band around the page,
are clipped in clip space before the divide.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from vecillus.clip import clip_halfspace, fan_triangles
from vecillus.records import frozen
from vecillus.shading import cross, unit

if TYPE_CHECKING:
    from vecillus.geom import Bools, Floats, Ints
    from vecillus.camera import Camera
    from vecillus.scene import Scene

GUARD = 4.0  # clip-space guard band: |x|, |y| <= GUARD * w, i.e. 1.5 pages beyond each edge


@frozen
class Projected:
    """A scene through a camera: clip-space vertices, view-space normals and which faces can be
    seen, and the render triangles on the page with the depths at their corners."""
    clip: np.ndarray  # (V, 4) clip-space vertices
    normals: np.ndarray  # (F, 3) unit view-space normals, oriented by winding (and scene.flip)
    front: np.ndarray  # (F,) bool: the winding normal faces the camera
    drawn: np.ndarray  # (F,) bool: face can be seen (not culled as a back face of a closed part)
    view_dirs: np.ndarray  # (F, 3) unit vectors from the face toward the eye, view space
    tri: np.ndarray  # (T, 3, 2) render triangles, page coordinates
    depth: np.ndarray  # (T, 3) depth at their corners, nearer = smaller
    tri_face: np.ndarray  # (T,) scene face (ordinal) of each render triangle
    width: float
    height: float
    perspective: bool
    near: float  # for -near/w depth
    view_rotation: np.ndarray  # 3x3 world -> view rotation
    face_page: np.ndarray  # (F, 3, 2) page positions of each face's corners (see face_whole)
    face_whole: np.ndarray  # (F,) bool: drawn and not cut by the near plane or guard band


def near_of(proj: Floats) -> float:
    """The near distance of a perspective projection matrix (OpenGL form)."""
    A, B = proj[2, 2], proj[2, 3]
    return B / (A - 1.0)


def page_xy(clip_xyw: Floats, width: float, height: float) -> Floats:
    """Clip (x, y, w) -> SVG user units: page_x = (x+1)/2 W, page_y = (1-y)/2 H."""
    w = clip_xyw[..., 2]
    x = clip_xyw[..., 0] / w
    y = clip_xyw[..., 1] / w
    return np.stack([(x + 1.0) * 0.5 * width, (1.0 - y) * 0.5 * height], axis=-1)


def depth_of(clip: Floats, perspective: bool, near: float) -> Floats:
    """Depth that is affine on the page, nearer = smaller."""
    if perspective:
        return -near / clip[..., 3]
    return clip[..., 2] / clip[..., 3]


def clip_planes(clip: Floats) -> Floats:
    """Signed distances to the near plane and the guard band, >= 0 inside; (..., 5)."""
    x, y, z, w = clip[..., 0], clip[..., 1], clip[..., 2], clip[..., 3]
    return np.stack([z + w, GUARD * w - x, GUARD * w + x, GUARD * w - y, GUARD * w + y], axis=-1)


def project(scene: Scene, camera: Camera) -> Projected:
    """The scene through the camera: a Projected with every drawn face (front-facing, or
    of an open part) as render triangles on the page.

    Vertices go to clip space (V, 4) and view space; face normals (F, 3) come from the view-space
    winding (reversed where scene.flip says the part is wound inward), and a face is `front`
    where it faces the eye. Faces wholly inside the near plane and the guard band stay one
    triangle each; faces cut by them are clipped in clip space (before the divide, so nothing
    behind the eye reaches the page) and fanned into triangles (T, 3, 2) with their depth (T, 3)
    and face (T,) (_clipped). `face_page` keeps the page corners (F, 3, 2) of the faces left whole."""
    V = scene.vertices
    Vh = np.concatenate([V, np.ones((len(V), 1))], axis=1)
    clip = Vh @ camera.mvp.T
    view = (Vh @ camera.view.T)[:, :3]
    F = scene.faces
    tv = view[F]
    n = unit(cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0]))
    n[scene.flip] *= -1
    if camera.perspective:
        to_eye = unit(-tv.mean(axis=1))
    else:
        to_eye = np.broadcast_to(np.array([0.0, 0.0, 1.0]), n.shape)
    facing = np.einsum("ij,ij->i", n, -tv[:, 0] if camera.perspective else to_eye)
    front = facing > 0
    drawn = front | ~scene.closed[scene.part]
    near = near_of(camera.proj) if camera.perspective else 0.0

    tc, tri_face, whole = _clipped(clip, F, drawn)
    with np.errstate(divide="ignore", invalid="ignore"):
        face_page = page_xy(clip[F][..., [0, 1, 3]], camera.width, camera.height)
    face_page[~whole] = 0.0
    tri = page_xy(tc[..., [0, 1, 3]], camera.width, camera.height)
    depth = depth_of(tc, camera.perspective, near)
    return Projected(clip=clip, normals=n, front=front, drawn=drawn, view_dirs=to_eye,
                     tri=tri, depth=depth, tri_face=tri_face, width=camera.width,
                     height=camera.height, perspective=camera.perspective, near=near,
                     view_rotation=camera.view[:3, :3], face_page=face_page, face_whole=whole)


def _clipped(clip: Floats, F: Ints, drawn: Bools) -> tuple[Floats, Ints, Bools]:
    """The drawn faces as clip-space triangles (T, 3, 4) with their face (T,): whole where all
    three corners are inside the near plane and the guard band, dropped where all lie outside
    one plane, else clipped by the five planes (all cut triangles at once) and fanned. Also
    the faces left whole (F,)."""
    faces = np.nonzero(drawn)[0]
    tc = clip[F[faces]]  # (T, 3, 4)
    d = clip_planes(tc)  # (T, 3, 5)
    inside = (d >= 0).all(axis=(1, 2))
    out = np.logical_and.reduce(d < 0, axis=1).any(axis=1)  # all three corners outside one plane
    keep_tc, keep_face = [tc[inside]], [faces[inside]]
    cut = ~inside & ~out
    if cut.any():
        P = tc[cut]
        cnt = np.full(len(P), 3)
        for k in range(5):  # five planes, each applied to all cut triangles at once
            P, cnt = clip_halfspace(P, cnt, clip_planes(P)[..., k])
        tris, src = fan_triangles(P, cnt)
        keep_tc.append(tris)
        keep_face.append(faces[cut][src])
    whole = np.zeros(len(F), dtype=bool)
    whole[faces[inside]] = True
    return np.concatenate(keep_tc), np.concatenate(keep_face), whole
