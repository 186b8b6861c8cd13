"""Light sets larger than one device buffer (#11 item 5): brute force splits them; the
methods that need one buffer refuse with the size, the limit and what to use."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from manylights import reference
from manylights.device import layout, runtime
from manylights.methods import brute

N_LIGHTS = 1000
LIMIT = 128 * layout.LIGHT_STRIDE * 4  # 128 float32 light records


@pytest.fixture
def small_buffers(monkeypatch):
    """A device whose largest buffer holds 128 light records (as POCL_MEMORY_LIMIT would)."""
    monkeypatch.setattr(runtime, "max_buffer_bytes", lambda dc: LIMIT)
    monkeypatch.setattr(brute, "max_buffer_bytes", lambda dc: LIMIT)


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    h, w = 3, 4
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
    gb = ml.GBuffer(pos, np.tile([0.0, 0, 1], (h, w, 1)), np.zeros((h, w), int), (0, 0, 3))
    mats = ml.Materials([[0] * 3], [[0.7] * 3], [[0.2] * 3], [10])
    lp = np.c_[rng.uniform(-2, 2, (N_LIGHTS, 2)), rng.uniform(0.3, 2, N_LIGHTS), np.ones(N_LIGHTS)]
    lights = ml.Lights(lp, rng.uniform(0, 1, (N_LIGHTS, 3)), attenuation="inverse_square")
    return gb, lights, mats


def test_brute_splits_light_sets(small_buffers):
    gb, lights, mats = _scene()
    stats: dict = {}
    img = ml.shade(gb, lights, mats, stats=stats)
    assert stats["launches"] >= N_LIGHTS // 128
    np.testing.assert_allclose(img, reference.shade(gb, lights, mats), rtol=1e-5)


@pytest.mark.parametrize(
    ("method", "options", "rtol"),
    [
        ("tiled", {"epsilon": 1e-9}, 1e-4),
        ("clustered", {"epsilon": 1e-9}, 1e-4),
        ("lightcuts", {"error_threshold": 0.01}, 0.01),
        ("lightcuts", {"cut_block": 2, "error_threshold": 0.01}, 0.05),
        ("stochastic", {"samples": 64}, 0.5),
        ("auto", {}, 0.05),
    ],
)
def test_every_method_splits_light_sets(small_buffers, method, options, rtol):
    """Before: tiled/clustered/lightcuts/stochastic died with INVALID_BUFFER_SIZE."""
    gb, lights, mats = _scene(1)
    stats: dict = {}
    img = ml.shade(
        gb, lights, mats, method=method, stats=stats, ambient_light=(0.1,) * 3, **options
    )
    truth = reference.shade(gb, lights, mats, ambient_light=(0.1,) * 3)
    assert stats["light_chunks"] >= N_LIGHTS // 128 or method == "auto"
    rel = np.abs(img - truth).max() / truth.max()
    assert rel <= rtol, rel


def test_buffers_not_made_of_lights_are_refused_clearly(small_buffers):
    rng = np.random.default_rng(2)
    h, w = 30, 40  # output planes of 3 × 1200 floats: over the 128-record limit
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
    gb = ml.GBuffer(pos, np.tile([0.0, 0, 1], (h, w, 1)), np.zeros((h, w), int), (0, 0, 3))
    _, lights, mats = _scene()
    match = rf"needs one device buffer of [\d,]+ bytes.*\({LIMIT:,} bytes.*method='brute'"
    with pytest.raises(ValueError, match=match):
        ml.shade(gb, lights, mats, method="tiled", epsilon=1e-4)
    np.testing.assert_allclose(
        ml.shade(gb, lights, mats), reference.shade(gb, lights, mats), rtol=1e-5
    )
