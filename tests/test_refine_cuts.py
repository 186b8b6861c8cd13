"""method="lightcuts", cut_reuse="refine": per-tile cuts refined from their block's cut."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.bench import scenes
from manylights.methods.refined_cuts import refine_threshold, tiles_of_blocks
from manylights.metrics import per_pixel_rel_error, rel_rmse
from test_lightcuts import AMBIENT, DIFFUSE, GLOSSY, spread_lights
from test_shared_cuts import flat_scene

REFINE = dict(method="lightcuts", cut_reuse="refine")


@pytest.fixture(scope="module", params=["clusters", "vpl", "glossy"])
def family_scene(request):
    """A small scene of the family (seed 2: neither a tuning nor a held-out seed), 2000 of
    its lights, and the float64 image."""
    scene = scenes.make_scene(request.param, (48, 32), seed=2)
    lights = scenes.make_lights("family", 900, scene, seed=2)
    kw = dict(scene.shade_kwargs, progress=False)
    truth = ml.shade(scene.gbuffer, lights, scene.materials, precision="float64", **kw)
    return scene, lights, kw, truth


def test_hoeffding_rule_at_every_pixel_of_families(family_scene):
    """The stated guarantee of the rule, now at every pixel (not only at the blocks'
    sample pixels): where no tile stopped at max_cut, the per-pixel relative error is
    <= error_threshold on >= 99.9 % of pixels."""
    scene, lights, kw, truth = family_scene
    stats = {}
    img = ml.shade(
        scene.gbuffer, lights, scene.materials, **REFINE, **kw, error_threshold=0.02,
        cut_block=4, stats=stats,
    )  # fmt: skip
    assert stats["unmet_fraction"] == 0  # (900 lights: a cut has at most 900 < max_cut nodes)
    err = per_pixel_rel_error(img, truth)[scene.gbuffer.foreground]
    assert np.mean(err <= 0.02) >= 0.999
    assert rel_rmse(img, truth) < 0.02
    assert stats["block_cut_mean"] <= stats["cut_mean"] < len(lights)
    assert stats["block_threshold"] == 0.02


@pytest.mark.parametrize("materials", [DIFFUSE, GLOSSY], ids=["diffuse", "glossy"])
def test_walter_rule_error_against_float64(rng, materials):
    """Walter's rule bounds no error (measured): >= 98 % of pixels within 2 % here, as per
    tile, from a coarser block cut (4x the threshold)."""
    gb, lights = random_gbuffer(rng, h=32, w=48), spread_lights(rng, 5000)
    truth = ml.shade(gb, lights, materials, ambient_light=AMBIENT, precision="float64")
    stats = {}
    img = ml.shade(
        gb, lights, materials, ambient_light=AMBIENT, **REFINE, criterion="walter",
        error_threshold=0.02, block_threshold=0.08, cut_block=4, max_cut=4096, stats=stats,
    )  # fmt: skip
    assert stats["unmet_fraction"] == 0
    assert stats["block_cut_mean"] < stats["cut_mean"]  # (the tiles refined further)
    err = per_pixel_rel_error(img, truth)[gb.foreground]
    assert np.mean(err <= 0.02) >= 0.98
    assert stats["cut_mean"] < len(lights) / 4


def test_lights_no_sample_pixel_sees_are_refined_at_every_pixel(rng):
    """Windowed lights of radius 0.12 over a floor: many reach pixels of a block but none of
    its 16 sample pixels. With a tiny threshold the rule refines every node that can reach
    a pixel to its leaves (a deterministic consequence: U > 0 there), so every pixel is
    brute force; summing the block's cut (cut_reuse="sum") misses those lights."""
    gb = flat_scene(rng, h=32, w=48)
    n = 400
    xyz = np.c_[rng.uniform(0, 4.8, n), rng.uniform(0, 3.2, n), rng.uniform(0.05, 0.2, n)]
    lights = ml.Lights(
        np.c_[xyz, np.ones(n)], rng.uniform(0, 1, (n, 3)), rng.uniform(0.5, 1.5, n) / n,
        attenuation="windowed", radius=np.full(n, 0.12),
    )  # fmt: skip
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT)
    fg = gb.foreground
    kw = dict(ambient_light=AMBIENT, method="lightcuts", error_threshold=1e-7, max_cut=1000)
    img = ml.shade(gb, lights, mats, **kw, cut_block=4, cut_reuse="refine", block_threshold=0.5)
    assert per_pixel_rel_error(img, truth)[fg].max() < 1e-4
    summed = ml.shade(gb, lights, mats, **kw, cut_block=4, strata=2)
    assert per_pixel_rel_error(summed, truth)[fg].max() > 0.05  # (the scene tells them apart)


