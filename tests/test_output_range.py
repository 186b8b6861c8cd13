"""One range policy (#11 item 1): results that fit the output precision are computed right
whatever the intensities; results that do not fit are refused, by every method."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from manylights import reference

GB1 = ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=(0, 0, 1))
HALF = ml.Materials([[0] * 3], [[0.5] * 3], [[0] * 3], [1])
OPTS = {"tiled": {"epsilon": 1e-30}, "clustered": {"epsilon": 1e-30}}
METHODS = ["brute", "tiled", "clustered", "lightcuts", "stochastic", "auto"]


@pytest.mark.parametrize("compensated", [True, False])
def test_issue_repro_two_bright_directional_lights(compensated):
    lights = ml.Lights([[0, 0, 1, 0]] * 2, [[1, 1, 1]] * 2, [2e38] * 2)
    img = ml.shade(GB1, lights, HALF, compensated=compensated)
    np.testing.assert_allclose(img, 2e38, rtol=1e-6)


@pytest.mark.parametrize("method", ["brute", "lightcuts", "stochastic", "auto"])
def test_result_beyond_float32_refused_by_every_method(method):
    lights = ml.Lights([[0, 0, 1, 0]] * 100, [[1, 1, 1]] * 100, [1e37] * 100)
    with pytest.raises(ValueError, match=r"is 5e\+38, beyond the float32 range.*float64"):
        ml.shade(GB1, lights, HALF, method=method)
    np.testing.assert_allclose(ml.shade(GB1, lights, HALF, precision="float64"), 5e38)


def _scene(seed):
    rng = np.random.default_rng(seed)
    h, w, n = 6, 9, 40
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
    nrm = rng.normal([0, 0, 1], 0.3, (h, w, 3))
    ids = rng.integers(-1, 2, (h, w))
    gb = ml.GBuffer(pos, nrm, ids, eye=(0, 0, 3))
    mats = ml.Materials(
        rng.uniform(0, 0.2, (2, 3)), rng.uniform(0, 1, (2, 3)), rng.uniform(0, 1, (2, 3)), [4, 20]
    )
    lp = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(0.3, 2, n), rng.integers(0, 2, n)]
    lp[lp[:, 3] == 0, 2] += 1
    att = ["inverse_square", "windowed"][seed % 2]
    radius = rng.uniform(1, 4, n) if att == "windowed" else None
    return gb, mats, lp, rng.uniform(0, 1, (n, 3)), rng.uniform(0.5, 2, n), att, radius


@pytest.mark.parametrize(("seed", "k"), [(3, 120), (4, 56), (5, 100)])
@pytest.mark.parametrize("method", METHODS)
def test_huge_intensities_scale_exactly(seed, k, method):
    """Intensities × 2**k: the image is 2**k times the plain one (power-of-two scaling is
    exact), where the plain kernels would overflow."""
    gb, mats, lp, col, inten, att, radius = _scene(seed)
    # the inverse-square bound 1/d_min² = 1e8 puts plain bounds at 2**(k + 34): k = 56 is
    # past lightcuts' own limit (its cuts went 55 % wrong), 100 and 120 past float32's
    plain = ml.Lights(lp, col, inten, attenuation=att, radius=radius)
    huge = ml.Lights(lp, col, np.ldexp(inten, k), attenuation=att, radius=radius)
    opts = {**OPTS.get(method, {}), "background": (0.25, 0.5, 1)}
    stats: dict = {}
    small = ml.shade(gb, plain, mats, method=method, ambient_light=(0.1,) * 3, **opts)
    big_opts = dict(opts)
    if "epsilon" in big_opts:
        big_opts["epsilon"] = np.ldexp(big_opts["epsilon"], k)
    big = ml.shade(
        gb,
        huge,
        mats,
        method=method,
        ambient_light=(np.ldexp(0.1, k),) * 3,
        stats=stats,
        **big_opts,
    )
    assert stats["radiance_scale"] < 1 or (k < 100 and method != "lightcuts")
    fg = gb.foreground
    assert np.isfinite(big).all()
    np.testing.assert_array_equal(
        big[~fg], np.broadcast_to(np.float32([0.25, 0.5, 1]), big[~fg].shape)
    )
    if method in ("brute", "tiled", "clustered"):  # exact methods: against float64 truth
        truth = reference.shade(gb, huge, mats, ambient_light=(np.ldexp(0.1, k),) * 3)
        np.testing.assert_allclose(big[fg], truth[fg], rtol=2e-5)
    np.testing.assert_allclose(
        big[fg].astype(np.float64), np.ldexp(small[fg].astype(np.float64), k), rtol=2e-5
    )


def test_ordinary_scenes_are_not_scaled():
    gb, mats, lp, col, inten, att, radius = _scene(6)
    stats: dict = {}
    ml.shade(gb, ml.Lights(lp, col, inten, attenuation=att, radius=radius), mats, stats=stats)
    assert stats["radiance_scale"] == 1.0


@pytest.mark.parametrize("method", ["brute", "lightcuts"])
def test_dark_scenes_bound_without_warnings(method):
    """Zero intensities and zero ambient give a bound of -inf, not NaN warnings."""
    dark = ml.Lights([[0, 0, 1, 1]] * 3, [[0, 0, 0]] * 3, attenuation="inverse_square")
    stats: dict = {}
    img = ml.shade(GB1, dark, HALF, method=method, stats=stats)
    assert stats["radiance_scale"] == 1.0 and not img.any()
