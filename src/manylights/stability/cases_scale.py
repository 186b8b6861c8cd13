"""Stability cases: light counts and dynamic range, image shapes, float32 range limits."""

from __future__ import annotations

import numpy as np

from ..records import GBuffer, Lights
from .scenes import MAT, WHITE, Scene, gb1, plane, random_lights

# --- many lights, dynamic range ------------------------------------------------------


def tiny_lights_scene(n: int, rng: np.random.Generator, h: int = 4, w: int = 8) -> Scene:
    """``n`` inverse-square lights of intensity ~1e-6 over an ``h × w`` plane patch."""
    pos, nrm = plane(h, w)
    gb = GBuffer(pos, nrm, np.zeros((h, w), int), eye=(0.1, 0.1, 3.0))
    xyz = np.c_[rng.uniform(-5, 5, (n, 2)), rng.uniform(1, 5, n)]
    lights = Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0.5, 1, (n, 3)),
        rng.uniform(0.5, 1.5, n) * 1e-6,
        attenuation="inverse_square",
    )
    return Scene(gb, lights, MAT, truth="float64-kernel", validate_pixels=4)


def million_lights(quick: bool) -> Scene:
    """1e6 (quick: 1e5) lights of intensity ~1e-6 summed per pixel (32 pixels)."""
    return tiny_lights_scene(100_000 if quick else 1_000_000, np.random.default_rng(5))


def dynamic_range(quick: bool) -> Scene:
    """Lights of intensity 1e4 and 1e-4 mixed (1e8); some pixels see only the dim ones."""
    rng = np.random.default_rng(6)
    pos, nrm = plane(4, 8, spacing=0.1)
    nrm = nrm.copy()
    nrm[:, 4:] = (0, 0, -1)  # right half faces away from the bright lights (z > 0)
    gb = GBuffer(pos, nrm, np.zeros((4, 8), int), eye=(0.0, 0.0, 3.0))
    n = 64
    xyz = np.c_[rng.uniform(-2, 2, (n, 2)), rng.choice([-1.0, 1.0], n) * rng.uniform(0.8, 3, n)]
    intensity = np.where(xyz[:, 2] > 0, 1e4, 1e-4) * rng.uniform(0.5, 1.5, n)
    lights = Lights(
        np.c_[xyz, np.ones(n)], rng.uniform(0.2, 1, (n, 3)), intensity, "inverse_square"
    )
    return Scene(gb, lights, MAT)


# --- image shapes ----------------------------------------------------------------------


def all_background(quick: bool) -> Scene:
    """Every pixel is background (material id −1)."""
    gb = GBuffer(np.zeros((3, 5, 3)), np.zeros((3, 5, 3)), np.full((3, 5), -1), (0, 0, 1))
    lights = random_lights(np.random.default_rng(7), 8, attenuation="windowed")
    return Scene(gb, lights, MAT, {"background": (0.25, 0.5, 1)})


def single_pixel(quick: bool) -> Scene:
    """A 1 × 1 image."""
    gb = gb1([[0.0, 0.0, 0.0]], [0, 0, 1], (0.1, 0, 2))
    return Scene(gb, random_lights(np.random.default_rng(8), 16), MAT)


def one_light(quick: bool) -> Scene:
    """A single light over a small image."""
    pos, nrm = plane(4, 8)
    gb = GBuffer(pos, nrm, np.zeros((4, 8), int), (0.1, 0.1, 3))
    return Scene(gb, Lights([[0.3, -0.2, 1.5, 1]], WHITE, attenuation="inverse_square"), MAT)


def no_lights(quick: bool) -> Scene:
    """An empty light set (valid): ambient only."""
    pos, nrm = plane(2, 4)
    gb = GBuffer(pos, nrm, np.zeros((2, 4), int), (0, 0, 3))
    return Scene(gb, Lights(np.zeros((0, 4)), np.zeros((0, 3))), MAT, {"ambient_light": (1, 2, 4)})


def tiled_image(quick: bool) -> Scene:
    """An image larger than one device tile, lights over several launches.

    Full mode: 2100 × 2048 pixels (> ``PIXEL_TILE`` = 2^22) and 3 lights. Quick mode:
    96 × 96 pixels with ``PIXEL_TILE`` = 1000 and ``LAUNCH_WORK`` = 2^14 patched in, so
    tiles, a ragged last tile and multi-launch accumulation are all exercised.
    """
    rng = np.random.default_rng(9)
    h, w = (96, 96) if quick else (2048, 2100)
    pos, nrm = plane(h, w, spacing=2.0 / w)
    ids = np.zeros((h, w), int)
    ids[::7, ::5] = -1
    gb = GBuffer(pos, nrm, ids, (0.1, 0.1, 3))
    lights = random_lights(rng, 200 if quick else 3)
    patch = {"PIXEL_TILE": 1000, "LAUNCH_WORK": 1 << 14} if quick else {}
    return Scene(gb, lights, MAT, patch=patch)


# --- float32 range: known bugs ---------------------------------------------------------


def dmin_underflow(quick: bool) -> Scene:
    """``d_min = 1e-200`` (d_min² underflows float32 and float64) and a light exactly at a pixel."""
    x = np.array([[0.1, 0.2, 0.0], [0.3, 0.2, 0.0]])
    gb = gb1(x, [0, 0, 1], eye=(0, 0, 3))
    lights = Lights(
        [[*x[0], 1], [0, 0, 1, 1]], WHITE * 2, attenuation="inverse_square", d_min=1e-200
    )
    return Scene(gb, lights, MAT, {"ambient_light": (0.2, 0.2, 0.2)})


def overflow_intensity(quick: bool) -> Scene:
    """A light of intensity 1e39 (finite in float64, inf in float32) behind the surface."""
    gb = gb1([[0, 0, 0], [0.1, 0, 0]], [0, 0, 1], (0, 0, 2))
    lights = Lights([[0, 0, 1, 1], [0, 0, -1, 1]], WHITE * 2, [1.0, 1e39])
    return Scene(gb, lights, MAT)


def overflow_position(quick: bool) -> Scene:
    """A point light at z = 1e39 (attenuation none: it lights like a directional light)."""
    gb = gb1([[0, 0, 0], [0.1, 0, 0]], [0, 0, 1], (0, 0, 2))
    lights = Lights([[0, 0, 1e39, 1], [0, 0, 1, 1]], WHITE * 2)
    return Scene(gb, lights, MAT)


def overflow_background(quick: bool) -> Scene:
    """A background colour of 1e39 (finite in float64, inf in float32)."""
    ids = np.array([[0, -1]])
    gb = GBuffer(np.zeros((1, 2, 3)), np.float64([[[0, 0, 1]] * 2]), ids, (0, 0, 2))
    return Scene(gb, Lights([[0, 0, 1, 1]], WHITE), MAT, {"background": (1e39, 0, 0)})
