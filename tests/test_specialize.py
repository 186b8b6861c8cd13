"""Every scene specialization gives the general kernel's image within float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import assert_specialized_matches, random_gbuffer, random_lights
from manylights.device.kernel_config import kernel_config, used_materials
from manylights.metrics import rel_rmse


def materials(rng, shininess, specular_scale=1.0):
    m = len(shininess)
    return ml.Materials(
        rng.uniform(0, 0.3, (m, 3)),
        rng.uniform(0, 1, (m, 3)),
        specular_scale * rng.uniform(0, 1, (m, 3)),
        shininess,
    )


CASES = {
    # name: (shininess per material, specular scale, directional fraction, expected power)
    "constant": ([32.0], 1.0, 0.2, "constant"),
    "constant-zero": ([0.0], 1.0, 0.2, "constant"),
    "constant-one": ([1.0], 1.0, 0.0, "constant"),
    "table": ([2.0, 8.0, 64.0, 255.0], 1.0, 0.2, "table"),
    "binary": ([float(s) for s in range(1, 12)], 1.0, 0.2, "binary"),
    # materials drawn per pixel: every work-item has a fractional lane, so no split power
    # (tests/test_shininess_split.py has the banded scenes that use it)
    "non-integer": ([8.5, 30.25], 1.0, 0.2, "exp2_log2"),
    "too-large-for-squarings": ([2000.0, 5.0], 1.0, 0.2, "exp2_log2"),
    "no-specular-colour": ([16.0], 0.0, 0.2, "pow"),
    "directional-only": ([4.0, 16.0], 1.0, 1.0, "table"),
}


ATTENUATIONS = ("none", "inverse_square", "windowed")
#: By default each case with one attenuation, in turn (every attenuation meets three
#: cases): the attenuation and the power are separate terms of the kernel, and each pair
#: is a PoCL build of its own (~0.5 s cold). The other pairs run with ``-m slow``.
CASE_ATTENUATION = [
    pytest.param(c, a, marks=() if a == ATTENUATIONS[k % 3] else pytest.mark.slow)
    for k, c in enumerate(CASES)
    for a in ATTENUATIONS
]


@pytest.mark.parametrize(("case", "attenuation"), CASE_ATTENUATION)
def test_specialized_equals_general(rng, case, attenuation):
    shininess, spec_scale, directional, power = CASES[case]
    gb = random_gbuffer(rng, n_materials=len(shininess))
    mats = materials(rng, shininess, spec_scale)
    lights = random_lights(rng, n=80, attenuation=attenuation, directional=directional)
    cfg = kernel_config(gb, lights, mats, precision="float32", specular="blinn-phong")
    assert cfg.spec_power == power
    assert ("directional" in cfg.light_kinds) == bool((~lights.is_point).any())
    assert ("point" in cfg.light_kinds) == bool(lights.is_point.any())
    assert (cfg.specular == "none") == (spec_scale == 0)
    assert_specialized_matches(gb, lights, mats)


@pytest.mark.parametrize("specular", ["phong", "none"])
def test_specialized_other_specular_models(rng, specular):
    gb = random_gbuffer(rng, n_materials=2)
    mats = materials(rng, [8.0, 64.0])
    lights = random_lights(rng, n=50, attenuation="inverse_square")
    general = ml.shade(gb, lights, mats, specular=specular, specialize=False)
    special = ml.shade(gb, lights, mats, specular=specular)
    assert rel_rmse(special, general) <= 2e-6


def test_unused_materials_do_not_shape_the_kernel(rng):
    """Only materials that some pixel shows count ("compile only what a scene uses")."""
    gb = random_gbuffer(rng, n_materials=1)  # every pixel is material 0 or background
    mats = materials(rng, [16.0, 7.5, 3.25])
    lights = random_lights(rng, n=10)
    cfg = kernel_config(gb, lights, mats, precision="float32", specular="blinn-phong")
    assert (cfg.spec_power, cfg.shininess) == ("constant", 16)


@pytest.mark.parametrize("high", [7, 1 << 16, np.iinfo(np.int32).max])
def test_used_materials_are_the_ids_shown(rng, high):
    """The sorted ids some pixel shows, background (-1) left out: counted below 2**16,
    sorted above (both ways the same ids as np.unique)."""
    ids = rng.integers(-1, 8, size=(30, 40)).astype(np.int32)
    ids[3, 4] = high
    gb = ml.GBuffer(np.zeros((30, 40, 3)), np.zeros((30, 40, 3)), ids, eye=(0, 0, 1))
    want = np.unique(ids)
    np.testing.assert_array_equal(used_materials(gb), want[want >= 0])
    none = ml.GBuffer(
        np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), -np.ones((2, 2), int), eye=(0, 0, 1)
    )
    assert used_materials(none).size == 0


def test_background_only_image(rng):
    gb = ml.GBuffer(np.zeros((3, 5, 3)), np.zeros((3, 5, 3)), np.full((3, 5), -1), (0, 0, 1))
    mats = materials(rng, [8.0])
    lights = random_lights(rng, n=10)
    out = ml.shade(gb, lights, mats, background=(0.25, 0.5, 1.0))
    np.testing.assert_array_equal(out, np.broadcast_to(np.float32([0.25, 0.5, 1.0]), out.shape))


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_naive_and_compensated_agree_for_few_lights(rng, precision):
    gb = random_gbuffer(rng)
    mats = materials(rng, [8.0, 32.0, 64.0])
    lights = random_lights(rng, n=200, attenuation="inverse_square")
    a = ml.shade(gb, lights, mats, precision=precision, compensated=False)
    b = ml.shade(gb, lights, mats, precision=precision)
    assert rel_rmse(a, b) <= (2e-6 if precision == "float32" else 1e-14)


def test_binary_power_stops_at_each_work_items_highest_bit(rng):
    """Materials in bands of whole work-items (16 pixels), shininess from 1 to 1000: the
    square-and-multiply loop stops early where a work-item's exponents are small, and the
    image is the general kernel's (float32 rounding)."""
    shininess = [1.0, 2.0, 3.0, 5.0, 9.0, 17.0, 33.0, 700.0, 1000.0]
    gb = random_gbuffer(rng, h=24, w=64, n_materials=len(shininess))
    ids = gb.material_id.copy()
    band = (np.arange(ids.size) // 16 % len(shininess)).reshape(ids.shape)
    ids[ids >= 0] = band[ids >= 0]
    gb = ml.GBuffer(gb.position, gb.normal, ids, eye=gb.eye)
    mats = materials(rng, shininess)
    lights = random_lights(rng, n=60, attenuation="inverse_square", directional=0.1)
    cfg = kernel_config(gb, lights, mats, precision="float32", specular="blinn-phong")
    assert (cfg.spec_power, cfg.shininess_bits) == ("binary", 10)
    assert_specialized_matches(gb, lights, mats)


def test_small_launches_use_every_compute_unit(rng):
    """A launch of fewer work-groups of GROUP than compute units runs in groups of one
    (auto's truth pixels: 8-16 work-items); the pixels' values do not depend on it: the
    same pixels shaded alone (groups of 1) and inside a larger image (groups of GROUP)
    are bitwise equal."""
    from manylights.methods.brute import GROUP, group_size
    from manylights.pixels import select_pixels

    assert group_size(1, 2) == 1 and group_size(GROUP, 2) == 1
    assert group_size(GROUP + 1, 2) == GROUP and group_size(2 * GROUP, 2) == GROUP
    assert group_size(3 * GROUP, 4) == 1 and group_size(4 * GROUP, 4) == GROUP
    gb = random_gbuffer(rng, h=32, w=64, n_materials=3)
    lights = random_lights(rng, n=300, attenuation="inverse_square", directional=0.1)
    mats = materials(rng, [8.0, 40.0, 3.0])
    whole = ml.shade(gb, lights, mats).reshape(-1, 3)
    pick = np.flatnonzero(gb.material_id.reshape(-1) >= 0)[::7][:200]
    alone = ml.shade(select_pixels(gb, pick), lights, mats).reshape(-1, 3)
    np.testing.assert_array_equal(alone, whole[pick])
