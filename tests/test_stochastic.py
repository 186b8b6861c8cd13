"""method="stochastic": unbiased (the mean over seeds converges), seeded, finite."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.metrics import rel_rmse


@pytest.fixture
def scene(rng):
    gb = random_gbuffer(rng, h=8, w=8)
    mats = random_materials(rng)
    lights = random_lights(rng, n=300, attenuation="inverse_square", directional=0.05)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=(0.02,) * 3)
    return gb, lights, mats, truth


def shade(scene, **options):
    gb, lights, mats, _ = scene
    return ml.shade(
        gb, lights, mats, ambient_light=(0.02,) * 3, method="stochastic", **options
    ).astype(np.float64)


def test_same_seed_same_image_other_seed_other_image(scene):
    a, b = shade(scene, samples=8, seed=5), shade(scene, samples=8, seed=5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, shade(scene, samples=8, seed=6))


def test_mean_over_seeds_converges_like_one_over_sqrt(scene):
    """Unbiased: the error of the mean over K seeds falls like 1/sqrt(K), towards 0."""
    truth = scene[3]
    fg = scene[0].foreground
    imgs = np.stack([shade(scene, samples=4, seed=k) for k in range(256)])
    err = {k: rel_rmse(imgs[:k].mean(0)[fg], truth[fg]) for k in (16, 256)}
    # sqrt(256 / 16) = 4, with room for the noise of the error estimate itself
    assert err[256] < err[16] / 2.5
    # and every pixel's mean is within 4.5 standard errors of the truth
    mean, se = imgs.mean(0), imgs.std(0, ddof=1) / np.sqrt(len(imgs))
    z = np.abs(mean - truth)[fg] / np.maximum(se[fg], 1e-9 * np.abs(truth[fg]).max())
    assert np.all(z < 4.5)


def test_error_falls_with_samples(scene):
    """Relative MSE over seeds falls at least like 1/samples (stratification helps)."""
    truth, fg = scene[3], scene[0].foreground

    def rel_mse(samples):
        return np.mean(
            [rel_rmse(shade(scene, samples=samples, seed=k)[fg], truth[fg]) ** 2 for k in range(8)]
        )

    m8, m64 = rel_mse(8), rel_mse(64)
    assert m64 < m8 / 8


def test_every_light_sampled_is_exact(scene):
    """With at least as many samples as lights, the cut holds every leaf: exact."""
    img = shade(scene, samples=400)
    assert rel_rmse(img, scene[3]) < 1e-5


def test_outputs_finite_with_hard_cases():
    """A light on a pixel (d = 0), a pixel inside a cluster, huge shininess, background."""
    pos = np.zeros((4, 4, 3))
    pos[..., 0] = np.arange(4)[None, :] * 0.1
    nrm = np.broadcast_to([0.0, 0.0, 1.0], pos.shape).copy()
    ids = np.zeros((4, 4), int)
    ids[0, 0] = -1
    ids[1] = 1
    gb = ml.GBuffer(pos, nrm, ids, eye=(0.1, 0.1, 2.0))
    rng = np.random.default_rng(0)
    xyz = np.r_[[[0.1, 0.0, 0.0]], rng.uniform(-0.3, 0.3, (200, 3))]
    lights = ml.Lights(
        np.c_[xyz, np.ones(201)], np.ones((201, 3)), attenuation="inverse_square", d_min=1e-6
    )
    mats = ml.Materials([[0.1] * 3] * 2, [[0.5] * 3] * 2, [[0.5] * 3] * 2, [4.0, 5000.0])
    for seed in range(8):
        img = ml.shade(gb, lights, mats, method="stochastic", samples=4, seed=seed)
        assert np.all(np.isfinite(img))


def test_stats(scene):
    stats = {}
    shade(scene, samples=16, stats=stats)
    assert stats["samples"] == 16 and stats["cut_mean"] <= 16 and stats["depth_mean"] > 0


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"samples": 0}, "samples"),
        ({"samples": 1}, "light trees"),  # point and directional lights: 2 at least
        ({"samples": 2.0}, "samples"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_options(scene, options, match):
    with pytest.raises(ValueError, match=match):
        shade(scene, **options)