@pytest.mark.parametrize(
    ("criterion", "precision", "strata"),
    [("hoeffding", "float32", 2), ("walter", "float32", 0), ("hoeffding", "float64", 2)],
)
def test_per_tile_block_at_the_target_reproduces_per_tile_lightcuts(
    rng, criterion, precision, strata
):
    """cut_block=1 and block_threshold=error_threshold: the select pass computes each tile's
    own lightcut (its lanes are the tile's pixels). "hoeffding" recomputes its sum before
    every stop, so the rule already holds and the refine pass adds no node: per-tile
    lightcuts' image within float rounding. "walter" tests its rule on bucketed keys
    (a quarter octave, conservative), freshly re-keyed here: a few tiles refine a few
    nodes further, never fewer."""
    gb, lights = random_gbuffer(rng, h=16, w=32), spread_lights(rng, 2000)
    mats = random_materials(rng)
    kw = dict(ambient_light=AMBIENT, method="lightcuts", criterion=criterion, strata=strata)
    kw.update(error_threshold=0.05, precision=precision, cut_block=1)
    per_tile, refined = {}, {}
    a = ml.shade(gb, lights, mats, **kw, stats=per_tile)
    b = ml.shade(gb, lights, mats, **kw, cut_reuse="refine", block_threshold=0.05, stats=refined)
    assert per_tile["unmet_fraction"] == 0
    assert refined["block_cut_mean"] == pytest.approx(per_tile["cut_mean"], rel=1e-12)
    if criterion == "hoeffding":
        tol = 1e-5 if precision == "float32" else 1e-12
        assert per_pixel_rel_error(b, a)[gb.foreground].max() < tol
        assert refined["cut_mean"] == per_tile["cut_mean"]
    else:
        assert per_tile["cut_mean"] <= refined["cut_mean"] < 1.01 * per_tile["cut_mean"]
        assert rel_rmse(b, a) < 0.01


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_bound_rule_holds_at_every_pixel_and_stops(rng, precision):
    """criterion="bound" refined from block cuts: the deterministic rule (Σ (U − L) <= ε'‖E‖,
    so ‖E − T‖ <= ε‖T‖) at every pixel, float32 adding its rounding, and the refinement
    stops there, far before the leaves (this kernel once tested only the Hoeffding sum, so
    "bound" refined every tile to its leaves)."""
    n, eps = 2000, 0.1
    centres = np.c_[rng.uniform(-3, 3, (4, 2)), rng.uniform(2, 3, 4)]
    xyz = centres[rng.integers(0, 4, n)] + rng.normal(0, 0.05, (n, 3))
    lights = ml.Lights(np.c_[xyz, np.ones(n)], rng.uniform(0, 1, (n, 3)), np.full(n, 40 / n))
    gb = random_gbuffer(rng, h=24, w=32)
    truth = ml.shade(gb, lights, DIFFUSE, ambient_light=AMBIENT, precision="float64")
    stats = {}
    img = ml.shade(
        gb, lights, DIFFUSE, ambient_light=AMBIENT, **REFINE, criterion="bound",
        error_threshold=eps, cut_block=4, max_cut=4096, precision=precision, stats=stats,
    )  # fmt: skip
    assert stats["unmet_fraction"] == 0
    assert per_pixel_rel_error(img, truth)[gb.foreground].max() <= eps * (1 + 1e-3)
    assert stats["block_cut_mean"] <= stats["cut_mean"] < n / 2


