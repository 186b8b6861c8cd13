"""float32 positions as high + low parts (``POSITION_SPLIT``, brute force).

Lights a few thousandths above surfaces far from the eye: rounding eye-relative
positions to float32 moves ``p − x`` by ~2^-24·|x| (1e-4 of it here); with the split it is
exact where p and x are close, and the image meets 1e-6 rel-RMSE against float64.
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.device import layout
from manylights.device.kernel_config import needs_position_split, rounding_error
from manylights.metrics import rel_rmse


def far_surface_scene(rng, distance=60.0, n_lights=200, h=24, w=32, height=(1e-3, 1e-2)):
    """A bumpy patch ``distance`` from the eye with point lights ``height`` above random
    points of it (float64 G-buffer: no input rounding of its own)."""
    u, v = np.meshgrid(np.linspace(-4, 4, w), np.linspace(-3, 3, h))
    pos = np.stack([u, v, -distance + 0.3 * np.sin(u) * np.cos(v)], axis=-1)
    nrm = np.stack([-0.3 * np.cos(u) * np.cos(v), 0.3 * np.sin(u) * np.sin(v), np.ones_like(u)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    eye = np.array([1.0, -2.0, 3.0])
    ids = rng.integers(0, 2, (h, w))
    ids[rng.uniform(size=(h, w)) < 0.1] = -1
    gb = ml.GBuffer(pos + eye, nrm, ids, eye=eye)
    k = rng.integers(0, h * w, n_lights)
    lift = rng.uniform(*height, n_lights)[:, None]
    xyz = pos.reshape(-1, 3)[k] + eye + nrm.reshape(-1, 3)[k] * lift
    lights = ml.Lights(
        np.c_[xyz, np.ones(n_lights)],
        rng.uniform(0, 1, (n_lights, 3)),
        rng.uniform(0.5, 1.5, n_lights),
        attenuation="inverse_square",
        d_min=0.05,
    )
    mats = ml.Materials(
        rng.uniform(0, 0.3, (2, 3)), rng.uniform(0, 1, (2, 3)), rng.uniform(0, 0.5, (2, 3)), [8, 20]
    )
    return gb, lights, mats


def test_split_records_add_up_to_the_float64_positions(rng):
    gb, lights, _ = far_surface_scene(rng, n_lights=20)
    mixed = ml.Lights(
        np.r_[lights.position, [[0.0, 0.6, 0.8, 0.0]]], np.ones((21, 3)), attenuation="none"
    )
    plain = layout.pack_lights(mixed, gb.eye, np.float32)
    split = layout.pack_lights(mixed, gb.eye, np.float32, split=True)
    assert split.records.shape == (21, layout.LIGHT_SPLIT_STRIDE)
    np.testing.assert_array_equal(split.records[:, : layout.LIGHT_STRIDE], plain.records)
    np.testing.assert_array_equal(split.ranges, plain.ranges)
    hi = split.records[:, layout.LIGHT_X : layout.LIGHT_Z + 1].astype(np.float64)
    lo = split.records[:, layout.LIGHT_X_LO : layout.LIGHT_Z_LO + 1].astype(np.float64)
    exact = layout.light_records(mixed, gb.eye)[:, :3]
    point = split.records[:, layout.LIGHT_KIND] == layout.LIGHT_KIND_POINT
    assert np.all(np.abs(hi + lo - exact)[point] <= 2.0**-47 * np.abs(exact[point]).max())
    assert np.all(lo[~point] == 0)  # directions have no low part
    assert np.any(lo[point] != 0)
    pix = layout.pack_pixels(gb, 0, gb.material_id.size, 16, np.float32, split=True)
    ref = layout.pack_pixels(gb, 0, gb.material_id.size, 16, np.float32)
    assert pix.position.shape == (6, ref.stride)
    np.testing.assert_array_equal(pix.position[:3], ref.position)
    fg = gb.material_id.reshape(-1) >= 0
    x = (gb.position.reshape(-1, 3) - gb.eye)[fg]
    back = (pix.position[:3].astype(np.float64) + pix.position[3:])[:, : fg.size][:, fg].T
    assert np.all(np.abs(back - x) <= 2.0**-47 * np.abs(x).max())


def test_split_reaches_1e_6_where_rounding_does_not(rng):
    """The specialized build splits (and meets 1e-6); the general build, which never
    splits, loses more than that to rounding positions on this scene."""
    gb, lights, mats = far_surface_scene(rng)
    assert needs_position_split(gb, lights, "float32")
    assert not needs_position_split(gb, lights, "float64")
    ref = ml.reference.shade(gb, lights, mats)
    stats = {}
    split = ml.shade(gb, lights, mats, stats=stats)
    assert "-DPOSITION_SPLIT=1" in stats["options"] and "split" in stats["kernel"]
    general = ml.shade(gb, lights, mats, specialize=False)
    assert rel_rmse(split, ref) <= 1e-6
    assert rel_rmse(general, ref) > 3e-6  # what the split buys here
    diffuse = ml.shade(gb, lights, mats, specular="none")
    assert rel_rmse(diffuse, ml.reference.shade(gb, lights, mats, specular="none")) <= 1e-6


@pytest.mark.parametrize("attenuation", ["none", "windowed"])
def test_split_with_other_attenuations_and_directional_lights(rng, attenuation):
    gb, lights, mats = far_surface_scene(rng, n_lights=80)
    radius = rng.uniform(0.5, 5, 81) if attenuation == "windowed" else None
    sun = [[0.0, 0.6, 0.8, 0.0]]
    both = ml.Lights(
        np.r_[lights.position, sun],
        np.r_[lights.color, [[1.0, 1.0, 1.0]]],
        np.r_[lights.intensity, 0.1],
        attenuation=attenuation,
        radius=radius,
        d_min=0.05,
    )
    stats = {}
    out = ml.shade(gb, both, mats, stats=stats)
    assert "-DPOSITION_SPLIT=1" in stats["options"]
    ref = ml.reference.shade(gb, both, mats)
    assert rel_rmse(out, ref) <= 1e-6
    if attenuation == "windowed":  # tiled culling runs the same kernel, split the same way
        stats = {}
        tiled = ml.shade(gb, both, mats, method="tiled", tile_size=8, stats=stats)
        assert "-DPOSITION_SPLIT=1" in stats["options"] and stats["error_bound"] == 0.0
        assert rel_rmse(tiled, ref) <= 1e-6


def test_no_split_where_lights_keep_their_distance(rng):
    """Lights ≥ 0.6 from every point of a slab near the eye: rounding costs ~1e-7, no split."""
    gb = random_gbuffer(rng)
    lights = random_lights(rng, n=100, attenuation="inverse_square")
    assert rounding_error(gb, lights) < 1e-6
    stats = {}
    ml.shade(gb, lights, random_materials(rng), stats=stats)
    assert not any("POSITION_SPLIT" in o for o in stats["options"])
    far = ml.Lights([[0, 0, 1, 0]], [[1, 1, 1]])  # directional only: nothing to split
    assert rounding_error(gb, far) == 0.0
