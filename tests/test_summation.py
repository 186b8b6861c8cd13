"""Float32 summation over a million lights: compensated (Kahan blocks) vs naive vs float64."""

from __future__ import annotations

import numpy as np

import manylights as ml
from manylights.metrics import rel_rmse


def million_light_scene(rng, n=1_000_000, h=4, w=8):
    ys, xs = np.mgrid[0:h, 0:w]
    pos = np.stack([0.05 * xs, 0.05 * ys, np.zeros(xs.shape)], -1).astype(np.float32)
    nrm = np.broadcast_to(np.float32([0, 0, 1]), pos.shape)
    gb = ml.GBuffer(pos, nrm, np.zeros((h, w), int), eye=(0.1, 0.1, 3.0))
    xyz = np.c_[rng.uniform(-5, 5, (n, 2)), rng.uniform(1, 5, n)]
    lights = ml.Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0.5, 1, (n, 3)),
        rng.uniform(0.5, 1.5, n) * 1e-6,
        attenuation="inverse_square",
    )
    mats = ml.Materials([[0, 0, 0]], [[0.7, 0.6, 0.5]], [[0.3, 0.3, 0.3]], [16.0])
    return gb, lights, mats


def test_compensated_sum_of_a_million_lights():
    rng = np.random.default_rng(5)
    gb, lights, mats = million_light_scene(rng)
    truth = ml.shade(gb, lights, mats, precision="float64")
    # the float64 kernel itself against the NumPy reference on a few pixels
    few = ml.GBuffer(gb.position[:1, :4], gb.normal[:1, :4], gb.material_id[:1, :4], gb.eye)
    assert rel_rmse(truth[:1, :4], ml.reference.shade(few, lights, mats)) <= 1e-12
    compensated = ml.shade(gb, lights, mats)
    naive = ml.shade(gb, lights, mats, compensated=False)
    err_comp, err_naive = rel_rmse(compensated, truth), rel_rmse(naive, truth)
    # claimed (device/kernel_config.py) ~4e-8 compensated, measured 3.6-4.0e-8 over seeds 5-8:
    # 1.5e-7 is ~4x the claim, so a 10x regression (4e-7) fails
    assert err_comp <= 1.5e-7
    assert err_naive > 100 * err_comp  # naive float32 (measured 1.2-1.3e-5): ~300x worse
