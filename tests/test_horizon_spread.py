"""Shared cuts' ``horizon_spread``: virtual lights shaded with their nodes' spread across the
tangent plane (``kernels/lights.h`` ``spread_weights``, :mod:`manylights.lighttree_spread`)."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import lighttree, lighttree_pack, lighttree_spread, spread_reference
from manylights.device import layout
from manylights.methods.virtual_lights import get_virtual_lights, virtual_lights
from test_lighttree import mixed_lights, subtree_lights
from weight_probe import probe_weights


def test_node_covariances_are_weighted_covariances(rng):
    """Each node's covariance is that of its point lights weighted by Σ I·C, to 1e-9 of
    its trace, and stays so for the scene moved 1e5 units away (no digits lost to |p|²)."""
    lights = mixed_lights(rng, 300, directional=0.2)
    tree = lighttree.build_tree(lights)
    cov = lighttree_spread.node_covariances(tree, lights)
    moved = ml.Lights(
        np.c_[lights.position[:, :3] + 1e5 * lights.position[:, 3:], lights.position[:, 3]],
        lights.color, lights.intensity,
    )  # fmt: skip
    cov_moved = lighttree_spread.node_covariances(lighttree.build_tree(moved), moved)
    w_all = lights.radiance.sum(1)
    checked = 0
    for r in range(tree.n_internal):
        idx = subtree_lights(tree, r)
        pts = idx[lights.is_point[idx]]
        if pts.size == 0:
            assert np.all(cov[r] == 0)
            continue
        w, p = w_all[pts], lights.position[pts, :3]
        mean = w @ p / w.sum()
        full = ((p - mean).T * w) @ (p - mean) / w.sum()
        want = [full[a, b] for a, b in lighttree_spread.COV_PAIRS]
        scale = max(np.trace(full), 1e-12)
        np.testing.assert_allclose(cov[r], want, rtol=0, atol=1e-9 * scale)
        checked += pts.size > 1
    assert checked > 50
    # (moving the lights may reorder the tree's nodes: compare the sorted traces)
    traces = np.sort(cov[:, :3].sum(1))
    np.testing.assert_allclose(np.sort(cov_moved[:, :3].sum(1)), traces, rtol=1e-6, atol=1e-9)


def test_node_variances_are_the_covariance_traces(rng):
    """node_variances (one bottom-up sum) is the trace of node_covariances to 1e-9 of it,
    0 for nodes without point-light intensity; get_variances gives the same, and the
    covariances' trace once those are cached."""
    lights = mixed_lights(rng, 300, directional=0.2)
    tree = lighttree.build_tree(lights)
    trace = lighttree_spread.node_covariances(tree, lights)[:, :3].sum(axis=1)
    var = lighttree_spread.node_variances(tree, lights)
    assert var.shape == (tree.n_internal,) and np.any(var == 0) and np.any(var > 0)
    np.testing.assert_allclose(var, trace, rtol=1e-9, atol=1e-12 * trace.max())
    np.testing.assert_allclose(lighttree_spread.get_variances(tree, lights), var, rtol=0)
    lighttree_spread.get_covariances(tree, lights)
    np.testing.assert_array_equal(lighttree_spread.get_variances(tree, lights), trace)


@pytest.mark.parametrize("m", np.linspace(-2.0, 2.0, 9))
@pytest.mark.parametrize("a", [0.0, 0.3, 1.0])
def test_horizon_terms_are_uniform_expectations(m, a):
    """horizon_mean and horizon_lit are E[max(0, z)] and P(z > 0) for z uniform on
    [m - a, m + a] (to 1e-6 by the midpoint rule), and the plain terms at a = 0."""
    z = m + a * (np.arange(200_000) + 0.5) / 100_000 - a
    mean, lit = spread_reference.horizon_mean(m, a), spread_reference.horizon_lit(m, a)
    assert mean == pytest.approx(np.maximum(z, 0).mean(), abs=1e-6)
    assert lit == pytest.approx(np.mean(z > 0), abs=1e-5)
    if a == 0:
        assert mean == max(m, 0.0) and lit == float(m > 0)


