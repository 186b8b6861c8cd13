"""Shared cuts' ``strata_threshold``: members with small bounds are written fewer levels down."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_materials
from manylights.metrics import per_pixel_rel_error, rel_rmse
from test_lightcuts import AMBIENT, GLOSSY, spread_lights
from test_shared_cuts import flat_scene


def shade(gb, lights, mats, **opts):
    stats = {}
    img = ml.shade(
        gb, lights, mats, ambient_light=AMBIENT, method="lightcuts", cut_block=2,
        error_threshold=0.03, stats=stats, **opts,
    )  # fmt: skip
    return img, stats


def far_lights(rng, n, z=(6.0, 10.0)):
    """Inverse-square lights over a region 15x wider than flat_scene's floor, ``z`` above
    it: farther from every pixel than a block's extent (about 1.1)."""
    xyz = np.c_[rng.uniform(-20, 20, (n, 2)), rng.uniform(*z, n)]
    return ml.Lights(np.c_[xyz, np.ones(n)], rng.uniform(0, 1, (n, 3)),
                     rng.uniform(0.5, 1.5, n) * 400 / n, attenuation="inverse_square")  # fmt: skip


@pytest.mark.parametrize("strata", [2, 3])
def test_huge_threshold_writes_one_level(rng, strata):
    """The select pass does not depend on the written levels: with every member below the
    threshold and far from the block, the written cut is the strata=1 one (each node's two
    children, never the node alone), virtual light for virtual light."""
    gb, lights = flat_scene(rng), far_lights(rng, 20000)
    mats = random_materials(rng)
    coarse, st_coarse = shade(gb, lights, mats, strata=strata, strata_threshold=1e30)
    level1, st_level1 = shade(gb, lights, mats, strata=1, strata_threshold=0.0)
    np.testing.assert_array_equal(coarse, level1)
    assert st_coarse["virtual_lights_mean"] == st_level1["virtual_lights_mean"]
    assert st_coarse["cut_mean"] == st_level1["cut_mean"]
    _, st_level0 = shade(gb, lights, mats, strata=0, strata_threshold=1e30)
    assert st_level0["virtual_lights_mean"] < st_level1["virtual_lights_mean"]


def test_near_field_keeps_every_level(rng):
    """Lights hugging the floor: members within a block's extent of a sample pixel keep
    all their strata whatever their val: the image's error stays that of every member at
    every level (within 5 %), where one level per member doubles it."""
    gb = flat_scene(rng)
    xyz = np.c_[rng.uniform(-0.2, 3.0, 20000), rng.uniform(-0.2, 2.2, 20000),
                rng.uniform(0.01, 0.05, 20000)]  # fmt: skip
    lights = ml.Lights(np.c_[xyz, np.ones(len(xyz))], rng.uniform(0, 1, xyz.shape),
                       np.full(len(xyz), 1e-3), attenuation="inverse_square")  # fmt: skip
    mats = random_materials(rng)
    img, st = shade(gb, lights, mats, strata=2, strata_threshold=1e30)
    level1, st_level1 = shade(gb, lights, mats, strata=1, strata_threshold=0.0)
    full, st_full = shade(gb, lights, mats, strata=2, strata_threshold=0.0)
    assert st_level1["virtual_lights_mean"] < st["virtual_lights_mean"]
    assert st["virtual_lights_mean"] > 0.8 * st_full["virtual_lights_mean"]
    truth = ml.shade(gb, lights, mats, ambient_light=AMBIENT, precision="float64")
    assert rel_rmse(img, truth) <= 1.05 * rel_rmse(full, truth)
    assert rel_rmse(level1, truth) > 1.5 * rel_rmse(full, truth)


