"""The fast light-tree build and pack against straightforward references, edge cases included."""

from __future__ import annotations

import math

import numpy as np
import pytest

import manylights as ml
from manylights import lighttree, lighttree_pack, morton
from manylights.device import layout
from manylights.shading_inputs import normalize_or_zero

FIELDS = ("order", "lo", "hi", "child", "rep", "radiance", "ratio")
FIELDS += ("min_inv_radius", "max_inv_radius", "size")


def reference_morton(points: np.ndarray) -> list[int]:
    """Bit by bit: 21 bits per axis over the bounding cube, x lowest."""
    lo = points.min(axis=0)
    extent = max(float(points[:, a].max() - lo[a]) for a in range(3))
    scale = (2**21 - 1) / (extent if extent > 0 else 1.0)
    codes = []
    for p in points:
        q = [int(float(p[a] - lo[a]) * scale) for a in range(3)]
        codes.append(sum(((q[a] >> b) & 1) << (3 * b + a) for b in range(21) for a in range(3)))
    return codes


def reference_tree(lights: ml.Lights, seed: int) -> dict:
    """The tree of the module docstring, one Python object per node: per kind, lights in
    (radius band, Morton code, index) order, neighbours (2j, 2j + 1) paired level by level with the
    odd last node carried up, representatives drawn with ``rng.random(pairs)`` per level."""
    rng = np.random.default_rng(seed)
    inv_r = np.zeros(len(lights)) if lights.radius is None else 1.0 / lights.radius
    rad = lights.color * lights.intensity[:, None]
    order, made, roots, kind_nodes = [], [], [], [0]
    for k in range(layout.LIGHT_KINDS):
        idx = np.flatnonzero(lights.kind == k)
        if idx.size == 0:
            kind_nodes.append(kind_nodes[-1])
            continue
        xyz = lights.position[idx, :3]
        pts = xyz if k in layout.POSITIONAL_KINDS else normalize_or_zero(xyz)
        code = reference_morton(pts)
        # windowed radii spanning >= 10x: bands equal in log radius, as many as keep each
        # within 5x (2 to 4), each band in Morton order
        band = [0] * idx.size
        if lights.radius is not None and k in layout.POSITIONAL_KINDS:
            r = [float(v) for v in lights.radius[idx]]
            if max(r) >= 10 * min(r):
                span = math.log(max(r) / min(r))
                n_bands = min(4, max(2, math.ceil(span / math.log(5) - 1e-9)))
                edges = [min(r) * math.exp(span * (j / n_bands)) for j in range(1, n_bands)]
                band = [sum(v >= e for e in edges) for v in r]
        sort = sorted(range(idx.size), key=lambda j: (band[j], code[j], j))
        level = []
        for j in sort:
            leaf, r = len(order), rad[idx[j]]
            w, mn = r[0] + r[1] + r[2], inv_r[idx[j]]
            level.append(dict(lo=pts[j], hi=pts[j], rad=r, w=w, rep=leaf, mn=mn, mx=mn))
            level[-1].update(size=1, ref=-1 - leaf)
            order.append(idx[j])
        levels = []
        while len(level) > 1:
            u = rng.random(len(level) // 2)
            up = []
            for j, (a, b) in enumerate(zip(level[0::2], level[1::2], strict=False)):
                w = a["w"] + b["w"]
                pick_a = u[j] * w < a["w"] or w <= 0
                node = dict(lo=np.minimum(a["lo"], b["lo"]), hi=np.maximum(a["hi"], b["hi"]))
                node.update(rad=a["rad"] + b["rad"], w=w, rep=a["rep"] if pick_a else b["rep"])
                node.update(mn=min(a["mn"], b["mn"]), mx=max(a["mx"], b["mx"]))
                up.append(dict(node, size=a["size"] + b["size"], child=(a, b)))
            levels.append(up)
            level = up + level[-1:] if len(level) % 2 else up
        for node in (nd for lev in reversed(levels) for nd in lev):  # top-down
            node["ref"] = len(made)
            made.append(node)
        roots.append(level[0]["ref"])
        kind_nodes.append(len(made))
    w_rep = np.array([rad[order[nd["rep"]]].sum() for nd in made])
    w = np.array([nd["w"] for nd in made])
    return dict(
        order=np.array(order),
        lo=np.array([nd["lo"] for nd in made]).reshape(-1, 3),
        hi=np.array([nd["hi"] for nd in made]).reshape(-1, 3),
        child=np.array([[c["ref"] for c in nd["child"]] for nd in made]).reshape(-1, 2),
        rep=np.array([nd["rep"] for nd in made]),
        radiance=np.array([nd["rad"] for nd in made]).reshape(-1, 3),
        ratio=np.divide(w, w_rep, out=np.zeros(w.size), where=w_rep > 0),
        min_inv_radius=np.array([nd["mn"] for nd in made]),
        max_inv_radius=np.array([nd["mx"] for nd in made]),
        size=np.array([nd["size"] for nd in made]),
        roots=tuple(roots),
        kind_nodes=tuple(kind_nodes),
    )


def light_set(
    rng, n, *, directional=0.3, windowed=False, same_point=False, dark=0.0, radius_ratio=4.0
):
    xyz = rng.uniform(-5, 5, (n, 3))
    if same_point:
        xyz[:] = xyz[0]
    w = (rng.uniform(size=n) >= directional).astype(float)
    xyz[w == 0] += 0.1  # never a zero direction
    intensity = rng.uniform(0.1, 2, n) * (rng.uniform(size=n) >= dark)
    return ml.Lights(
        np.c_[xyz, w],
        rng.uniform(0, 1, (n, 3)),
        intensity,
        attenuation="windowed" if windowed else "none",
        radius=0.5 * radius_ratio ** rng.uniform(0, 1, n) if windowed else None,
    )


CASES = [
    dict(n=1, directional=0.0),
    dict(n=1, directional=1.0),
    dict(n=2, directional=0.0),
    dict(n=2, directional=0.5),
    dict(n=3),
    dict(n=7, directional=0.0),
    dict(n=33, windowed=True),
    dict(n=64, same_point=True, directional=0.0),  # every Morton code equal
    dict(n=100, same_point=True),
    dict(n=129, dark=0.5),  # zero-intensity lights: nodes of weight 0 keep child a
    dict(n=257, directional=1.0),
    dict(n=300, windowed=True, directional=0.1),
    dict(n=65, windowed=True, directional=0.0, radius_ratio=100.0),  # three radius bands
    dict(n=300, windowed=True, directional=0.2, radius_ratio=100.0),
    dict(n=40, windowed=True, directional=0.0, radius_ratio=10.5, same_point=True),
    dict(n=90, windowed=True, directional=0.0, radius_ratio=1e5),  # four (the most)
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(f"{k}{v}" for k, v in c.items()))
@pytest.mark.parametrize("seed", [0, 5])
def test_build_equals_the_reference_exactly(case, seed):
    lights = light_set(np.random.default_rng([seed, case["n"]]), **case)
    tree = lighttree.build_tree(lights, seed)
    ref = reference_tree(lights, seed)
    for name in FIELDS:  # same structure, same bits (the same float operations in order)
        got = getattr(tree, name)
        assert got.shape == ref[name].shape and got.flags.c_contiguous, name
        np.testing.assert_array_equal(got, ref[name], err_msg=name)
    assert tree.roots == ref["roots"] and tree.kind_nodes == ref["kind_nodes"]
    assert tree.lo.dtype == tree.radiance.dtype == np.float64
    assert tree.child.dtype == tree.rep.dtype == np.int32 and tree.size.dtype == np.int64


def test_morton_order_is_the_stable_sort_of_the_codes():
    rng = np.random.default_rng(2)
    pts = rng.integers(0, 6, (3000, 3)) * rng.uniform(0.5, 2.0)  # many equal codes
    order, codes = morton.morton_order(pts)
    ref = reference_morton(pts)
    np.testing.assert_array_equal(order, sorted(range(len(ref)), key=lambda j: (ref[j], j)))
    np.testing.assert_array_equal(codes, np.array(ref, np.uint64)[order])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_blocked_pack_matches_whole_array_fields(dtype):
    """Many blocks, a kind boundary inside one: every field as computed on whole arrays."""
    rng = np.random.default_rng(9)
    lights = light_set(rng, 20_000, directional=0.3, windowed=True)
    eye = np.array([0.5, -1.0, 2.0])
    tree = lighttree.build_tree(lights, 1)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, eye, dtype, strata=2)
    rec = layout.light_records(lights, eye)[tree.order]
    np.testing.assert_array_equal(leaves, rec.astype(dtype))
    point = (tree.node_kind == layout.LIGHT_KIND_POINT)[:, None]
    assert point.any() and not point.all()
    for col, box, side in ((layout.NODE_LO, tree.lo, -1), (layout.NODE_HI, tree.hi, 1)):
        rel = np.where(point, box - eye, box)
        got = nodes[:, col : col + 3].astype(np.float64)
        assert np.all(side * (got - rel) >= 0)  # outwards
        np.testing.assert_allclose(got, rel, rtol=2e-6 if dtype == np.float32 else 0, atol=1e-29)
    rgb = slice(layout.NODE_RADIANCE, layout.NODE_RADIANCE + 3)
    np.testing.assert_array_equal(nodes[:, rgb], tree.radiance.astype(dtype))
    np.testing.assert_array_equal(nodes[:, layout.NODE_RATIO], tree.ratio.astype(dtype))
    np.testing.assert_array_equal(nodes[:, layout.NODE_KIND], tree.node_kind)
    spread = lighttree_pack.strata_spread(tree, 2)
    assert np.all(nodes[:, layout.NODE_STRATA_SPREAD] >= spread)
    assert np.all(nodes[:, layout.NODE_MIN_INV_RADIUS] <= tree.min_inv_radius)
    assert np.all(nodes[:, layout.NODE_MAX_INV_RADIUS] >= tree.max_inv_radius)
    rep = leaves[tree.rep]
    np.testing.assert_array_equal(
        nodes[:, layout.NODE_REP_POS : layout.NODE_REP_POS + 3], rep[:, :3]
    )
    np.testing.assert_array_equal(
        nodes[:, layout.NODE_REP_RGB : layout.NODE_REP_RGB + 3], rep[:, 4:7]
    )
    ints = nodes.view(np.int32) if dtype == np.float32 else nodes
    np.testing.assert_array_equal(
        ints[:, layout.NODE_CHILD_A : layout.NODE_CHILD_B + 1], tree.child
    )
    np.testing.assert_array_equal(ints[:, layout.NODE_REP], tree.rep)
    grand = ints[:, layout.NODE_GRANDCHILD : layout.NODE_GRANDCHILD + 4]
    for r in rng.choice(tree.n_internal, 200, replace=False):
        want = []
        for c in tree.child[r]:
            want += list(tree.child[c]) if c >= 0 else [c, layout.NO_STRATUM]
        np.testing.assert_array_equal(grand[r], want)