#: The probe's per-record statement (and its setup): the kernel spread_weights.
PROBE_CALL = "spread_weights(rec, extra + r * SPREAD_ROW, &p, &q, 3, &wd, &ws)"
PROBE_SETUP = "const normal_quad_t q = normal_quad(&p);"


@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
@pytest.mark.parametrize("specular", ["blinn-phong", "phong", "none"])
def test_spread_weights_match_the_numpy_twin(attenuation, specular):
    """The kernel's spread_weights against spread_reference.spread_weights (float64) on
    every virtual light of a tree (leaves: covariance 0) at random pixels: within 1e-4 of
    the largest weight per record (float32), and the leaves' rows equal
    the plain point lights of the reference."""
    rng = np.random.default_rng(5)
    gb = random_gbuffer(rng, h=8, w=8)
    mats = random_materials(rng)
    some = random_lights(rng, n=150, attenuation=attenuation, directional=0.0)
    # half the lights in a thin cluster straddling z = 0, where the spread matters
    position = np.array(some.position)
    position[:75, :3] = rng.normal(0, [0.5, 0.5, 0.15], (75, 3))
    lights = ml.Lights(position, some.color, some.intensity, attenuation=attenuation,
                       radius=some.radius, d_min=0.05)  # fmt: skip
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(
        tree, lights, gb.eye, np.float64, estimate="centroid"
    )
    vls = virtual_lights(tree, lights, nodes, leaves, np.float64, "centroid", spread=True)
    table = vls.spread_records()
    got = probe_weights(PROBE_CALL, "-DLIGHT_SPREAD=1", gb, lights, mats, vls.records, vls.spread,
                        specular=specular, setup=PROBE_SETUP)  # fmt: skip
    x, n, v, s = got.x, got.n, got.v, got.s
    want = spread_reference.spread_weights(
        x, n, v, s, table, attenuation=attenuation, d_min=lights.d_min, specular=specular
    )
    for g, w in zip((got.wd, got.ws), want, strict=True):
        scale = np.abs(w).max(axis=0, keepdims=True) + 1e-12
        assert np.all(np.abs(g - w) <= 1e-4 * scale)
    # LIGHT_SPREAD_MAX bounds the spread across any plane (the kernel's shortcut)
    normals = rng.normal(size=(500, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    spread = spread_reference.spread_across(normals, table)
    assert np.all(spread <= table[:, layout.LIGHT_SPREAD_MAX])
    assert np.any(spread > 0.5 * table[:, layout.LIGHT_SPREAD_MAX])
    # the leaves (C = 0) are the plain point lights: the reference's diffuse sum
    order = tree.order
    leaf_lights = ml.Lights(
        lights.position[order], lights.color[order], lights.intensity[order],
        attenuation=attenuation, radius=None if lights.radius is None else lights.radius[order],
        d_min=lights.d_min,
    )  # fmt: skip
    flat = ml.GBuffer(x[None] + gb.eye, n[None], np.zeros((1, x.shape[0]), int), eye=gb.eye)
    white = ml.Materials(np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 3)), [1.0])
    plain = ml.reference.shade(flat, leaf_lights, white, specular="none").reshape(-1, 3)
    leaf_sum = want[0][:, tree.n_internal :] @ leaf_lights.radiance.sum(1)
    # (rtol: the G-buffer renormalizes the float32 unit normals in float64)
    np.testing.assert_allclose(leaf_sum, plain.sum(1), rtol=1e-6)


