"""Device buffers the shading methods share: read-only copies and the output planes.

OpenCL refuses zero-size buffers, so an empty array goes up as a few zeros (the kernels
never read them: their counts are 0). Output planes are ``(3, stride)`` SoA; with Kahan
summation (``SUM_COMPENSATED``, :mod:`manylights.kernel_config`) a second set of planes
holds the compensation, and the true sum is ``total - compensation``.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

#: Elements of the stand-in for an empty array.
EMPTY_STAND_IN = 8


def read_only(dc, a: np.ndarray) -> cl.Buffer:
    """A read-only device copy of ``a`` (an empty ``a``: :data:`EMPTY_STAND_IN` zeros)."""
    a = np.ascontiguousarray(a if a.size else np.zeros(EMPTY_STAND_IN, a.dtype))
    return cl.Buffer(dc.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)


def output_planes(dc, stride: int, dtype) -> tuple[cl.Buffer, cl.Buffer]:
    """``(out, comp)``: two read-write ``(3, stride)`` planes (total and compensation)."""
    size = 3 * stride * np.dtype(dtype).itemsize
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
