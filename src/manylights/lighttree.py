"""Binary light trees for the light-tree methods (``"lightcuts"``, ``"stochastic"``).

One tree per light kind (``Lights.kind``): point lights clustered by position, directional
lights by direction (their unit vectors, treated as points around the origin). Built bottom-up,
level by level, with array operations only (no Python loop over lights or nodes):

1. Sort the lights stably by the 63-bit Morton code of their quantized positions
   (:mod:`manylights.morton`). Windowed lights whose radii span ``RADIUS_SPLIT_RATIO``
   or more (largest / smallest, per kind) are first split into two *radius bands*,
   below and at or above the geometric mean of the extremes (:func:`radius_band`), each
   band in Morton order: the tree's top split separates them, so no node below it mixes
   radii more than ``sqrt(max / min)``-fold. A node's window estimate uses one radius
   (:mod:`manylights.lighttree_moments`), and is wrong wherever the window of some of
   its lights closes at the pixel and others' does not. On the ``windowed`` family
   (radii 100×, 1e6 lights, tuning seeds 0–3, 480×256 mosaic, lightcuts default) the
   two bands took rel-RMSE from 0.65–1.91 % to 0.45–1.31 % (to 0.42–0.89 % with
   ``max_cut`` counted per band, as lightcuts does); 3, 4, 6 or 8 bands, or the log
   radius as a fourth Morton coordinate, were worse (every band is refined in space on
   its own, and cuts stopped at ``max_cut`` on up to 68 % of the pixels).
2. Pair neighbours ``(2j, 2j + 1)`` of each level into parents; an odd last node is
   carried up unchanged (it pairs with the last node of a later level). A parent's box is
   the union of its children's, its radiance the sum, and its *representative* light one
   child's representative: child ``a``'s when ``u · I_node < I_a`` (or ``I_node <= 0``)
   for ``u`` the level's next ``rng.random(pairs)`` draw, i.e. with probability
   proportional to scalar intensity (Walter et al. 2005), from a seeded generator. Each
   level's fields are computed straight into their place in the output, one array
   operation per field (one row per axis while building).

Internal nodes are stored top-down (root first); children are references (internal node or
leaf). Node estimates scale the representative's radiance so that the estimate is unbiased
over the representative choice, channel by channel::

    est = radiance[rep] · (I_node / I_rep),      I = Σ_channels radiance

(the kernels bound both the estimate and the truth with ``max(est, Σ radiance)`` per
channel). Measured alternative: a radix split at the highest differing Morton bit (Karras
2012: octree-aligned clusters) gave 40 % smaller cuts but larger errors per cut on the demo
scene, and needed longer than these balanced pairs to get 99 % of pixels within 2 %.
Build plus pack (:mod:`manylights.lighttree_pack`, float32, strata 2), 1e6 lights of the
``clusters``/``volume`` families on the 2-core machine under load: 0.51–0.65 cpu-s,
2.4–3.3× less than the earlier builder (which made the same trees, bit for bit).

Trees are cached per :class:`~manylights.records.Lights` object (weakly: a tree lives as
long as its light set) and per ``seed``; :mod:`manylights.lighttree_pack` turns one into
the kernels' eye-relative records (``kernels/layout.h`` NODE_*).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .device.layout import LIGHT_KINDS, POSITIONAL_KINDS
from .morton import morton_sort
from .records import Lights
from .shading_inputs import normalize_or_zero

#: Most levels below a cut node that its estimate may be stratified over.
MAX_STRATA = 4
#: Windowed radii spanning this ratio or more are split into two bands (module docstring).
RADIUS_SPLIT_RATIO = 10.0


def radius_band(radius: np.ndarray | None) -> np.ndarray | None:
    """``(n,)`` bool, ``radius >= sqrt(min · max)``: the radius band of each light, or None
    where there are no radii or they span less than :data:`RADIUS_SPLIT_RATIO`.

    Examples
    --------
    >>> radius_band(np.array([1.0, 50.0, 3.0, 100.0])).tolist()
    [False, True, False, True]
    >>> radius_band(np.array([1.0, 2.0])) is None
    True
    """
    if radius is None or radius.size == 0:
        return None
    r_min, r_max = float(radius.min()), float(radius.max())
    if not r_max >= RADIUS_SPLIT_RATIO * r_min:
        return None
    return radius >= np.sqrt(r_min) * np.sqrt(r_max)


def radius_bands(lights: Lights) -> int:
    """Number of radius bands (1 or 2, :func:`radius_band`) of the point lights' tree."""
    if lights.radius is None:
        return 1
    point = np.isin(lights.kind, POSITIONAL_KINDS)
    radius = lights.radius if point.all() else lights.radius[point]
    return 1 if radius_band(radius) is None else 2


