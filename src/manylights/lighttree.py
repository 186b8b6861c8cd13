"""Binary light trees for the light-tree methods (``"lightcuts"``, ``"stochastic"``).

One tree per light kind (``Lights.kind``): point lights clustered by position, directional
lights by direction (their unit vectors, treated as points around the origin). Built bottom-up,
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
long as its light set) and per ``seed``; :mod:`manylights.lighttree_pack` turns one into
the kernels' eye-relative records (``kernels/layout.h`` NODE_*).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .device.layout import LIGHT_KINDS, POSITIONAL_KINDS
from .records import Lights
from .shading_inputs import normalize_or_zero

#: Most levels below a cut node that its estimate may be stratified over.
MAX_STRATA = 4

_MORTON_BITS = 21


@dataclass(frozen=True, eq=False)
class LightTree:
    """A flattened light tree, one per light kind (world coordinates, float64).

    Children are *references*: ``r >= 0`` is internal node ``r``, ``r < 0`` is leaf
    ``-1 - r``. Leaf ``k`` is light ``order[k]``; leaves and internal nodes are grouped by
    kind, in kind-code order.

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
        Root reference of each non-empty kind, in kind-code order.
    root_kinds : tuple of int
        The kind code of each root.
    kind_nodes, kind_leaves : tuple of int
        ``LIGHT_KINDS + 1`` boundaries: kind ``k``'s internal nodes are
        ``kind_nodes[k]:kind_nodes[k + 1]``, its leaves likewise.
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
    root_kinds: tuple[int, ...]
    kind_nodes: tuple[int, ...]
    kind_leaves: tuple[int, ...]
    depth: int

    @property
    def n_internal(self) -> int:
        return int(self.child.shape[0])

    @property
    def node_kind(self) -> np.ndarray:
        """``(n_internal,)`` kind code of each internal node."""
        return np.repeat(np.arange(LIGHT_KINDS), np.diff(self.kind_nodes))

    def leaves_of(self, kind: int) -> slice:
        """The leaves of kind ``kind``."""
        return slice(self.kind_leaves[kind], self.kind_leaves[kind + 1])

    def roots_of(self, kinds) -> list[int]:
        """Root references of the trees of ``kinds`` (empty kinds have none)."""
        return [r for r, k in zip(self.roots, self.root_kinds, strict=True) if k in kinds]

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
    kind = lights.kind
    kinds = [np.flatnonzero(kind == k) for k in range(LIGHT_KINDS)]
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
    orders, roots, root_kinds, depth = [], [], [], 0
    kind_nodes, kind_leaves = [0], [0]
    for k, idx in enumerate(kinds):
        node0, leaf0 = kind_nodes[-1], kind_leaves[-1]
        count = 0
        if idx.size:
            xyz = lights.position[idx, :3]
            pts = xyz if k in POSITIONAL_KINDS else normalize_or_zero(xyz)
            order, root, count, levels = _build_kind(
                pts, rad[idx], weight[idx], inv_r[idx], leaf0, node0, rng, out
            )
            orders.append(idx[order])
            roots.append(root)
            root_kinds.append(k)
            depth = max(depth, levels)
        kind_nodes.append(node0 + count)
        kind_leaves.append(leaf0 + idx.size)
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
        root_kinds=tuple(root_kinds),
        kind_nodes=tuple(kind_nodes),
        kind_leaves=tuple(kind_leaves),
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
