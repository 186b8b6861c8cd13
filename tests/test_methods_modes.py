"""Every method in both precisions and every specular mode, where it is exact (issue 15).

Exact settings: culling of windowed lights (small radii, so lights really are culled),
Lightcuts refined to the leaves, stochastic sampling with more samples than lights.
Against the float64 reference, at the brute-force claims: float32 rel-RMSE <= 5e-7
(README: ~1e-7), float64 <= 1e-14 — tight enough that float32 arithmetic anywhere in a
float64 build fails. (Shared cuts are exact only where every light is lit at the sample
pixels: ``test_shared_cuts.py``; ``auto`` in both precisions: ``test_auto.py``.)
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.metrics import max_rel_error, rel_rmse

N_LIGHTS = 150
EXACT = {
    "brute": {},
    "tiled": {"tile_size": 8},
    "clustered": {"tile_size": 8, "slices": 4},
    "lightcuts": {
        "error_threshold": 1e-7,
        "max_cut": 1000,
        "cut_block": 1,
        "criterion": "bound",
        "estimate": "representative",
    },
    "stochastic": {"samples": N_LIGHTS + 8},
}
TOL = {"float32": (5e-7, 1e-5), "float64": (1e-14, 1e-13)}
KW = dict(ambient_light=(0.05, 0.1, 0.02), background=(0.3, -0.1, 2.0))


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(77)
    gb = random_gbuffer(rng, h=20, w=36)
    lights = random_lights(rng, n=N_LIGHTS, attenuation="windowed")
    return gb, lights, random_materials(rng)


@pytest.mark.parametrize("specular", ["blinn-phong", "phong", "none"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("name", list(EXACT))
def test_exact_settings_match_the_reference(scene, name, precision, specular):
    gb, lights, mats = scene
    stats = {}
    img = ml.shade(
        gb, lights, mats, method=name, precision=precision, specular=specular, stats=stats,
        **EXACT[name], **KW,
    )  # fmt: skip
    assert img.dtype == np.dtype(precision) and img.shape == gb.shape + (3,)
    ref = ml.reference.shade(gb, lights, mats, specular=specular, **KW)
    rmse_tol, max_tol = TOL[precision]
    assert rel_rmse(img, ref) <= rmse_tol
    assert max_rel_error(img, ref) <= max_tol
    bg = ~gb.foreground
    np.testing.assert_array_equal(
        img[bg], np.broadcast_to(img.dtype.type(KW["background"]), (bg.sum(), 3))
    )
    if name in ("tiled", "clustered"):
        assert stats["mean_lights_per_pixel"] < 0.9 * N_LIGHTS  # lights really were culled


@pytest.mark.parametrize("name", ["tiled", "clustered"])
def test_inverse_square_culling_never_drops_directional_lights(name):
    """Point lights far from most pixels are culled at this epsilon; the directional lights
    reach every pixel: the image is at least their (uncullable) share, and within the stated
    bound of the truth."""
    rng = np.random.default_rng(5)
    gb, mats = random_gbuffer(rng, h=24, w=40), random_materials(rng)
    point = random_lights(rng, n=200, attenuation="inverse_square", directional=0.0)
    sun = ml.Lights([[0.3, 0.2, 1, 0], [-0.5, 0.1, 1, 0]], [[1, 0.8, 0.6], [0.2, 0.3, 0.9]])
    both = ml.Lights(
        np.r_[point.position, sun.position],
        np.r_[point.color, sun.color],
        np.r_[0.02 * point.intensity, sun.intensity],  # dim points: small radii
        attenuation="inverse_square",
    )
    stats = {}
    img = ml.shade(gb, both, mats, method=name, epsilon=0.05, stats=stats)
    assert stats["mean_lights_per_pixel"] < 0.5 * len(both)  # most point lights culled
    truth = ml.reference.shade(gb, both, mats)
    sun_only = ml.reference.shade(
        gb, ml.Lights(sun.position, sun.color, attenuation="inverse_square"), mats
    )
    rounding = 1e-5 * np.abs(truth) + 1e-7
    assert np.all(img >= sun_only - rounding)
    assert np.all(np.abs(img - truth) <= stats["error_bound"] + rounding)
    assert np.abs(img - truth).max() > 1e-3  # and culling did change the image
