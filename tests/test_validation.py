"""Bad input raises ValueError/TypeError naming the argument and what was expected."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import plane_scene

P = np.zeros((2, 3, 3), np.float32)
N = np.tile(np.float32([0, 0, 1]), (2, 3, 1))
IDS = np.zeros((2, 3), np.int32)
EYE = (0, 0, 5)
MATS = ml.Materials([[0.1] * 3], [[0.5] * 3], [[0.5] * 3], [8])
LIGHTS = ml.Lights([[0, 0, 1, 1]], [[1, 1, 1]])
GB = ml.GBuffer(P, N, IDS, EYE)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"position": P[..., :2]}, ValueError, r"position must have shape \(2, 3, 3\)"),
        ({"normal": N[0]}, ValueError, "normal must have shape"),
        ({"position": P.astype(np.int32)}, TypeError, "position must be float32 or float64"),
        ({"normal": N.astype(np.float16)}, TypeError, "normal must be float32 or float64"),
        ({"material_id": IDS.astype(float)}, TypeError, "material_id must be an integer"),
        ({"material_id": IDS[0]}, ValueError, r"material_id must have shape \(H, W\)"),
        ({"material_id": IDS - 2}, ValueError, "material_id must be >= -1"),
        ({"material_id": np.zeros((0, 0), int)}, ValueError, "H, W >= 1"),
        ({"eye": (0, 0)}, ValueError, r"eye must have shape \(3\)"),
        ({"eye": (0, 0, np.nan)}, ValueError, "eye contains NaN"),
        ({"position": np.where(True, np.nan, P)}, ValueError, "position contains NaN or Inf"),
        ({"normal": np.full_like(N, np.inf)}, ValueError, "normal contains NaN or Inf"),
    ],
)
def test_gbuffer_rejects(kwargs, exc, match):
    args = {"position": P, "normal": N, "material_id": IDS, "eye": EYE, **kwargs}
    with pytest.raises(exc, match=match):
        ml.GBuffer(**args)


def test_gbuffer_allows_nan_at_background():
    ids = IDS.copy()
    ids[0, 0] = -1
    pos = P.copy()
    pos[0, 0] = np.nan
    assert ml.GBuffer(pos, N, ids, EYE).foreground.sum() == 5


@pytest.mark.parametrize(
    ("component", "want"),
    [((3e38, 3e38, 3e38), True), ((np.inf, -np.inf, 0), False), ((1, np.nan, 1), False)],
)
def test_gbuffer_finite_check_at_foreground(component, want):
    """The check sums a pixel's components first: a finite pixel whose sum overflows is
    accepted, inf - inf and NaN are not; the same values at background pixels pass."""
    pos = np.tile(np.float32(component), (2, 3, 1))
    ids = IDS.copy()
    if want:
        assert ml.GBuffer(pos, N, ids, EYE).position.max() == np.float32(3e38)
    else:
        with pytest.raises(ValueError, match="position contains NaN or Inf at foreground"):
            ml.GBuffer(pos, N, ids, EYE)
    ids[:] = -1
    assert ml.GBuffer(pos, N, ids, EYE).foreground.sum() == 0


def test_gbuffer_accepts_fortran_order_and_copies():
    gb = ml.GBuffer(np.asfortranarray(P), N, np.asfortranarray(IDS), EYE)
    assert gb.position.flags.c_contiguous and not gb.position.flags.writeable


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"position": [[0, 0, 1]]}, ValueError, r"position must have shape \(N, 4\)"),
        ({"position": [[0, 0, 1, 0.5]]}, ValueError, r"w\) must be 0 \(directional\) or 1"),
        ({"position": [[0, 0, 0, 0]]}, ValueError, "zero-length direction"),
        ({"position": [[0, np.nan, 0, 1]]}, ValueError, "position contains NaN"),
        ({"position": [["a", "b", "c", "d"]]}, TypeError, "position must be a real numeric"),
        ({"color": [[1, 1]]}, ValueError, r"color must have shape \(1, 3\)"),
        ({"color": [[1, -1, 1]]}, ValueError, "color must be >= 0"),
        ({"intensity": [-1.0]}, ValueError, "intensity must be >= 0"),
        ({"intensity": [1.0, 2.0]}, ValueError, r"intensity must have shape \(1\)"),
        ({"intensity": [np.inf]}, ValueError, "intensity contains NaN or Inf"),
        (
            {"attenuation": "quadratic"},
            ValueError,
            "attenuation='quadratic' is not valid; expected one of none, inverse_square",
        ),
        ({"attenuation": "windowed"}, ValueError, "needs radius"),
        ({"attenuation": "windowed", "radius": [-1.0]}, ValueError, "radius must be >= 0"),
        ({"attenuation": "windowed", "radius": [0.0]}, ValueError, "radius must be > 0"),
        ({"radius": [1.0]}, ValueError, "radius is only used with attenuation='windowed'"),
        ({"d_min": 0}, ValueError, "d_min must be a finite number > 0"),
        ({"d_min": np.nan}, ValueError, "d_min must be a finite number > 0"),
    ],
)
def test_lights_reject(kwargs, exc, match):
    args = {"position": [[0, 0, 1, 1]], "color": [[1, 1, 1]], **kwargs}
    with pytest.raises(exc, match=match):
        ml.Lights(**args)


def test_empty_light_set_is_valid():
    lights = ml.Lights(np.zeros((0, 4)), np.zeros((0, 3)))
    assert len(lights) == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"ambient": np.zeros((0, 3))}, "at least one material"),
        ({"diffuse": [[0.5, 0.5]]}, r"diffuse must have shape \(1, 3\)"),
        ({"specular": [[0.5, -0.5, 0.5]]}, "specular must be >= 0"),
        ({"shininess": [-2.0]}, "shininess must be >= 0"),
        ({"shininess": [np.nan]}, "shininess contains NaN"),
    ],
)
def test_materials_reject(kwargs, match):
    args = {
        "ambient": [[0.1] * 3],
        "diffuse": [[0.5] * 3],
        "specular": [[0.5] * 3],
        "shininess": [8.0],
        **kwargs,
    }
    with pytest.raises(ValueError, match=match):
        ml.Materials(**args)


@pytest.mark.parametrize("impl", [ml.shade, ml.reference.shade])
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"method": "magic"}, ValueError, "method='magic' is not valid; expected one of brute"),
        ({"precision": "float16"}, ValueError, "precision='float16' is not valid"),
        ({"specular": "cook-torrance"}, ValueError, "specular='cook-torrance' is not valid"),
        ({"ambient_light": (1, 1)}, ValueError, r"ambient_light must have shape \(3\)"),
        ({"ambient_light": (1, -1, 1)}, ValueError, "ambient_light must be >= 0"),
        ({"background": (0, np.nan, 0)}, ValueError, "background contains NaN"),
    ],
)
def test_shade_rejects_options(impl, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        impl(GB, LIGHTS, MATS, **kwargs)


@pytest.mark.parametrize("impl", [ml.shade, ml.reference.shade])
def test_shade_rejects_records(impl):
    with pytest.raises(TypeError, match="gbuffer must be a manylights.GBuffer, got ndarray"):
        impl(P, LIGHTS, MATS)
    with pytest.raises(TypeError, match="lights must be a manylights.Lights"):
        impl(GB, [[0, 0, 1, 1]], MATS)
    with pytest.raises(TypeError, match="materials must be a manylights.Materials"):
        impl(GB, LIGHTS, None)
    gb = ml.GBuffer(P, N, IDS + 3, EYE)
    with pytest.raises(ValueError, match="material_id has id 3 but materials has only 1"):
        impl(gb, LIGHTS, MATS)


def test_unknown_device():
    with pytest.raises(ValueError, match="device='no-such-device' matches no OpenCL device"):
        ml.shade(GB, LIGHTS, MATS, device="no-such-device")
    with pytest.raises(TypeError, match="device must be None, a pyopencl.Device"):
        ml.shade(GB, LIGHTS, MATS, device=3.5)


# ------------------------------------------------------- records own their data (#11)


def test_lights_own_their_data_so_the_light_tree_is_not_stale():
    gb, mats, lp, col = plane_scene()
    base = lp.copy()
    lights = ml.Lights(base[:], col, attenuation="inverse_square")
    first = ml.shade(gb, lights, mats, method="lightcuts", precision="float64")
    base[:, 2] += 1  # a write through the caller's array must not reach the record
    again = ml.shade(gb, lights, mats, method="lightcuts", precision="float64")
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(lights.position, lp)


@pytest.mark.parametrize("attr", ["position", "color", "intensity"])
def test_lights_arrays_read_only_and_not_reassignable(attr):
    gb, mats, lp, col = plane_scene()
    lights = ml.Lights(lp, col)
    with pytest.raises(ValueError, match="read-only"):
        getattr(lights, attr)[0] = 5
    with pytest.raises(AttributeError):
        setattr(lights, attr, getattr(lights, attr).copy())


def test_gbuffer_and_materials_own_their_data():
    gb, mats, lp, col = plane_scene()
    pos = gb.position.copy()
    ids = np.zeros(gb.shape, np.int32)
    g2 = ml.GBuffer(pos, gb.normal.copy(), ids, eye=(0, 0, 4))
    pos[0, 0] = np.nan
    ids[0, 0] = -5
    assert np.isfinite(g2.position).all() and g2.material_id.min() == 0
    diffuse = np.full((1, 3), 0.5)
    m = ml.Materials([[0] * 3], diffuse, [[0] * 3], [1])
    diffuse[0, 0] = -1
    assert m.diffuse.min() == 0.5
    with pytest.raises(AttributeError):
        m.diffuse = diffuse


def test_tiny_directional_light_is_a_direction():
    gb, mats, _, _ = plane_scene()
    tiny = ml.Lights([[1e-200, 0, 1e-201, 0]], [[1, 1, 1]])
    unit = ml.Lights([[1, 0, 0.1, 0]], [[1, 1, 1]])
    np.testing.assert_allclose(ml.shade(gb, tiny, mats), ml.shade(gb, unit, mats), rtol=1e-6)
    with pytest.raises(ValueError, match="zero-length direction"):
        ml.Lights([[0, 0, 0, 0]], [[1, 1, 1]])
