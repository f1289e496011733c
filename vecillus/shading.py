"""Shading: the paper's formulas as pure functions of unit view-space normals.

paint.py turns these into colour ramps of one scalar per face corner; they are kept here in
their direct form, which the tests check against values worked out by hand.

Gooch tone (Section 4.2). With t = (1 + l.n) / 2,
    I = t k_warm + (1 - t) k_cool,    k_cool = k_blue + alpha k_d,  k_warm = k_yellow + beta k_d
with k_blue = (0, 0, b) and k_yellow = (y, y, 0). Equation 2 as printed swaps k_cool and
k_warm; Section 4.4's two-light form (and the paper's figures, warm where the light falls)
shows warm must face the light, so that is what is implemented. Phong (Equation 1): I = k_d k_a + k_d max(0, l.n). Highlights are the
Phong specular term s = strength max(0, n.h)^exponent blended toward white: I + s (1 - I).
"""

import numpy as np


def unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def tone_parameter(normals, light):
    """t = (1 + l.n) / 2 in [0, 1]: 1 facing the light, 0 facing away."""
    return 0.5 * (1.0 + normals @ unit(np.asarray(light, dtype=np.float64)))


def cool_warm(s):
    """Equation 3: k_cool = (0, 0, b) + alpha k_d, k_warm = (y, y, 0) + beta k_d."""
    kd = np.asarray(s.color, dtype=np.float64)
    return np.array([0.0, 0.0, s.b]) + s.alpha * kd, np.array([s.y, s.y, 0.0]) + s.beta * kd


def gooch_colors(t, s):
    """Equations 2-3 (warm toward the light) for tone parameters t (N,)."""
    k_cool, k_warm = cool_warm(s)
    t = np.asarray(t, dtype=np.float64)[..., None]
    return t * k_warm + (1.0 - t) * k_cool


def phong_colors(normals, light, s):
    """Equation 1: k_d k_a + k_d max(0, l.n)."""
    kd = np.asarray(s.color, dtype=np.float64)
    ln = np.maximum(0.0, normals @ unit(np.asarray(light, dtype=np.float64)))
    return kd * s.ambient + kd * ln[:, None]


def specular(normals, view_dirs, light, h):
    """Phong highlight intensity strength * max(0, n.h)^exponent, h the half vector."""
    half = unit(unit(np.asarray(light, dtype=np.float64))[None, :] + view_dirs)
    nh = np.maximum(0.0, np.einsum("ij,ij->i", normals, half))
    return h.strength * nh ** h.exponent


def two_light_colors(normals, light, s, negative_lights=True):
    """Section 4.4's approximation with ordinary (clamped) diffuse lights on a white object.

    Lights at l and -l with intensities (k_warm - k_cool)/2 and (k_cool - k_warm)/2 over an
    ambient (k_cool + k_warm)/2; each light contributes intensity * max(0, l.n), and the sum
    is clamped to [0, 1] as a frame buffer would. Where nothing clamps it equals Equation 2
    with warm toward the light: (k_c + k_w)/2 + (k_w - k_c)/2 l.n = t k_w + (1 - t) k_c.
    """
    k_cool, k_warm = cool_warm(s)
    ln = normals @ unit(np.asarray(light, dtype=np.float64))
    ambient = (k_cool + k_warm) / 2
    front, back = (k_warm - k_cool) / 2, (k_cool - k_warm) / 2
    if not negative_lights:
        front, back = np.clip(front, 0, 1), np.clip(back, 0, 1)
    c = ambient + np.maximum(0.0, ln)[:, None] * front + np.maximum(0.0, -ln)[:, None] * back
    return np.clip(c, 0.0, 1.0)

