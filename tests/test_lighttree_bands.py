"""Radius bands of the light tree (lighttree.band_edges): windowed radii spanning >= 10x are
split into bands equal in log radius at the top of the tree (2 for 10x, 3 for 100x), so that
no node below the splits mixes radii across a band edge."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_materials
from manylights import lighttree, lighttree_moments, morton
from manylights.bench import scenes
from manylights.metrics import rel_rmse
from manylights.shading_inputs import normalize_or_zero
from test_lighttree_build import light_set


def windowed_lights(rng, n, ratio, directional=0.0):
    """Windowed lights mixed in space, radii log-uniform over exactly ``ratio``."""
    xyz = rng.uniform(-2, 2, (n, 3))
    xyz[:, 2] = rng.choice([-1, 1], n) * rng.uniform(0.8, 3.0, n)
    u = rng.uniform(0, 1, n)
    u = (u - u.min()) / (u.max() - u.min())
    return ml.Lights(
        np.c_[xyz, (rng.uniform(size=n) >= directional).astype(float)],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.1, 2, n),
        attenuation="windowed",
        radius=0.3 * ratio**u,
    )


def test_radius_bands_are_equal_in_log_radius():
    r = np.array([1.0, 4.6, 4.7, 21.5, 21.6, 100.0])  # 100x: edges 100^(1/3), 100^(2/3)
    np.testing.assert_allclose(lighttree.band_edges(r), [100 ** (1 / 3), 100 ** (2 / 3)])
    assert lighttree.radius_band(r).tolist() == [0, 0, 1, 1, 2, 2]
    ten = np.array([1.0, 3.16, 3.17, 10.0])  # 10x: two, at the geometric mean
    assert lighttree.radius_band(ten).tolist() == [0, 0, 1, 1]
    assert lighttree.band_edges(np.array([1.0, 1e6])).size == lighttree.MAX_RADIUS_BANDS - 1
    assert lighttree.radius_band(np.array([1.0, 9.99])) is None  # under RADIUS_SPLIT_RATIO
    assert lighttree.radius_band(None) is None


@pytest.mark.parametrize("n_bands", [2, 3])
def test_morton_sort_with_a_band_is_band_then_morton(rng, n_bands):
    pts = rng.uniform(-1, 1, (500, 3))
    band = rng.integers(0, n_bands, 500)
    order = morton.morton_sort(pts, band == 1 if n_bands == 2 else band)
    code = morton.morton_codes(pts)
    np.testing.assert_array_equal(order, np.lexsort((np.arange(500), code, band)))
    with pytest.raises(ValueError, match="band must be non-negative"):
        morton.morton_sort(pts, band - 1)


@pytest.mark.parametrize(("n", "ratio"), [(64, 100.0), (1000, 100.0), (4097, 100.0), (999, 12.0)])
def test_no_node_below_the_splits_mixes_the_bands(rng, n, ratio):
    """Each level has at most one node per band edge holding lights of two bands (the
    pairs are consecutive in band order): every other node's radii lie in one band."""
    lights = windowed_lights(rng, n, ratio)
    tree = lighttree.build_tree(lights)
    band = lighttree.radius_band(lights.radius)
    edges = lighttree.band_edges(lights.radius)
    assert edges.size == (2 if ratio == 100.0 else 1)
    largest = np.searchsorted(edges, 1.0 / tree.min_inv_radius, side="right")
    smallest = np.searchsorted(edges, 1.0 / tree.max_inv_radius * (1 + 1e-12), side="right")
    mixed = largest != smallest
    assert 1 <= mixed.sum() <= edges.size * tree.depth
    assert np.all(band[tree.order] == np.sort(band))  # leaves: band 0 first
    # radii under 10x: no split, the plain Morton order
    plain = windowed_lights(np.random.default_rng(1), n, 9.0)
    order = lighttree.build_tree(plain).order
    np.testing.assert_array_equal(order, morton.morton_sort(plain.position[:, :3]))


