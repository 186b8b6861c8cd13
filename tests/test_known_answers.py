"""Known answers for every documented convention, computed by hand in the test (issue 15).

The reference and the kernels share host helpers (``squared_distance_floor``, the layout),
so comparing them cannot catch a convention both get wrong. Here every expected value is
written out from ``conventions.py`` with plain arithmetic — no project helper — and every
implementation (``impls.IMPLS``: the reference, brute force in both precisions, the peers,
the approximate methods in their exact settings) must give it.

Geometry is chosen so that the numbers are exact or nearly so in float32: light, eye and
normal along axes where a convention does not need otherwise.
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from impls import IMPLS, RTOL, applicable

WHITE = [1.0, 1.0, 1.0]
CA, CD, CS = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.25, 0.125]), np.array([0.3, 0.4, 0.6])
#: The shininess of every test whose property does not depend on it (N·H = 1, unlit or
#: background pixels, the off-mirror lobes): one value, so the kernels specialized to a
#: constant shininess are one PoCL build per attenuation and light kind, not one per test.
S = 16.0


def mats(*shininess):
    m = len(shininess)
    return ml.Materials([CA] * m, [CD] * m, [CS] * m, list(shininess))


def pixels(pos, nrm, eye, ids=None):
    pos = np.asarray(pos, np.float64).reshape(1, -1, 3)
    nrm = np.broadcast_to(np.asarray(nrm, np.float64), pos.shape)
    ids = np.zeros(pos.shape[:2], int) if ids is None else np.asarray(ids).reshape(1, -1)
    return ml.GBuffer(pos, nrm.copy(), ids, eye)


def check(name, gb, lights, materials, expected, **kw):
    impl = IMPLS[name]
    out = impl.shade(gb, lights, materials, **kw)
    expected = np.asarray(expected, np.float64).reshape(out.shape)
    rtol = RTOL[impl.precision]
    np.testing.assert_allclose(out, expected, rtol=rtol, atol=rtol * np.abs(expected).max())
    return out


# --- attenuation: 1 / max(d², d_min²) -------------------------------------------------


@pytest.mark.parametrize("impl", applicable("inverse_square"))
def test_inverse_square_clamps_at_d_min_squared(impl):
    """Light A at d = 0.25 < d_min = 0.5: 1/d_min² = 4 (not 1/d_min = 2, not 1/d² = 16);
    light B at d = 2 > d_min: 1/d² = 1/4. Both on the normal, eye on it: N·L = N·H = 1."""
    gb = pixels([[0, 0, 0]], [0, 0, 1], eye=(0, 0, 4))
    lights = ml.Lights(
        [[0, 0, 0.25, 1], [0, 0, 2, 1]],
        [[1, 0.5, 0.25], WHITE],
        [1.0, 2.0],
        attenuation="inverse_square",
        d_min=0.5,
    )
    radiance = np.array([1, 0.5, 0.25]) * 4.0 + np.array(WHITE) * 2.0 / 4.0
    check(impl, gb, lights, mats(S), (CD + CS) * radiance)


@pytest.mark.parametrize("impl", applicable("windowed"))
def test_windowed_clamps_at_d_min_squared(impl):
    """The same lights windowed: A (r = 1) has (1 − (1/4)⁴)² / 0.5², B (r = 4) has
    (1 − (1/2)⁴)² / 2²."""
    gb = pixels([[0, 0, 0]], [0, 0, 1], eye=(0, 0, 4))
    lights = ml.Lights(
        [[0, 0, 0.25, 1], [0, 0, 2, 1]],
        [[1, 0.5, 0.25], WHITE],
        [1.0, 2.0],
        attenuation="windowed",
        radius=[1.0, 4.0],
        d_min=0.5,
    )
    att_a = (1 - 0.25**4) ** 2 / 0.5**2
    att_b = (1 - 0.5**4) ** 2 / 2.0**2
    radiance = np.array([1, 0.5, 0.25]) * att_a + np.array(WHITE) * 2.0 * att_b
    check(impl, gb, lights, mats(S), (CD + CS) * radiance)


@pytest.mark.parametrize("impl", applicable("inverse_square"))
def test_tiny_d_min_stays_finite_at_d_zero_neighbour(impl):
    """d_min = 1e-3 (d_min² = 1e-6, a normal float32): a light 1e-4 above the pixel gives
    exactly 1/d_min² = 1e6 per unit radiance."""
    gb = pixels([[0, 0, 0]], [0, 0, 1], eye=(0, 0, 1))
    lights = ml.Lights([[0, 0, 1e-4, 1]], [WHITE], attenuation="inverse_square", d_min=1e-3)
    check(impl, gb, lights, mats(S), (CD + CS) * 1e6)


# --- the specular lobe -------------------------------------------------------------------


def grazing_light_eye_below():
    """N = +z; a directional light just above the horizon, N·L = 0.01/√1.0001 > 0; the eye
    below the surface plane on the light's side, so N·H < 0 and R·V < 0: both lobes clamp
    to max(0, ·) = 0."""
    gb = pixels([[0, 0, 0]], [0, 0, 1], eye=(1, 0, -0.5))
    lights = ml.Lights([[1, 0, 0.01, 0]], [WHITE], [2.0])
    n_dot_l = 0.01 / np.sqrt(1 + 0.01**2)
    return gb, lights, n_dot_l


@pytest.mark.parametrize("specular", ["blinn-phong", "phong"])
@pytest.mark.parametrize("impl", applicable("none"))
def test_pow_zero_zero_is_one(impl, specular):
    """s = 0: the lobe is max(0, x)^0 = 1 wherever N·L > 0, also where x = N·H or R·V <= 0."""
    gb, lights, n_dot_l = grazing_light_eye_below()
    check(impl, gb, lights, mats(0.0), 2.0 * (CD * n_dot_l + CS * 1.0), specular=specular)


@pytest.mark.parametrize("specular", ["blinn-phong", "phong"])
@pytest.mark.parametrize("impl", applicable("none"))
def test_clamped_lobe_is_zero_for_positive_shininess(impl, specular):
    gb, lights, n_dot_l = grazing_light_eye_below()
    check(impl, gb, lights, mats(1.0), 2.0 * CD * n_dot_l, specular=specular)


@pytest.mark.parametrize("impl", applicable("none"))
def test_half_vector_undefined_gives_no_blinn_phong_lobe(impl):
    """L = −V exactly (light straight above, eye straight below): H = normalize(0) is
    undefined and the Blinn-Phong lobe is 0, even at s = 0 where pow(0, 0) would be 1.
    Phong there: R = L, R·V = −1, so its lobe is 0^s: 1 at s = 0, 0 at s = 16."""
    gb = pixels([[0, 0, 0], [0, 0, 0]], [0, 0, 1], eye=(0, 0, -2), ids=[0, 1])
    lights = ml.Lights([[0, 0, 1, 0]], [WHITE])
    m = mats(0.0, 16.0)
    check(impl, gb, lights, m, [CD, CD], specular="blinn-phong")
    check(impl, gb, lights, m, [CD + CS, CD], specular="phong")
    check(impl, gb, lights, m, [CD, CD], specular="none")


def off_mirror():
    """Light at 45° in the xz plane, eye off the mirror direction (towards −x, +y, +z)."""
    c = np.sqrt(0.5)
    view = np.array([-0.3, 0.4, 1.0])
    v = view / np.linalg.norm(view)
    gb = pixels([[0, 0, 0]], [0, 0, 1], eye=tuple(5 * v))
    lights = ml.Lights([[1, 0, 1, 0]], [WHITE], [1.5])
    l_dir = np.array([c, 0, c])
    return gb, lights, l_dir, v


@pytest.mark.parametrize("impl", applicable("none"))
def test_phong_off_the_mirror_direction(impl):
    """R = 2(N·L)N − L = (−c, 0, c); R·V = (0.3c + c)/|(−0.3, 0.4, 1)| ≈ 0.8222 (with the
    wrong R = 2(N·L)N + L it would be 2.7c/1.118 ≈ 1.708, and (R·V)^16 would be 5e3)."""
    gb, lights, l_dir, v = off_mirror()
    c = l_dir[2]
    r_dot_v = (0.3 * c + 1.0 * c) / np.sqrt(0.3**2 + 0.4**2 + 1.0)
    assert 0.8 < r_dot_v < 0.85
    check(impl, gb, lights, mats(S), 1.5 * (CD * c + CS * r_dot_v**S), specular="phong")


@pytest.mark.parametrize("impl", applicable("none"))
def test_blinn_phong_off_the_mirror_direction(impl):
    """H = normalize(L + V), components written out; N·H its z component."""
    gb, lights, l_dir, v = off_mirror()
    h = np.array([l_dir[0] + v[0], l_dir[1] + v[1], l_dir[2] + v[2]])
    n_dot_h = h[2] / np.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2)
    c = l_dir[2]
    check(impl, gb, lights, mats(S), 1.5 * (CD * c + CS * n_dot_h**S))


# --- unlit and background pixels, lights on the surface ------------------------------------


@pytest.mark.parametrize("impl", applicable("windowed"))
def test_zero_normal_gets_ambient_only(impl):
    """|N| = 0 is unlit: Ca ⊙ A exactly, with lights on every side."""
    gb = pixels([[0, 0, 0], [0.5, 0, 0]], [0, 0, 0], eye=(0, 0, 3))
    lights = ml.Lights(
        [[0, 0, 1, 1], [0, 0, -1, 1], [1, 0, 0, 1]],
        [WHITE] * 3,
        attenuation="windowed",
        radius=[5.0] * 3,
    )
    ambient = np.array([0.5, 1.0, 2.0])
    check(impl, gb, lights, mats(S), [CA * ambient] * 2, ambient_light=ambient)


@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
def test_light_at_the_shaded_point_adds_nothing(attenuation):
    """A point light exactly at x (d = 0) has no direction: only light B, 2 above on the
    normal with the eye on it too, lights x: (Cd + Cs)·att(2), plus the ambient term."""
    radius = {"radius": [1.0, 4.0]} if attenuation == "windowed" else {}
    lights = ml.Lights(
        [[0.5, 0.25, 0, 1], [0.5, 0.25, 2, 1]], [WHITE] * 2, attenuation=attenuation, **radius
    )
    att_b = {"none": 1.0, "inverse_square": 1 / 4, "windowed": (1 - 0.5**4) ** 2 / 4}
    gb = pixels([[0.5, 0.25, 0]], [0, 0, 1], eye=(0.5, 0.25, 3))
    ambient = np.array([1.0, 1.0, 1.0])
    expected = CA * ambient + (CD + CS) * att_b[attenuation]
    for name in applicable(attenuation):
        check(name, gb, lights, mats(S), expected, ambient_light=ambient)


@pytest.mark.parametrize("impl", applicable("windowed"))
def test_background_pixels_get_the_background_exactly(impl):
    """id −1 pixels: the background unchanged (negative and large values too), whatever
    their position and normal hold; foreground pixels beside them are shaded."""
    pos = np.array([[[np.nan, np.nan, np.nan], [0, 0, 0], [0, 0, 0]]])
    nrm = np.array([[[np.nan, 0, 0], [0, 0, 1], [0, 0, 1]]])
    gb = ml.GBuffer(pos, nrm, [[-1, 0, -1]], eye=(0, 0, 4))
    lights = ml.Lights([[0, 0, 2, 1]], [WHITE], attenuation="windowed", radius=[4.0])
    bg = np.array([-0.5, 2.0, 1e3])
    out = check(
        impl,
        gb,
        lights,
        mats(S),
        [bg, (CD + CS) * (1 - 0.5**4) ** 2 / 4, bg],
        background=bg,
    )
    np.testing.assert_array_equal(out[0, [0, 2]], np.broadcast_to(bg.astype(out.dtype), (2, 3)))


@pytest.mark.parametrize("impl", applicable("none"))
def test_directional_light_is_normalized_and_not_attenuated(impl):
    """xyz (0, 0, 7) points up: L = +z whatever its length; no fall-off with distance."""
    gb = pixels([[0, 0, 0], [3, 4, -100]], [0, 0, 1], eye=(0, 0, 1000))
    lights = ml.Lights([[0, 0, 7, 0]], [[1, 2, 4]])
    # V is +z only at the first pixel; at the second, N·H = cos(angle(V, z)/2)^… by hand
    v2 = np.array([0 - 3, 0 - 4, 1000 + 100.0])
    v2 = v2 / np.linalg.norm(v2)
    h2 = np.array([v2[0], v2[1], v2[2] + 1.0])
    n_dot_h2 = h2[2] / np.linalg.norm(h2)
    rad = np.array([1, 2, 4])
    check(impl, gb, lights, mats(S), [(CD + CS) * rad, (CD + CS * n_dot_h2**S) * rad])
