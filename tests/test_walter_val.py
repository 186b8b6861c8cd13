"""CRITERION_WALTER's node val (``kernels/lighttree.h`` ``walter_val``): U, weighted where
the node's estimate is biased by the pixel's horizon."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_lights
from manylights.device import layout
from test_lightcuts import DIFFUSE
from weight_probe import probe_weights

#: The probed val for u = 1 (wd) and u = 0 (ws), with l = 0 (a bound's floor).
PROBE_CALL = (
    "__global const real *nd = extra + r * NODE_STRIDE; "
    "wd = walter_val(ONE, ZERO, nd, &p); ws = walter_val(ZERO, ZERO, nd, &p)"
)


def floor_and_boxes(eye):
    """A floor at z = 0 (normal +z) seen from ``eye``, and node records of two boxes over
    it (eye-relative): one wholly above its plane, one across it."""
    y, x = np.mgrid[0:8, 0:8] / 4.0
    pos = np.stack([x, y, np.zeros_like(x)], axis=-1)
    gb = ml.GBuffer(pos, np.broadcast_to([0.0, 0.0, 1.0], pos.shape), np.zeros((8, 8), int), eye)
    nodes = np.zeros((2, layout.NODE_STRIDE))
    for row, (z0, z1) in enumerate(((0.5, 1.0), (-0.2, 0.3))):
        nodes[row, layout.NODE_LO : layout.NODE_LO + 3] = np.array([0.2, 0.3, z0]) - eye
        nodes[row, layout.NODE_HI : layout.NODE_HI + 3] = np.array([1.5, 1.2, z1]) - eye
    return gb, nodes


@pytest.mark.parametrize(
    ("attenuation", "option", "above", "across"),
    [
        ("windowed", "-DWINDOW_STRADDLE=1", 1.0, 2.5),  # shared cuts of window mixtures
        ("windowed", "-DWINDOW_STRADDLE=0", 1.0, 1.0),
        ("inverse_square", "-DWINDOW_STRADDLE=1", 2.5, 2.5),  # l = 0 < u: STRADDLE_WEIGHT
    ],
)
def test_walter_val_weights(rng, attenuation, option, above, across):
    """Windowed lights with WINDOW_STRADDLE: U for a box wholly above every pixel's
    tangent plane, STRADDLE_WEIGHT · U (2.5 U) for one across it, 0 where U = 0; without
    it U; other lights STRADDLE_WEIGHT · U wherever L = 0 < U, the box aside."""
    eye = np.array([0.9, -2.0, 3.0])
    gb, nodes = floor_and_boxes(eye)
    lights = random_lights(rng, n=4, attenuation=attenuation, directional=0.0)
    records = np.zeros((2, layout.LIGHT_STRIDE))
    got = probe_weights(PROBE_CALL, option, gb, lights, DIFFUSE, records, nodes,
                        specular="none", header="lighttree.h")  # fmt: skip
    np.testing.assert_allclose(got.wd[:, 0], above, rtol=1e-6)
    np.testing.assert_allclose(got.wd[:, 1], across, rtol=1e-6)
    assert np.all(got.ws == 0)
