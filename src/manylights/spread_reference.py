"""The float64 NumPy twin of the spread shading of virtual lights (``kernels/lights.h``
``spread_weights``, ``kernels/terms.h`` ``horizon_lit``, ``horizon_mean``).

A virtual light standing for a light-tree node sits at the node's centroid ``c`` with the
node's summed radiance and its position covariance ``C``
(:mod:`manylights.lighttree_spread`). At a shaded point ``x`` with normal ``N`` the
node's offsets above the tangent plane, ``z = N·(p − x)``, have mean ``m = N·(c − x)`` and
variance ``Nᵀ C N``; taken as uniform on ``[m − a, m + a]``, ``a = sqrt(3 Nᵀ C N)``, with
``a`` at most the room the node's box leaves about ``m`` along ``N`` (so that a node
wholly on one side of the plane is shaded as one light there):

    wd = att(d) · horizon_mean(m, a) / d,   ws = att(d) · horizon_lit(m, a) · lobe(L),

with ``d = |c − x|`` and ``L = (c − x) / d``. ``C = 0`` gives the plain point light.
Each function is named like its kernel twin.
"""

from __future__ import annotations

import numpy as np

from .device import layout
from .lighttree_spread import COV_PAIRS
from .reference import (
    attenuation_inverse_square,
    attenuation_none,
    attenuation_windowed,
    dot3,
    spec_power,
    specular_blinn_phong,
)


def horizon_lit(m: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``P(z > 0) = clamp((m + a) / (2a), 0, 1)``; ``[m > 0]`` where ``a = 0``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip((m + a) / (2 * a), 0.0, 1.0)
    return np.where(a > 0, u, (m > 0).astype(np.float64))


def horizon_mean(m: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``E[max(0, z)] = a u² + max(0, m − a)`` with ``u = horizon_lit(m, a)``: the
    smoothed ``max(0, m)`` (``(m + a)² / (4a)`` where ``|m| < a``)."""
    u = horizon_lit(m, a)
    return a * u * u + np.maximum(m - a, 0.0)


def spread_across(n: np.ndarray, records: np.ndarray) -> np.ndarray:
    """``(pixels, records)``: the spread ``a`` of each spread record's lights across the
    tangent planes of unit normals ``n`` ``(p, 3)``: ``sqrt(3 Nᵀ C N)``, at most the room
    the record's box leaves about its centroid along ``N`` (``kernels/lights.h``
    ``spread_horizon``)."""
    rec = np.asarray(records, np.float64)
    quad = np.zeros((n.shape[0], rec.shape[0]))
    for k, (i, j) in enumerate(COV_PAIRS):
        factor = 1.0 if i == j else 2.0
        quad += factor * n[:, None, i] * n[:, None, j] * rec[None, :, layout.LIGHT_COV_XX + k]
    box_offset = rec[None, :, layout.LIGHT_BOX_DX : layout.LIGHT_BOX_DZ + 1]
    half = rec[None, :, layout.LIGHT_BOX_HX : layout.LIGHT_BOX_HZ + 1]
    extent = dot3(np.abs(n)[:, None, :], half)
    room = np.maximum(extent - np.abs(dot3(n[:, None, :], box_offset)), 0.0)
    return np.minimum(np.sqrt(3.0 * np.maximum(quad, 0.0)), room)


def spread_weights(x, n, v, s, records, *, attenuation, d_min, specular="blinn-phong"):
    """``(wd, ws)``, each ``(pixels, records)``: unit-radiance weights of virtual lights
    given as spread records ``(k, LIGHT_SPREAD_STRIDE)`` (``kernels/layout.h``: eye-relative
    position, 1/radius, covariance, box offset and half extents) at eye-relative pixels
    ``x``, normals ``n``, view directions ``v`` ``(p, 3)`` of shininess ``s`` ``(p,)``.

    Examples
    --------
    >>> import numpy as np
    >>> from manylights.device import layout
    >>> x, n, v = np.zeros((1, 3)), np.array([[0.0, 0, 1]]), np.array([[0.0, 0, 1]])
    >>> rec = np.zeros((2, layout.LIGHT_SPREAD_STRIDE)); rec[:, layout.LIGHT_X] = 1.0
    >>> rec[1, layout.LIGHT_COV_ZZ] = 0.01; rec[1, layout.LIGHT_BOX_HZ] = 0.5
    >>> wd, ws = spread_weights(x, n, v, np.ones(1), rec, attenuation="none", d_min=0.0)
    >>> wd.round(4).tolist()  # on the horizon: 0 for one light, a/4 for the cluster
    [[0.0, 0.0433]]
    """
    x, n, v = (np.asarray(a, np.float64) for a in (x, n, v))
    rec = np.asarray(records, np.float64)
    t = rec[None, :, layout.LIGHT_X : layout.LIGHT_Z + 1] - x[:, None, :]
    d2 = dot3(t, t)
    has_dir = d2 > 0
    d = np.sqrt(np.where(has_dir, d2, 1.0))
    l_dir = t / d[..., None]
    m = dot3(n[:, None, :], t)
    a = spread_across(n, rec)
    if attenuation == "none":
        att = attenuation_none(d2)
    elif attenuation == "inverse_square":
        att = attenuation_inverse_square(d2, d_min)
    else:
        att = attenuation_windowed(d2, rec[None, :, layout.LIGHT_INV_RADIUS], d_min)
    att = np.where(has_dir, att, 0.0)
    wd = att * horizon_mean(m, a) / d
    if specular == "none":
        return wd, np.zeros_like(wd)
    if specular == "blinn-phong":  # (the gate open: the lobe alone, gated by horizon_lit)
        gate = np.ones_like(m)
        lobe = specular_blinn_phong(n[:, None, :], l_dir, v[:, None, :], gate, s[:, None])
    else:  # Phong's lobe max(0, R.V)^s, R = 2(N.L)N - L, ungated
        r = 2.0 * (m / d)[..., None] * n[:, None, :] - l_dir
        lobe = spec_power(dot3(r, v[:, None, :]), s[:, None])
    return wd, att * horizon_lit(m, a) * lobe