@dataclass(frozen=True, eq=False)
class LightTree:
    """A flattened light tree, one per light kind (world coordinates, float64).

    Children are *references*: ``r >= 0`` is internal node ``r``, ``r < 0`` is leaf
    ``-1 - r``. Leaf ``k`` is light ``order[k]``; leaves and internal nodes are grouped by
    kind, in kind-code order.

    Attributes
    ----------
    order : (n_lights,) int64
        Light index of each leaf (tree order: (radius band,) Morton order within each kind).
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


class _Level(NamedTuple):
    """One level's nodes (or leaves) as views: boxes and radiance ``(3, m)``, the rest
    ``(m,)``; ``ref`` the references the parents store as children."""

    lo: np.ndarray
    hi: np.ndarray
    rad: np.ndarray
    w: np.ndarray
    min_inv_r: np.ndarray
    max_inv_r: np.ndarray
    rep: np.ndarray
    size: np.ndarray
    ref: np.ndarray

    def part(self, s: slice) -> _Level:
        return _Level(*(a[..., s] for a in self))


def _pair(a: _Level, b: _Level, store: dict, dst: slice, u: np.ndarray) -> None:
    """Parents of the pairs ``(a[j], b[j])`` into ``store[...][dst]``; ``u`` the uniform
    draws that pick each parent's representative (child ``a`` with probability
    ``w_a / w``; always ``a`` when ``w <= 0``)."""
    for name, ufunc in (("lo", np.minimum), ("hi", np.maximum), ("rad", np.add)):
        ufunc(getattr(a, name), getattr(b, name), out=store[name][:, dst])
    w = np.add(a.w, b.w, out=store["w"][dst])
    np.minimum(a.min_inv_r, b.min_inv_r, out=store["min_inv_r"][dst])
    np.maximum(a.max_inv_r, b.max_inv_r, out=store["max_inv_r"][dst])
    np.add(a.size, b.size, out=store["size"][dst])
    pick_a = u * w < a.w
    pick_a |= w <= 0
    store["rep"][dst] = np.where(pick_a, a.rep, b.rep)
    store["child"][dst, 0] = a.ref
    store["child"][dst, 1] = b.ref


def _build_kind(points, lights: Lights, idx, leaf0: int, node0: int, rng, store, positional):
    """Build one kind's tree over leaves ``leaf0 + k`` (``k`` in (radius band, Morton)
    order of ``points``, the kind's lights ``idx``, or all lights when ``idx`` is None).

    Internal nodes are written into ``store`` from index ``node0``, top-down (root
    first), level by level from the leaves up: the pairs ``(2j, 2j + 1)`` of a level in
    three array operations per field, written straight into their place, and an odd last
    node carried up (it pairs with the last node of a later level). Returns ``(order,
    sorted weights, root reference, number of internal nodes, levels)``.
    """
    radius = lights.radius if positional else None
    if radius is not None and idx is not None:
        radius = radius.take(idx)
    order = morton_sort(points, radius_band(radius))
    n = order.size
    light = order if idx is None else idx.take(order)
    pts, rad = np.empty((3, n)), np.empty((3, n))  # the leaves in order, one row per axis
    intensity = lights.intensity.take(light)
    for a in range(3):
        points[:, a].take(order, out=pts[a])
        lights.color[:, a].take(light, out=rad[a])
        rad[a] *= intensity  # as lights.radiance
    del intensity
    w_leaf = rad[0] + rad[1]
    w_leaf += rad[2]  # as radiance.sum(axis=1)
    inv_r = np.zeros(n) if lights.radius is None else 1.0 / lights.radius.take(light)
    rep = np.arange(leaf0, leaf0 + n, dtype=np.int32)
    size = np.broadcast_to(np.int64(1), (n,))
    level = _Level(pts, pts, rad, w_leaf, inv_r, inv_r, rep, size, -1 - rep)
    sizes, m = [], n  # internal nodes per level, bottom-up
    while m > 1:
        sizes.append(m // 2)
        m = -(-m // 2)
    n_int = sum(sizes)
    start = node0 + n_int
    carried = None  # the odd node waiting for a partner: a one-element _Level
    for m in sizes:
        start -= m
        u = rng.random(m)
        v = level.w.size
        p = v // 2
        _pair(
            level.part(slice(0, 2 * p, 2)),
            level.part(slice(1, 2 * p, 2)),
            store,
            slice(start, start + p),
            u[:p],
        )
        if v % 2 and carried is not None:
            _pair(level.part(slice(v - 1, v)), carried, store, slice(start + p, start + m), u[p:])
            carried = None
        elif v % 2:
            carried = level.part(slice(v - 1, v))
        level = _Level(
            *(store[k][..., start : start + m] for k in _Level._fields[:-1]),
            np.arange(start, start + m, dtype=np.int32),
        )
    root = int(level.ref[0]) if carried is None else int(carried.ref[0])
    return order, w_leaf, root, n_int, len(sizes) + 1


def build_tree(lights: Lights, seed: int = 0) -> LightTree:
    """Build the light tree of ``lights`` (see the module docstring); not cached."""
    if len(lights) == 0:
        raise ValueError("a light tree needs at least one light")
    rng = np.random.default_rng(seed)
    kind = lights.kind
    counts = np.bincount(kind, minlength=LIGHT_KINDS).tolist()
    kinds = [None if c == len(lights) else np.flatnonzero(kind == k) for k, c in enumerate(counts)]
    n_int = sum(max(c - 1, 0) for c in counts)
    store = {
        "lo": np.empty((3, n_int)),
        "hi": np.empty((3, n_int)),
        "rad": np.empty((3, n_int)),
        "w": np.empty(n_int),
        "min_inv_r": np.empty(n_int),
        "max_inv_r": np.empty(n_int),
        "rep": np.empty(n_int, np.int32),
        "size": np.empty(n_int, np.int64),
        "child": np.empty((n_int, 2), np.int32),
    }
    orders, roots, root_kinds, depth = [], [], [], 0
    kind_nodes, kind_leaves = [0], [0]
    w_rep = np.empty(n_int)
    for k, idx in enumerate(kinds):  # idx None: every light is of kind k
        node0, leaf0 = kind_nodes[-1], kind_leaves[-1]
        count = 0
        if counts[k]:
            xyz = lights.position[:, :3] if idx is None else np.take(lights.position[:, :3], idx, 0)
            pts = xyz if k in POSITIONAL_KINDS else normalize_or_zero(xyz)
            order, w_leaf, root, count, levels = _build_kind(
                pts, lights, idx, leaf0, node0, rng, store, k in POSITIONAL_KINDS
            )
            orders.append(order if idx is None else idx.take(order))
            nodes = slice(node0, node0 + count)
            w_rep[nodes] = w_leaf.take(store["rep"][nodes] - leaf0)
            roots.append(root)
            root_kinds.append(k)
            depth = max(depth, levels)
        kind_nodes.append(node0 + count)
        kind_leaves.append(leaf0 + counts[k])
    order = orders[0] if len(orders) == 1 else np.concatenate(orders)
    ratio = np.divide(store["w"], w_rep, out=np.zeros(n_int), where=w_rep > 0)
    boxes = {}  # (n_internal, 3) rows, each written into the memory of the field before
    spare = np.empty((n_int, 3))
    for name in ("lo", "hi", "rad"):
        soa = store.pop(name)
        np.copyto(spare, soa.T)
        boxes[name], spare = spare, soa.reshape(n_int, 3)
    return LightTree(
        order=order,
        lo=boxes["lo"],
        hi=boxes["hi"],
        child=store["child"],
        rep=store["rep"],
        radiance=boxes["rad"],
        ratio=ratio,
        min_inv_radius=store["min_inv_r"],
        max_inv_radius=store["max_inv_r"],
        size=store["size"],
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
