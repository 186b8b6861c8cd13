"""Intensity-weighted centroids of light-tree nodes: the deterministic cluster estimate.

A node of lights ``i`` (scalar intensities ``w_i = Σ_channels I_i·C_i``, positions
``p_i``) is estimated, with ``estimate="centroid"`` (``kernels/lighttree.h``
``centroid_weights``), as one light of the node's summed radiance ``Σ I_i·C_i`` at the
intensity-weighted centroid ``c = Σ w_i p_i / Σ w_i``:

    E_node = (Σ_i I_i·C_i) ⊙ (Cd · wd(c) + Cs · ws(c))

Its colour sum is exact (the intensity-weighted mean colour times the summed intensity is
the summed radiance), and the first-order term of the Taylor expansion of any smooth term
``f(p)`` about ``c`` vanishes for the scalar intensity:
``Σ w_i f(p_i) = W f(c) + ½ Σ w_i (p_i − c)ᵀ ∇²f (p_i − c) + …``: for a node whose
lights share one colour the error is second order in the node's spread
(``tests/test_lighttree.py``: halving a cluster quarters it), where a random
representative's is first order (and random). With mixed colours each channel keeps a
first-order residue, ``(Σ_i I_ic p_i − I_c c)·∇f``, proportional to how colour varies
with position across the node (per-channel centroids would need 6 more reals per node).
Terms with kinks (the horizon ``max(0, N·L)``, a sharp lobe) are first order where the
kink crosses the node; the bounds' refinement handles those.

The second-order term needs the node's full covariance (6 numbers): for the diffuse
inverse-square term ``f = N·(p − x) / |p − x|³`` (a dipole field, harmonic away from
``x``) the trace part vanishes (``∇²f = 0``), so an isotropic spread alone corrects
nothing; the covariance would not fit the 32-real node record (``NODE_STRIDE``) and is not
used.

Windowed lights: the window ``(1 − (d/r)⁴)²`` cuts each light off at its own radius, so
no single mean radius stands for a node whose radii differ (an intensity-weighted mean
``1/r`` gave 27 % rel-RMSE on the windowed family, radii varying 100×: the small radii
dominate the mean and shut the window). The centroid light takes the radius of the node's
representative (chosen ∝ intensity when the tree is built): its window factor is then
unbiased over that choice, ``E[W·win(d, r_rep)] = Σ w_i win(d, r_i)``, while the
position keeps the centroid's second-order error; such estimates are random again. Where
radii span 10× or more the tree is split into radius bands at its top
(:func:`manylights.lighttree.band_edges`: 2 for 10×, 3 for 100×), so that below the
splits no node mixes radii across a band edge and the representative's radius is close
to its lights': with radii varying 100× the error was a bias shared by whole regions of the
image (the same top nodes' radii, too small, shut the window for every pixel near them).

Validity of the bounds: ``c`` is a convex combination of the node's lights, so it lies in
the node's box (and in its rounded, outward-widened copy), and its window radius (a
light's of the node) within ``[min 1/r, max 1/r]``: the estimate is one of
the values ``node_bounds`` bounds, ``L <= E <= U``, like the truth ``T``; hence, per pixel
and deterministically, ``‖E − T‖₁ <= U − L`` (L1 colour; ``tests/test_lightcuts.py``).

Directional nodes hold unit directions: their normalized mean may leave the node's box,
so a directional node's estimate direction is that of one of its lights, the one nearest
(largest dot product) to the intensity-weighted mean direction among its children's picks
(deterministic; exact when all its lights point alike).

Computed bottom-up from the tree's structure only (``child``, ``order``): any build that
gives a valid :class:`~manylights.lighttree.LightTree` gives valid centroids.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .device.layout import LIGHT_KIND_DIRECTIONAL
from .lighttree import LightTree
from .records import Lights
from .shading_inputs import normalize_or_zero


@dataclass(frozen=True, eq=False)
class NodeCentroids:
    """Per internal node (world coordinates, float64).

    Attributes
    ----------
    position : (n_internal, 3)
        Point nodes: the intensity-weighted centroid (the box centre where the node's
        intensity is 0); directional nodes: the unit direction of the light picked.
    inv_radius : (n_internal,)
        ``1 / r`` of the node's representative (windowed lights; 0 otherwise).
    weight : (n_internal,)
        ``W = Σ w_i``, the node's scalar intensity.
    """

    position: np.ndarray
    inv_radius: np.ndarray
    weight: np.ndarray


def levels_bottom_up(tree: LightTree) -> list[np.ndarray]:
    """Internal nodes grouped by depth below their root, deepest group first."""
    n = tree.n_internal
    depth = np.full(n, -1, np.int64)
    level = np.array([r for r in tree.roots if r >= 0], np.int64)
    groups = []
    d = 0
    while level.size:
        if np.any(depth[level] >= 0):
            raise ValueError("the light tree is not a forest: a node is reached twice")
        depth[level] = d
        groups.append(level)
        ch = tree.child[level].reshape(-1)
        level = ch[ch >= 0].astype(np.int64)
        d += 1
    if np.any(depth < 0):
        raise ValueError("the light tree has internal nodes no root reaches")
    return groups[::-1]


def child_columns(tree: LightTree) -> np.ndarray:
    """``(n_internal, 2)``: the column of each node's children in a table of internal nodes
    first, then the leaves (reference ``r >= 0``: column ``r``; leaf ``l``: ``n + l``)."""
    n = tree.n_internal
    return np.where(tree.child >= 0, tree.child, n - 1 - tree.child.astype(np.int64))


def sum_bottom_up(table: np.ndarray, columns: np.ndarray, levels: list[np.ndarray]) -> None:
    """Fill each internal node's columns of ``table`` (rows of quantities, laid out as
    :func:`child_columns` says, the leaves' columns given) with the sum of its children's,
    deepest ``levels`` first (:func:`levels_bottom_up`)."""
    for level in levels:
        ra, rb = columns[level, 0], columns[level, 1]
        for quantity in table:  # (row by row: 4x faster than table[:, ra])
            quantity[level] = quantity.take(ra) + quantity.take(rb)


def leaf_weights(tree: LightTree, lights: Lights) -> np.ndarray:
    """``(leaves,)`` float64: each leaf's scalar intensity ``w_i = I_i · Σ_channels C_i``,
    in tree order (the colour sum taken before the gather: 1e6 lights in 0.02 s, where
    ``lights.radiance`` gathered and summed took 0.1-0.2 s).

    >>> import numpy as np, manylights as ml
    >>> from manylights import lighttree
    >>> lights = ml.Lights([[0, 0, 1, 1], [2, 0, 1, 1]], [[1, 1, 1], [1, 0, 0]], [1.0, 3.0])
    >>> sorted(leaf_weights(lighttree.build_tree(lights), lights).tolist())
    [3.0, 3.0]
    """
    colour_sum = np.asarray(lights.color, np.float64).sum(axis=1)
    return (colour_sum * np.asarray(lights.intensity, np.float64)).take(tree.order)


def node_centroids(tree: LightTree, lights: Lights) -> NodeCentroids:
    """The :class:`NodeCentroids` of ``tree`` over ``lights`` (see the module docstring)."""
    n = tree.n_internal
    order = tree.order
    # (np.take: 1.6x as fast as fancy indexing for these row gathers)
    pos = np.take(np.asarray(lights.position, np.float64), order, axis=0)[:, :3]
    leaf_w = leaf_weights(tree, lights)
    leaf_ir = (
        np.zeros(order.size) if lights.radius is None else 1.0 / np.asarray(lights.radius)[order]
    )
    leaf_kind = np.asarray(lights.kind)[order]
    directional = leaf_kind == LIGHT_KIND_DIRECTIONAL
    leaf_pos = pos.copy()
    if directional.any():  # (normalizing every row cost 0.1 s at 1e6 point lights)
        leaf_pos[directional] = normalize_or_zero(pos[directional])
    # one table, a row per quantity (w, then Σ w_i p_i): internal nodes first, then the
    # leaves (reference r: column r, leaf l: column n + l), so each level is two gathers
    # along contiguous rows (row gathers of (k, 3) arrays took 3x as long)
    table = np.zeros((4, n + order.size))
    table[0, n:] = leaf_w
    for a in range(3):  # (axis by axis: a transposed (leaves, 3) product took 0.09 s)
        np.multiply(leaf_w, leaf_pos[:, a], out=table[1 + a, n:])
    any_directional = bool(np.any(directional))
    if any_directional:  # directional: the chosen light's direction
        pick = np.zeros((n + order.size, 3))
        pick[n:] = leaf_pos
    columns, levels = child_columns(tree), levels_bottom_up(tree)
    sum_bottom_up(table, columns, levels)
    if any_directional:  # the child's pick nearer the node's mean direction
        for level in levels:
            pa, pb = pick[columns[level, 0]], pick[columns[level, 1]]
            better_b = np.einsum("jk,kj->k", table[1:, level], pb - pa) > 0
            pick[level] = np.where(better_b[:, None], pb, pa)
    w = table[0, :n]
    lit = w > 0
    safe = np.where(lit, w, 1.0)
    position = np.ascontiguousarray((table[1:, :n] / safe).T)
    if not lit.all():
        position[~lit] = 0.5 * (tree.lo[~lit] + tree.hi[~lit])  # (the box centre)
    # (rounding: keep it in the box, where the bounds hold)
    position = np.clip(position, tree.lo, tree.hi)
    if any_directional:
        node_dir = (tree.node_kind == LIGHT_KIND_DIRECTIONAL)[:, None]
        position = np.where(node_dir, pick[:n], position)
    # the window radius: the representative's (see the module docstring)
    inv_radius = np.clip(leaf_ir[tree.rep], tree.min_inv_radius, tree.max_inv_radius)
    return NodeCentroids(position, inv_radius, w)


def centroid_lights(tree: LightTree, lights: Lights, nodes) -> Lights:
    """Internal ``nodes`` of ``tree`` as the lights their centroid estimate shades: one
    light each at :attr:`NodeCentroids.position` with the node's summed radiance and its
    representative's radius. The NumPy mirror of ``lighttree.h``'s ESTIMATE_CENTROID: the reference
    shading these lights is the kernel's estimate of the nodes (``tests/test_lightcuts.py``).

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> from manylights import lighttree
    >>> lights = ml.Lights([[0, 0, 1, 1], [2, 0, 1, 1]], [[1, 1, 1], [1, 0, 0]], [1.0, 3.0])
    >>> tree = lighttree.build_tree(lights)
    >>> one = centroid_lights(tree, lights, tree.roots)
    >>> one.position[0, :3].tolist(), one.radiance[0].tolist()  # weights 3 and 3
    ([1.0, 0.0, 1.0], [4.0, 1.0, 1.0])
    """
    nodes = np.asarray(nodes, np.int64)
    cen = get_centroids(tree, lights)
    rad = tree.radiance[nodes]
    scale = rad.max(axis=1)
    colour = rad / np.where(scale > 0, scale, 1.0)[:, None]
    w = np.where(tree.node_kind[nodes] == LIGHT_KIND_DIRECTIONAL, 0.0, 1.0)
    radius = None if lights.radius is None else 1.0 / cen.inv_radius[nodes]
    return Lights(
        np.c_[cen.position[nodes], w],
        colour,
        scale,
        attenuation=lights.attenuation,
        radius=radius,
        d_min=lights.d_min,
    )


def get_centroids(tree: LightTree, lights: Lights) -> NodeCentroids:
    """:func:`node_centroids`, cached per tree (weakly, as the tree itself)."""
    got = _cache.get(tree)
    if got is None:
        got = _cache[tree] = node_centroids(tree, lights)
    return got


_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
