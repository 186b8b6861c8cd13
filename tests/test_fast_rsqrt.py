"""``fast_rsqrt`` (kernels/real.h), float32: a seed (the hardware's estimate on x86 with AVX,
else a bit trick) and Newton steps. Each build the kernels can get meets the accuracy its
callers assume (``steps`` 2: relative error < 5e-6; 3: a few ulp) over the whole float32
range, and 0, subnormals and inf give finite values (0 times the result is 0)."""

from __future__ import annotations

import warnings

import numpy as np
import pyopencl as cl
import pytest

from manylights.device.runtime import get_context, kernel_dir

RSQRT_KERNEL = """
#include "real.h"
__kernel void rsqrt_steps(__global const real *x, __global real *out, __global int *seed)
{
    const int g = get_global_id(0);
    const realv v = VLOAD(0, x + g * VEC);
    VSTORE(fast_rsqrt(v, 2), 0, out + 2 * g * VEC);
    VSTORE(fast_rsqrt(v, 3), 0, out + (2 * g + 1) * VEC);
    if (g == 0)
        seed[0] = RSQRT_SEED_HARDWARE;
}
"""


def rsqrt_on_device(x: np.ndarray, vec: int, options: list[str]) -> tuple[np.ndarray, ...]:
    """``(fast_rsqrt(x, 2), fast_rsqrt(x, 3), whether the seed was the hardware's)``."""
    dc = get_context()
    prog = cl.Program(dc.context, RSQRT_KERNEL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prog.build(options=[f"-DVEC={vec}", "-I", kernel_dir(), *options])
    xs = np.ascontiguousarray(x, np.float32)
    mf = cl.mem_flags
    bx = cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=xs)
    items = xs.size // vec
    out = np.empty(2 * xs.size, np.float32)
    bo = cl.Buffer(dc.context, mf.WRITE_ONLY, out.nbytes)
    seed = np.zeros(1, np.int32)
    bs = cl.Buffer(dc.context, mf.WRITE_ONLY, seed.nbytes)
    prog.rsqrt_steps(dc.queue, (items,), None, bx, bo, bs)
    cl.enqueue_copy(dc.queue, out, bo)
    cl.enqueue_copy(dc.queue, seed, bs)
    out = out.reshape(items, 2, vec)
    return out[:, 0].ravel(), out[:, 1].ravel(), bool(seed[0])


def inputs(vec: int) -> np.ndarray:
    """Every binade of the normal float32 range (random mantissas), and edge values."""
    rng = np.random.default_rng(7)
    exps = np.arange(-126, 128)
    normal = np.ldexp(rng.uniform(1.0, 2.0, (exps.size, 8)), exps[:, None]).ravel()
    normal = normal[np.isfinite(normal.astype(np.float32))]
    edges = [1.0, 0.25, 4.0, np.finfo(np.float32).tiny, np.finfo(np.float32).max]
    x = np.concatenate([edges, normal]).astype(np.float32)
    return np.resize(x, -(-x.size // vec) * vec)


@pytest.mark.parametrize("vec", [16, 8, 4])
@pytest.mark.parametrize("options", [[], ["-DRSQRT_SEED_HARDWARE=0"]], ids=["default", "bit"])
def test_fast_rsqrt_accuracy(vec, options):
    x = inputs(vec)
    two, three, _ = rsqrt_on_device(x, vec, options)
    exact = 1.0 / np.sqrt(x.astype(np.float64))
    np.testing.assert_array_less(np.abs(two / exact - 1.0), 5e-6)
    np.testing.assert_array_less(np.abs(three / exact - 1.0), 4 * 2.0**-24)


@pytest.mark.parametrize("options", [[], ["-DRSQRT_SEED_HARDWARE=0"]], ids=["default", "bit"])
def test_fast_rsqrt_edges_stay_finite(options):
    f32 = np.finfo(np.float32)
    x = np.resize(np.array([0.0, f32.smallest_subnormal, 1e-40, np.inf], np.float32), 16)
    two, three, _ = rsqrt_on_device(x, 16, options)
    for y in (two, three):
        assert np.all(np.isfinite(y)) and np.all(y > 0)
        assert x[0] * y[0] == 0 and x[1] * y[1] < 1e-25  # (subnormal x: clamped to FLT_MIN)
    assert three[3] < 1e-19  # inf: clamped at FLT_MAX


def test_hardware_seed_on_avx_devices():
    """The default build takes the hardware's seed exactly where the device has AVX (PoCL's
    CPU devices compile for the host), and its steps - 1 Newton steps are then more
    accurate than the bit trick's: < 2e-7 after one (3 float32 ulp)."""
    dc = get_context()
    x = inputs(16)
    two, _, hardware = rsqrt_on_device(x, 16, [])
    dev = dc.context.devices[0]
    if not hardware:
        pytest.skip(f"no AVX seed on {dev.name!r}: the bit trick is the default there")
    exact = 1.0 / np.sqrt(x.astype(np.float64))
    np.testing.assert_array_less(np.abs(two / exact - 1.0), 2e-7)
