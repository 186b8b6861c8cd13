"""One range policy for every method: sums that fit the output precision are computed
right; results that do not fit are refused with a ``ValueError``.

The kernels sum ``I_i·C_i·att_i·(…)`` in the output precision; near its largest value
(float32: 3.4e38) partial sums, Kahan compensations or light-tree node sums overflow to
Inf (and Inf − Inf to NaN) although the pixel's true value fits. Before a method runs,
:func:`range_scale` bounds every term and partial sum from the records alone:
``max(Ca·A) + max(1, Cd + Cs) · Σ_i max(I_i·C_i) · att_max`` (``att_max = 1 /
d_min²`` floored as the kernels floor it, 1 without attenuation). If that bound is over
``finfo.max / 2**HEADROOM_BITS``, light intensities, the ambient light and the options in
radiance units (:attr:`Method.radiance_options`) are divided by a power of two ``2**k``
that brings it under, the method runs on the scaled scene, and the image is multiplied back
by ``2**k`` in float64 — exact in binary, so values are what an unbounded float would give
up to the usual rounding. A pixel whose value still exceeds the output precision cannot be
represented: the call is refused, naming the pixel, its value and the remedies.

Scenes whose bound is in range (all ordinary ones) run unscaled, bit for bit as before;
``stats["radiance_scale"]`` reports ``2**-k`` (1.0 then). A scaled scene is a new light
set each call, so light-tree methods rebuild its tree (no cache) — only such scenes pay.
"""

from __future__ import annotations

import math

import numpy as np

from ..device.kernel_config import used_materials
from ..records import Lights
from ..shading_inputs import squared_distance_floor

#: Bits of headroom kept below the largest finite value (blocks, compensation, tree nodes).
HEADROOM_BITS = 8


def radiance_bound_log2(request, *, coarse: bool = False) -> float:
    """``log2`` of a bound of every term and partial sum of the lighting sum (``-inf``
    when everything is zero), computed without overflowing float64; see the module
    docstring. ``coarse``: ``N · max(I) · max(C)`` for the light sum (a few maxima: an
    upper bound of the exact one, cheap for millions of lights)."""
    lights, mats = request.lights, request.materials
    used = used_materials(request.gbuffer)
    if used.size == 0:
        return -math.inf
    with np.errstate(divide="ignore"):  # log2(0) = -inf: a zero factor
        ambient = np.log2(mats.ambient[used]) + np.log2(request.ambient_light)
    logs = [float(np.max(ambient))]
    if len(lights) and coarse:
        top_i, top_c = float(np.max(lights.intensity)), float(np.max(lights.color))
        per = [math.log2(top_i) + math.log2(top_c)] if top_i > 0 and top_c > 0 else []
        light_logs = [math.log2(len(lights)) + p for p in per]
    elif len(lights):
        # per light: log2 of max(I·C) as log2(I) + log2(max C) (neither product overflows)
        with np.errstate(divide="ignore"):
            per = np.log2(lights.intensity) + np.log2(np.max(lights.color, axis=1))
        top = float(np.max(per))
        light_logs = []
        if math.isfinite(top):  # (-inf: every light is dark)
            light_logs.append(top + math.log2(float(np.sum(np.exp2(per - top)))))
    else:
        light_logs = []
    for light_sum in light_logs:
        att = 0.0
        if lights.attenuation != "none":
            att = -math.log2(squared_distance_floor(lights.d_min, request.dtype))
        lobe = max(1.0, float(np.max(mats.diffuse[used] + mats.specular[used])))
        logs.append(light_sum + att + math.log2(lobe))
    return max(logs)


def range_scale(request, exponent_share: float = 1.0) -> int:
    """``k`` such that dividing intensities and ambient by ``2**k`` keeps the bound under
    ``exponent_share`` of the precision's exponent range, less :data:`HEADROOM_BITS`
    (0: no scaling needed); see :attr:`Method.exponent_share`."""
    top = math.log2(float(np.finfo(request.dtype).max)) - HEADROOM_BITS
    limit = top * exponent_share
    if radiance_bound_log2(request, coarse=True) <= limit:
        return 0  # (every ordinary scene: no exact sum needed)
    bound = radiance_bound_log2(request)
    return max(0, math.ceil(bound - limit)) if math.isfinite(bound) else 0


def scaled_request(request, k: int):
    """``request`` with light intensities and ambient light divided by ``2**k``."""
    lights = request.lights
    s = math.ldexp(1.0, -k)
    scaled = Lights(
        lights.position,
        lights.color,
        lights.intensity * s,
        attenuation=lights.attenuation,
        radius=lights.radius,
        d_min=lights.d_min,
    )
    return request.derive(lights=scaled, ambient_light=request.ambient_light * s)


def unscale_image(request, image: np.ndarray, k: int) -> np.ndarray:
    """The scaled run's ``image`` times ``2**k`` in float64, background pixels as given,
    in the output precision; ``ValueError`` if a pixel exceeds it."""
    out = np.ldexp(image.astype(np.float64), k)
    out[~request.gbuffer.foreground] = request.background
    limit = float(np.finfo(request.dtype).max)
    over = ~(np.abs(out) <= limit)
    if np.any(over):
        r, c, ch = (int(i) for i in np.argwhere(over)[0])
        value = out[r, c, ch]
        raise ValueError(
            f"the result at pixel (row {r}, column {c}) channel {ch} is {value:.3g}, beyond "
            f"the {np.dtype(request.dtype).name} range (±{limit:.3g}): use precision='float64'"
            " or scale the light intensities down"
        )
    return out.astype(request.dtype)
