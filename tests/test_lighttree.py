"""Light tree: structure, representatives, caching, packing, and the kernel's node bounds."""

from __future__ import annotations

import gc
import warnings
import weakref

import numpy as np
import pyopencl as cl
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import lighttree, lighttree_moments, lighttree_pack
from manylights.device import layout
from manylights.device.kernel_config import kernel_config
from manylights.device.layout import pack_pixel_selection
from manylights.device.runtime import get_context, kernel_dir
from manylights.methods.tree_driver import tile_index


def subtree_lights(tree, r):
    """Light indices under reference r."""
    out, stack = [], [r]
    while stack:
        q = stack.pop()
        if q < 0:
            out.append(tree.order[-1 - q])
        else:
            stack += list(tree.child[q])
    return np.array(out)


def mixed_lights(rng, n, directional=0.3):
    xyz = rng.uniform(-5, 5, (n, 3))
    w = (rng.uniform(size=n) >= directional).astype(float)
    xyz[w == 0] += 0.1  # never a zero direction
    return ml.Lights(np.c_[xyz, w], rng.uniform(0, 1, (n, 3)), rng.uniform(0.1, 2, n))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 33, 200])
def test_tree_structure(rng, n):
    lights = mixed_lights(rng, n)
    tree = lighttree.build_tree(lights)
    assert sorted(tree.order.tolist()) == list(range(n))
    n_kinds = int(lights.is_point.any()) + int((~lights.is_point).any())
    assert len(tree.roots) == n_kinds and tree.n_internal == n - n_kinds
    reached = np.concatenate([subtree_lights(tree, r) for r in tree.roots])
    assert sorted(reached.tolist()) == list(range(n))  # every light exactly once
    pts = np.where(
        lights.is_point[:, None],
        lights.position[:, :3],
        lights.position[:, :3] / np.linalg.norm(lights.position[:, :3], axis=1, keepdims=True),
    )
    for r in range(tree.n_internal):
        under = subtree_lights(tree, r)
        assert len({bool(lights.is_point[i]) for i in under}) == 1  # one kind per tree
        assert tree.node_kind[r] == lights.kind[under[0]]
        assert np.all(pts[under] >= tree.lo[r] - 1e-12) and np.all(pts[under] <= tree.hi[r] + 1e-12)
        np.testing.assert_allclose(tree.radiance[r], lights.radiance[under].sum(0), rtol=1e-12)
        assert tree.size[r] == under.size
        assert tree.order[tree.rep[r]] in under
        np.testing.assert_allclose(
            tree.ratio[r],
            lights.radiance[under].sum() / lights.radiance[tree.order[tree.rep[r]]].sum(),
        )


def test_representative_probability_proportional_to_intensity():
    lights = ml.Lights([[0, 0, 0, 1], [1, 0, 0, 1]], [[1, 1, 1], [1, 1, 1]], [1.0, 3.0])
    trees = [lighttree.build_tree(lights, seed=s) for s in range(400)]
    reps = [t.order[t.rep[0]] for t in trees]
    frac = np.mean(np.array(reps) == 1)
    assert abs(frac - 0.75) < 0.07  # 400 draws: sd 0.022


def test_same_seed_same_tree_and_cache(rng):
    lights = mixed_lights(rng, 500)
    a, b = lighttree.build_tree(lights, 7), lighttree.build_tree(lights, 7)
    np.testing.assert_array_equal(a.rep, b.rep)
    np.testing.assert_array_equal(a.lo, b.lo)
    t1, cached1 = lighttree.get_tree(lights, 0)
    t2, cached2 = lighttree.get_tree(lights, 0)
    assert t2 is t1 and not cached1 and cached2
    ref = weakref.ref(t1)
    del t1, t2, lights
    gc.collect()
    assert ref() is None  # the cache does not keep light sets (or their trees) alive


