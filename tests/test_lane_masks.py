"""``any_lane`` and ``all_lanes`` (kernels/real.h): the OR / AND trees that replace OpenCL's
``any`` and ``all`` in the kernels give the same answer as NumPy's on every mask pattern
tried, for each vector width and precision the kernels are built with."""

from __future__ import annotations

import warnings

import numpy as np
import pyopencl as cl
import pytest

from manylights.device.runtime import get_context, kernel_dir

MASK_KERNEL = """
#include "real.h"
__kernel void reduce(__global const real *x, __global int *out)
{
    const int g = get_global_id(0);
    const realv v = VLOAD(0, x + g * VEC);
    /* (two comparisons and their AND, as the kernels use them) */
    const maskv m = (v > ZERO) & (v < (realv)(2));
    out[3 * g] = any_lane(m);
    out[3 * g + 1] = all_lanes(m);
    out[3 * g + 2] = any_lane(v > ZERO) + 2 * all_lanes(v != ZERO);
}
"""


def reduce_on_device(x: np.ndarray, vec: int, double: bool) -> np.ndarray:
    dc = get_context()
    if double and "cl_khr_fp64" not in dc.context.devices[0].extensions:
        pytest.skip("the device has no float64")
    prog = cl.Program(dc.context, MASK_KERNEL)
    opts = [f"-DVEC={vec}", f"-DREAL_DOUBLE={int(double)}", "-I", kernel_dir()]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prog.build(options=opts)
    xs = np.ascontiguousarray(x, np.float64 if double else np.float32)
    mf = cl.mem_flags
    bx = cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=xs)
    items = xs.size // vec
    out = np.empty(3 * items, np.int32)
    bo = cl.Buffer(dc.context, mf.WRITE_ONLY, out.nbytes)
    prog.reduce(dc.queue, (items,), None, bx, bo)
    cl.enqueue_copy(dc.queue, out, bo)
    return out.reshape(items, 3)


def patterns(vec: int, rng) -> np.ndarray:
    """Work-items whose lanes hold 1 (in both comparisons), 0, -1 or 3: none, every one,
    each single lane, each single lane missing, and random mixes."""
    rows = [np.zeros(vec), np.ones(vec), np.full(vec, 3.0), np.full(vec, -1.0)]
    for k in range(vec):
        one = np.zeros(vec)
        one[k] = 1.0
        rows.append(one)
        rows.append(1.0 - one)  # every lane but k
        far = np.ones(vec)
        far[k] = 3.0  # lane k > 0 but not < 2
        rows.append(far)
    rows.extend(rng.choice([-1.0, 0.0, 1.0, 3.0], (64, vec)))
    return np.array(rows)


@pytest.mark.parametrize(("vec", "double"), [(16, False), (8, False), (4, False), (4, True)])
def test_lane_reductions_match_numpy(vec, double):
    x = patterns(vec, np.random.default_rng(vec))
    got = reduce_on_device(x.ravel(), vec, double)
    inside = (x > 0) & (x < 2)
    np.testing.assert_array_equal(got[:, 0], inside.any(axis=1))
    np.testing.assert_array_equal(got[:, 1], inside.all(axis=1))
    np.testing.assert_array_equal(got[:, 2], (x > 0).any(axis=1) + 2 * (x != 0).all(axis=1))
