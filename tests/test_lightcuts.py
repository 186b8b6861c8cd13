"""method="lightcuts": the per-pixel error guarantee, max_cut, options, edge cases."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import lighttree, lighttree_moments, lighttree_pack
from manylights.bench import scenes
from manylights.device import layout
from manylights.methods.lightcuts import PER_TILE_HOEFFDING
from manylights.metrics import per_pixel_rel_error, rel_rmse

AMBIENT = (0.02, 0.02, 0.02)

DIFFUSE = ml.Materials(
    [[0.1, 0.1, 0.1]] * 3,
    [[0.8, 0.5, 0.3], [0.2, 0.6, 0.9], [0.5, 0.5, 0.5]],
    [[0, 0, 0]] * 3,
    [1.0, 1.0, 1.0],
)
GLOSSY = ml.Materials(
    [[0.1, 0.1, 0.1]] * 3,
    [[0.1, 0.05, 0.05], [0.05, 0.1, 0.1], [0.1, 0.1, 0.1]],
    [[0.9, 0.8, 0.6], [0.7, 0.7, 0.9], [1.0, 1.0, 1.0]],
    [32.0, 128.0, 512.0],
)


def lit_scene(rng, n=1500, attenuation="inverse_square", h=48, w=64):
    return random_gbuffer(rng, h=h, w=w), random_lights(rng, n=n, attenuation=attenuation)


def spread_lights(rng, n):
    """Inverse-square lights over a region 6x wider than the surface, 0.5 to 2.5 above it."""
    xyz = np.c_[rng.uniform(-6, 6, (n, 2)), rng.uniform(0.5, 2.5, n)]
    return ml.Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.5, 1.5, n) * 40 / n,
        attenuation="inverse_square",
    )


@pytest.mark.parametrize("materials", [DIFFUSE, GLOSSY], ids=["diffuse", "glossy"])
@pytest.mark.parametrize("specular", ["blinn-phong", "phong"])
@pytest.mark.parametrize(("n", "threshold"), [(5000, 0.02), (20000, 0.05)])
def test_per_pixel_error_within_threshold(rng, materials, specular, n, threshold):
    """ "hoeffding" per tile with representatives: per-pixel relative error <=
    error_threshold on >= 99.9 % (its stated probability, 7e-4, on these scenes)."""
    gb, lights = random_gbuffer(rng, h=32, w=48), spread_lights(rng, n)
    truth = ml.shade(  # the float64 kernel (tests/test_shade_vs_reference.py: = reference)
        gb, lights, materials, ambient_light=AMBIENT, specular=specular, precision="float64"
    )
    stats = {}
    img = ml.shade(
        gb,
        lights,
        materials,
        ambient_light=AMBIENT,
        specular=specular,
        method="lightcuts",
        error_threshold=threshold,
        max_cut=4096,
        stats=stats,
        **PER_TILE_HOEFFDING,
    )
    assert stats["unmet_fraction"] == 0  # the rule was met everywhere (not cut off)
    err = per_pixel_rel_error(img, truth)[gb.foreground]
    assert np.mean(err <= threshold) >= 0.999
    assert stats["cut_mean"] < n / 4  # far fewer nodes than lights


def test_refined_to_the_leaves_is_exact(rng):
    gb, lights = lit_scene(rng, n=300, h=16, w=16)
    lights = ml.Lights(
        np.r_[lights.position, [[0.2, 0.3, 1.0, 0.0]]],
        np.r_[lights.color, [[0.5, 0.5, 0.5]]],
        np.r_[lights.intensity, [0.7]],
        attenuation="inverse_square",
    )
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT)
    img = ml.shade(
        gb, lights, mats, ambient_light=AMBIENT, method="lightcuts", error_threshold=1e-7,
        max_cut=1000,
    )  # fmt: skip
    assert rel_rmse(img, truth) < 1e-5


@pytest.mark.parametrize("max_cut", [2, 7, 64])
def test_max_cut_respected(rng, max_cut):
    gb, lights = lit_scene(rng, n=800, h=16, w=24)
    stats = {}
    img = ml.shade(gb, lights, DIFFUSE, method="lightcuts", max_cut=max_cut, stats=stats)
    assert np.all(np.isfinite(img))
    assert stats["cut_max"] <= max_cut
    assert stats["unmet_fraction"] > 0  # too small a cut for the rule: reported


@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
@pytest.mark.parametrize(
    "options",
    [
        {},
        {"criterion": "walter"},
        {"strata": 0},
    ],
    ids=["default", "walter", "strata0"],
)
def test_modes_and_options_close_to_reference(rng, attenuation, options):
    gb, lights = lit_scene(rng, n=600, attenuation=attenuation, h=16, w=24)
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT)
    stats = {}
    img = ml.shade(
        gb, lights, mats, ambient_light=AMBIENT, method="lightcuts", max_cut=2000, stats=stats,
        **options,
    )  # fmt: skip
    assert np.all(np.isfinite(img))
    # Walter's per-node rule bounds the error less tightly
    assert rel_rmse(img, truth) < (0.03 if options else 0.01)
    assert {"cut_mean", "cut_max", "unmet_fraction", "tree_build_s", "shade_s"} <= set(stats)


def test_float64(rng):
    """float64 lightcuts at the default threshold: its approximation error (1 %) hides the
    precision; float64 arithmetic itself is checked at 1e-14 where the cut is refined to the
    leaves (tests/test_methods_modes.py)."""
    gb, lights = lit_scene(rng, n=200, h=8, w=12)
    mats = random_materials(rng)
    truth = ml.reference.shade(gb, lights, mats)
    stats = {}
    img = ml.shade(gb, lights, mats, method="lightcuts", precision="float64", stats=stats)
    assert img.dtype == np.float64 and stats["tile"] == (2, 2)
    assert rel_rmse(img, truth) < 0.01


def test_background_unlit_and_degenerate_pixels():
    """Background colour kept; zero normal: ambient only; a light on a pixel; huge s."""
    pos = np.zeros((4, 4, 3))
    pos[..., 0] = np.arange(4)[None, :] * 0.1
    pos[..., 1] = np.arange(4)[:, None] * 0.1
    nrm = np.broadcast_to([0.0, 0.0, 1.0], pos.shape).copy()
    nrm[0, 0] = 0  # unlit
    ids = np.zeros((4, 4), int)
    ids[3, 3] = -1  # background
    ids[2] = 1  # very glossy row
    gb = ml.GBuffer(pos, nrm, ids, eye=(0.1, 0.1, 2.0))
    lights = ml.Lights(
        [[0.1, 0.1, 0.0, 1], [0.2, 0.2, 0.5, 1], [0.0, 0.3, 0.4, 1], [0, 0, 1, 0]],
        np.ones((4, 3)),
        attenuation="inverse_square",
        d_min=1e-3,
    )  # light 0 sits exactly on pixel (1, 1)
    mats = ml.Materials([[0.2] * 3] * 2, [[0.5] * 3] * 2, [[0.5] * 3] * 2, [8.0, 10000.0])
    truth = ml.reference.shade(gb, lights, mats, ambient_light=AMBIENT, background=(3, 2, 1))
    stats = {}
    img = ml.shade(
        gb, lights, mats, ambient_light=AMBIENT, background=(3, 2, 1), method="lightcuts",
        stats=stats,
    )  # fmt: skip
    assert np.all(np.isfinite(img))
    np.testing.assert_array_equal(img[3, 3], np.float32([3, 2, 1]))
    np.testing.assert_allclose(img[0, 0], 0.2 * 0.02, rtol=1e-6)
    np.testing.assert_allclose(img, truth, rtol=2e-3)  # 4 lights: refined to the leaves
    assert stats["cut_max"] <= 4


def test_all_background_and_tree_cache(rng):
    gb = ml.GBuffer(np.zeros((5, 7, 3)), np.ones((5, 7, 3)), -np.ones((5, 7), int), (0, 0, 1))
    lights = random_lights(rng, n=50)
    stats = {}
    img = ml.shade(gb, lights, DIFFUSE, method="lightcuts", background=(1, 0, 0))
    np.testing.assert_array_equal(img, np.broadcast_to(np.float32([1, 0, 0]), img.shape))
    kw = dict(method="lightcuts", cut_block=1)  # (shared cuts build no tree for no pixels)
    img = ml.shade(gb, lights, DIFFUSE, background=(1, 0, 0), stats=stats, **kw)
    np.testing.assert_array_equal(img, np.broadcast_to(np.float32([1, 0, 0]), img.shape))
    again = {}
    ml.shade(gb, lights, DIFFUSE, stats=again, **kw)
    assert not stats["tree_cached"] and again["tree_cached"] and again["tree_build_s"] == 0


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"error_threshold": 0}, "error_threshold"),
        ({"error_threshold": 1.5}, "error_threshold"),
        ({"max_cut": 0}, "max_cut"),
        ({"max_cut": 2.5}, "max_cut"),
        ({"max_cut": 1, "cut_block": 1}, "number of light trees"),
        ({"criterion": "exact"}, "criterion"),
        ({"strata": 9}, "strata"),
        ({"estimate": "median"}, "estimate"),
    ],
)
def test_bad_options(rng, options, match):
    gb, lights = lit_scene(rng, n=10, h=4, w=4)
    with pytest.raises(ValueError, match=match):
        ml.shade(gb, lights, DIFFUSE, method="lightcuts", **options)


def test_unknown_option_lists_valid_ones(rng):
    gb, lights = lit_scene(rng, n=10, h=4, w=4)
    with pytest.raises(TypeError, match="error_threshold"):
        ml.shade(gb, lights, DIFFUSE, method="lightcuts", epsilon=0.1)


@pytest.mark.parametrize("estimate", ["representative", "centroid"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_bound_criterion_holds_at_every_pixel(rng, estimate, precision):
    """criterion="bound" is deterministic: E and T lie in [L, U] for every cut node, so
    Σ (U − L) <= ε'‖E‖ gives ‖E − T‖ <= ε‖T‖ at every pixel (unmet_fraction 0), for either
    estimate; float32 only adds its rounding (1e-3 of ε). (Diffuse: the lobe's lower
    bound is 0, so on glossy surfaces the rule refines specular nodes to the leaves.)"""
    n, eps = 2000, 0.1
    centres = np.c_[rng.uniform(-3, 3, (4, 2)), rng.uniform(2, 3, 4)]
    xyz = centres[rng.integers(0, 4, n)] + rng.normal(0, 0.05, (n, 3))
    lights = ml.Lights(np.c_[xyz, np.ones(n)], rng.uniform(0, 1, (n, 3)), np.full(n, 40 / n))
    gb = random_gbuffer(rng, h=12, w=16)
    kw = dict(ambient_light=AMBIENT)
    truth = ml.shade(gb, lights, DIFFUSE, precision="float64", **kw)
    stats = {}
    img = ml.shade(
        gb, lights, DIFFUSE, method="lightcuts", criterion="bound", error_threshold=eps,
        estimate=estimate, max_cut=4096, precision=precision, cut_block=1, stats=stats, **kw,
    )  # fmt: skip
    assert stats["unmet_fraction"] == 0
    err = per_pixel_rel_error(img, truth)[gb.foreground]
    assert err.max() <= eps * (1 + 1e-3)
    assert stats["cut_mean"] < n / 2  # it stopped before the leaves


@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
@pytest.mark.parametrize("strata", [0, 2])
def test_centroid_estimate_mirrors_numpy(rng, attenuation, strata):
    """A cut of the roots only (max_cut = number of roots): the kernel's centroid estimate
    (each root: its strata, ``strata`` levels down, as centroid lights; leaves exact) equals
    the NumPy reference shading lighttree_moments.centroid_lights (float64)."""
    gb, lights = lit_scene(rng, n=400, attenuation=attenuation, h=8, w=12)
    mats = random_materials(rng)
    tree, _ = lighttree.get_tree(lights, 0)
    img = ml.shade(
        gb, lights, mats, method="lightcuts", estimate="centroid", precision="float64",
        max_cut=len(tree.roots), strata=strata, cut_block=1, ambient_light=AMBIENT,
    )  # fmt: skip
    refs = list(tree.roots)
    if strata == 2:
        refs = [q for r in refs for q in lighttree_pack.grandchildren(tree)[r]]
        refs = [q for q in refs if q != layout.NO_STRATUM]
    inner = [q for q in refs if q >= 0]
    leaf = [tree.order[-1 - q] for q in refs if q < 0]
    one = lighttree_moments.centroid_lights(tree, lights, inner)
    both = ml.Lights(
        np.r_[one.position, lights.position[leaf]],
        np.r_[one.color, lights.color[leaf]],
        np.r_[one.intensity, lights.intensity[leaf]],
        attenuation=attenuation,
        radius=None if lights.radius is None else np.r_[one.radius, lights.radius[leaf]],
        d_min=lights.d_min,
    )
    want = ml.reference.shade(gb, both, mats, ambient_light=AMBIENT)
    np.testing.assert_allclose(img, want, rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def family_scenes():
    out = {}
    for name in ("clusters", "glossy"):
        scene = scenes.make_scene(name, (192, 108), 0)
        out[name] = scene, scenes.make_lights("family", 10000, scene, 0)
    return out


@pytest.mark.parametrize("family", ["clusters", "glossy"])
def test_default_meets_its_measured_claim_on_families(family_scenes, family):
    """The default (centroids, "walter" 3 %, cut_block 4) on two scene families (small
    images, 1e4 lights): ≥ 99 % of pixels within 2 % and rel-RMSE ≤ 1 % (a measured
    property, stated as such in lightcuts.py); the old estimate at the same setting is
    measurably worse (rel-RMSE ≥ 1.25× the new); "hoeffding" exceeds ε on no more than its
    stated 7e-4 of the pixels whose tiles met the rule. (How often max_cut is hit depends on the
    resolution: a 16×16-pixel block spans 100× more of the scene here than at 1080p.)"""
    scene, lights = family_scenes[family]
    gb, fg = scene.gbuffer, scene.gbuffer.foreground
    truth = ml.shade(gb, lights, scene.materials, precision="float64", **scene.shade_kwargs)
    st = {}
    img = ml.shade(gb, lights, scene.materials, method="lightcuts", stats=st, **scene.shade_kwargs)
    assert np.mean(per_pixel_rel_error(img, truth)[fg] <= 0.02) >= 0.99
    new = rel_rmse(img[fg], truth[fg])
    assert new <= 0.01
    old = ml.shade(
        gb, lights, scene.materials, method="lightcuts", estimate="representative",
        **scene.shade_kwargs,
    )  # fmt: skip
    assert rel_rmse(old[fg], truth[fg]) >= 1.25 * new  # (measured: 1.5x here, 2-5x at 1e6)
    # "hoeffding" per tile: its stated probability (7e-4 per pixel whose tile met the rule)
    img = ml.shade(
        gb, lights, scene.materials, method="lightcuts", max_cut=4096, stats=st,
        **PER_TILE_HOEFFDING, **scene.shade_kwargs,
    )  # fmt: skip
    above = np.mean(per_pixel_rel_error(img, truth)[fg] > 0.02)
    assert above <= st["unmet_fraction"] + 7e-4 + 2e-3  # (+ sampling slack over ~1e4 px)
