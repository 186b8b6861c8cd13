"""Fast paths of the shininess power (kernels/power.h).

* ``uniform_power``: a work-item whose lanes share one integer exponent takes a scalar
  square-and-multiply loop in the "binary" and "table" builds. Its products are those of
  the vector paths in the same order, so a lane gives bitwise the same value either way.
* ``power_fraction_poly``: ``x^f`` by polynomial log2 and exp2 (float32 "any" fractions),
  within the same lane-by-lane bound as the library's ``exp2(f·log2 x)``.
* A work-item whose fractional parts are all 1/2 takes a square root in an "any" build,
  bitwise as the "half" build does.
"""

from __future__ import annotations

import numpy as np
import pytest

from manylights.device.kernel_config import FLOAT32_VEC, KernelConfig
from test_shininess_split import device_power, power_tolerance, relative_error, truth

#: 12 integer exponents (> 8: the "binary" power), up to the largest squaring handles
INTEGERS = np.array([1, 2, 3, 7, 12, 37, 100, 128, 255, 500, 1000, 1023], np.float64)


def integer_lanes(rng, n_items=96):
    """x with 0, 1, tiny values and values just below 1; each work-item one exponent."""
    n = n_items * FLOAT32_VEC
    x = rng.uniform(0, 1, n)
    x[::7] = 1 - rng.integers(1, 64, x[::7].size) * 2.0**-24
    x[1::11] = 10.0 ** rng.uniform(-6, -1, x[1::11].size)
    x[2::13], x[3::17] = 0.0, 1.0
    s = np.repeat(rng.choice(INTEGERS, n_items), FLOAT32_VEC)
    return x, s


def spoil(s, rng):
    """The same exponents with lane 0 of every work-item changed: no work-item uniform."""
    mixed = s.copy().reshape(-1, FLOAT32_VEC)
    mixed[:, 0] = np.where(mixed[:, 0] == 3.0, 7.0, 3.0)
    return mixed.reshape(-1)


CONFIGS = {
    "binary": KernelConfig(spec_power="binary", shininess_bits=10),
    "table": KernelConfig(spec_power="table", shininess_table=(3, 7, 37, 128, 1000)),
}


@pytest.mark.parametrize("power", CONFIGS)
def test_uniform_work_items_are_bitwise_the_vector_path(rng, power):
    cfg = CONFIGS[power]
    x, s = integer_lanes(rng)
    if power == "table":  # its exponents only
        s = np.repeat(rng.choice(cfg.shininess_table, s.size // FLOAT32_VEC), FLOAT32_VEC)
        s = np.float64(s)
    uniform = device_power(cfg, x, s)
    mixed = device_power(cfg, x, spoil(s, rng))
    lanes = np.arange(s.size) % FLOAT32_VEC != 0  # (lane 0 has another exponent)
    np.testing.assert_array_equal(uniform[lanes], mixed[lanes])
    assert np.all(relative_error(uniform, truth(x, s)) <= power_tolerance(x, s))
    assert np.all(uniform[np.float32(x) == 1] == 1)
    assert np.all(uniform[np.float32(x) == 0] == 0)


def fraction_lanes(rng, n_items=256):
    """x over [FLT_MIN, 1] (log-uniform, uniform, just below 1, exactly 0 and 1), s = n + f
    with f in (0, 1) (0.01 ... 0.99 and random); every work-item mixed (two exponents)."""
    n = n_items * FLOAT32_VEC
    tiny = float(np.finfo(np.float32).tiny)
    x = np.where(rng.uniform(size=n) < 0.5, 10.0 ** rng.uniform(np.log10(tiny), 0, n), 0.0)
    x = np.where(x == 0, rng.uniform(0, 1, n), x)
    x[::7] = 1 - rng.integers(1, 256, x[::7].size) * 2.0**-24
    x[2::13], x[3::17] = 0.0, 1.0
    f = rng.choice([0.01, 0.1, 0.25, 0.3, 0.7, 0.99], n)
    f[::2] = rng.uniform(0.001, 0.999, f[::2].size)
    s = rng.choice([0.0, 1.0, 4.0, 37.0], n) + f
    s[::FLOAT32_VEC] = 4.0  # an integer lane in every work-item: no uniform shortcut
    return x, s


def test_fraction_polynomial_within_the_stated_bound(rng):
    cfg = KernelConfig(spec_power="table", shininess_table=(0, 1, 4, 37), shininess_fraction="any")
    x, s = fraction_lanes(rng)
    got, want = device_power(cfg, x, s), truth(x, s)
    err, bound = relative_error(got, want), power_tolerance(x, s)
    assert np.all(err <= bound)
    # the polynomial's own part is small: where x^n is exact (n = 0) within 1.5|y| u + 5 u
    x32, s32 = np.float64(np.float32(x)), np.float64(np.float32(s))
    whole = np.floor(s32) == 0
    pos = whole & (x32 > 0)
    y = (s32 * np.log2(np.where(pos, x32, 1.0)))[pos]
    assert np.all(err[pos] <= (1.5 * np.abs(y) + 5) * 2.0**-24)
    assert np.all(got[(np.float32(x) == 0) & (np.float32(s) > 0)] == 0)
    assert np.all(got[np.float32(x) == 1] == 1)


def test_uniform_halves_take_the_square_root(rng):
    """12.5 in an "any" build: work-items of that material alone are bitwise the "half"
    build's x^12 · sqrt(x); a work-item with another fraction keeps the polynomial."""
    n_items = 64
    x = rng.uniform(0, 1, n_items * FLOAT32_VEC)
    s = np.full(x.size, 12.5)
    any_cfg = KernelConfig(spec_power="table", shininess_table=(12, 37), shininess_fraction="any")
    half_cfg = KernelConfig(spec_power="constant", shininess=12, shininess_fraction="half")
    np.testing.assert_array_equal(device_power(any_cfg, x, s), device_power(half_cfg, x, s))
    mixed = s.copy()
    mixed[::FLOAT32_VEC] = 37.3
    got = device_power(any_cfg, x, mixed)
    assert np.all(relative_error(got, truth(x, mixed)) <= power_tolerance(x, mixed))
