"""The float64 NumPy reference: ground truth for every kernel and every test.

Written for clarity and bounded memory (pixels × lights in chunks), not for speed.
Each term is a small function named exactly like its twin in ``kernels/terms.h`` (the
power: ``power.h``), so a failing comparison points at one term. The model is documented
in :mod:`manylights.conventions`.
"""

from __future__ import annotations

import numpy as np

from .conventions import PRECISIONS, SPECULARS, check_choice
from .records import GBuffer, Lights, Materials
from .shading_inputs import (
    check_shade_args,
    eye_relative_light_vectors,
    normalize_or_zero,
    squared_distance_floor,
)

#: pixels × lights evaluated at once (bounds the reference's temporary memory).
CHUNK_ELEMENTS = 1 << 20


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis."""
    return np.einsum("...k,...k->...", a, b)


def diffuse_lambert(n_dot_l: np.ndarray) -> np.ndarray:
    """Lambert: ``max(0, N·L)`` (lecture 25, "Diffuse Lighting (Lambertian)")."""
    return np.maximum(n_dot_l, 0.0)


def spec_power(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``max(0, x)^s`` with ``pow(0, 0) = 1``.

    The kernels may evaluate it as ``x^floor(s) · x^(s − floor(s))`` (``kernels/power.h``,
    ``SHININESS_FRACTION``): the same value, which float64 ``power`` gives to ~1e-16.
    """
    with np.errstate(divide="ignore"):
        return np.power(np.maximum(x, 0.0), s)


def specular_blinn_phong(n, l_dir, v_dir, n_dot_l, s):
    """Blinn-Phong: ``[N·L > 0] · max(0, N·H)^s``, ``H = normalize(L + V)``.

    The lobe is 0 where ``|L + V| = 0`` (H undefined).
    """
    h = l_dir + v_dir
    h_len = np.sqrt(dot3(h, h))
    safe = np.where(h_len > 0, h_len, 1.0)
    n_dot_h = np.where(h_len > 0, dot3(n, h) / safe, 0.0)
    lobe = np.where(h_len > 0, spec_power(n_dot_h, s), 0.0)
    return np.where(n_dot_l > 0, lobe, 0.0)


def specular_phong(n, l_dir, v_dir, n_dot_l, s):
    """Phong: ``[N·L > 0] · max(0, R·V)^s`` with ``R = 2(N·L)N − L``."""
    r = 2.0 * n_dot_l[..., None] * n - l_dir
    return np.where(n_dot_l > 0, spec_power(dot3(r, v_dir), s), 0.0)


def attenuation_none(d2: np.ndarray) -> np.ndarray:
    """The seed's model: no fall-off."""
    return np.ones_like(d2)


def attenuation_inverse_square(d2: np.ndarray, d_min: float) -> np.ndarray:
    """``1 / max(d², d_min²)`` (``d_min²`` floored at the smallest normal float64)."""
    return 1.0 / np.maximum(d2, squared_distance_floor(d_min, np.float64))


def attenuation_windowed(d2: np.ndarray, inv_radius: np.ndarray, d_min: float) -> np.ndarray:
    """``clamp(1 − (d/r)⁴, 0, 1)² / max(d², d_min²)`` (Karis 2013, finite support)."""
    ratio2 = d2 * inv_radius * inv_radius
    window = np.clip(1.0 - ratio2 * ratio2, 0.0, 1.0)
    return window * window / np.maximum(d2, squared_distance_floor(d_min, np.float64))


