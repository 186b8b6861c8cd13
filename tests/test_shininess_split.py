"""Non-integer shininess as x^floor(s) · x^f (kernels/power.h SHININESS_FRACTION).

The term itself is checked against float64 ``pow`` lane by lane (x at 0, near 0, near 1,
at 1; s with halves, other fractions and s < 1; work-items with and without fractional
lanes), and whole images against the reference and the general build.
"""

from __future__ import annotations

import warnings

import numpy as np
import pyopencl as cl
import pytest

import manylights as ml
from conftest import assert_specialized_matches, random_lights
from manylights.device.kernel_config import (
    FLOAT32_VEC,
    KernelConfig,
    fractional_workitems,
    kernel_config,
    shininess_fraction,
)
from manylights.device.runtime import get_context, kernel_dir
from manylights.metrics import rel_rmse

POWER_KERNEL = """
#include "real.h"
#include "terms.h"
__kernel void power(__global const real *x, __global const real *s, __global real *out)
{
    const int g = get_global_id(0) * VEC;
    VSTORE(spec_power(VLOAD(0, x + g), VLOAD(0, s + g)), 0, out + g);
}
"""


def device_power(cfg: KernelConfig, x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``spec_power(x, s)`` of a float32 build with ``cfg``'s options, lane by lane."""
    dc = get_context()
    prog = cl.Program(dc.context, POWER_KERNEL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prog.build(options=[*cfg.options(), "-I", kernel_dir()])
    mf = cl.mem_flags
    x32, s32 = np.float32(x), np.float32(s)
    bx = cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x32)
    bs = cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=s32)
    out = np.empty_like(x32)
    bo = cl.Buffer(dc.context, mf.WRITE_ONLY, out.nbytes)
    prog.power(dc.queue, (x32.size // cfg.vec,), None, bx, bs, bo)
    cl.enqueue_copy(dc.queue, out, bo)
    return out


def lanes(rng, shininess, n_items=64):
    """x in [0, 1] with 0, 1, tiny values and values just below 1; per work-item either
    every lane's s drawn from ``shininess`` or every lane the first (integer) value."""
    n = n_items * FLOAT32_VEC
    x = rng.uniform(0, 1, n)
    x[::7] = 1 - rng.integers(1, 64, x[::7].size) * 2.0**-24  # just below 1
    x[1::11] = 10.0 ** rng.uniform(-30, -1, x[1::11].size)  # near 0
    x[2::13], x[3::17] = 0.0, 1.0
    s = rng.choice(shininess, n)
    s.reshape(n_items, FLOAT32_VEC)[::3] = shininess[0]  # work-items without fractions
    return x, s


def truth(x, s):
    """float64 pow of the float32-rounded inputs, pow(0, 0) = 1."""
    return np.power(np.float64(np.float32(x)), np.float64(np.float32(s)))


#: name: (shininess, expected fraction code, integer-part power)
POWERS = {
    "half": ([4.0, 12.5], "half", "table"),
    "any": ([4.0, 37.3, 1000.0], "any", "table"),
    "below-one": ([2.0, 0.5, 0.25], "any", "table"),
    "constant-half": ([0.0, 0.5], "half", "table"),
    "binary-any": ([3.0, *(k + 0.3 for k in range(1, 12))], "any", "binary"),
}


@pytest.mark.parametrize("case", POWERS)
def test_split_power_equals_pow(rng, case):
    shininess, fraction, power = POWERS[case]
    s_all = np.array(shininess)
    whole = tuple(int(v) for v in np.unique(np.floor(s_all)))
    cfg = KernelConfig(
        spec_power=power,
        shininess_table=whole if power == "table" else (),
        shininess_bits=max(whole).bit_length() if power == "binary" else 0,
        shininess_fraction=fraction,
    )
    assert shininess_fraction(s_all) == fraction
    x, s = lanes(rng, s_all)
    got, want = device_power(cfg, x, s), truth(x, s)
    assert np.all(relative_error(got, want) <= power_tolerance(x, s))
    assert np.all(got[(np.float32(x) == 0) & (np.float32(s) > 0)] == 0)
    assert np.all(got[np.float32(x) == 1] == 1)
    assert np.all(got[np.float32(s) == 0] == 1)


def relative_error(got, want):
    """|got / want - 1|; below twice float32's smallest normal (``-cl-denorms-are-zero``
    flushes those) 0 if ``got`` is within that of ``want``, else inf."""
    tiny = 2 * float(np.finfo(np.float32).tiny)
    rel = np.abs(got / np.maximum(want, tiny) - 1)
    return np.where(want > tiny, rel, np.where(np.abs(got - want) <= tiny, 0.0, np.inf))


def power_tolerance(x, s):
    """float32 rounding of x^n · x^f, in units of u = 2^-24: a chain of squarings for x^n
    loses up to about n·u (the first square's rounding is squared log2 n times: this is
    the integer path's error, and the same as rounding x itself to float32 costs x^s);
    exp2(f·log2 x) about 2·|f·log2 x|·u + a few u; 8 u for the rest."""
    x32, s32 = np.float64(np.float32(x)), np.float64(np.float32(s))
    f = s32 - np.floor(s32)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_term = np.where(x32 > 0, np.abs(f * np.log2(np.where(x32 > 0, x32, 1.0))), 0.0)
    return (np.floor(s32) + 2 * log_term + 8) * 2.0**-24


def test_split_power_tolerance_is_tight_enough(rng):
    """The bound above is not loose: s = 1000.3 near x ~ 0.98 uses a good part of it."""
    s = np.full(64 * FLOAT32_VEC, 1000.3)
    x = rng.uniform(0.97, 0.99, s.size)
    split = KernelConfig(spec_power="constant", shininess=1000, shininess_fraction="any")
    want = truth(x, s)
    err_split = relative_error(device_power(split, x, s), want)
    assert np.all(err_split <= power_tolerance(x, s))
    assert err_split.max() >= 0.05 * power_tolerance(x, s).max()


def banded(rng, n_materials, h=32, w=48):
    """A G-buffer whose materials come in horizontal bands (whole work-items share one)."""
    pos = np.stack(
        [rng.uniform(-1, 1, (h, w)), rng.uniform(-1, 1, (h, w)), rng.uniform(-0.2, 0.2, (h, w))],
        axis=-1,
    )
    nrm = rng.normal(size=(h, w, 3))
    nrm[..., 2] = np.abs(nrm[..., 2]) + 0.5
    ids = np.repeat(np.arange(h) * n_materials // h, w).reshape(h, w)
    ids[rng.uniform(size=(h, w)) < 0.1] = -1
    return ml.GBuffer(pos.astype(np.float32), nrm.astype(np.float32), ids, eye=(0.3, 0.2, 4.0))


def glossy(rng, shininess):
    m = len(shininess)
    return ml.Materials(
        rng.uniform(0, 0.3, (m, 3)),
        rng.uniform(0, 1, (m, 3)),
        rng.uniform(0.3, 1, (m, 3)),
        shininess,
    )


@pytest.mark.parametrize(
    ("shininess", "describe"),
    [([4.0, 12.5], "{4,12}+1/2"), ([4.0, 37.3, 1000.0], "{4,37,1000}+f"), ([0.5], "s=0+1/2")],
)
@pytest.mark.parametrize("attenuation", ["none", "inverse_square"])
def test_split_power_images(rng, shininess, describe, attenuation):
    gb, mats = banded(rng, len(shininess)), glossy(rng, shininess)
    lights = random_lights(rng, n=60, attenuation=attenuation)
    cfg = kernel_config(gb, lights, mats, precision="float32", specular="blinn-phong")
    assert describe in cfg.describe()
    assert_specialized_matches(gb, lights, mats)


def test_mixed_work_items_keep_exp2_log2(rng):
    """Materials drawn per pixel put a fractional lane in (nearly) every work-item: both
    halves would run there, so the build keeps exp2(s·log2 x) for fractions other than 1/2."""
    gb = banded(rng, 2)
    ids = gb.material_id.copy()
    ids[ids >= 0] = rng.integers(0, 2, int((ids >= 0).sum()))
    gb = ml.GBuffer(gb.position, gb.normal, ids, eye=gb.eye)
    lights = random_lights(rng, n=10)
    mixed = glossy(rng, [4.0, 37.3])
    assert fractional_workitems(gb, mixed, FLOAT32_VEC, np.float32) > 0.9
    cfg = kernel_config(gb, lights, mixed, precision="float32", specular="blinn-phong")
    assert (cfg.spec_power, cfg.shininess_fraction) == ("exp2_log2", "none")
    halves = glossy(rng, [4.0, 12.5])  # a square root is cheap enough everywhere
    cfg = kernel_config(gb, lights, halves, precision="float32", specular="blinn-phong")
    assert (cfg.spec_power, cfg.shininess_fraction) == ("table", "half")


def test_fractions_are_those_of_the_kernel_precision(rng):
    """4 - 1e-9 is 4 in float32 (an integer: no fractional code) but not in float64 (there
    every work-item has the fraction: exp2/log2, see test_mixed_work_items_keep_exp2_log2)."""
    gb, lights = banded(rng, 1), random_lights(rng, n=10)
    mats = glossy(rng, [4.0 - 1e-9])
    f32 = kernel_config(gb, lights, mats, precision="float32", specular="blinn-phong")
    f64 = kernel_config(gb, lights, mats, precision="float64", specular="blinn-phong")
    assert (f32.spec_power, f32.shininess, f32.shininess_fraction) == ("constant", 4, "none")
    assert (f64.spec_power, f64.shininess, f64.shininess_fraction) == ("exp2_log2", 0, "none")
    assert "-DSHININESS_FRACTION" not in " ".join(f32.options())
    ref = ml.reference.shade(gb, lights, mats)
    assert rel_rmse(ml.shade(gb, lights, mats, precision="float64"), ref) <= 1e-12