def test_packed_boxes_contain_rounded_lights():
    rng = np.random.default_rng(3)
    base = np.array([1e5, -2e5, 3e5])
    lights = ml.Lights(
        np.c_[rng.uniform(-1, 1, (300, 3)) + base, np.ones(300)], rng.uniform(0, 1, (300, 3))
    )
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, base + 0.5, np.float32)
    for r in range(tree.n_internal):
        idx = np.flatnonzero(np.isin(tree.order, subtree_lights(tree, r)))
        p = leaves[idx, :3]
        assert np.all(p >= nodes[r, 0:3]) and np.all(p <= nodes[r, 3:6])
    ints = nodes.view(np.int32)
    np.testing.assert_array_equal(
        ints[:, layout.NODE_CHILD_A : layout.NODE_CHILD_B + 1], tree.child
    )
    np.testing.assert_array_equal(ints[:, layout.NODE_REP], tree.rep)
    np.testing.assert_array_equal(
        nodes[:, layout.NODE_REP_POS : layout.NODE_REP_POS + 3], leaves[tree.rep, :3]
    )


def test_strata_spread():
    n = 64
    lights = ml.Lights(np.c_[np.arange(n), np.zeros((n, 2)), np.ones(n)], np.ones((n, 3)))
    tree = lighttree.build_tree(lights)
    root = tree.roots[0]
    assert lighttree_pack.strata_spread(tree, 0)[root] == 1
    for k in (1, 2, 3):  # 2^k equal inner descendants: sqrt(2^k / 4^k)
        np.testing.assert_allclose(lighttree_pack.strata_spread(tree, k)[root], 2 ** (-k / 2))
    # a node whose descendants k levels down are all leaves has no variance left
    bottom = [r for r in range(tree.n_internal) if np.all(tree.child[r] < 0)]
    assert np.all(lighttree_pack.strata_spread(tree, 1)[bottom] == 0)


def test_too_large_for_float32_is_refused():
    lights = ml.Lights([[0, 0, 1, 1], [0, 0, 2, 1]], [[1, 1, 1]] * 2, [1.0, 1e39])
    tree = lighttree.build_tree(lights)
    with pytest.raises(ValueError, match="float32 range"):
        lighttree_pack.packed_nodes(tree, lights, np.zeros(3), np.float32)


@pytest.mark.slow
def test_one_million_lights_give_a_complete_tree_of_depth_21():
    """Structure at scale (the build's speed is the benchmark's to show, not a test's)."""
    rng = np.random.default_rng(0)
    n = 1_000_000
    lights = ml.Lights(
        np.c_[rng.uniform(-5, 5, (n, 3)), np.ones(n)],
        rng.uniform(0, 1, (n, 3)),
        attenuation="inverse_square",
    )
    tree = lighttree.build_tree(lights)
    assert tree.n_internal == n - 1 and tree.depth == 21


PROBE = r"""
#include "lighttree.h"
__kernel void probe(__global const real *pos, __global const real *nrm, __global const int *mid,
                    __global const real *materials, __global const real *nodes,
                    const real d_min2, const int n_nodes, const int stride,
                    __global real *u_out, __global real *l_out, __global real *e_out)
{
    const int base = get_global_id(0) * VEC;
    int ids[VEC];
    const surface_t p = load_surface(pos, nrm, mid, materials, stride, base, d_min2, ids);
    for (int r = 0; r < n_nodes; ++r) {
        __global const real *nd = nodes + r * NODE_STRIDE;
        real er, eg, eb;
        node_est_rgb(nd, &er, &eg, &eb);
        realv u, l, wd, ws, cr, cg, cb;
        inner_bounds(nd, er, eg, eb, &p, &u, &l);
        rep_weights(nd, &p, &wd, &ws);
        weights_rgb(er, eg, eb, wd, ws, &p, &cr, &cg, &cb);
        VSTORE(u, 0, u_out + r * stride + base);
        VSTORE(l, 0, l_out + r * stride + base);
        VSTORE(cr + cg + cb, 0, e_out + r * stride + base);
    }
}
"""


