"""Binary light trees for the light-tree methods (``"lightcuts"``, ``"stochastic"``).

One tree per light kind: point lights clustered by position, directional lights by
direction (their unit vectors, treated as points around the origin). Built bottom-up,
level by level, with array operations only (no Python loop over lights):

1. Sort the lights by the 63-bit Morton code of their quantized positions.
2. Pair neighbours ``(2j, 2j + 1)`` of each level into parents; an odd last node is
   carried up unchanged. A parent's box is the union of its children's, its radiance the
   sum, and its *representative* light one child's representative, picked with probability
   proportional to scalar intensity (Walter et al. 2005), from a seeded generator.

Internal nodes are stored top-down (root first); children are references (internal node or
leaf). Node estimates scale the representative's radiance so that the estimate is unbiased
over the representative choice, channel by channel::

    est = radiance[rep] · (I_node / I_rep),      I = Σ_channels radiance

(the kernels bound both the estimate and the truth with ``max(est, Σ radiance)`` per
channel). Measured alternative: a radix split at the highest differing Morton bit (Karras
2012: octree-aligned clusters) gave 40 % smaller cuts but larger errors per cut on the demo
scene, and needed longer than these balanced pairs to get 99 % of pixels within 2 %.
Build time, 1e6 point lights on the 2-core machine: 0.8–1.3 s (21 levels).

Trees are cached per :class:`~manylights.records.Lights` object (weakly: a tree lives as
long as its light set) and per ``seed``; :func:`packed_nodes` turns one into the kernel's
eye-relative records (``kernels/lighttree.h``).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from . import layout
from .records import Lights
from .shading_inputs import normalize_or_zero

#: Internal-node record of the kernels (``kernels/lighttree.h`` mirrors these): NODE_STRIDE
#: ``real`` values per node (box, summed radiance, ratio ``I_node / I_rep``, smallest and
#: largest ``1 / r``, strata spread, a copy of the representative's light record), and
#: ``int`` fields (child and grandchild references, the representative's leaf index) stored
#: as bit patterns (float32) or values (float64): a node is one 128-byte record. Leaves are
#: light records (``layout.LIGHT_*``) in tree order.
NODE_STRIDE = 32
NODE_LO, NODE_HI, NODE_RADIANCE = 0, 3, 6
NODE_RATIO, NODE_MIN_INV_RADIUS, NODE_MAX_INV_RADIUS = 12, 13, 14
NODE_STRATA_SPREAD = 16
NODE_REP_POS, NODE_REP_RGB, NODE_REP_INV_RADIUS = 17, 20, 23
NODE_CHILD_A, NODE_CHILD_B, NODE_REP, NODE_GRANDCHILD = 24, 25, 26, 27
#: Grandchild slot under a leaf child (``kernels/lighttree.h`` NO_STRATUM).
NO_STRATUM = np.iinfo(np.int32).min
#: Most levels below a cut node that its estimate may be stratified over.
MAX_STRATA = 4

_MORTON_BITS = 21


@dataclass(frozen=True, eq=False)
class LightTree:
    """A flattened light tree over both light kinds (world coordinates, float64).

    Children are *references*: ``r >= 0`` is internal node ``r``, ``r < 0`` is leaf
    ``-1 - r``. Leaf ``k`` is light ``order[k]``; point leaves come first.

    Attributes
    ----------
    order : (n_lights,) int64
        Light index of each leaf (tree order: Morton order within each kind).
    lo, hi : (n_internal, 3) float64
        Node bounding boxes (point nodes: positions; directional nodes: unit directions).
    child : (n_internal, 2) int32
        References of the two children.
    rep : (n_internal,) int32
        Leaf index of the node's representative light.
    radiance : (n_internal, 3) float64
        Summed ``I · C`` of the node's lights.
    ratio : (n_internal,) float64
        ``I_node / I_rep`` (scalar intensities): the estimate is ``radiance[rep] · ratio``.
    min_inv_radius, max_inv_radius : (n_internal,) float64
        Smallest and largest ``1 / r`` in the node (windowed lights; 0 otherwise).
    size : (n_internal,) int64
        Number of lights under the node.
    roots : tuple of int
        Root reference of each non-empty kind, point tree first.
    first_directional_node, first_directional_leaf : int
        Internal nodes / leaves from these indices on belong to the directional tree.
    depth : int
        Number of levels (leaves included) of the deepest tree.
    """

    order: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    child: np.ndarray
    rep: np.ndarray
    radiance: np.ndarray
    ratio: np.ndarray
    min_inv_radius: np.ndarray
    max_inv_radius: np.ndarray
    size: np.ndarray
    roots: tuple[int, ...]
    first_directional_node: int
    first_directional_leaf: int
    depth: int

    @property
    def n_internal(self) -> int:
        return int(self.child.shape[0])

    def estimate_radiance(self, lights: Lights) -> np.ndarray:
        """``(n_internal, 3)``: ``radiance[rep] · ratio``, the estimate per unit geometry."""
        return lights.radiance[self.order[self.rep]] * self.ratio[:, None]


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the low 21 bits of ``v`` (uint64)."""
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in (
        (32, 0x1F00000000FFFF),
        (16, 0x1F0000FF0000FF),
        (8, 0x100F00F00F00F00F),
        (4, 0x10C30C30C30C30C3),
        (2, 0x1249249249249249),
    ):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_order(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(order, sorted codes)``: ``(n, 3)`` points sorted by the Morton code of their
    quantized positions.

    One scale for all axes (the largest extent): Morton cells are cubes, so clusters stay
    compact for flat light sets too. Measured on the demo scene (lights in a 9 × 1.5 × 8
    slab, 480×270, error_threshold 0.2): with 1e4 lights, 0.56 s of shading against 5.3 s
    for per-axis scaling (whose slab-shaped clusters needed 4× larger cuts); with 1e6
    lights per-axis scaling was slightly more accurate per second (99.7 % of pixels within
    2 % in 1.25 s, cubes 98.2 % in 1.12 s), which a smaller threshold makes up.
    """
    lo = points.min(axis=0)
    extent = float((points.max(axis=0) - lo).max())
    scale = (2**_MORTON_BITS - 1) / (extent if extent > 0 else 1.0)
    q = ((points - lo) * scale).astype(np.uint64)
    code = _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1))
    code |= _spread_bits(q[:, 2]) << np.uint64(2)
    order = np.argsort(code, kind="stable")
    return order, code[order]


def _build_kind(points, radiance, weight, inv_radius, leaf0: int, node0: int, rng, out):
    """Build one kind's tree over leaves ``leaf0 + k`` (``k`` in Morton order).

    Internal nodes are written into ``out`` from index ``node0``, top-down (root first).
    Returns ``(order, root reference, number of internal nodes, levels)``.
    """
    order, _ = morton_order(points)
    n = order.size
    lev = {
        "lo": points[order],
        "rad": radiance[order],
        "w": weight[order],
        "rep": np.arange(leaf0, leaf0 + n, dtype=np.int64),
        "inv_r": inv_radius[order],
        "max_inv_r": inv_radius[order],
        "size": np.ones(n, np.int64),
    }
    lev["hi"] = lev["lo"]
    ref = -1 - lev["rep"]
    sizes, m = [], n  # internal nodes per level, bottom-up
    while m > 1:
        sizes.append(m // 2)
        m = -(-m // 2)
    n_int = sum(sizes)
    top = np.cumsum([0, *sizes[::-1]])  # top-down start of each level
    starts = [node0 + top[len(sizes) - 1 - li] for li in range(len(sizes))]  # bottom-up
    for li, m in enumerate(sizes):
        cnt = ref.size
        a, b = slice(0, 2 * m, 2), slice(1, 2 * m, 2)
        idx = slice(starts[li], starts[li] + m)
        nxt = {
            "lo": np.minimum(lev["lo"][a], lev["lo"][b]),
            "hi": np.maximum(lev["hi"][a], lev["hi"][b]),
            "rad": lev["rad"][a] + lev["rad"][b],
            "w": lev["w"][a] + lev["w"][b],
            "inv_r": np.minimum(lev["inv_r"][a], lev["inv_r"][b]),
            "max_inv_r": np.maximum(lev["max_inv_r"][a], lev["max_inv_r"][b]),
            "size": lev["size"][a] + lev["size"][b],
        }
        pick_a = (rng.random(m) * nxt["w"] < lev["w"][a]) | (nxt["w"] <= 0)
        nxt["rep"] = np.where(pick_a, lev["rep"][a], lev["rep"][b])
        for k in ("lo", "hi", "rad", "w", "rep", "inv_r", "max_inv_r", "size"):
            out[k][idx] = nxt[k]
        out["child"][idx, 0] = ref[a]
        out["child"][idx, 1] = ref[b]
        new_ref = np.arange(idx.start, idx.stop, dtype=np.int64)
        if cnt % 2:  # the odd last node goes up unchanged
            nxt = {k: np.concatenate([v, lev[k][-1:]]) for k, v in nxt.items()}
            new_ref = np.concatenate([new_ref, ref[-1:]])
        lev, ref = nxt, new_ref
    return order, int(ref[0]), n_int, len(sizes) + 1


def build_tree(lights: Lights, seed: int = 0) -> LightTree:
    """Build the light tree of ``lights`` (see the module docstring); not cached."""
    if len(lights) == 0:
        raise ValueError("a light tree needs at least one light")
    rng = np.random.default_rng(seed)
    rad = lights.radiance
    weight = rad.sum(axis=1)
    inv_r = 1.0 / lights.radius if lights.radius is not None else np.zeros(len(lights))
    is_point = lights.is_point
    kinds = [np.flatnonzero(is_point), np.flatnonzero(~is_point)]
    n_int = sum(max(k.size - 1, 0) for k in kinds)
    out = {
        "lo": np.empty((n_int, 3)),
        "hi": np.empty((n_int, 3)),
        "rad": np.empty((n_int, 3)),
        "w": np.empty(n_int),
        "rep": np.empty(n_int, np.int32),
        "inv_r": np.empty(n_int),
        "max_inv_r": np.empty(n_int),
        "size": np.empty(n_int, np.int64),
        "child": np.empty((n_int, 2), np.int32),
    }
    orders, roots, depth, node0, leaf0 = [], [], 0, 0, 0
    first = (n_int, len(lights))
    for k, idx in enumerate(kinds):
        if k == 1:
            first = (node0, leaf0)
        if idx.size == 0:
            continue
        xyz = lights.position[idx, :3]
        pts = xyz if k == 0 else normalize_or_zero(xyz)
        order, root, count, levels = _build_kind(
            pts, rad[idx], weight[idx], inv_r[idx], leaf0, node0, rng, out
        )
        orders.append(idx[order])
        roots.append(root)
        depth = max(depth, levels)
        node0 += count
        leaf0 += idx.size
    order = np.concatenate(orders)
    w_rep = weight[order[out["rep"]]]
    ratio = np.divide(out["w"], w_rep, out=np.zeros(n_int), where=w_rep > 0)
    return LightTree(
        order=order,
        lo=out["lo"],
        hi=out["hi"],
        child=out["child"],
        rep=out["rep"],
        radiance=out["rad"],
        ratio=ratio,
        min_inv_radius=out["inv_r"],
        max_inv_radius=out["max_inv_r"],
        size=out["size"],
        roots=tuple(roots),
        first_directional_node=first[0],
        first_directional_leaf=first[1],
        depth=depth,
    )


_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def get_tree(lights: Lights, seed: int = 0) -> tuple[LightTree, bool]:
    """The cached tree of ``lights`` for ``seed``: ``(tree, was_cached)``."""
    per_lights = _cache.setdefault(lights, {})
    if seed in per_lights:
        return per_lights[seed], True
    tree = build_tree(lights, seed)
    per_lights.clear()  # keep one tree per light set
    per_lights[seed] = tree
    return tree, False


#: Relative outward widening of rounded boxes: more than half an ulp of float32 (2^-24),
#: plus an absolute margin for values near zero.
_WIDEN_REL, _WIDEN_ABS = 2.0**-22, 1e-30


def _outward(a: np.ndarray, sign: float, dtype) -> np.ndarray:
    """``a`` rounded to ``dtype`` so the result is <= a (``sign = -1``) or >= a (``+1``)."""
    if np.dtype(dtype) == np.float64:
        return a
    return (a + sign * (np.abs(a) * _WIDEN_REL + _WIDEN_ABS)).astype(dtype)


def strata_spread(tree: LightTree, depth: int) -> np.ndarray:
    """``sqrt(Σ_d I_d² / I_node²)`` over each node's inner descendants ``depth`` levels down.

    A node estimated as the sum of its descendants' estimates (the *strata*; leaves among
    them are exact) has a Hoeffding range term this factor times the node's own
    (``kernels/lightcuts.cl``); 1 for ``depth = 0``.
    """
    n = tree.n_internal
    w = tree.radiance.sum(axis=1)
    if depth == 0 or n == 0:
        return np.ones(n)
    # s_k(node) = sum of I_d^2 over inner descendants d exactly k levels down (leaves: 0)
    s = w * w
    a, b = tree.child[:, 0], tree.child[:, 1]
    ia, ib = np.maximum(a, 0), np.maximum(b, 0)
    for _ in range(depth):
        s = np.where(a >= 0, s[ia], 0.0) + np.where(b >= 0, s[ib], 0.0)
    return np.sqrt(s) / np.where(w > 0, w, 1.0)


def grandchildren(tree: LightTree) -> np.ndarray:
    """``(n_internal, 4)`` references: children of child a, then of child b.

    Under a leaf child, its two slots hold the leaf and :data:`NO_STRATUM`.
    """
    out = np.empty((tree.n_internal, 4), np.int32)
    for k in range(2):
        c = tree.child[:, k]
        inner = c >= 0
        below = tree.child[np.maximum(c, 0)]
        out[:, 2 * k] = np.where(inner, below[:, 0], c)
        out[:, 2 * k + 1] = np.where(inner, below[:, 1], NO_STRATUM)
    return out


def packed_nodes(tree: LightTree, lights: Lights, eye: np.ndarray, dtype, strata: int = 0):
    """Kernel records for ``eye``: ``(nodes, leaves)``.

    ``nodes`` is ``(n_internal, NODE_STRIDE)`` of ``dtype`` with point-node boxes relative to
    ``eye``, rounded outwards (the rounded box still contains every light of the node);
    ``leaves`` the light records ``(n_lights, layout.LIGHT_STRIDE)`` in tree order (point
    positions eye-relative).
    """
    eye = np.asarray(eye, np.float64)
    n, fd = tree.n_internal, tree.first_directional_node
    leaves = np.zeros((len(lights), layout.LIGHT_STRIDE), dtype=dtype)
    vec = lights.position[tree.order, :3] - eye
    fl = tree.first_directional_leaf
    if fl < len(lights):
        vec[fl:] = normalize_or_zero(lights.position[tree.order[fl:], :3])
    for name, a in (
        ("lights (positions relative to the eye)", vec),
        ("lights (I·C)", lights.radiance),
        ("light-tree radiance sums", tree.radiance),
    ):  # beyond the kernel precision's range: a clear refusal, not inf
        layout.to_precision(name, a[:0] if a.size == 0 else a, dtype)
    leaves[:, layout.LIGHT_X : layout.LIGHT_Z + 1] = vec
    leaves[:, layout.LIGHT_R : layout.LIGHT_B + 1] = lights.radiance[tree.order]
    nodes = np.zeros((n, NODE_STRIDE), dtype=dtype)
    for col, box, sign in ((NODE_LO, tree.lo, -1.0), (NODE_HI, tree.hi, 1.0)):
        rel = box.copy()
        rel[:fd] -= eye
        nodes[:, col : col + 3] = _outward(rel, sign, dtype)
    nodes[:, NODE_RADIANCE : NODE_RADIANCE + 3] = tree.radiance
    nodes[:, NODE_RATIO] = tree.ratio
    if lights.radius is not None:
        leaves[:, layout.LIGHT_INV_RADIUS] = 1.0 / lights.radius[tree.order]
        nodes[:, NODE_MIN_INV_RADIUS] = _outward(tree.min_inv_radius, -1.0, dtype)
        nodes[:, NODE_MAX_INV_RADIUS] = _outward(tree.max_inv_radius, 1.0, dtype)
    nodes[:, NODE_STRATA_SPREAD] = _outward(strata_spread(tree, strata), 1.0, dtype)
    rep = leaves[tree.rep]
    nodes[:, NODE_REP_POS : NODE_REP_POS + 3] = rep[:, layout.LIGHT_X : layout.LIGHT_Z + 1]
    nodes[:, NODE_REP_RGB : NODE_REP_RGB + 3] = rep[:, layout.LIGHT_R : layout.LIGHT_B + 1]
    nodes[:, NODE_REP_INV_RADIUS] = rep[:, layout.LIGHT_INV_RADIUS]
    ints = nodes.view(np.int32) if np.dtype(dtype) == np.float32 else nodes
    ints[:, NODE_CHILD_A : NODE_CHILD_B + 1] = tree.child
    ints[:, NODE_REP] = tree.rep
    ints[:, NODE_GRANDCHILD : NODE_GRANDCHILD + 4] = grandchildren(tree)
    return nodes, leaves


def get_packed(lights: Lights, eye: np.ndarray, dtype, seed: int = 0, strata: int = 0) -> tuple:
    """``(tree, records, timings)``: the cached tree and its records for this eye and dtype.

    ``timings`` has ``tree_build_s`` (0 when cached), ``tree_pack_s``, ``tree_cached``.
    """
    import time

    t0 = time.perf_counter()
    tree, cached = get_tree(lights, seed)
    t1 = time.perf_counter()
    key = (tuple(np.asarray(eye, np.float64).tolist()), np.dtype(dtype).name, strata)
    entry = _packed.get(tree)
    if entry is None or entry[0] != key:
        entry = (key, packed_nodes(tree, lights, eye, dtype, strata))
        _packed[tree] = entry
    t2 = time.perf_counter()
    times = {"tree_build_s": 0.0 if cached else t1 - t0, "tree_pack_s": t2 - t1}
    return tree, entry[1], {**times, "tree_cached": cached}


_packed: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
