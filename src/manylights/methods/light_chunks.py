"""Light sets too large for one device buffer, for every method: shade them in parts.

The lighting sum is linear in the lights, so a light set split in two shades as the sum of
its halves' images (the ambient term and the background once). When a method needs one
buffer that grows with the light count — the light set of tiled/clustered, the light tree
of lightcuts/stochastic — and the device cannot allocate it
(:class:`manylights.device.buffers.BufferTooLarge` with ``per_light``), :func:`run_in_chunks`
halves the light set until each part fits, and adds the parts' images in float64.

Each part keeps its method's promise, so the sum does: exact methods stay exact;
Lightcuts' bound ``error < threshold × estimate`` per part sums to the same bound; the
stochastic estimate stays unbiased. ``stats`` are the first part's, with ``shade_s``
summed over the parts and ``light_chunks`` the number of parts (1 when none was split).
Light trees of parts are not cached (a part is a new light set each call).
"""

from __future__ import annotations

import numpy as np

from ..device.buffers import BufferTooLarge
from ..records import Lights


def light_subset(lights: Lights, index: slice) -> Lights:
    """The lights ``index`` of ``lights`` (same attenuation and ``d_min``)."""
    return Lights(
        lights.position[index],
        lights.color[index],
        lights.intensity[index],
        attenuation=lights.attenuation,
        radius=None if lights.radius is None else lights.radius[index],
        d_min=lights.d_min,
    )


def run_in_chunks(run, request, options: dict):
    """``run(request, **options)``, or, if a per-light buffer does not fit, the sum over
    halves of the light set (recursively); returns ``(image, stats)``."""
    try:
        image, stats = run(request, **options)
        return image, {"light_chunks": 1, **stats}  # (auto: its chosen run's count)
    except BufferTooLarge as exc:
        if not exc.per_light or len(request.lights) < 2:
            raise
    half = len(request.lights) // 2
    first = request.derive(lights=light_subset(request.lights, slice(0, half)))
    rest = request.derive(
        lights=light_subset(request.lights, slice(half, None)), ambient_light=(0, 0, 0)
    )
    image_a, stats = run_in_chunks(run, first, options)
    image_b, stats_b = run_in_chunks(run, rest, options)
    total = image_a.astype(np.float64) + image_b
    fg = request.gbuffer.foreground
    total[~fg] = image_a[~fg]  # the background, once
    stats = {
        **stats,
        "shade_s": stats["shade_s"] + stats_b["shade_s"],
        "light_chunks": stats["light_chunks"] + stats_b["light_chunks"],
    }
    return total.astype(image_a.dtype), stats