def test_bands_only_for_point_lights(rng):
    """Directional lights' radii (unused) never split their tree, nor the point lights'."""
    lights = light_set(rng, 300, directional=0.5, windowed=True, radius_ratio=100.0)
    assert lighttree.radius_bands(lights) == 3
    point = lights.kind == 0
    radius = lights.radius.copy()
    radius[point] = 1.0 + 3.0 * rng.uniform(size=point.sum())  # points within 4x, rest 100x
    mixed = ml.Lights(lights.position, lights.color, lights.intensity,
                      attenuation="windowed", radius=radius)  # fmt: skip
    assert lighttree.radius_bands(mixed) == 1
    tree = lighttree.build_tree(mixed)
    d = normalize_or_zero(mixed.position[tree.order[tree.leaves_of(1)], :3])
    assert np.all(np.diff(morton.morton_codes(d).astype(np.float64)) >= 0)
    assert lighttree.radius_bands(light_set(rng, 50, windowed=True, radius_ratio=4.0)) == 1
    assert lighttree.radius_bands(light_set(rng, 50)) == 1


@pytest.mark.parametrize("strata", [0, 2])
def test_centroid_mirror_on_a_banded_tree(rng, strata):
    """The kernel's centroid estimate of the smallest cut, the root's children (max_cut 1
    counts per band: 2), each by its strata ``strata`` levels down, equals the NumPy
    mirror (lighttree_moments.centroid_lights) on a banded tree too (float64)."""
    gb = random_gbuffer(rng, h=8, w=12)
    mats = random_materials(rng)
    lights = windowed_lights(rng, 400, 20.0)  # (two bands: the root's children)
    tree, _ = lighttree.get_tree(lights, 0)
    img = ml.shade(
        gb, lights, mats, method="lightcuts", precision="float64", max_cut=1,
        strata=strata, cut_block=1,
    )  # fmt: skip
    refs = [int(c) for c in tree.child[tree.roots[0]]]
    for _ in range(strata):
        refs = [int(c) for r in refs for c in (tree.child[r] if r >= 0 else [r])]
    inner = [q for q in refs if q >= 0]
    assert not [q for q in refs if q < 0]
    want = ml.reference.shade(gb, lighttree_moments.centroid_lights(tree, lights, inner), mats)
    np.testing.assert_allclose(img, want, rtol=1e-9, atol=1e-12)


def test_max_cut_counts_per_band(rng):
    gb = random_gbuffer(rng, h=8, w=8)
    mats = random_materials(rng)
    st = {}
    ml.shade(gb, windowed_lights(rng, 300, 100.0), mats, method="lightcuts", stats=st)
    assert st["max_cut"] == 3000  # (3 bands)
    ml.shade(gb, windowed_lights(rng, 300, 20.0), mats, method="lightcuts", stats=st)
    assert st["max_cut"] == 2000
    ml.shade(gb, windowed_lights(rng, 300, 5.0), mats, method="lightcuts", stats=st)
    assert st["max_cut"] == 2000  # (one band: summed shared cuts' default)
    ml.shade(gb, windowed_lights(rng, 300, 5.0), mats, method="lightcuts", cut_block=1, stats=st)
    assert st["max_cut"] == 1000  # (per-tile cuts' default)
    ml.shade(gb, windowed_lights(rng, 300, 100.0), mats, method="lightcuts", max_cut=3000,
             stats=st)  # fmt: skip
    assert st["max_cut"] == 4096  # (lightcuts.MAX_CUT, the queue's capacity)


@pytest.fixture(scope="module")
def windowed_scene():
    scene = scenes.make_scene("windowed", (192, 108), 0)
    return scene, scenes.make_lights("family", 20000, scene, 0)


def test_bands_cut_the_windowed_error(windowed_scene, monkeypatch):
    """The windowed family (radii 100x), small image, 2e4 lights, per-tile cuts (at this
    size a shared block spans ~100x more of the scene than at 1080p): the default's
    rel-RMSE with the bands is under 0.75 % and at most 0.65x that of the same lights'
    tree without them (measured: 0.43 % against 0.82 %)."""
    scene, lights = windowed_scene
    gb, fg = scene.gbuffer, scene.gbuffer.foreground
    truth = ml.shade(gb, lights, scene.materials, precision="float64", **scene.shade_kwargs)

    def err():  # (a new light set each time: its tree is not cached)
        copy = ml.Lights(
            lights.position,
            lights.color,
            lights.intensity,
            attenuation="windowed",
            radius=lights.radius,
            d_min=lights.d_min,
        )
        img = ml.shade(
            gb, copy, scene.materials, method="lightcuts", cut_block=1, **scene.shade_kwargs
        )
        return rel_rmse(img[fg], truth[fg])

    banded = err()
    monkeypatch.setattr(lighttree, "RADIUS_SPLIT_RATIO", np.inf)
    plain = err()
    assert banded <= 0.0075 and banded <= 0.65 * plain, (banded, plain)
