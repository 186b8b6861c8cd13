"""Device buffers the shading methods share: read-only copies and the output planes.

OpenCL refuses zero-size buffers, so an empty array goes up as a few zeros (the kernels
never read them: their counts are 0). Output planes are ``(3, stride)`` SoA; with Kahan
summation (``SUM_COMPENSATED``, :mod:`manylights.device.kernel_config`) a second set of planes
holds the compensation, and the true sum is ``total - compensation``.

Every buffer made here is checked against the device's largest allocation
(:func:`check_size`): a light set or image too large for one buffer is refused with a
``ValueError`` naming the size, the limit and what to do, not pyopencl's
``INVALID_BUFFER_SIZE``. Brute force splits light sets and pixel tiles to fit, so only
methods that need one buffer for something (a light tree, light lists) are refused.

A light tree's records and virtual-light table are the same host arrays from call to call
(cached per light set): :func:`kept_read_only` keeps their device copies too, so auto's
pilot run and the render it chooses, or frames of one light set, upload them once (0.2 s at
1e6 lights on PoCL here).
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict

import numpy as np
import pyopencl as cl

from . import runtime

#: Elements of the stand-in for an empty array.
EMPTY_STAND_IN = 8


class BufferTooLarge(ValueError):
    """One device buffer would exceed the device's largest allocation; ``per_light``: its
    size grows with the light count (a light set, a light tree), so fewer lights fit."""

    def __init__(self, message: str, *, per_light: bool) -> None:
        super().__init__(message)
        self.per_light = per_light


def check_size(dc, nbytes: int, what: str, *, per_light: bool = False) -> None:
    """:class:`BufferTooLarge` if one buffer of ``nbytes`` is over the device's largest
    allocation (``per_light``: a buffer that grows with the light count)."""
    limit = runtime.max_buffer_bytes(dc)
    if nbytes > limit:
        raise BufferTooLarge(
            f"{what} needs one device buffer of {nbytes:,} bytes, more than the largest "
            f"{dc.describe()} allocates ({limit:,} bytes, CL_DEVICE_MAX_MEM_ALLOC_SIZE): "
            "use method='brute', which splits light sets and pixels across buffers, or "
            "fewer lights or pixels",
            per_light=per_light,
        )


def read_only(
    dc, a: np.ndarray, what: str = "an input array", *, per_light: bool = False
) -> cl.Buffer:
    """A read-only device copy of ``a`` (an empty ``a``: :data:`EMPTY_STAND_IN` zeros);
    ``what`` names it in the error if it is too large (:func:`check_size`)."""
    a = np.ascontiguousarray(a if a.size else np.zeros(EMPTY_STAND_IN, a.dtype))
    check_size(dc, a.nbytes, what, per_light=per_light)
    return cl.Buffer(dc.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)


#: Device copies kept by :func:`kept_read_only`: ``(id(context), id(array))`` to
#: ``(weak reference to the array, buffer)``, least recently used first.
KEPT: OrderedDict[tuple[int, int], tuple[weakref.ref, cl.Buffer]] = OrderedDict()
#: Guards :data:`KEPT` (auto prepares its render's copies on a second thread).
KEPT_LOCK = threading.RLock()
#: Most of a device's global memory the kept copies may hold (the oldest go first).
KEPT_SHARE = 0.25


def kept_read_only(
    dc, a: np.ndarray, what: str = "an input array", *, per_light: bool = False
) -> cl.Buffer:
    """:func:`read_only` of ``a``, the device copy kept for later calls with the same
    array object while it lives. For arrays cached and never written again (a packed light
    tree, its virtual-light table): ``a`` is made read-only here, so writing to it
    afterwards raises rather than leaving a stale device copy. Kept copies hold at most
    :data:`KEPT_SHARE` of the device's global memory."""
    if not (a.size and a.flags.c_contiguous and a.flags.owndata):
        return read_only(dc, a, what, per_light=per_light)  # (a temporary or a view)
    key = (id(dc.context), id(a))
    with KEPT_LOCK:
        got = KEPT.get(key)
        if got is not None and got[0]() is a:
            KEPT.move_to_end(key)
            return got[1]
    buf = read_only(dc, a, what, per_light=per_light)
    a.flags.writeable = False
    with KEPT_LOCK:
        KEPT[key] = (weakref.ref(a, lambda _ref, key=key: _forget(key)), buf)
        limit = KEPT_SHARE * int(dc.device.global_mem_size)
        while len(KEPT) > 1 and sum(b.size for _, b in KEPT.values()) > limit:
            KEPT.popitem(last=False)
    return buf


def _forget(key) -> None:
    with KEPT_LOCK:
        KEPT.pop(key, None)


def output_planes(dc, stride: int, dtype) -> tuple[cl.Buffer, cl.Buffer]:
    """``(out, comp)``: two read-write ``(3, stride)`` planes (total and compensation)."""
    size = 3 * stride * np.dtype(dtype).itemsize
    check_size(dc, size, "the output image")
    mf = cl.mem_flags
    return cl.Buffer(dc.context, mf.READ_WRITE, size), cl.Buffer(dc.context, mf.READ_WRITE, size)


def download_planes(dc, out_buf, comp_buf, stride: int, dtype, *, compensated: bool) -> np.ndarray:
    """The ``(3, stride)`` sums of a brute-force build: ``out - comp`` (rounded in float64)
    when it kept a Kahan compensation, else ``out``."""
    planes = np.empty((3, stride), dtype=dtype)
    cl.enqueue_copy(dc.queue, planes, out_buf)
    if compensated:
        comp = np.empty_like(planes)
        cl.enqueue_copy(dc.queue, comp, comp_buf)
        planes = (planes.astype(np.float64) - comp).astype(dtype)
    return planes
