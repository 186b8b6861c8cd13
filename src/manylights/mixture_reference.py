"""The float64 NumPy twin of windowed virtual lights' window mixtures (``kernels/lights.h``
``mixture_weights``, ``kernels/terms.h`` ``window_factor``, ``window_second_order``).

A virtual light standing for a light-tree node of windowed lights sits at the node's
centroid ``c`` with the node's summed radiance. The window of one light,
``W = clamp(1 − q², 0, 1)²`` with ``q = d²/r²`` (Karis 2013), cuts it off at its own
radius, so the node needs a radius. One radius per node was biased (+5 … +11 %,
``benchmarks/results/heldout_1080p_s10.md``), and the tree's representative's (drawn with
probability proportional to intensity: unbiased) noisy. The row shades the mixture
``(1 − f) W(r_a) + f W(r_b)``: for internal nodes ``f = 1/2`` and ``r_a``, ``r_b`` the
two points of a quadrature of the node's intensity-weighted log-radius distribution
(:func:`manylights.methods.virtual_lights.radius_points`).

Lights spread about ``c`` see a window averaged over their offsets, and ``W`` is convex
near its edge, so the centroid alone comes out low. To second order, with the isotropic
part ``σ² = tr C / 3`` of the node's covariance ``C`` (:mod:`manylights.lighttree_spread`)
and the diffuse ``g = N·t / d³`` harmonic (``∇²g = 0``):

    E[W g] ≈ W g + σ²/2 · ∇²(W g) = g · (W + κ q (5q² − 1)),   κ = 4σ²/r²,

inside the window (``q < 1``); beyond it ``W`` (0); never below 0. Each function is named
like its kernel twin.
"""

from __future__ import annotations

import numpy as np

from .device import layout
from .reference import attenuation_inverse_square, dot3, specular_blinn_phong, specular_phong


def window_factor(d2: np.ndarray, inv_radius: np.ndarray) -> np.ndarray:
    """``clamp(1 − q², 0, 1)²``, ``q = d² / r²``: one windowed light's window."""
    q = d2 * inv_radius * inv_radius
    window = np.clip(1.0 - q * q, 0.0, 1.0)
    return window * window


def window_second_order(d2: np.ndarray, inv_radius: np.ndarray, curvature) -> np.ndarray:
    """The window of lights spread about the point at ``d²``, to second order (module
    docstring): ``max(0, W + κ q (5q² − 1))`` inside the window, ``W`` beyond it;
    ``curvature`` is ``κ = 4σ²/r²``.

    Examples
    --------
    >>> import numpy as np
    >>> window_second_order(np.array([0.0, 0.81, 4.0]), 1.0, 0.01).round(4).tolist()
    [1.0, 0.1367, 0.0]
    """
    q = d2 * inv_radius * inv_radius
    term = np.where(q < 1.0, curvature * q * (5.0 * q * q - 1.0), 0.0)
    return np.maximum(window_factor(d2, inv_radius) + term, 0.0)


def mixture_weights(x, n, v, s, records, mixture, *, d_min, specular="blinn-phong"):
    """``(wd, ws)``, each ``(pixels, records)``: unit-radiance weights of windowed light
    records ``(k, LIGHT_STRIDE)`` with their mixture rows ``(k, MIXTURE_STRIDE)``
    (``kernels/layout.h``) at eye-relative pixels ``x``, normals ``n``, view directions
    ``v`` ``(p, 3)`` of shininess ``s`` ``(p,)``; ``specular``: ``"blinn-phong"``,
    ``"phong"`` or ``"none"``."""
    x, n, v = (np.asarray(a, np.float64) for a in (x, n, v))
    rec, mix = np.asarray(records, np.float64), np.asarray(mixture, np.float64)
    t = rec[None, :, layout.LIGHT_X : layout.LIGHT_Z + 1] - x[:, None, :]
    d2 = dot3(t, t)
    has_dir = d2 > 0
    l_dir = t / np.sqrt(np.where(has_dir, d2, 1.0))[..., None]
    n_dot_l = np.where(has_dir, dot3(n[:, None, :], l_dir), 0.0)
    wa = window_second_order(
        d2, rec[None, :, layout.LIGHT_INV_RADIUS], mix[None, :, layout.MIXTURE_CURVATURE_A]
    )
    wb = window_second_order(
        d2, mix[None, :, layout.MIXTURE_INV_RADIUS_B], mix[None, :, layout.MIXTURE_CURVATURE_B]
    )
    f = mix[None, :, layout.MIXTURE_FRACTION_B]
    att = (wa + f * (wb - wa)) * attenuation_inverse_square(d2, d_min)
    wd = att * np.maximum(n_dot_l, 0.0)
    if specular == "none":
        return wd, np.zeros_like(wd)
    lobes = {"blinn-phong": specular_blinn_phong, "phong": specular_phong}
    if specular not in lobes:
        raise ValueError(f"specular must be 'blinn-phong', 'phong' or 'none', got {specular!r}")
    lobe = lobes[specular](n[:, None, :], l_dir, v[:, None, :], n_dot_l, s[:, None])
    return wd, att * lobe