@pytest.mark.parametrize("attenuation", ["none", "inverse_square", "windowed"])
@pytest.mark.parametrize("specular", ["blinn-phong", "phong", "none"])
def test_node_bounds_hold(attenuation, specular):
    """L <= truth <= U and L <= estimate <= U for every node at every pixel (L1 colour)."""
    rng = np.random.default_rng(11)
    gb = random_gbuffer(rng, h=8, w=8)
    mats = random_materials(rng)
    lights = random_lights(rng, n=120, attenuation=attenuation, directional=0.15)
    dc = get_context()
    cfg = kernel_config(gb, lights, mats, precision="float32", specular=specular, specialize=False)
    prog = cl.Program(dc.context, PROBE)
    with warnings.catch_warnings():  # (e.g. PoCL's float16 ABI notes without AVX-512)
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prog.build(options=[*cfg.options(), "-I", kernel_dir()])
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, gb.eye, np.float32)
    index = tile_index(*gb.shape, 4)
    pix = pack_pixel_selection(gb, index, np.float32)
    pos, nrm, ids = pix.position, pix.normal, pix.material_id
    mats_rec = layout.pack_materials(mats, np.zeros(3), np.float32)
    mf = cl.mem_flags

    def buf(a):
        return cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    n, stride = tree.n_internal, index.size
    outs = [cl.Buffer(dc.context, mf.WRITE_ONLY, n * stride * 4) for _ in range(3)]
    cl.Kernel(prog, "probe")(
        dc.queue, (stride // 16,), None,
        *[buf(np.ascontiguousarray(a)) for a in (pos, nrm, ids, mats_rec, nodes)],
        np.float32(lights.d_min**2), np.int32(n), np.int32(stride), *outs,
    )  # fmt: skip
    u, lo, est = (np.empty((n, stride), np.float32) for _ in range(3))
    for host, dev in zip((u, lo, est), outs, strict=True):
        cl.enqueue_copy(dc.queue, host, dev)
    pix = index[index >= 0]
    keep = (index >= 0) & (ids >= 0)
    per_light = np.empty((len(lights), pix.size))
    for i in range(len(lights)):
        one = ml.Lights(
            lights.position[i : i + 1],
            lights.color[i : i + 1],
            lights.intensity[i : i + 1],
            attenuation=attenuation,
            radius=None if lights.radius is None else lights.radius[i : i + 1],
            d_min=lights.d_min,
        )
        per_light[i] = (
            ml.reference.shade(gb, one, mats, specular=specular).reshape(-1, 3)[pix].sum(1)
        )
    act = keep[index >= 0]
    for r in range(n):
        truth = per_light[subtree_lights(tree, r)].sum(0)[act]
        uu, ll, ee = (a[r][index >= 0][act] for a in (u, lo, est))
        tol = 1e-5 * np.maximum(uu, 1e-6)
        assert np.all(truth <= uu + tol) and np.all(truth >= ll - tol)
        assert np.all(ee <= uu + tol) and np.all(ee >= ll - tol)


@pytest.mark.parametrize("attenuation", ["inverse_square", "windowed"])
def test_centroids_are_weighted_means_inside_the_boxes(attenuation):
    """lighttree_moments: each point node's centroid is Σ w_i p_i / Σ w_i over its lights
    (w = Σ channels of I·C), inside its float32-packed box; its 1/r its representative's;
    a directional node's direction is one of its lights'."""
    rng = np.random.default_rng(5)
    lights = mixed_lights(rng, 400)
    if attenuation == "windowed":
        lights = ml.Lights(
            lights.position, lights.color, lights.intensity, attenuation="windowed",
            radius=rng.uniform(0.5, 50, 400),
        )  # fmt: skip
    tree = lighttree.build_tree(lights)
    cen = lighttree_moments.node_centroids(tree, lights)
    eye = np.array([0.3, -0.2, 5.0])
    nodes, _ = lighttree_pack.packed_nodes(tree, lights, eye, np.float32, estimate="centroid")
    packed = nodes[:, layout.NODE_CENTROID : layout.NODE_CENTROID + 3]
    w = lights.radiance.sum(axis=1)
    for r in range(tree.n_internal):
        under = subtree_lights(tree, r)
        assert np.all(packed[r] >= nodes[r, 0:3]) and np.all(packed[r] <= nodes[r, 3:6])
        if tree.node_kind[r] == layout.LIGHT_KIND_DIRECTIONAL:
            dirs = lights.position[under, :3] / np.linalg.norm(
                lights.position[under, :3], axis=1, keepdims=True
            )
            assert np.min(np.abs(dirs - cen.position[r]).max(axis=1)) < 1e-12
            continue
        want = (w[under, None] * lights.position[under, :3]).sum(0) / w[under].sum()
        np.testing.assert_allclose(cen.position[r], want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(packed[r] + eye, want, rtol=1e-5, atol=1e-5)
        if attenuation == "windowed":  # the representative's (an unbiased window)
            assert cen.inv_radius[r] == 1 / lights.radius[tree.order[tree.rep[r]]]


def test_centroid_error_is_second_order():
    """The first-order term vanishes about the centroid: shrinking a cluster of lights of
    one colour (above a plane, every light lit at every pixel) by 2 cuts the centroid
    estimate's error ~4x; NumPy reference, one node, diffuse and a smooth lobe. (Mixed
    colours keep a first-order term per channel: lighttree_moments' docstring.)"""
    rng = np.random.default_rng(2)
    n = 64
    offsets, intensity = rng.normal(size=(n, 3)), rng.uniform(0.5, 1.5, n)
    colour = np.tile([0.9, 0.6, 0.3], (n, 1))
    y, x = np.mgrid[-1:1:6j, -1:1:8j]
    gb = ml.GBuffer(
        np.dstack([x, y, np.zeros_like(x)]), np.dstack([0 * x, 0 * x, 1 + 0 * x]),
        np.zeros(x.shape, np.int32), eye=(0.0, 0.0, 5.0),
    )  # fmt: skip
    mats = ml.Materials([[0, 0, 0]], [[0.6, 0.5, 0.4]], [[0.3, 0.3, 0.3]], [8.0])
    errs = []
    for h in (0.08, 0.04, 0.02):
        pos = np.array([0.3, -0.2, 1.6]) + h * offsets
        lights = ml.Lights(np.c_[pos, np.ones(n)], colour, intensity)
        tree = lighttree.build_tree(lights)
        one = lighttree_moments.centroid_lights(tree, lights, tree.roots)
        truth = ml.reference.shade(gb, lights, mats, ambient_light=(0, 0, 0))
        est = ml.reference.shade(gb, one, mats, ambient_light=(0, 0, 0))
        errs.append(np.abs(est - truth).sum() / np.abs(truth).sum())
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5, errs


def test_packed_records_are_kept_per_strata_and_estimate(rng):
    """Switching strata or estimate on one tree re-uses earlier packs (up to
    PACKED_PER_TREE of them), and each key gets its own records."""
    lights = random_lights(rng, n=300, attenuation="inverse_square")
    eye = np.array([0.0, 0.0, 5.0])

    def records(strata, estimate):
        return lighttree_pack.get_packed(lights, eye, np.float32, strata=strata, estimate=estimate)

    _, first, _ = records(2, "centroid")
    _, other, _ = records(3, "centroid")
    _, third, _ = records(2, "representative")
    _, again, times = records(2, "centroid")
    assert again[0] is first[0] and times["tree_cached"]
    assert other[0] is not first[0] and third[0] is not first[0]
    spread = layout.NODE_STRATA_SPREAD
    assert not np.array_equal(first[0][:, spread], other[0][:, spread])
    tree = records(2, "centroid")[0]
    fresh = lighttree_pack.packed_nodes(tree, lights, eye, np.float32, 2, "centroid")
    np.testing.assert_array_equal(first[0], fresh[0])
    for strata in range(lighttree_pack.PACKED_PER_TREE):  # three other keys push it out
        records(strata, "representative")
    _, evicted, _ = records(2, "centroid")
    assert evicted[0] is not first[0]
    np.testing.assert_array_equal(evicted[0], first[0])
