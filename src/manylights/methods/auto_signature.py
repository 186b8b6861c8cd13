"""The signature ``method="auto"`` keeps its decisions by (:data:`.auto.DECISIONS`)."""

from __future__ import annotations

import hashlib

import numpy as np

from .protocol import ShadeRequest


def signature(request: ShadeRequest, **settings) -> str:
    """A digest of everything the decision depends on: the records' contents, the
    request's settings, the device and auto's options."""
    g, li, m = request.gbuffer, request.lights, request.materials
    h = hashlib.blake2b(digest_size=20)
    arrays = (
        g.position, g.normal, g.material_id, g.eye,
        li.position, li.color, li.intensity, li.radius,
        m.ambient, m.diffuse, m.specular, m.shininess,
        request.ambient_light, request.background,
    )  # fmt: skip
    for a in arrays:
        if a is None:
            h.update(b"None")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        if a.size:  # (a memoryview of an empty array cannot be cast)
            h.update(memoryview(a).cast("B"))
    scalars = (
        li.attenuation, li.d_min, request.precision, request.specular,
        request.launch_work, request.pixel_tile, sorted(settings.items()),
    )  # fmt: skip
    h.update(repr(scalars).encode())
    h.update(request.device.describe().encode())
    return h.hexdigest()
