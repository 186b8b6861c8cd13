"""Windowed virtual lights' window mixtures (kernels/lights.h mixture_weights, its NumPy
twin manylights.mixture_reference, methods/virtual_lights.py mixture_fields)."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import lighttree, lighttree_pack, mixture_reference
from manylights.device import layout
from manylights.lighttree_spread import get_covariances
from manylights.methods.virtual_lights import (
    MAX_CURVATURE,
    RADIUS_SPREAD,
    radius_points,
    virtual_lights,
)
from weight_probe import probe_weights


def windowed_lights(rng, n=400):
    """Windowed lights, half of them in a tight cluster, radii spanning 20x."""
    some = random_lights(rng, n=n, attenuation="windowed", directional=0.0)
    position = np.array(some.position)
    position[: n // 2, :3] = rng.normal([0.3, -0.2, 1.2], 0.2, (n // 2, 3))
    radius = np.exp(rng.uniform(np.log(0.3), np.log(6.0), n))
    return ml.Lights(position, some.color, some.intensity, attenuation="windowed",
                     radius=radius, d_min=0.05)  # fmt: skip


@pytest.mark.parametrize("sigma", [0.02, 0.05])
def test_second_order_window_is_the_spread_clusters_window(sigma):
    """For an isotropic Gaussian cluster (radius 1, std sigma) at distances d = 0.3..0.95,
    the diffuse weight of its lights' mean, E[W(|y|) N.y / |y|^3], is matched by the
    centroid's weight with window_second_order to within 0.25x the error of the plain
    window or 3e-4 of the weight (where the term changes sign, d^2 = r^2 / sqrt(5)), and
    the worst error over the distances is below 0.15x the plain window's (-11 % and -42 %
    at d = 0.95: 0.01 % and +4.7 % with the term)."""
    rng = np.random.default_rng(3)
    z = rng.normal(size=(400_000, 3))
    z = np.concatenate([z, -z])  # (antithetic: the odd orders cancel exactly)
    normal = np.array([0.0, 0.0, 1.0])
    worst = np.zeros(2)
    for d in np.linspace(0.3, 0.95, 8):
        centre = d * np.array([0.6, 0.0, 0.8])
        y = centre + sigma * z
        dist2 = (y * y).sum(axis=1)
        exact = np.mean(mixture_reference.window_factor(dist2, 1.0) * (y @ normal) / dist2**1.5)
        g = centre @ normal / d**3
        plain = mixture_reference.window_factor(np.array(d * d), 1.0) * g
        second = mixture_reference.window_second_order(np.array(d * d), 1.0, 4 * sigma**2) * g
        assert abs(second - exact) <= max(0.25 * abs(plain - exact), 3e-4 * exact)
        worst = np.maximum(worst, np.abs([plain - exact, second - exact]) / exact)
    assert worst[1] <= 0.15 * worst[0]


@pytest.mark.parametrize("sigma", [0.2, 0.3])
def test_capped_curvature_keeps_large_clusters_no_worse(sigma):
    """Past the expansion's reach (sigma >= 0.2 r) the uncapped term overshoots near the
    window's edge (sigma 0.3, d = 0.9: +93 % against the plain window's -71 %); capped at
    MAX_CURVATURE the error there (d = 0.8 ... 0.95 r) is below the plain window's."""
    rng = np.random.default_rng(4)
    z = rng.normal(size=(200_000, 3))
    z = np.concatenate([z, -z])
    for d in (0.8, 0.85, 0.9, 0.95):
        centre = d * np.array([0.6, 0.0, 0.8])
        y = centre + sigma * z
        dist2 = (y * y).sum(axis=1)
        exact = np.mean(
            mixture_reference.window_factor(dist2, 1.0) * np.maximum(y[:, 2], 0) / dist2**1.5
        )
        plain = mixture_reference.window_factor(np.array(d * d), 1.0)
        capped = mixture_reference.window_second_order(np.array(d * d), 1.0, MAX_CURVATURE)
        g = centre[2] / d**3
        assert abs(capped * g - exact) < abs(plain * g - exact)
    assert 4 * sigma**2 > MAX_CURVATURE


