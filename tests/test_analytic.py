"""Analytic cases (pbrt-style), checked on both the OpenCL kernel and the reference."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml

IMPLS = {"opencl": ml.shade, "reference": ml.reference.shade}
RTOL = {"opencl": 2e-6, "reference": 1e-13}


def plane(h=4, w=5, z=0.0, eye=(0.0, 0.0, 3.0)):
    """A patch of the plane z = const facing +z, every pixel material 0."""
    ys, xs = np.mgrid[0:h, 0:w]
    pos = np.stack([0.1 * xs, 0.1 * ys, np.full(xs.shape, z)], -1).astype(np.float32)
    nrm = np.broadcast_to(np.float32([0, 0, 1]), pos.shape)
    return ml.GBuffer(pos, nrm, np.zeros((h, w), int), eye=eye)


def single_pixel(eye=(0.0, 0.0, 2.0)):
    return ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=eye)


MATS = ml.Materials([[0.1, 0.2, 0.3]], [[0.5, 0.25, 0.125]], [[0.3, 0.3, 0.3]], [16.0])


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("d", [0.5, 1.0, 3.0])
def test_light_along_normal_inverse_square(impl, d):
    """Light and eye on the normal: N·L = N·H = 1, so color = (Cd + Cs) · I / d²."""
    lights = ml.Lights([[0, 0, d, 1]], [[1, 1, 1]], [2.0], attenuation="inverse_square")
    out = IMPLS[impl](single_pixel(eye=(0, 0, 5)), lights, MATS)[0, 0]
    expected = (MATS.diffuse[0] + MATS.specular[0]) * 2.0 / d**2
    np.testing.assert_allclose(out, expected, rtol=RTOL[impl])


@pytest.mark.parametrize("impl", IMPLS)
def test_light_off_axis_blinn_phong(impl):
    """Light at 45°, eye on the normal: N·L = cos45°, H at 22.5° so N·H = cos22.5°."""
    d = 2.0
    c = np.sqrt(0.5)
    lights = ml.Lights([[d * c, 0, d * c, 1]], [[1, 1, 1]], attenuation="inverse_square")
    out = IMPLS[impl](single_pixel(eye=(0, 0, 4)), lights, MATS)[0, 0]
    expected = (MATS.diffuse[0] * c + MATS.specular[0] * np.cos(np.pi / 8) ** 16) / d**2
    np.testing.assert_allclose(out, expected, rtol=RTOL[impl])


@pytest.mark.parametrize("impl", IMPLS)
def test_phong_mirror_direction(impl):
    """Phong: eye in the mirror direction of the light gives R·V = 1."""
    c = np.sqrt(0.5)
    lights = ml.Lights([[c, 0, c, 0]], [[1, 1, 1]])
    out = IMPLS[impl](single_pixel(eye=(-c, 0, c)), lights, MATS, specular="phong")[0, 0]
    np.testing.assert_allclose(out, MATS.diffuse[0] * c + MATS.specular[0], rtol=RTOL[impl])


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
def test_split_intensity_is_linear(impl, attenuation):
    """N lights of intensity I/N at one place equal one light of intensity I."""
    gb = plane()
    n = 7
    radius = {"radius": [3.0]} if attenuation == "windowed" else {}
    one = ml.Lights([[0.2, 0.1, 1.0, 1]], [[1, 0.5, 0.2]], [3.5], attenuation=attenuation, **radius)
    radius_n = {"radius": [3.0] * n} if attenuation == "windowed" else {}
    many = ml.Lights(
        [[0.2, 0.1, 1.0, 1]] * n,
        [[1, 0.5, 0.2]] * n,
        [3.5 / n] * n,
        attenuation=attenuation,
        **radius_n,
    )
    a = IMPLS[impl](gb, one, MATS)
    b = IMPLS[impl](gb, many, MATS)
    np.testing.assert_allclose(b, a, rtol=10 * RTOL[impl])


@pytest.mark.parametrize("impl", IMPLS)
def test_light_behind_surface_adds_nothing(impl):
    lights = ml.Lights([[0.1, 0.2, -1.0, 1], [0, 1, -0.5, 0]], [[1, 1, 1], [1, 1, 1]])
    out = IMPLS[impl](plane(), lights, MATS, ambient_light=(0.5, 0.5, 0.5))
    np.testing.assert_allclose(
        out, np.broadcast_to(MATS.ambient[0] * 0.5, out.shape), rtol=RTOL[impl]
    )


@pytest.mark.parametrize("impl", IMPLS)
def test_no_lights_gives_ambient_only(impl):
    lights = ml.Lights(np.zeros((0, 4)), np.zeros((0, 3)))
    out = IMPLS[impl](plane(), lights, MATS, ambient_light=(1.0, 2.0, 4.0))
    np.testing.assert_allclose(
        out, np.broadcast_to(MATS.ambient[0] * [1, 2, 4], out.shape), rtol=RTOL[impl]
    )


@pytest.mark.parametrize("impl", IMPLS)
def test_directional_equals_far_point_light(impl):
    """A directional light equals a point light very far along its direction ("none")."""
    direction = np.array([0.3, -0.2, 1.0])
    far = 1e7 * direction / np.linalg.norm(direction)
    a = IMPLS[impl](plane(), ml.Lights([[*direction, 0]], [[1, 1, 1]]), MATS)
    b = IMPLS[impl](plane(), ml.Lights([[*far, 1]], [[1, 1, 1]]), MATS)
    np.testing.assert_allclose(b, a, rtol=max(1e-6, RTOL[impl]))


@pytest.mark.parametrize("impl", IMPLS)
def test_light_at_shaded_point_adds_nothing(impl):
    for att in ("none", "inverse_square"):
        lights = ml.Lights([[0, 0, 0, 1]], [[1, 1, 1]], attenuation=att)
        out = IMPLS[impl](single_pixel(), lights, MATS)
        np.testing.assert_array_equal(out, 0.0)


@pytest.mark.parametrize("impl", IMPLS)
def test_windowed_has_finite_support(impl):
    """Beyond its radius a windowed light contributes exactly nothing."""
    lights = ml.Lights([[0, 0, 2.0, 1]], [[1, 1, 1]], attenuation="windowed", radius=[1.99])
    np.testing.assert_array_equal(IMPLS[impl](single_pixel(), lights, MATS), 0.0)
    inside = ml.Lights([[0, 0, 1.0, 1]], [[1, 1, 1]], attenuation="windowed", radius=[2.0])
    win = (1 - (1 / 2) ** 4) ** 2
    out = IMPLS[impl](single_pixel(eye=(0, 0, 3)), inside, MATS)[0, 0]
    np.testing.assert_allclose(out, win * (MATS.diffuse[0] + MATS.specular[0]), rtol=RTOL[impl])


@pytest.mark.parametrize("impl", IMPLS)
def test_shininess_zero_is_constant_lobe(impl):
    """pow(0, 0) = 1: with s = 0 the lobe is 1 wherever N·L > 0, even where N·H <= 0."""
    mats = ml.Materials([[0, 0, 0]], [[0, 0, 0]], [[1, 1, 1]], [0.0])
    lights = ml.Lights([[1, 0, 0.01, 0]], [[1, 1, 1]])  # grazing light, N·L > 0
    out = IMPLS[impl](single_pixel(eye=(-1, 0, 0.001)), lights, mats)[0, 0]
    np.testing.assert_allclose(out, [1, 1, 1], rtol=RTOL[impl])
