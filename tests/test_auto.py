"""method="auto": where approximate methods must be chosen it chooses one and meets
max_error against float64 near the target; the same inputs give the same choice and image;
float64 and directional lights; a clear refusal of a bad target."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_materials
from manylights.metrics import rel_rmse


def held_out_lights(rng, attenuation, n=3000):
    xyz = np.c_[rng.uniform(-1.2, 1.2, (n, 2)), rng.uniform(0.3, 1.5, n)]
    radius = rng.uniform(0.2, 0.6, n) if attenuation == "windowed" else None
    return ml.Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.5, 1.5, n) / n,
        attenuation=attenuation,
        radius=radius,
    )


@pytest.fixture(scope="module")
def many_lights():
    """48×64 pixels × 20,000 dim inverse-square lights, a seed not used while developing
    auto: brute force costs several times a light-tree method's time here (measured on the
    pilot: 0.67 s vs 0.15 s for lightcuts cut_block=4, box loaded), so auto must trade."""
    rng = np.random.default_rng(2024)
    gb = random_gbuffer(rng, h=48, w=64)
    mats = random_materials(rng)
    lights = held_out_lights(rng, "inverse_square", n=20_000)
    return gb, lights, mats, ml.shade(gb, lights, mats, precision="float64")


TARGET = 0.03


def test_auto_chooses_an_approximate_method_near_the_target(many_lights):
    """Not brute force, not an exact setting; the whole image within the target against
    float64, and near it: auto spends the error it is allowed."""
    gb, lights, mats, truth = many_lights
    stats = {}
    img = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=stats)
    chosen = stats["auto"]["chosen"]
    assert chosen["method"] != "brute" and chosen["rel_rmse"] > 1e-4, chosen
    err = rel_rmse(img, truth)
    assert TARGET / 20 <= err <= TARGET
    assert chosen["rel_rmse_upper95"] <= TARGET
    assert err <= 2 * chosen["rel_rmse_upper95"]  # the pilot's estimate stood for the image
    refused = [c for c in stats["auto"]["candidates"] if "refused" in c]
    assert refused == []  # inverse-square lights: every method takes them (epsilon given)


def test_auto_same_inputs_same_choice_same_image(many_lights):
    """Issue 11 item 7: the same call twice (also with new records holding the same
    values) makes the same choice and gives the same image."""
    gb, lights, mats, _ = many_lights
    first, second, copied = {}, {}, {}
    a = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=first)
    b = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=second)
    same = ml.Lights(
        np.array(lights.position), np.array(lights.color), np.array(lights.intensity),
        attenuation=lights.attenuation,
    )  # fmt: skip
    c = ml.shade(gb, same, mats, method="auto", max_error=TARGET, stats=copied)
    assert second["auto"]["cached"] and copied["auto"]["cached"]
    assert second["auto"]["chosen"] == first["auto"]["chosen"] == copied["auto"]["chosen"]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_auto_decides_again_when_the_inputs_change():
    """A light moved in place of a copy: a new decision, not the one kept for the old set."""
    rng = np.random.default_rng(11)
    gb, mats = random_gbuffer(rng, h=8, w=8), random_materials(rng)
    lights = held_out_lights(rng, "windowed", n=50)
    first, again, moved_stats = {}, {}, {}
    ml.shade(gb, lights, mats, method="auto", stats=first)
    ml.shade(gb, lights, mats, method="auto", stats=again)
    moved = lights.position.copy()
    moved[0, 2] += 0.5
    other = ml.Lights(moved, lights.color, lights.intensity, "windowed", lights.radius)
    ml.shade(gb, other, mats, method="auto", stats=moved_stats)
    assert [s["auto"]["cached"] for s in (first, again, moved_stats)] == [False, True, False]


def test_auto_float64_with_directional_lights():
    """float64 and a mix of point and directional lights: the target met against the
    reference; at a target only exact candidates meet, float64 exactness (1e-12)."""
    rng = np.random.default_rng(7)
    gb, mats = random_gbuffer(rng, h=24, w=32), random_materials(rng)
    point = held_out_lights(rng, "inverse_square", n=2000)
    n_dir = 6
    sun = np.c_[rng.normal(size=(n_dir, 3)) + [0, 0, 2], np.zeros(n_dir)]
    lights = ml.Lights(
        np.r_[point.position, sun],
        np.r_[point.color, rng.uniform(0, 1, (n_dir, 3))],
        np.r_[point.intensity, np.full(n_dir, 0.05)],
        attenuation="inverse_square",
    )
    truth = ml.reference.shade(gb, lights, mats)
    for target, tol in ((0.02, 0.02), (1e-9, 1e-12)):
        stats = {}
        img = ml.shade(
            gb, lights, mats, method="auto", precision="float64", max_error=target, stats=stats
        )
        assert img.dtype == np.float64
        assert rel_rmse(img, truth) <= tol, stats["auto"]["chosen"]


def test_auto_rejects_bad_target():
    rng = np.random.default_rng(1)
    gb = random_gbuffer(rng, h=8, w=8)
    lights = held_out_lights(rng, "windowed", n=10)
    with pytest.raises(ValueError, match=r"max_error must be a number in \(0, 1\)"):
        ml.shade(gb, lights, random_materials(rng), method="auto", max_error=0)