def _light_sum(x, n, v, cd, cs, s, lights: Lights, light_vec, specular: str) -> np.ndarray:
    """Σ over lights for a chunk of pixels; ``x`` and ``light_vec`` are eye-relative."""
    out = np.zeros(x.shape[:1] + (3,))
    rad = lights.radiance
    is_point = lights.is_point
    inv_r = None if lights.radius is None else 1.0 / lights.radius
    per_chunk = max(1, CHUNK_ELEMENTS // max(1, x.shape[0]))
    for start in range(0, len(lights), per_chunk):
        sl = slice(start, start + per_chunk)
        pt = is_point[sl]
        to_light = np.where(
            pt[None, :, None], light_vec[None, sl, :] - x[:, None, :], light_vec[None, sl, :]
        )
        d2 = dot3(to_light, to_light)
        has_dir = d2 > 0  # a point light at the shaded point adds nothing
        l_dir = to_light / np.sqrt(np.where(has_dir, d2, 1.0))[..., None]
        n_dot_l = np.where(has_dir, dot3(n[:, None, :], l_dir), 0.0)
        if lights.attenuation == "none":
            att = attenuation_none(d2)
        elif lights.attenuation == "inverse_square":
            att = attenuation_inverse_square(d2, lights.d_min)
        else:
            att = attenuation_windowed(d2, inv_r[None, sl], lights.d_min)
        att = np.where(pt[None, :], att, 1.0)  # directional lights do not attenuate
        term = cd[:, None, :] * diffuse_lambert(n_dot_l)[..., None]
        if specular != "none":
            spec_fn = specular_blinn_phong if specular == "blinn-phong" else specular_phong
            lobe = spec_fn(n[:, None, :], l_dir, v[:, None, :], n_dot_l, s[:, None])
            term = term + cs[:, None, :] * lobe[..., None]
        weight = np.where(has_dir, att, 0.0)[..., None] * rad[None, sl, :]
        out += np.sum(weight * term, axis=1)
    return out


def shade(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    ambient_light=(0, 0, 0),
    method: str = "brute",
    precision: str = "float64",
    specular: str = "blinn-phong",
    background=(0, 0, 0),
    device=None,
) -> np.ndarray:
    """Shade ``gbuffer`` in float64 NumPy; same signature and meaning as :func:`manylights.shade`.

    ``method``, ``precision`` and ``device`` are accepted for signature compatibility
    and validated, but the reference is always exact brute force in float64.

    Returns
    -------
    (H, W, 3) float64 linear radiance.

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> gb = ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=(0, 0, 1))
    >>> lights = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]], attenuation="inverse_square")
    >>> mats = ml.Materials([[0, 0, 0]], [[0.5, 0.5, 0.5]], [[0, 0, 0]], [1])
    >>> ml.reference.shade(gb, lights, mats)[0, 0]  # Cd * I / d² = 0.5 / 4
    array([0.125, 0.125, 0.125])
    """
    from .methods import names  # (the registry; the reference itself needs no device)

    check_choice("method", method, names())
    check_choice("precision", precision, PRECISIONS)
    check_choice("specular", specular, SPECULARS)
    ambient_light, background = check_shade_args(
        gbuffer, lights, materials, ambient_light, background
    )
    h, w = gbuffer.shape
    ids = gbuffer.material_id.reshape(-1)
    fg = np.flatnonzero(ids >= 0)
    out = np.empty((h * w, 3))
    out[:] = background
    x_all = gbuffer.position.reshape(-1, 3)[fg].astype(np.float64) - gbuffer.eye
    n_all = normalize_or_zero(gbuffer.normal.reshape(-1, 3)[fg].astype(np.float64))
    light_vec = eye_relative_light_vectors(lights, gbuffer.eye)
    pix_chunk = 4096
    for start in range(0, fg.size, pix_chunk):
        sl = slice(start, start + pix_chunk)
        m = ids[fg[sl]]
        x = x_all[sl]
        v = normalize_or_zero(-x)
        direct = _light_sum(
            x,
            n_all[sl],
            v,
            materials.diffuse[m],
            materials.specular[m],
            materials.shininess[m],
            lights,
            light_vec,
            specular,
        )
        out[fg[sl]] = materials.ambient[m] * ambient_light + direct
    return out.reshape(h, w, 3)
