"""Records own their data; option values are checked by name; seeds are whole (#11)."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml


def _scene(n=20, seed=0):
    rng = np.random.default_rng(seed)
    h, w = 6, 8
    pos = np.zeros((h, w, 3))
    pos[..., 0], pos[..., 1] = np.meshgrid(np.linspace(-1, 1, w), np.linspace(-1, 1, h))
    nrm = np.tile([0.0, 0.0, 1.0], (h, w, 1))
    gb = ml.GBuffer(pos, nrm, np.zeros((h, w), np.int32), eye=(0, 0, 4))
    mats = ml.Materials([[0] * 3], [[0.6] * 3], [[0.3] * 3], [8])
    lp = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(0.5, 2, n), np.ones(n)]
    col = rng.uniform(0.2, 1, (n, 3))
    return gb, mats, lp, col


def test_lights_own_their_data_so_the_light_tree_is_not_stale():
    gb, mats, lp, col = _scene()
    base = lp.copy()
    lights = ml.Lights(base[:], col, attenuation="inverse_square")
    first = ml.shade(gb, lights, mats, method="lightcuts", precision="float64")
    base[:, 2] += 1  # a write through the caller's array must not reach the record
    again = ml.shade(gb, lights, mats, method="lightcuts", precision="float64")
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(lights.position, lp)


@pytest.mark.parametrize("attr", ["position", "color", "intensity"])
def test_lights_arrays_read_only_and_not_reassignable(attr):
    gb, mats, lp, col = _scene()
    lights = ml.Lights(lp, col)
    with pytest.raises(ValueError, match="read-only"):
        getattr(lights, attr)[0] = 5
    with pytest.raises(AttributeError):
        setattr(lights, attr, getattr(lights, attr).copy())


def test_gbuffer_and_materials_own_their_data():
    gb, mats, lp, col = _scene()
    pos = gb.position.copy()
    ids = np.zeros(gb.shape, np.int32)
    g2 = ml.GBuffer(pos, gb.normal.copy(), ids, eye=(0, 0, 4))
    pos[0, 0] = np.nan
    ids[0, 0] = -5
    assert np.isfinite(g2.position).all() and g2.material_id.min() == 0
    diffuse = np.full((1, 3), 0.5)
    m = ml.Materials([[0] * 3], diffuse, [[0] * 3], [1])
    diffuse[0, 0] = -1
    assert m.diffuse.min() == 0.5
    with pytest.raises(AttributeError):
        m.diffuse = diffuse
