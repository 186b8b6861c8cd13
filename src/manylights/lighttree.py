"""Binary light trees for the light-tree methods (``"lightcuts"``, ``"stochastic"``).

One tree per light kind (``Lights.kind``): point lights clustered by position, directional
lights by direction (their unit vectors, treated as points around the origin). Built bottom-up,
level by level, with array operations only (no Python loop over lights or nodes):

1. Sort the lights stably by the 63-bit Morton code of their quantized positions
   (:mod:`manylights.morton`). Windowed lights whose radii span ``RADIUS_SPLIT_RATIO``
   or more (largest / smallest, per kind) are first split into *radius bands* equal in
   log radius, as many as keep each within ``BAND_RATIO`` (2 for a 10× span, 3 for 100×;
   :func:`band_edges`), each band in Morton order: the tree's top splits separate them,
   so no node below them mixes radii across a band edge. A node's window estimate uses
   one radius, its representative's (:mod:`manylights.lighttree_moments`), and is wrong
   wherever the window of some of its lights closes at the pixel and others' does not.
   On the ``windowed`` family (radii 100×, 1e6 lights, tuning seeds 0–3, 480×256 mosaic,
   per-tile cuts) two bands took rel-RMSE from 0.65–1.91 % to 0.45–1.31 % (to
   0.42–0.89 % with ``max_cut`` counted per band, as lightcuts does); more bands were
   worse there (cuts stopped at ``max_cut`` on up to 68 % of the pixels). With block-shared
   cuts (1920×1080, 2048 pixels against float64, lightcuts default) three bands did
   better than two on all 7 seeds tried: rel-RMSE 0.40–0.58 % against 0.46–1.09 %, every
   seed 100 % within 2 % (two: 98.5 % on seed 601, whose representatives' radii at the
   top of the tree shut windows over whole regions: bias −1.05 %, against −0.07 …
   −0.66 % with tree seeds 1–4), for 9–12 % more virtual lights
   (``benchmarks/results/heldout_1080p_s10.md``).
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
#: Windowed radii spanning this ratio or more are split into radius bands (module docstring).
RADIUS_SPLIT_RATIO = 10.0
#: Radius bands are equal in log radius, as many as keep each within this ratio (at least
#: 2 once split, at most :data:`MAX_RADIUS_BANDS`): radii spanning 10x get 2, 100x get 3.
BAND_RATIO = 5.0
MAX_RADIUS_BANDS = 4


def band_edges(radius: np.ndarray | None) -> np.ndarray | None:
    """``(K - 1,)`` increasing radii that split ``radius`` into ``K`` bands equal in log
    radius (module docstring), or None where there are no radii or they span less than
    :data:`RADIUS_SPLIT_RATIO` (one band).

    Examples
    --------
    >>> band_edges(np.array([1.0, 100.0])).round(3).tolist()  # 100x: 3 bands
    [4.642, 21.544]
    >>> band_edges(np.array([2.0, 20.0])).round(4).tolist()  # 10x: 2, at the geometric mean
    [6.3246]
    >>> band_edges(np.array([1.0, 2.0])) is None
    True
    """
    if radius is None or radius.size == 0:
        return None
    r_min, r_max = float(radius.min()), float(radius.max())
    if not r_max >= RADIUS_SPLIT_RATIO * r_min:
        return None
    span = np.log(r_max / r_min)
    k = int(min(MAX_RADIUS_BANDS, max(2, np.ceil(span / np.log(BAND_RATIO) - 1e-9))))
    return r_min * np.exp(span * np.arange(1, k) / k)


def radius_band(radius: np.ndarray | None) -> np.ndarray | None:
    """``(n,)`` uint8: the radius band of each light (0: the smallest radii; a radius at an
    edge of :func:`band_edges` is in the band above it), or None where there is one band.

    Examples
    --------
    >>> radius_band(np.array([1.0, 50.0, 3.0, 100.0, 10.0])).tolist()
    [0, 2, 0, 2, 1]
    >>> radius_band(np.array([1.0, 2.0])) is None
    True
    """
    edges = band_edges(radius)
    if edges is None:
        return None
    return np.searchsorted(edges, radius, side="right").astype(np.uint8)


def radius_bands(lights: Lights) -> int:
    """Number of radius bands (:func:`band_edges`) of the point lights' tree."""
    if lights.radius is None:
        return 1
    point = np.isin(lights.kind, POSITIONAL_KINDS)
    radius = lights.radius if point.all() else lights.radius[point]
    edges = band_edges(radius)
    return 1 if edges is None else edges.size + 1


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
