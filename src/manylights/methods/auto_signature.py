"""The signature ``method="auto"`` keeps its decisions by (:data:`.auto.DECISIONS`), and a
cheap fingerprint of it.

The signature digests every array in full (SHA-256, ~1.3 GB/s here: ~0.1 s at 1080p with
1e6 lights). A call whose fingerprint (shapes, scalars and a strided sample of each
array) matches no decision kept cannot have a decision kept, so :func:`signature_later`
computes its signature on a second thread while auto chooses (``hashlib`` releases the
GIL on large buffers) and the choice does not wait for it.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from .protocol import ShadeRequest

#: Elements of each array the fingerprint samples (evenly strided).
FINGERPRINT_SAMPLE = 4096
_POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="manylights-auto-signature")


def _arrays(request: ShadeRequest) -> tuple:
    g, li, m = request.gbuffer, request.lights, request.materials
    return (
        g.position, g.normal, g.material_id, g.eye,
        li.position, li.color, li.intensity, li.radius,
        m.ambient, m.diffuse, m.specular, m.shininess,
        request.ambient_light, request.background,
    )  # fmt: skip


def _scalars(request: ShadeRequest, settings: dict) -> bytes:
    li = request.lights
    scalars = (
        li.attenuation, li.d_min, request.precision, request.specular,
        request.launch_work, request.pixel_tile, sorted(settings.items()),
    )  # fmt: skip
    return repr(scalars).encode() + request.device.describe().encode()


def signature(request: ShadeRequest, **settings) -> str:
    """A digest of everything the decision depends on: the records' contents, the
    request's settings, the device and auto's options."""
    h = hashlib.sha256()  # (SHA-NI: ~2.4x blake2b here)
    for a in _arrays(request):
        if a is None:
            h.update(b"None")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        if a.size:  # (a memoryview of an empty array cannot be cast)
            h.update(memoryview(a).cast("B"))
    h.update(_scalars(request, settings))
    return h.hexdigest()


def fingerprint(request: ShadeRequest, **settings) -> str:
    """A digest of the shapes, the scalars and :data:`FINGERPRINT_SAMPLE` evenly strided
    elements of each array: equal signatures have equal fingerprints."""
    h = hashlib.sha256()
    for a in _arrays(request):
        if a is None:
            h.update(b"None")
            continue
        flat = np.asarray(a).reshape(-1)
        h.update(f"{flat.dtype.str}{np.shape(a)}".encode())
        step = max(1, flat.size // FINGERPRINT_SAMPLE)
        h.update(np.ascontiguousarray(flat[::step]).tobytes())
    h.update(_scalars(request, settings))
    return h.hexdigest()


def signature_later(request: ShadeRequest, **settings) -> Future:
    """:func:`signature` on a second thread (its ``result()`` is the digest)."""
    return _POOL.submit(signature, request, **settings)
