"""The paper's shading equations in their direct form: the oracle the models' ramps are held to.

numpy only, never imports vecillus: each function is one equation of Gooch et al. (1998),
written from the paper, of unit view-space normals (N, 3) and a style's settings `s` (its
shading, highlight or metal section, read by attribute).

Gooch tone (Section 4.2). With t = (1 + l.n) / 2,
    I = t k_warm + (1 - t) k_cool,    k_cool = k_blue + alpha k_d,  k_warm = k_yellow + beta k_d
with k_blue = (0, 0, b) and k_yellow = (y, y, 0). Equation 2 as printed swaps k_cool and
k_warm; Section 4.4's two-light form (and the paper's figures, warm where the light falls)
shows warm must face the light, so that is the oracle. Phong (Equation 1):
I = k_d k_a + k_d max(0, l.n). Highlights are the Phong specular term
s = strength max(0, n.h)^exponent, h the half vector of the light and the view direction.
"""

import numpy as np


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def tone_parameter(normals, light):
    """t = (1 + l.n) / 2 in [0, 1]: 1 facing the light, 0 facing away."""
    return 0.5 * (1.0 + np.asarray(normals, dtype=np.float64) @ _unit(light))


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
    ln = np.maximum(0.0, np.asarray(normals, dtype=np.float64) @ _unit(light))
    return kd * s.ambient + kd * ln[:, None]


def specular(normals, view_dirs, light, h):
    """Phong highlight intensity strength * max(0, n.h)^exponent, h the half vector."""
    half = _unit(_unit(light)[None, :] + view_dirs)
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
    ln = np.asarray(normals, dtype=np.float64) @ _unit(light)
    ambient = (k_cool + k_warm) / 2
    front, back = (k_warm - k_cool) / 2, (k_cool - k_warm) / 2
    if not negative_lights:
        front, back = np.clip(front, 0, 1), np.clip(back, 0, 1)
    c = ambient + np.maximum(0.0, ln)[:, None] * front + np.maximum(0.0, -ln)[:, None] * back
    return np.clip(c, 0.0, 1.0)


def constant_colors(normals, s):
    """The constant model: k_d at every normal."""
    return np.broadcast_to(np.asarray(s.color, dtype=np.float64), (len(normals), 3))


def metal_colors(normals, across, light, m):
    """Section 4.3 for a streak axis seen across `across` (unit, view space): s = (1 + n.b)/2,
    N stripes of intensities drawn uniformly from [low, high] by numpy's generator seeded
    with `seed`, centred at (k + 1/2)/N, the stripe nearest the light's own s white, linear
    between centres and constant beyond the outer ones (grey; `warm` = 0)."""
    s = 0.5 * (1.0 + np.asarray(normals, dtype=np.float64) @ _unit(across))
    centres = (np.arange(m.stripes) + 0.5) / m.stripes
    intensity = np.random.default_rng(m.seed).uniform(m.low, m.high, m.stripes)
    intensity[np.argmin(np.abs(centres - 0.5 * (1.0 + _unit(light) @ _unit(across))))] = 1.0
    return np.repeat(np.interp(s, centres, intensity)[:, None], 3, axis=1)