def straddling_scene(rng, n=20000, sigma=0.25):
    """A 64x64 floor (normal +z) and ``n`` inverse-square lights in Gaussian clusters
    centred on it (half of each below it): every cluster straddles the horizon."""
    h = w = 64
    y, x = np.mgrid[0:h, 0:w] / 16.0
    pos = np.stack([x, y, np.zeros_like(x)], axis=-1)
    gb = ml.GBuffer(pos, np.broadcast_to([0.0, 0.0, 1.0], pos.shape),
                    np.zeros((h, w), int), eye=(2, 2, 5))  # fmt: skip
    centres = rng.uniform(0, 4, (6, 2))
    xy = centres[rng.integers(0, 6, n)] + rng.normal(0, sigma, (n, 2))
    xyz = np.c_[xy, rng.normal(0, sigma, n)]
    lights = ml.Lights(np.c_[xyz, np.ones(n)], rng.uniform(0.5, 1, (n, 3)),
                       np.full(n, 50.0 / n), attenuation="inverse_square", d_min=0.02)  # fmt: skip
    mats = ml.Materials([[0.0] * 3], [[0.7] * 3], [[0.3] * 3], [16.0])
    return gb, lights, mats


@pytest.mark.parametrize("seed", [1, 3])
def test_spread_removes_the_straddling_bias(seed):
    """Lights straddling the floor: node centroids alone are biased low (Jensen: the
    horizon's max(0, N.L) is convex) and 5-11 % of pixels are over 2 % off; with their
    spread at least 99.5 % are within 2 % and the bias is at most 3/4 of it (what is left
    is the centroid's second-order error in the distance)."""
    gb, lights, mats = straddling_scene(np.random.default_rng(seed))
    truth = ml.shade(gb, lights, mats, precision="float64")
    got = {}
    for spread in (False, True):
        st = {}
        img = ml.shade(gb, lights, mats, method="lightcuts", horizon_spread=spread, stats=st)
        assert st["horizon_spread"] is spread
        within = np.mean(ml.metrics.per_pixel_rel_error(img, truth) <= 0.02)
        got[spread] = within, np.mean(img - truth) / np.mean(truth)
    assert got[False][0] < 0.95 and got[True][0] >= 0.995
    assert got[False][1] < -0.003  # biased low without the spread
    assert abs(got[True][1]) <= 0.75 * abs(got[False][1])


def test_default_and_errors(rng):
    """On by default for shared cuts of centroids (not of windowed lights: their window
    mixtures instead); refused where it does not apply."""
    gb, lights, mats = straddling_scene(rng, n=500)
    st = {}
    ml.shade(gb, lights, mats, method="lightcuts", stats=st)
    assert st["horizon_spread"] is True
    windowed = ml.Lights(lights.position, lights.color, lights.intensity, attenuation="windowed",
                         radius=np.full(len(lights), 2.0))  # fmt: skip
    ml.shade(gb, windowed, mats, method="lightcuts", stats=st)
    assert st["horizon_spread"] is False and st["window_mixture"] is True
    ml.shade(gb, windowed, mats, method="lightcuts", horizon_spread=True, stats=st)
    assert st["horizon_spread"] is True and st["window_mixture"] is False
    ml.shade(gb, lights, mats, method="lightcuts", estimate="representative", stats=st)
    assert st["horizon_spread"] is False
    for bad in ({"cut_block": 1}, {"estimate": "representative"}, {"cut_reuse": "refine"}):
        with pytest.raises(ValueError, match="horizon_spread=True applies to shared cuts"):
            ml.shade(gb, lights, mats, method="lightcuts", horizon_spread=True, **bad)
    with pytest.raises(TypeError, match="horizon_spread must be True or False or None"):
        ml.shade(gb, lights, mats, method="lightcuts", horizon_spread="yes")


def test_virtual_light_table_is_kept_per_tree(rng):
    """The last table is reused for the same tree and packed records (auto's pilot and its
    render), and rebuilt for another setting."""
    gb, lights, _ = straddling_scene(rng, n=300)
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(
        tree, lights, gb.eye, np.float32, estimate="centroid"
    )
    args = (tree, lights, nodes, leaves, np.float32, "centroid")
    first = get_virtual_lights(*args, True)
    assert get_virtual_lights(*args, True) is first
    plain = get_virtual_lights(*args, False)
    assert plain is not first and plain.spread is None
    assert first.spread.shape == (
        len(first.records),
        layout.LIGHT_SPREAD_STRIDE - layout.LIGHT_STRIDE,
    )
    np.testing.assert_array_equal(plain.records, first.records)
    with pytest.raises(ValueError, match="built without the spread"):
        plain.spread_records()
