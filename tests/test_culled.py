"""Tiled and clustered culling: exact for windowed lights, bounded by epsilon otherwise."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from manylights.metrics import max_rel_error, rel_rmse


def stepped_scene(h=48, w=64):
    """A wall at depth 4 with a box in front at depth 1.5: depth discontinuities in tiles."""
    ys, xs = np.mgrid[0:h, 0:w]
    u, v = xs / w * 4 - 2, ys / h * 3 - 1.5
    near = (np.abs(u) < 0.7) & (np.abs(v) < 0.5)
    z = np.where(near, -1.5, -4.0)
    scale = -z / 4.0  # perspective-like: nearer pixels cover less world space
    pos = np.stack([u * scale, v * scale, z], -1).astype(np.float32)
    nrm = np.broadcast_to(np.float32([0, 0, 1]), pos.shape).copy()
    nrm[near, 0] = 0.3
    ids = np.where(near, 1, 0)
    ids[:3] = -1  # a background band
    return ml.GBuffer(pos, nrm, ids, eye=(0, 0, 0))


MATS = ml.Materials(
    [[0.1] * 3, [0.05] * 3],
    [[0.7, 0.6, 0.5], [0.2, 0.3, 0.8]],
    [[0.3] * 3, [0.6] * 3],
    [16.0, 64.0],
)


def windowed_lights(rng, n=400):
    """Small-radius lights near both surfaces, straddling tiles; some behind the eye."""
    xyz = np.c_[rng.uniform(-2.2, 2.2, n), rng.uniform(-1.6, 1.6, n), rng.uniform(-4.5, 0.3, n)]
    w = np.ones(n)
    w[:5] = 0  # directional lights go to every tile
    xyz[:5] = rng.normal(size=(5, 3)) + [0, 0, 3]
    return ml.Lights(
        np.c_[xyz, w],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.05, 0.3, n),
        attenuation="windowed",
        radius=rng.uniform(0.1, 0.8, n),
    )


@pytest.mark.parametrize("method", ["tiled", "clustered"])
@pytest.mark.parametrize("tile_size", [1, 7, 16, 64])
def test_windowed_equals_brute(rng, method, tile_size):
    gb = stepped_scene()
    lights = windowed_lights(rng)
    kw = dict(ambient_light=(0.1, 0.1, 0.1), background=(0.2, 0.1, 0.0))
    brute = ml.shade(gb, lights, MATS, **kw)
    stats = {}
    img = ml.shade(gb, lights, MATS, method=method, tile_size=tile_size, stats=stats, **kw)
    assert rel_rmse(img, brute) <= 1e-6
    assert max_rel_error(img, brute) <= 1e-5
    assert stats["list_overflow"] == 0 and stats["error_bound"] == 0.0
    assert stats["mean_lights_per_pixel"] < len(lights)  # culling did cull
    np.testing.assert_array_equal(
        img[:3], np.broadcast_to(np.float32([0.2, 0.1, 0]), img[:3].shape)
    )


def test_clustered_lists_are_shorter_across_depth_discontinuities(rng):
    gb = stepped_scene()
    lights = windowed_lights(rng)
    tiled, clustered = {}, {}
    ml.shade(gb, lights, MATS, method="tiled", stats=tiled)
    ml.shade(gb, lights, MATS, method="clustered", stats=clustered)
    assert clustered["mean_lights_per_pixel"] < tiled["mean_lights_per_pixel"]


@pytest.mark.parametrize("method", ["tiled", "clustered"])
def test_inverse_square_error_within_reported_bound(rng, method):
    gb = stepped_scene()
    n = 300
    xyz = np.c_[rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-4, -0.5, n)]
    lights = ml.Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0, 1, (n, 3)),
        np.full(n, 0.01),
        attenuation="inverse_square",
    )
    brute = ml.shade(gb, lights, MATS, precision="float64")
    stats = {}
    eps = 1e-3
    img = ml.shade(gb, lights, MATS, method=method, epsilon=eps, stats=stats)
    assert stats["mean_lights_per_pixel"] < n
    err = np.abs(img.astype(np.float64) - brute).max()
    assert 0 < err <= stats["error_bound"] + 1e-5 * np.abs(brute).max()
    # the culled lights only ever darken the image (every term is >= 0)
    assert np.all(img <= brute * (1 + 1e-5) + 1e-7)


def test_refusals():
    gb = stepped_scene()
    none = ml.Lights([[0, 0, -1, 1]], [[1, 1, 1]])
    with pytest.raises(ValueError, match="attenuation='none' lights reach every pixel"):
        ml.shade(gb, none, MATS, method="tiled")
    inv = ml.Lights([[0, 0, -1, 1]], [[1, 1, 1]], attenuation="inverse_square")
    with pytest.raises(ValueError, match="give epsilon="):
        ml.shade(gb, inv, MATS, method="clustered")
    with pytest.raises(ValueError, match="epsilon must be a finite number > 0"):
        ml.shade(gb, inv, MATS, method="tiled", epsilon=-1.0)
    with pytest.raises(TypeError, match="method='tiled' takes no option 'slices'"):
        ml.shade(gb, inv, MATS, method="tiled", slices=4, epsilon=1e-3)
    with pytest.raises(ValueError, match=r"tile_size must be an integer in \[1, 4096\]"):
        ml.shade(gb, inv, MATS, method="tiled", tile_size=0, epsilon=1e-3)
    with pytest.raises(TypeError, match="method='brute' takes no option 'tile_size'"):
        ml.shade(gb, inv, MATS, tile_size=8)
