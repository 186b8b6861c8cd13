"""method="auto" meets max_error on scenes it has not seen, and says what it chose."""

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


@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
@pytest.mark.parametrize("max_error", [0.05, 0.01])
def test_auto_meets_max_error(attenuation, max_error):
    rng = np.random.default_rng(2024)  # a scene not used while developing auto
    gb = random_gbuffer(rng, h=72, w=96)
    mats = random_materials(rng)
    lights = held_out_lights(rng, attenuation)
    stats = {}
    img = ml.shade(
        gb, lights, mats, method="auto", max_error=max_error, pilot_pixels=1024, stats=stats
    )
    truth = ml.shade(gb, lights, mats, precision="float64")
    assert rel_rmse(img, truth) <= max_error
    chosen = stats["auto"]["chosen"]
    assert chosen["method"] in ml.methods.names()
    assert chosen["method"] == "brute" or chosen["rel_rmse_upper95"] <= max_error
    assert len(stats["auto"]["candidates"]) >= 2


def test_auto_rejects_bad_target():
    rng = np.random.default_rng(1)
    gb = random_gbuffer(rng, h=8, w=8)
    lights = held_out_lights(rng, "windowed", n=10)
    with pytest.raises(ValueError, match=r"max_error must be a number in \(0, 1\)"):
        ml.shade(gb, lights, random_materials(rng), method="auto", max_error=0)
