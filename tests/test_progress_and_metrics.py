"""The progress-bar path of every method, and ``metrics.py`` against answers by hand.

With ``progress=True`` each method draws a bar that reaches 100 % and gives exactly the
image it gives without one (the bar path waits after each launch; nothing else changes).
The metrics' definitions (``manylights.metrics`` docstring) are checked on arrays small
enough to work out on paper.
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import metrics, shading

SETTINGS = {
    "brute": {},
    "tiled": {"epsilon": 1e-4},
    "clustered": {"epsilon": 1e-4},
    "lightcuts": {},
    "lightcuts-shared": {"cut_block": 2},
    "stochastic": {"samples": 16},
}


@pytest.mark.parametrize("name", list(SETTINGS))
def test_progress_bar_reaches_the_end_and_changes_nothing(name, capsys, monkeypatch):
    rng = np.random.default_rng(21)
    gb, mats = random_gbuffer(rng, h=24, w=40), random_materials(rng)
    lights = random_lights(rng, n=300, attenuation="inverse_square")
    monkeypatch.setattr(shading, "LAUNCH_WORK", 1 << 14)  # brute: several launches, updates
    method = "lightcuts" if name == "lightcuts-shared" else name
    kw = dict(method=method, **SETTINGS[name])
    quiet = ml.shade(gb, lights, mats, progress=False, **kw)
    assert capsys.readouterr().err == ""
    barred = ml.shade(gb, lights, mats, progress=True, **kw)
    err = capsys.readouterr().err
    assert "100%" in err, err
    np.testing.assert_array_equal(barred, quiet)


# --- metrics -----------------------------------------------------------------------------


def test_rel_rmse_by_hand():
    truth = np.array([[[1.0, 0, 0], [0, 1, 0]]])
    image = np.array([[[1.0, 0, 0], [0, 2, 0]]])
    # sqrt((0 + 1) / (1 + 1))
    assert metrics.rel_rmse(image, truth) == pytest.approx(np.sqrt(0.5), rel=1e-15)
    assert metrics.rel_rmse(truth, truth) == 0.0
    assert metrics.rel_rmse(2 * truth, truth) == pytest.approx(1.0, rel=1e-15)


def test_per_pixel_relative_error_and_its_floor_by_hand():
    truth = np.array([[3.0, 4, 0], [0, 0, 0], [0, 0, 1e-6]])
    image = np.array([[3.0, 4, 1], [0, 0, 0.01], [0, 0, 0]])
    # norms 5, 0, 1e-6; RMS of the norms sqrt((25 + 0 + 1e-12) / 3); floor 1e-3 of it
    rms = np.sqrt((25 + 1e-12) / 3)
    floor = 1e-3 * rms
    expected = [1 / 5, 0.01 / floor, 1e-6 / max(1e-6, floor)]
    got = metrics.per_pixel_rel_error(image, truth)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert metrics.max_rel_error(image, truth) == pytest.approx(0.01 / floor, rel=1e-12)
    assert metrics.frac_above(image, truth, 0.1) == pytest.approx(2 / 3)
    assert metrics.frac_above(image, truth, 0.5) == pytest.approx(1 / 3)
    # a floor of 0 makes the black pixel's error relative to nothing: infinite
    assert np.isinf(metrics.per_pixel_rel_error(image, truth, floor=0)[1])
    # the shape follows the image's leading axes
    assert metrics.per_pixel_rel_error(image.reshape(1, 3, 3), truth.reshape(1, 3, 3)).shape == (
        1,
        3,
    )


def test_black_truth_and_empty_images():
    zero = np.zeros((2, 2, 3))
    assert metrics.max_rel_error(zero, zero) == 0.0
    assert np.isinf(metrics.max_rel_error(zero + 1, zero))
    empty = np.zeros((0, 3))
    assert metrics.max_rel_error(empty, empty) == 0.0
    assert metrics.frac_above(empty, empty, 0.1) == 0.0
