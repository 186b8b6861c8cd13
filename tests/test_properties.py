"""Property-based tests (hypothesis): random scenes large enough to exercise the machinery.

Each example draws a *layout* (image up to 9 × 40 pixels, i.e. up to 23 work-items of
16 pixels; up to 200 lights, i.e. several Kahan blocks of 64; attenuation, specular mode,
light kinds) and a seed; the arrays come from ``numpy.random.default_rng(seed)``, so a
failure prints the layout and seed that reproduce it. The launch size
(``manylights.shading.LAUNCH_WORK``) and the device tile (``PIXEL_TILE``) are drawn too,
so a scene is split into several launches (each takes at least 64 lights) and tiles.

Drawn scenes stay clear of the documented float32 limits (``manylights stability``
measures those): lights >= 0.6 from every surface point, the eye <= ~6 away; pixels that
see some light at ``|N·L| < 1e-3`` (the ``[N·L > 0]`` gate), with ``|L + V| < 1e-2``
(Blinn-Phong's H) or within 1e-3 of a windowed light's radius are made background;
shininess 0 or in [1, 256]. Tolerances: float32 max per-pixel relative error <= 1e-4
(the stability suite's, set by ``s·2^-24`` at s = 256) and rel-RMSE <= 2e-6; float64
1e-12 and 1e-14.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, find, given, note, settings
from hypothesis import strategies as st

import manylights as ml
from manylights.conventions import ATTENUATIONS, SPECULARS
from manylights.metrics import max_rel_error, rel_rmse
from manylights.stability.run import patched

SETTINGS = settings(
    max_examples=50,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate, Phase.shrink],
    suppress_health_check=[HealthCheck.too_slow],
)
TOL = {"float32": (1e-4, 2e-6), "float64": (1e-12, 1e-14)}
SHININESS = (0.0, 1.0, 2.0, 8.5, 16.0, 64.0, 200.0)


@st.composite
def layouts(draw, attenuation=None, max_lights=200, specular=None):
    """The structure of a scene; its numbers come from ``seed`` (see :func:`build`)."""
    return {
        "seed": draw(st.integers(0, 2**32 - 1)),
        "h": draw(st.integers(1, 9)),
        "w": draw(st.integers(1, 40)),
        "n": draw(st.integers(0, max_lights)),
        "directional": draw(st.sampled_from([0.0, 0.25, 1.0])),
        "attenuation": attenuation or draw(st.sampled_from(ATTENUATIONS)),
        "specular": specular or draw(st.sampled_from(SPECULARS)),
        "n_mat": draw(st.integers(1, 3)),
        # None: the defaults (one launch, one tile); else forced small
        "launch_work": draw(st.sampled_from([None, 1 << 10, 1 << 13])),
        "pixel_tile": draw(st.sampled_from([None, 16, 53, 100])),
    }


def build(layout, safe=True):
    """``(gbuffer, lights, materials, shade options)`` of ``layout``."""
    rng = np.random.default_rng(layout["seed"])
    h, w, n, n_mat = layout["h"], layout["w"], layout["n"], layout["n_mat"]
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), rng.uniform(-0.2, 0.2, h * w)]
    nrm = rng.normal(size=(h * w, 3)) * 10.0 ** rng.integers(-20, 21, (h * w, 1))
    nrm[rng.uniform(size=h * w) < 0.1] = 0.0  # unlit pixels: ambient only
    ids = rng.integers(0, n_mat, h * w)
    ids[rng.uniform(size=h * w) < 0.15] = -1
    eye = np.array([0.3, 0.2, 4.0]) + rng.uniform(-1, 1, 3)
    is_point = rng.uniform(size=n) >= layout["directional"]
    xyz = np.c_[rng.uniform(-2, 2, (n, 2)), rng.choice([-1.0, 1.0], n) * rng.uniform(0.8, 3, n)]
    if not safe and n and is_point[0]:
        xyz[0] = pos[0]  # a point light exactly on a pixel (d = 0)
    att = layout["attenuation"]
    radius = rng.uniform(0.5, 4.0, n) if att == "windowed" else None
    lights = ml.Lights(
        np.c_[xyz, is_point.astype(float)],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0, 2, n),
        attenuation=att,
        radius=radius,
    )
    if safe:
        ids[~clear_of_limits(pos, nrm, eye, lights)] = -1
    gb = ml.GBuffer(
        pos.reshape(h, w, 3).astype(np.float32),
        nrm.reshape(h, w, 3).astype(np.float32),
        ids.reshape(h, w),
        eye,
    )
    mats = ml.Materials(
        rng.uniform(0, 1, (n_mat, 3)),
        rng.uniform(0, 1, (n_mat, 3)),
        rng.uniform(0, 1, (n_mat, 3)),
        rng.choice(SHININESS, n_mat),
    )
    options = {
        "specular": layout["specular"],
        "ambient_light": rng.uniform(0, 1, 3),
        "background": rng.uniform(-1, 1, 3),
    }
    return gb, lights, mats, options


def clear_of_limits(pos, nrm, eye, lights) -> np.ndarray:
    """Pixels whose every light is clear of the documented float32 limits (module doc)."""
    x = pos.astype(np.float32).astype(np.float64)
    n = nrm.astype(np.float32).astype(np.float64)
    length = np.linalg.norm(n, axis=1)
    n = n / np.where(length > 0, length, 1.0)[:, None]
    if len(lights) == 0:
        return np.ones(len(x), bool)
    p = lights.position
    to_l = np.where(lights.is_point[None, :, None], p[None, :, :3] - x[:, None], p[None, :, :3])
    d = np.linalg.norm(to_l, axis=2)
    l_dir = to_l / d[..., None]
    v = eye - x
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    n_dot_l = np.einsum("pk,plk->pl", n, l_dir)
    ok = np.all((np.abs(n_dot_l) >= 1e-3) | (length == 0)[:, None], axis=1)
    ok &= np.all(np.linalg.norm(l_dir + v[:, None], axis=2) >= 1e-2, axis=1)
    if lights.radius is not None:
        ratio4 = (d / lights.radius) ** 4
        ok &= np.all((np.abs(1 - ratio4) >= 1e-3) | ~lights.is_point[None, :], axis=1)
    return ok


def limits(layout) -> dict:
    """The module constants this layout forces small (``manylights.shading``)."""
    return {k.upper(): layout[k] for k in ("launch_work", "pixel_tile") if layout[k] is not None}


def assert_matches_reference(out, ref, precision):
    max_tol, rmse_tol = TOL[precision]
    assert out.dtype == np.dtype(precision) and np.all(np.isfinite(out))
    assert max_rel_error(out, ref) <= max_tol
    assert rel_rmse(out, ref) <= rmse_tol


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_kernel_matches_reference(precision):
    """The general kernel (``specialize=False``: few distinct builds) against the reference."""

    @SETTINGS
    @given(layouts())
    def check(layout):
        gb, lights, mats, opts = build(layout)
        stats: dict = {}
        with patched(limits(layout)):
            out = ml.shade(
                gb, lights, mats, precision=precision, specialize=False, stats=stats, **opts
            )
        note(f"launches={stats['launches']}")
        assert_matches_reference(out, ml.reference.shade(gb, lights, mats, **opts), precision)

    check()


def test_strategy_reaches_several_work_items_blocks_launches_and_tiles():
    """The layouts do reach what the issue asked: > 3 work-items, > 2 light blocks of 64, and
    several launches (each at least 64 lights) over several device tiles."""

    def big(layout):
        gb, lights, mats, opts = build(layout)
        if gb.foreground.sum() <= 48 or len(lights) <= 128 or layout["pixel_tile"] is None:
            return False
        stats: dict = {}
        with patched(limits(layout)):
            ml.shade(gb, lights, mats, specialize=False, stats=stats, **opts)
        tiles = -(-gb.shape[0] * gb.shape[1] // layout["pixel_tile"])
        return tiles >= 2 and stats["launches"] >= 2 * tiles

    find(layouts(), big, settings=settings(SETTINGS, phases=[Phase.generate]))


@settings(SETTINGS, max_examples=15)
@given(layouts(), st.integers(-10, 20), st.sampled_from([0.0, 0.5, 1e3, 1e4]))
def test_every_output_is_finite(layout, log_intensity, shininess):
    """Anywhere inside the float32 range (lights on pixels, grazing, s up to 1e4): finite.

    Intensities up to 4e20 with ``d_min = 1e-6`` keep every true value below ~1e34. The
    float32 kernel is the scene's specialized build; float64 (range to 1e308) runs the
    general build, one build for all examples (each specialized one is a PoCL build cold).
    """
    gb, lights, mats, opts = build(layout, safe=False)
    lights = ml.Lights(
        lights.position,
        lights.color,
        lights.intensity * 10.0**log_intensity,
        attenuation=lights.attenuation,
        radius=lights.radius,
        d_min=1e-6,
    )
    mats = ml.Materials(mats.ambient, mats.diffuse, mats.specular, np.full(len(mats), shininess))
    with patched(limits(layout)):
        for precision, specialize in (("float32", True), ("float64", False)):
            out = ml.shade(gb, lights, mats, precision=precision, specialize=specialize, **opts)
            assert np.all(np.isfinite(out))


#: One material table for the method tests, one shininess: the kernels are specialized to
#: the shininess values the pixels show, and each subset of a table is another PoCL build
#: (the power codes are tested on every method in test_methods_modes.py and
#: test_known_answers.py; here it is the tiles, launches, lists and cuts).
FIXED_MATERIALS = ml.Materials(
    [[0.1, 0.2, 0.1], [0.2, 0.1, 0.0], [0.0, 0.1, 0.2]],
    [[0.6, 0.5, 0.4], [0.3, 0.7, 0.2], [0.5, 0.5, 0.9]],
    [[0.4, 0.5, 0.6], [0.8, 0.2, 0.3], [0.1, 0.6, 0.4]],
    [16.0, 16.0, 16.0],
)

#: Settings where each approximate method is exact (float32 rounding only).
EXACT = {
    "tiled": {"tile_size": 4},
    "clustered": {"tile_size": 4, "slices": 3},
    "lightcuts": {
        "error_threshold": 1e-7,
        "max_cut": 1000,
        "cut_block": 1,
        "criterion": "bound",
        "estimate": "representative",
    },
    "stochastic": {"samples": 256},  # more than the lights: every leaf in the cut
}


#: Examples of the method properties: few by default (each new image size or light mix is
#: a new PoCL build of the method's kernels: ~100 s cold for 30 examples here), many when slow.
METHOD_EXAMPLES = [10, pytest.param(100, marks=pytest.mark.slow)]


@pytest.mark.parametrize("examples", METHOD_EXAMPLES)
def test_approximate_methods_in_exact_settings_match_the_reference(examples):
    """Culling windowed lights, Lightcuts refined to the leaves, stochastic with a sample per
    light: the reference within float32's tolerance (light-tree methods refuse an empty
    light set: a known bug, the stability case no-lights)."""

    @settings(SETTINGS, max_examples=examples)
    @given(layouts(attenuation="windowed", specular="blinn-phong"))
    def check(layout):
        gb, lights, _, opts = build(layout)
        ref = ml.reference.shade(gb, lights, FIXED_MATERIALS, **opts)
        for name, options in EXACT.items():
            if len(lights) == 0 and name in ("lightcuts", "stochastic"):
                continue  # known bug (issue 15): strict xfail in test_stability.py
            out = ml.shade(gb, lights, FIXED_MATERIALS, method=name, **options, **opts)
            assert_matches_reference(out, ref, "float32")

    check()


@pytest.mark.parametrize("examples", METHOD_EXAMPLES)
def test_culling_error_within_its_stated_bound(examples):
    """Inverse-square culling drops lights adding < epsilon: every channel's error is within
    ``stats["error_bound"]`` (plus float32 rounding), and culling only darkens."""

    @settings(SETTINGS, max_examples=examples)
    @given(layouts(attenuation="inverse_square", specular="blinn-phong"), st.integers(-6, -2))
    def check(layout, log_epsilon):
        gb, lights, _, opts = build(layout)
        ref = ml.reference.shade(gb, lights, FIXED_MATERIALS, **opts)
        for name in ("tiled", "clustered"):
            stats: dict = {}
            out = ml.shade(
                gb, lights, FIXED_MATERIALS, method=name, epsilon=10.0**log_epsilon,
                stats=stats, **opts,
            )  # fmt: skip
            rounding = 1e-5 * np.abs(ref) + 1e-7
            assert np.all(np.abs(out - ref) <= stats["error_bound"] + rounding), name
            assert np.all(out <= ref + rounding), name

    check()
