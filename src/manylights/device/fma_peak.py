"""The machine's FMA peak on the OpenCL device (``kernels/fma_peak.cl``).

The ceiling the benchmark puts its throughputs against: independent ``fma`` chains on
512-bit vectors (``float16``; ``double8`` for float64), counted as 2 flops per lane per fma.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pyopencl as cl

from .kernel_interface import FMA_PEAK
from .runtime import DeviceContext, get_context

#: Independent fma chains per work-item: enough to cover FMA latency × ports (4 × 2 here).
CHAINS = 12
#: Work-groups per compute unit, so every core stays busy until the end.
GROUPS_PER_UNIT = 16


def _run(dc: DeviceContext, kernel: cl.Kernel, dtype, n_items: int, iterations: int) -> float:
    out = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, n_items * np.dtype(dtype).itemsize)
    dc.queue.finish()
    t0 = time.perf_counter()
    FMA_PEAK.launch(
        dc.queue,
        kernel,
        (n_items,),
        (1,),
        dtype=dtype,
        out=out,
        iterations=iterations,
        a=0.999999,
        b=1e-6,
    )
    dc.queue.finish()
    elapsed = time.perf_counter() - t0
    result = np.empty(n_items, dtype)
    cl.enqueue_copy(dc.queue, result, out)
    if not np.all(np.isfinite(result)):  # the kernel keeps x bounded; anything else is a bug
        raise RuntimeError("fma_peak produced non-finite values")
    return elapsed


def _peak(dc: DeviceContext, double: bool, seconds: float) -> tuple[float, int, int]:
    dtype = np.float64 if double else np.float32
    lanes = 8 if double else 16
    kernel = FMA_PEAK.build(dc, (f"-DREAL_DOUBLE={int(double)}", f"-DCHAINS={CHAINS}"))
    n_items = GROUPS_PER_UNIT * max(1, dc.device.max_compute_units)
    _run(dc, kernel, dtype, n_items, 1)  # warm-up: PoCL compiles the work-group code here
    iterations = 1024
    # Calibrate: grow the launch until it takes a measurable time.
    while (elapsed := _run(dc, kernel, dtype, n_items, iterations)) < 0.02 and iterations < 2**28:
        iterations *= 4
    iterations = max(1, min(2**30, int(iterations * seconds / max(elapsed, 1e-9))))
    best = math.inf
    for _ in range(3):  # best of three: the least disturbed by other processes
        best = min(best, _run(dc, kernel, dtype, n_items, max(1, iterations // 3)))
    flops = 2.0 * lanes * CHAINS * n_items * max(1, iterations // 3)
    return flops / best / 1e9, n_items, iterations // 3


def measure_fma_peak(dc: DeviceContext | None = None, *, seconds: float = 0.5) -> dict:
    """Measure the device's FMA throughput in float32 (and float64 where it has fp64).

    Parameters
    ----------
    dc : DeviceContext, optional
        Default: :func:`manylights.device.runtime.get_context`.
    seconds : float
        Approximate total timed time per precision (split into three launches, best kept).

    Returns
    -------
    dict
        ``float32_gflops``; ``float64_gflops`` (``None`` without fp64); ``device``;
        ``chains``, ``work_items`` and ``iterations`` of the timed launches. Flops count
        2 per fma per vector lane.

    Examples
    --------
    >>> from manylights.device.fma_peak import measure_fma_peak
    >>> measure_fma_peak(seconds=0.05)["float32_gflops"] > 0  # doctest: +SKIP
    True
    """
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"seconds must be a finite number > 0, got {seconds!r}")
    dc = dc or get_context()
    f32, n_items, iters = _peak(dc, False, seconds)
    f64 = _peak(dc, True, seconds)[0] if dc.has_fp64 else None
    return {
        "float32_gflops": f32,
        "float64_gflops": f64,
        "device": dc.describe(),
        "chains": CHAINS,
        "work_items": n_items,
        "iterations": iters,
    }