def leaves_of(tree, ref) -> list[int]:
    """The leaves (tree order) under reference ``ref``."""
    if ref < 0:
        return [-1 - ref]
    return [*leaves_of(tree, int(tree.child[ref, 0])), *leaves_of(tree, int(tree.child[ref, 1]))]


def test_mixture_fields_are_the_nodes_radius_points(rng):
    """Each internal row: 1/r at exp(mu -+ k s) of its lights' intensity-weighted log radii
    (the record's the smaller radius, the row's the larger), within the node's radii, f =
    1/2 and 4 sigma^2/r^2 per radius, at most MAX_CURVATURE (reached by some); leaf rows a
    single light's (f = 0, no curvature)."""
    lights = windowed_lights(rng)
    eye = np.array([0.0, -4.0, 1.0])
    tree = lighttree.build_tree(lights, seed=2)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, eye, np.float64, estimate="centroid")
    vls = virtual_lights(tree, lights, nodes, leaves, np.float64, "centroid", mixture=True)
    n = tree.n_internal
    radius = lights.radius[tree.order]
    leaf_w = lights.radiance[tree.order].sum(axis=1)
    sigma2 = get_covariances(tree, lights)[:, :3].sum(axis=1) / 3
    mix, rec = vls.mixture, vls.records
    for q in range(n):
        under = leaves_of(tree, q)
        w, log_r = leaf_w[under], np.log(radius[under])
        mu = (w * log_r).sum() / w.sum()
        s = np.sqrt(max((w * log_r**2).sum() / w.sum() - mu * mu, 0.0))
        r = np.clip(np.exp(mu + RADIUS_SPREAD * s * np.array([-1.0, 1.0])),
                    radius[under].min(), radius[under].max())  # fmt: skip
        assert rec[q, layout.LIGHT_INV_RADIUS] == pytest.approx(1 / r[0], rel=1e-9)
        assert mix[q, layout.MIXTURE_INV_RADIUS_B] == pytest.approx(1 / r[1], rel=1e-9)
        assert mix[q, layout.MIXTURE_FRACTION_B] == 0.5
        kappa = np.minimum(4 * sigma2[q] / r**2, MAX_CURVATURE)
        got = mix[q, [layout.MIXTURE_CURVATURE_A, layout.MIXTURE_CURVATURE_B]]
        np.testing.assert_allclose(got, kappa, rtol=1e-9)
    assert mix[:n, layout.MIXTURE_CURVATURE_A].max() == MAX_CURVATURE
    np.testing.assert_allclose(mix[n:, layout.MIXTURE_INV_RADIUS_B], 1 / radius, rtol=1e-12)
    assert not mix[n:, layout.MIXTURE_FRACTION_B :].any()
    with pytest.raises(ValueError, match="mixture=True is for windowed lights' centroids"):
        virtual_lights(tree, lights, nodes, leaves, np.float64, "centroid", True, True)


def test_radius_points_of_one_radius_are_it(rng):
    """Lights of one radius: both points are that radius, so the mixture is their window."""
    some = windowed_lights(rng, n=64)
    lights = ml.Lights(some.position, some.color, some.intensity, attenuation="windowed",
                       radius=np.full(64, 2.5), d_min=0.05)  # fmt: skip
    tree = lighttree.build_tree(lights)
    inv_a, inv_b = radius_points(tree, lights, np.full(64, 0.4))
    np.testing.assert_allclose(inv_a, 0.4, rtol=1e-12)
    np.testing.assert_allclose(inv_b, 0.4, rtol=1e-12)