def test_directional_lights_refined_from_their_roots(rng):
    """Point lights from the block's cut, directional ones from their own tree's root: to
    the leaves, brute force (float32 rounding)."""
    gb = random_gbuffer(rng, h=20, w=28)
    lights = random_lights(rng, n=300, attenuation="inverse_square", directional=0.1)
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT)
    kw = dict(ambient_light=AMBIENT, **REFINE, error_threshold=1e-7, max_cut=1000)
    img = ml.shade(gb, lights, mats, **kw, cut_block=2)
    assert rel_rmse(img, truth) < 1e-5
    only = ml.Lights([[0.3, 0.2, 1.0, 0.0], [-0.5, 0.1, 0.8, 0.0]], np.ones((2, 3)))
    img = ml.shade(gb, only, mats, **kw, cut_block=3)
    assert rel_rmse(img, ml.reference.shade(gb, only, mats, ambient_light=AMBIENT)) < 1e-6
    empty = ml.GBuffer(np.zeros((5, 7, 3)), np.ones((5, 7, 3)), -np.ones((5, 7), int), (0, 0, 1))
    img = ml.shade(empty, lights, mats, **kw, cut_block=2, background=(1, 0, 0))
    np.testing.assert_array_equal(img, np.broadcast_to(np.float32([1, 0, 0]), img.shape))


def test_deterministic_and_max_cut_respected(rng):
    gb, lights = random_gbuffer(rng, h=24, w=40), spread_lights(rng, 20000)
    mats = random_materials(rng)
    kw = dict(ambient_light=AMBIENT, **REFINE, error_threshold=0.01, cut_block=3)
    stats = {}
    a = ml.shade(gb, lights, mats, **kw, stats=stats)
    np.testing.assert_array_equal(a, ml.shade(gb, lights, mats, **kw))
    assert stats["cut_max"] <= 1000 and stats["unmet_fraction"] > 0
    assert stats["cut_reuse"] == "refine" and stats["virtual_lights_mean"] == 0


def test_tiles_map_to_their_blocks(rng):
    gb = random_gbuffer(rng, h=37, w=53, background=0.6)
    lanes, tile_block = tiles_of_blocks(gb, block_px=8, vec=16)
    lanes = lanes.reshape(-1, 16)
    w = gb.shape[1]
    fg = gb.material_id.reshape(-1) >= 0
    keys = np.unique((np.flatnonzero(fg) // w // 8) * -(-w // 8) + np.flatnonzero(fg) % w // 8)
    for tile, blk in zip(lanes, tile_block, strict=True):
        pix = tile[tile >= 0]
        assert fg[pix].any()
        key = (pix // w // 8) * -(-w // 8) + pix % w // 8
        assert np.all(key == keys[blk])
    covered = lanes[lanes >= 0]
    assert np.unique(covered).size == covered.size  # each pixel in one tile at most
    assert np.isin(np.flatnonzero(fg), covered).all()  # every foreground pixel shaded


def test_default_block_threshold():
    assert refine_threshold("refine", 0.02, None) == 0.02
    assert refine_threshold("refine", 0.02, 0.08) == 0.08
    assert refine_threshold("refine", 0.7, None) == 0.7


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"cut_reuse": "share"}, "cut_reuse='share' is not valid"),
        ({"cut_reuse": "refine", "block_threshold": 1.5}, "block_threshold must be"),
        ({"cut_reuse": "refine", "block_threshold": 0.01}, "finer than error_threshold"),
        ({"cut_block": 4, "block_threshold": 0.1}, "applies to cut_reuse='refine' only"),
        ({"cut_reuse": "refine", "max_cut": 1}, "max_cut=1 is less than 2"),
    ],
)
def test_bad_options(rng, options, match):
    gb = random_gbuffer(rng, h=4, w=4)
    lights = random_lights(rng, n=10, attenuation="inverse_square", directional=0.3)
    with pytest.raises(ValueError, match=match):
        ml.shade(gb, lights, DIFFUSE, method="lightcuts", error_threshold=0.02, **options)
