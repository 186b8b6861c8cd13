"""Position covariances of light-tree nodes: how far a node's lights spread about its centroid.

A node's centroid light (:mod:`manylights.lighttree_moments`) shades the node's summed
radiance at the intensity-weighted centroid ``c``. Where the node straddles a shaded
point's tangent plane, that one light is biased low: ``max(0, N·L)`` is convex, so by
Jensen's inequality ``Σ w_i max(0, N·(p_i − x)) ≥ W max(0, N·(c − x))``, and the bias is
the same at neighbouring pixels (the flat top of a box a light cluster straddles came out
2–3 % low over its whole face). The shared-cut shade pass (``kernels/lights.h``
``spread_weights``) corrects it to second order with the spread of the lights' offsets
``N·(p_i − x)``: their intensity-weighted variance is ``Nᵀ C N`` for the node's
covariance

    C = Σ w_i (p_i − c)(p_i − c)ᵀ / W,

six numbers per node (``xx, yy, zz, xy, xz, yz``, ``kernels/layout.h`` ``LIGHT_COV_*``).

Computed bottom-up from the tree's structure (``child``, ``order``), as the raw moments
``Σ w_i q_i q_iᵀ`` of positions ``q_i = p_i − o`` relative to the intensity-weighted
mean ``o`` of all point lights (so that a scene 1e5 units from the origin loses no
digits to ``|p|²``), then ``C = Σ w q qᵀ / W − (c − o)(c − o)ᵀ`` with the node's ``W``
and centroid ``c`` from :func:`manylights.lighttree_moments.get_centroids`, clipped at 0
on the diagonal (rounding). Directional nodes (and nodes of zero intensity) get 0.
"""

from __future__ import annotations

import weakref

import numpy as np

from .device.layout import LIGHT_KIND_DIRECTIONAL
from .lighttree import LightTree
from .lighttree_moments import (
    child_columns,
    get_centroids,
    leaf_weights,
    levels_bottom_up,
    sum_bottom_up,
)
from .records import Lights

#: The covariance entries, in ``LIGHT_COV_*`` order: pairs of axes.
COV_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def point_offsets(tree: LightTree, lights: Lights) -> tuple:
    """``(w, q, o)``: the leaves' scalar intensities in tree order, 0 for directional
    lights (:func:`~manylights.lighttree_moments.leaf_weights`), ``(3, leaves)`` their
    positions relative to ``o``, the intensity-weighted mean of the point lights, axis by
    axis (module docstring)."""
    order = tree.order
    w = leaf_weights(tree, lights)
    w = np.where(np.asarray(lights.kind).take(order) == LIGHT_KIND_DIRECTIONAL, 0.0, w)
    pos = np.asarray(lights.position, np.float64)
    q = np.stack([pos[:, a].take(order) for a in range(3)])
    total = w.sum()
    origin = (q @ w) / total if total > 0 else np.zeros(3)
    q -= origin[:, None]
    return w, q, origin


def node_covariances(tree: LightTree, lights: Lights) -> np.ndarray:
    """``(n_internal, 6)`` float64: each internal node's intensity-weighted position
    covariance (module docstring), entries in :data:`COV_PAIRS` order.

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> from manylights import lighttree
    >>> lights = ml.Lights([[0, 0, 1, 1], [2, 0, 1, 1]], np.ones((2, 3)), [1.0, 1.0])
    >>> tree = lighttree.build_tree(lights)
    >>> node_covariances(tree, lights)[tree.roots[0]].round(12).tolist()  # x: ±1 about 1
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    """
    n = tree.n_internal
    w, q, origin = point_offsets(tree, lights)
    # rows w q_a q_b (6): internal nodes first, then the leaves, as in
    # lighttree_moments.node_centroids (each level is two gathers along contiguous rows)
    table = np.zeros((6, n + w.size))
    for k, (a, b) in enumerate(COV_PAIRS):
        np.multiply(w * q[a], q[b], out=table[k, n:])
    sum_bottom_up(table, child_columns(tree), levels_bottom_up(tree))
    lit, safe, mean = _node_means(tree, lights, origin)
    cov = np.empty((n, 6))
    for k, (a, b) in enumerate(COV_PAIRS):
        cov[:, k] = table[k, :n] / safe - mean[a] * mean[b]
    cov[:, :3] = np.maximum(cov[:, :3], 0.0)
    cov[~lit] = 0.0
    return cov


def node_variances(tree: LightTree, lights: Lights) -> np.ndarray:
    """``(n_internal,)`` float64: the trace of each internal node's covariance
    (:func:`node_covariances`), ``Σ w_i |p_i − c|² / W``, from one bottom-up sum instead
    of six (what a window mixture needs, :mod:`manylights.methods.virtual_lights`).

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> from manylights import lighttree
    >>> lights = ml.Lights([[0, 0, 1, 1], [2, 0, 3, 1]], np.ones((2, 3)), [1.0, 1.0])
    >>> tree = lighttree.build_tree(lights)
    >>> float(node_variances(tree, lights)[tree.roots[0]].round(12))  # 1 along x and z
    2.0
    """
    n = tree.n_internal
    w, q, origin = point_offsets(tree, lights)
    table = np.zeros((1, n + w.size))
    np.multiply(w, np.einsum("ij,ij->j", q, q), out=table[0, n:])
    sum_bottom_up(table, child_columns(tree), levels_bottom_up(tree))
    lit, safe, mean = _node_means(tree, lights, origin)
    var = np.maximum(table[0, :n] / safe - np.einsum("ij,ij->j", mean, mean), 0.0)
    var[~lit] = 0.0
    return var


def _node_means(tree: LightTree, lights: Lights, origin: np.ndarray) -> tuple:
    """``(lit, safe, mean)``: which internal nodes have point-light intensity, their
    intensity (1 where none) and ``(3, n_internal)`` centroids relative to ``origin``."""
    cen = get_centroids(tree, lights)
    lit = (cen.weight > 0) & (tree.node_kind != LIGHT_KIND_DIRECTIONAL)
    safe = np.where(lit, cen.weight, 1.0)
    return lit, safe, (cen.position - origin).T


def get_covariances(tree: LightTree, lights: Lights) -> np.ndarray:
    """:func:`node_covariances`, cached per tree (weakly, as the tree itself)."""
    got = _cache.get(tree)
    if got is None:
        got = _cache[tree] = node_covariances(tree, lights)
    return got


def get_variances(tree: LightTree, lights: Lights) -> np.ndarray:
    """:func:`node_variances`, cached per tree (weakly, as the tree itself); the trace of
    :func:`get_covariances` where that is cached already."""
    got = _cache.get(tree)
    if got is not None:
        return got[:, :3].sum(axis=1)
    got = _variances.get(tree)
    if got is None:
        got = _variances[tree] = node_variances(tree, lights)
    return got


_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_variances: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