def test_mixtures_are_nearer_the_nodes_window_than_representatives(rng):
    """A node's mixture window (no curvature) against its lights' intensity-weighted window,
    sum_l w_l W(d, r_l) / w, at distances across the window's reach: over the root and its
    children, at most a third of the RMS error of the node's random representative over 48
    tree seeds (the tree picks leaf l with probability w_l / w), summed over distances."""
    lights = windowed_lights(rng, n=300)
    d2 = np.linspace(0.05, 36.0, 60)
    w_leaf = lights.radiance.sum(axis=1)
    first = lighttree.build_tree(lights, seed=0)
    probe = [first.roots[0], *[int(c) for c in first.child[first.roots[0]] if c >= 0]]
    nodes, leaves = lighttree_pack.packed_nodes(first, lights, np.zeros(3), np.float64,
                                                estimate="centroid")  # fmt: skip
    vls = virtual_lights(first, lights, nodes, leaves, np.float64, "centroid", mixture=True)
    rec, mix = vls.records[probe], vls.mixture[probe]
    wa = mixture_reference.window_factor(d2[:, None], rec[:, layout.LIGHT_INV_RADIUS])
    wb = mixture_reference.window_factor(d2[:, None], mix[:, layout.MIXTURE_INV_RADIUS_B])
    mixed = wa + mix[:, layout.MIXTURE_FRACTION_B] * (wb - wa)
    single = []
    for seed in range(48):
        tree = lighttree.build_tree(lights, seed=seed)
        assert np.array_equal(tree.child, first.child)  # (the seed draws representatives only)
        rep_ir = 1.0 / lights.radius[tree.order[tree.rep[probe]]]
        single.append(mixture_reference.window_factor(d2[:, None], rep_ir))
    single = np.array(single)
    for k, q in enumerate(probe):
        light = first.order[leaves_of(first, q)]
        w = w_leaf[light] / w_leaf[light].sum()
        want = mixture_reference.window_factor(d2[:, None], 1.0 / lights.radius[light]) @ w
        rep_rms = np.sqrt(((single[:, :, k] - want) ** 2).mean(axis=0))
        assert np.abs(mixed[:, k] - want).sum() <= rep_rms.sum() / 3


#: The probe's per-record statement: the kernel mixture_weights.
PROBE_CALL = "mixture_weights(rec, extra + r * MIXTURE_STRIDE, &p, 3, &wd, &ws)"


@pytest.mark.parametrize("specular", ["blinn-phong", "phong", "none"])
def test_mixture_weights_match_the_numpy_twin(rng, specular):
    """The kernel's mixture_weights against mixture_reference.mixture_weights (float64) on
    every virtual light of a tree at random pixels: within 1e-4 of the largest weight per
    record (float32); some rows' curvature terms are large enough to matter."""
    gb = random_gbuffer(rng, h=8, w=8)
    mats = random_materials(rng)
    lights = windowed_lights(rng, n=150)
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, gb.eye, np.float64,
                                                estimate="centroid")  # fmt: skip
    vls = virtual_lights(tree, lights, nodes, leaves, np.float64, "centroid", mixture=True)
    curvature = vls.mixture[:, layout.MIXTURE_CURVATURE_A]
    assert curvature.max() > 0.05
    got = probe_weights(PROBE_CALL, "-DLIGHT_MIXTURE=1", gb, lights, mats, vls.records,
                        vls.mixture, specular=specular)  # fmt: skip
    x, n, v, s = got.x, got.n, got.v, got.s
    want = mixture_reference.mixture_weights(
        x, n, v, s, vls.records, vls.mixture, d_min=lights.d_min, specular=specular
    )
    for g, w in zip((got.wd, got.ws), want, strict=True):
        scale = np.abs(w).max(axis=0, keepdims=True) + 1e-12
        assert np.all(np.abs(g - w) <= 1e-4 * scale)
    # with f = 0 and no curvature a row is the plain windowed light of its record
    plain = vls.mixture.copy()
    plain[:, layout.MIXTURE_FRACTION_B :] = 0
    wd, _ = mixture_reference.mixture_weights(x, n, v, s, vls.records, plain, d_min=0.05)
    t = vls.records[None, :, :3] - x[:, None, :]
    d2 = (t * t).sum(axis=2)
    att = ml.reference.attenuation_windowed(d2, vls.records[None, :, layout.LIGHT_INV_RADIUS], 0.05)
    np.testing.assert_allclose(wd, att * np.maximum((n[:, None, :] * t).sum(2), 0) / np.sqrt(d2),
                               rtol=1e-12, atol=1e-300)  # fmt: skip
    with pytest.raises(ValueError, match="specular must be 'blinn-phong', 'phong' or 'none'"):
        mixture_reference.mixture_weights(x, n, v, s, vls.records, plain, d_min=0.05,
                                          specular="ward")  # fmt: skip
