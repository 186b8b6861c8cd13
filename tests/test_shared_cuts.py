"""method="lightcuts" with cut_block > 1: one cut per block of tiles, summed as virtual lights."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import lighttree, lighttree_pack
from manylights.methods.shared_cut_options import CUT_BLOCK, CUT_BLOCK_WINDOWED
from manylights.methods.virtual_lights import virtual_lights
from manylights.metrics import per_pixel_rel_error, rel_rmse
from test_lightcuts import AMBIENT, DIFFUSE, GLOSSY, spread_lights


def flat_scene(rng, h=20, w=28):
    """A floor (normal +z, 15 % background) under lights 0.3 to 1.5 above it."""
    y, x = np.mgrid[0:h, 0:w] / 10.0
    pos = np.stack([x, y, np.zeros_like(x)], axis=-1)
    ids = np.where(rng.random((h, w)) < 0.15, -1, rng.integers(0, 3, (h, w)))
    return ml.GBuffer(pos, np.broadcast_to([0.0, 0.0, 1.0], pos.shape), ids, eye=(1.4, 1, 4))


@pytest.mark.parametrize("cut_block", [2, 4])
@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_refined_to_the_leaves_is_exact(rng, cut_block, attenuation, precision):
    """Every light lit at the sample pixels: the cut of all lights (plus the directional
    ones, summed exactly) is brute force over each block."""
    gb = flat_scene(rng)
    n = 300
    xyz = np.c_[rng.uniform(-0.5, 3.2, n), rng.uniform(-0.5, 2.4, n), rng.uniform(0.3, 1.5, n)]
    lights = ml.Lights(
        np.r_[np.c_[xyz, np.ones(n)], [[0.2, 0.3, 1.0, 0.0]]],
        rng.uniform(0, 1, (n + 1, 3)),
        rng.uniform(0.5, 1.5, n + 1) / n,
        attenuation=attenuation,
        radius=np.full(n + 1, 10.0) if attenuation == "windowed" else None,
    )
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT)
    stats = {}
    img = ml.shade(
        gb, lights, mats, ambient_light=AMBIENT, method="lightcuts", error_threshold=1e-7,
        max_cut=1000, cut_block=cut_block, precision=precision, stats=stats,
    )  # fmt: skip
    assert rel_rmse(img, truth) < (1e-5 if precision == "float32" else 1e-12)
    assert stats["virtual_lights_mean"] == pytest.approx(n)  # every point light, once
    side = 4 if precision == "float32" else 2
    assert stats["block"] == (cut_block * side, cut_block * side)


@pytest.mark.parametrize("materials", [DIFFUSE, GLOSSY], ids=["diffuse", "glossy"])
def test_error_against_float64(rng, materials):
    """Measured, not guaranteed (the rule is checked at sample pixels only): on these
    scenes >= 99 % of pixels are within the threshold and the relative RMSE is below it."""
    gb, lights = random_gbuffer(rng, h=32, w=48), spread_lights(rng, 20000)
    truth = ml.shade(gb, lights, materials, ambient_light=AMBIENT, precision="float64")
    stats = {}
    img = ml.shade(
        gb, lights, materials, ambient_light=AMBIENT, method="lightcuts", error_threshold=0.02,
        max_cut=2000, cut_block=2, stats=stats,
    )  # fmt: skip
    err = per_pixel_rel_error(img, truth)[gb.foreground]
    assert np.mean(err <= 0.02) >= 0.99
    assert rel_rmse(img, truth) < 0.02
    assert stats["cut_mean"] < len(lights) / 4


def test_deterministic_and_close_to_per_tile_cuts(rng):
    gb, lights = random_gbuffer(rng, h=24, w=40), spread_lights(rng, 5000)
    mats = random_materials(rng)
    kw = dict(ambient_light=AMBIENT, method="lightcuts", error_threshold=0.05)
    a = ml.shade(gb, lights, mats, cut_block=3, **kw)
    b = ml.shade(gb, lights, mats, cut_block=3, **kw)
    np.testing.assert_array_equal(a, b)
    per_tile = ml.shade(gb, lights, mats, cut_block=1, **kw)
    assert rel_rmse(a, per_tile) < 0.05


def test_virtual_lights_carry_each_nodes_intensity(rng):
    """Row q: the representative's position, radiance scaled to the node's intensity."""
    lights = random_lights(rng, n=500, attenuation="windowed", directional=0.0)
    tree = lighttree.build_tree(lights, seed=3)
    eye = np.array([0.1, -0.2, 3.0])
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, eye, np.float64)
    table = virtual_lights(tree, lights, nodes, leaves, np.float64).records
    n = tree.n_internal
    assert table.shape == (n + len(lights), leaves.shape[1])
    np.testing.assert_array_equal(table[n:], leaves)
    rgb = slice(ml.device.layout.LIGHT_R, ml.device.layout.LIGHT_B + 1)
    np.testing.assert_allclose(table[:n, rgb].sum(1), tree.radiance.sum(1), rtol=1e-12)
    xyz = slice(ml.device.layout.LIGHT_X, ml.device.layout.LIGHT_Z + 1)
    np.testing.assert_array_equal(table[:n, xyz], leaves[tree.rep][:, xyz])


def test_directional_only_and_all_background(rng):
    gb = random_gbuffer(rng, h=12, w=12)
    lights = ml.Lights([[0.3, 0.2, 1.0, 0.0], [-0.5, 0.1, 0.8, 0.0]], np.ones((2, 3)))
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats)
    img = ml.shade(gb, lights, mats, method="lightcuts", cut_block=2)
    assert rel_rmse(img, truth) < 1e-6
    empty = ml.GBuffer(np.zeros((5, 7, 3)), np.ones((5, 7, 3)), -np.ones((5, 7), int), (0, 0, 1))
    img = ml.shade(empty, lights, mats, method="lightcuts", cut_block=2, background=(1, 0, 0))
    np.testing.assert_array_equal(img, np.broadcast_to(np.float32([1, 0, 0]), img.shape))


@pytest.mark.parametrize("value", [0, 65, 2.0, True, "4"])
def test_bad_cut_block(rng, value):
    gb = random_gbuffer(rng, h=4, w=4)
    with pytest.raises(ValueError, match="cut_block must be an integer in"):
        ml.shade(gb, random_lights(rng, n=10), DIFFUSE, method="lightcuts", cut_block=value)


@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
def test_default_cut_block_follows_the_lights(rng, attenuation):
    """cut_block=None (the default): blocks of 4×4 tiles, 6×6 for windowed lights' summed
    cuts (shared_cut_options.CUT_BLOCK_WINDOWED); a cut_block given is used as given, and a
    refined call keeps 4."""
    gb = flat_scene(rng, h=40, w=52)
    lights = random_lights(rng, n=50)
    if attenuation == "windowed":
        radius = rng.uniform(1, 3, len(lights))
        lights = ml.Lights(
            lights.position, lights.color, lights.intensity, attenuation="windowed", radius=radius
        )
    want = {"inverse_square": CUT_BLOCK, "windowed": CUT_BLOCK_WINDOWED}[attenuation]
    for options, block in (({}, want), ({"cut_block": 3}, 3), ({"cut_reuse": "refine"}, 4)):
        stats = {}
        ml.shade(gb, lights, DIFFUSE, method="lightcuts", stats=stats, **options)
        assert stats["cut_block"] == block
        assert stats["block"] == (4 * block, 4 * block)  # float32 tiles of 4x4 pixels
