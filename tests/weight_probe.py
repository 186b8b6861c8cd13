"""Run a probe kernel that writes one light-evaluation function's weights (wd, ws) for
every record at every pixel, to compare with its NumPy twin
(``test_horizon_spread.py``: ``spread_weights``; ``test_window_mixture.py``:
``mixture_weights``)."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import pyopencl as cl

from manylights.device import layout
from manylights.device.kernel_config import kernel_config
from manylights.device.layout import pack_pixel_selection
from manylights.device.runtime import get_context, kernel_dir
from manylights.methods.tree_driver import tile_index


class ProbedWeights(NamedTuple):
    """The kernel's ``wd``, ``ws`` ``(lit pixels, records)`` (float64 of its float32) and
    the lit pixels' eye-relative positions, normals, view directions ``(p, 3)`` and
    shininess ``(p,)``, as the twin takes them."""

    wd: np.ndarray
    ws: np.ndarray
    x: np.ndarray
    n: np.ndarray
    v: np.ndarray
    s: np.ndarray


#: The probe kernel (``{include}``: the header of the function probed): per work-item (VEC
#: pixels), the surface, then ``{setup}``, then for
#: every record ``r`` (``rec``; its ``extra`` row) the statement ``{call}``, which sets
#: ``wd`` and ``ws``; they are written to ``wd_out``, ``ws_out`` at row ``r``.
PROBE_SOURCE = r"""
{include}
__kernel void probe(__global const real *pos, __global const real *nrm, __global const int *mid,
                    __global const real *materials, __global const real *records,
                    __global const real *extra, const real d_min2, const int n_records,
                    const int stride,
                    __global real *wd_out, __global real *ws_out)
{
    const int base = get_global_id(0) * VEC;
    int ids[VEC];
    const surface_t p = load_surface(pos, nrm, mid, materials, stride, base, d_min2, ids);
    {setup}
    for (int r = 0; r < n_records; ++r) {
        __global const real *rec = records + r * LIGHT_STRIDE;
        realv wd, ws;
        {call};
        VSTORE(wd, 0, wd_out + r * stride + base);
        VSTORE(ws, 0, ws_out + r * stride + base);
    }
}
"""


def probe_weights(
    call, option, gb, lights, mats, records, extra, *, specular, setup="", header="lights.h"
):
    """Build :data:`PROBE_SOURCE` around ``call`` (``setup``, ``header``) with the scene's general
    float32 options and ``option``, and run it over every pixel of ``gb`` in 4×4 tiles on
    ``records`` ``(k, LIGHT_STRIDE)`` and their ``extra`` rows."""
    dc = get_context()
    cfg = kernel_config(gb, lights, mats, precision="float32", specular=specular, specialize=False)
    source = PROBE_SOURCE.replace("{include}", f'#include "{header}"')
    source = source.replace("{setup}", setup).replace("{call}", call)
    prog = cl.Program(dc.context, source)
    with warnings.catch_warnings():  # (e.g. PoCL's float16 ABI notes without AVX-512)
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prog.build(options=[*cfg.options(), option, "-I", kernel_dir()])
    index = tile_index(*gb.shape, 4)
    pix = pack_pixel_selection(gb, index, np.float32)
    mats_rec = layout.pack_materials(mats, np.zeros(3), np.float32)
    mf = cl.mem_flags

    def buf(a):
        return cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    k, stride = records.shape[0], index.size
    outs = [cl.Buffer(dc.context, mf.WRITE_ONLY, k * stride * 4) for _ in range(2)]
    inputs = (pix.position, pix.normal, pix.material_id, mats_rec,
              records.astype(np.float32), extra.astype(np.float32))  # fmt: skip
    cl.Kernel(prog, "probe")(
        dc.queue, (stride // cfg.vec,), None, *[buf(np.ascontiguousarray(a)) for a in inputs],
        np.float32(lights.d_min**2), np.int32(k), np.int32(stride), *outs,
    )  # fmt: skip
    got = [np.empty((k, stride), np.float32) for _ in range(2)]
    for host, dev in zip(got, outs, strict=True):
        cl.enqueue_copy(dc.queue, host, dev)
    lit = (index >= 0) & (pix.material_id >= 0)
    x = np.c_[pix.position[0], pix.position[1], pix.position[2]][lit].astype(np.float64)
    n = np.c_[pix.normal[0], pix.normal[1], pix.normal[2]][lit].astype(np.float64)
    v = -x / np.linalg.norm(x, axis=1, keepdims=True)
    s = mats.shininess[pix.material_id[lit]]
    wd, ws = (g[:, lit].T.astype(np.float64) for g in got)
    return ProbedWeights(wd, ws, x, n, v, s)
