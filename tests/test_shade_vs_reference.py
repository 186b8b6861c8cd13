"""The OpenCL brute force against the float64 reference on random G-buffers.

Tolerances (metrics defined in manylights.metrics) sit a small stated factor above what
the README claims, so a 10x regression fails: float32 "rel-RMSE ~1e-7" (measured here
1.1-2.1e-7 over 12 seeds x 9 modes, max per-pixel 2-4.2e-6) gets rel-RMSE <= 5e-7 (5x the
claim) and max <= 1e-5 (2.4x the worst measured); float64 (measured <= 1e-15 rel-RMSE,
1.5e-14 max) gets 1e-14 and 1e-13.
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.metrics import max_rel_error, rel_rmse

TOL = {"float32": (5e-7, 1e-5), "float64": (1e-14, 1e-13)}
RMSE32 = TOL["float32"][0]


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("specular", ["blinn-phong", "phong", "none"])
@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
def test_matches_reference(rng, attenuation, specular, precision):
    gb = random_gbuffer(rng)
    mats = random_materials(rng)
    lights = random_lights(rng, attenuation=attenuation)
    kw = dict(ambient_light=(0.2, 0.1, 0.05), specular=specular, background=(0.3, 0.4, 0.5))
    ref = ml.reference.shade(gb, lights, mats, **kw)
    img = ml.shade(gb, lights, mats, precision=precision, **kw)
    assert img.dtype == np.dtype(precision)
    assert img.shape == gb.shape + (3,)
    assert np.all(np.isfinite(img))
    rmse_tol, max_tol = TOL[precision]
    assert rel_rmse(img, ref) <= rmse_tol
    assert max_rel_error(img, ref) <= max_tol
    # background pixels get exactly the background colour
    bg = ~gb.foreground
    expected = np.array([0.3, 0.4, 0.5], dtype=precision)
    np.testing.assert_array_equal(img[bg], np.broadcast_to(expected, img[bg].shape))


@pytest.mark.parametrize("kind", ["point", "directional"])
def test_light_kinds_alone(rng, kind):
    gb = random_gbuffer(rng)
    mats = random_materials(rng)
    lights = random_lights(
        rng, attenuation="inverse_square", directional=1.0 if kind == "directional" else 0.0
    )
    ref = ml.reference.shade(gb, lights, mats)
    assert rel_rmse(ml.shade(gb, lights, mats), ref) <= RMSE32


def test_many_launches_accumulate(rng, monkeypatch):
    """Chunking lights and pixels into many launches gives the single-launch result."""
    import manylights.shading as shading

    gb = random_gbuffer(rng, h=30, w=50)
    mats = random_materials(rng)
    lights = random_lights(rng, n=300, attenuation="windowed")
    whole = ml.shade(gb, lights, mats, ambient_light=(0.1, 0.1, 0.1))
    monkeypatch.setattr(shading, "LAUNCH_WORK", 64 * 7)  # 64 lights per launch
    monkeypatch.setattr(shading, "PIXEL_TILE", 7 * 16 + 3)  # ragged pixel tiles
    stats = {}
    chunked = ml.shade(gb, lights, mats, ambient_light=(0.1, 0.1, 0.1), stats=stats)
    assert stats["launches"] > 20
    ref = ml.reference.shade(gb, lights, mats, ambient_light=(0.1, 0.1, 0.1))
    assert rel_rmse(chunked, ref) <= RMSE32
    np.testing.assert_allclose(chunked, whole, rtol=1e-6, atol=1e-8)


def test_deterministic(rng):
    gb = random_gbuffer(rng)
    mats = random_materials(rng)
    lights = random_lights(rng, n=100, attenuation="inverse_square")
    a = ml.shade(gb, lights, mats)
    b = ml.shade(gb, lights, mats)
    np.testing.assert_array_equal(a, b)


def test_far_from_origin_stays_accurate(rng):
    """Positions and lights offset by 1e6 in float64: the host subtracts the eye first."""
    gb = random_gbuffer(rng, dtype=np.float64)
    mats = random_materials(rng)
    lights = random_lights(rng, attenuation="inverse_square")
    off = np.array([1e6, -1e6, 1e6])
    gb_far = ml.GBuffer(gb.position + off, gb.normal, gb.material_id, gb.eye + off)
    pos = lights.position.copy()
    pos[lights.is_point, :3] += off
    lights_far = ml.Lights(pos, lights.color, lights.intensity, attenuation="inverse_square")
    ref = ml.reference.shade(gb, lights, mats)
    assert rel_rmse(ml.shade(gb_far, lights_far, mats), ref) <= RMSE32