@pytest.mark.parametrize(
    ("position", "intensity", "culprit"),
    [
        ([[0, 0, 1e39, 1], [0, 0, 2, 1], [1, 0, 0, 0]], [1.0, 1.0, 1.0], "positions"),
        ([[0, 0, -4e38, 1]], [1.0], "positions"),
        ([[0, 0, 1, 1], [0, 0, 2, 1]], [1.0, 1e39], r"I·C"),
        ([[0, 0, 1, 1], [0, 0, 2, 0], [1, 0, 0, 0]], [1.0, 2e38, 2e38], "light-tree radiance"),
        ([[0, 0, 1, 1], [0, 0, 2, 1], [0, 0, 3, 1]], [2e38, 1.0, 2e38], "light-tree radiance"),
    ],
)
def test_float32_refusal_names_the_culprit(position, intensity, culprit):
    lights = ml.Lights(position, np.ones((len(position), 3)), intensity)
    tree = lighttree.build_tree(lights)
    with pytest.raises(ValueError, match=f"{culprit}.*beyond the float32 range"):
        lighttree_pack.packed_nodes(tree, lights, np.zeros(3), np.float32)
    nodes, _ = lighttree_pack.packed_nodes(tree, lights, np.zeros(3), np.float64)
    assert np.all(np.isfinite(nodes))