def test_virtual_lights_fall_with_the_threshold(rng):
    """Same cut at every threshold; the written virtual lights shrink from 2**strata per
    member (threshold 0) towards two per member."""
    gb, lights = flat_scene(rng), far_lights(rng, 20000)
    mats = random_materials(rng)
    counts, cuts = [], []
    for t in (0.0, 0.25, 0.5, 1.0, 1e30):
        _, st = shade(gb, lights, mats, strata=2, strata_threshold=t)
        assert st["strata_threshold"] == t
        counts.append(st["virtual_lights_mean"])
        cuts.append(st["cut_mean"])
    assert len(set(cuts)) == 1
    assert all(a >= b for a, b in zip(counts[:-1], counts[1:], strict=True))
    assert counts[0] > 1.5 * counts[-1]  # most members have inner grandchildren
    assert counts[0] > counts[2]  # and 0.5 drops some of them


@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
def test_defaults_per_attenuation(rng, attenuation):
    """strata 2 (windowed lights: with their window mixtures; shared cuts of representatives
    3); strata_threshold 1.0 with the horizon spread (the default for centroids but for
    windowed lights), 0.75 with window mixtures (windowed centroids), else 0.5."""
    gb = random_gbuffer(rng, h=16, w=16)
    lights = spread_lights(rng, 2000)
    if attenuation == "windowed":
        lights = ml.Lights(
            lights.position, lights.color, lights.intensity, attenuation="windowed",
            radius=rng.uniform(0.5, 50.0, len(lights)),
        )  # fmt: skip
    mats = random_materials(rng)
    _, st = shade(gb, lights, mats)
    assert st["strata_threshold"] == (0.75 if attenuation == "windowed" else 1.0)
    assert st["horizon_spread"] is (attenuation != "windowed")
    assert st["strata"] == 2
    assert st["window_mixture"] is (attenuation == "windowed")
    levels = "-DWRITE_MIN_LEVELS=0" if attenuation == "windowed" else "-DWRITE_MIN_LEVELS=1"
    assert levels in st["options"]
    _, st_rep = shade(gb, lights, mats, estimate="representative")
    assert st_rep["strata"] == (3 if attenuation == "windowed" else 2)
    assert st_rep["window_mixture"] is False
    assert st_rep["strata_threshold"] == 0.5
    _, st_plain = shade(gb, lights, mats, horizon_spread=False)
    assert st_plain["strata_threshold"] == (0.75 if attenuation == "windowed" else 0.5)
    st_tile = {}
    ml.shade(gb, lights, mats, method="lightcuts", cut_block=1, stats=st_tile)
    assert st_tile["strata"] == 2 and "strata_threshold" not in st_tile
    _, st_hoeffding = shade(gb, lights, mats, criterion="hoeffding")
    assert st_hoeffding["strata_threshold"] == 0.0


def test_default_threshold_error_against_float64(rng):
    """Measured, not guaranteed: glossy random scene, 20000 lights, the default (1.0)."""
    gb, lights = random_gbuffer(rng, h=32, w=48), spread_lights(rng, 20000)
    truth = ml.shade(gb, lights, GLOSSY, ambient_light=AMBIENT, precision="float64")
    img, st = shade(gb, lights, GLOSSY)
    assert st["strata_threshold"] == 1.0
    err = per_pixel_rel_error(img, truth)[gb.foreground]
    assert np.mean(err <= 0.02) >= 0.99
    assert rel_rmse(img, truth) < 0.01


@pytest.mark.parametrize(
    "opts, match",
    [
        ({"strata_threshold": -0.5}, r"strata_threshold must be a finite number >= 0 or None"),
        ({"strata_threshold": np.nan}, r"strata_threshold must be a finite number >= 0"),
        ({"strata_threshold": 0.5, "cut_block": 1}, r"strata_threshold=0.5 applies to shared"),
        (
            {"strata_threshold": 0.5, "criterion": "hoeffding"},
            r"strata_threshold=0.5 does not apply to criterion='hoeffding'",
        ),
        (
            {"strata_threshold": 0.5, "cut_reuse": "refine"},
            r"strata_threshold=0.5 applies to shared cuts only .*cut_reuse='refine'",
        ),
    ],
)
def test_bad_strata_threshold(rng, opts, match):
    gb, lights = random_gbuffer(rng, h=8, w=8), spread_lights(rng, 100)
    kw = {"cut_block": 2, **opts}
    with pytest.raises(ValueError, match=match):
        ml.shade(gb, lights, random_materials(rng), method="lightcuts", **kw)
