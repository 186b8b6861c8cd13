"""The light tree's kernel records (``kernels/layout.h`` NODE_*): nodes and leaves for an eye.

Boxes are rounded outwards to the kernel precision, so a rounded box still contains every
light of its node; the records of the last eye, precision and strata are cached per tree
(weakly, as the trees themselves in :mod:`manylights.lighttree`).
"""

from __future__ import annotations

import time
import weakref

import numpy as np

from . import layout
from .layout import (
    NO_STRATUM,
    NODE_CENTROID,
    NODE_CENTROID_INV_RADIUS,
    NODE_CHILD_A,
    NODE_CHILD_B,
    NODE_GRANDCHILD,
    NODE_HI,
    NODE_KIND,
    NODE_LO,
    NODE_MAX_INV_RADIUS,
    NODE_MIN_INV_RADIUS,
    NODE_RADIANCE,
    NODE_RATIO,
    NODE_REP,
    NODE_REP_INV_RADIUS,
    NODE_REP_POS,
    NODE_REP_RGB,
    NODE_STRATA_SPREAD,
    NODE_STRIDE,
)
from .lighttree import LightTree, get_tree
from .lighttree_moments import get_centroids
from .records import Lights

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


def packed_nodes(
    tree: LightTree,
    lights: Lights,
    eye: np.ndarray,
    dtype,
    strata: int = 0,
    estimate: str = "representative",
):
    """Kernel records for ``eye``: ``(nodes, leaves)``.

    ``nodes`` is ``(n_internal, NODE_STRIDE)`` of ``dtype`` with the boxes of positional
    kinds' nodes relative to ``eye``, rounded outwards (the rounded box still contains every
    light of the node); ``leaves`` the light records ``(n_lights, LIGHT_STRIDE)`` in tree
    order (:func:`manylights.layout.light_records`: positions eye-relative). With
    ``estimate="centroid"`` the ``NODE_CENTROID*`` fields hold
    :func:`manylights.lighttree_moments.node_centroids` (eye-relative, clipped to the
    rounded box); otherwise they are 0.
    """
    if estimate not in layout.ESTIMATES:
        raise ValueError(f"estimate must be one of {tuple(layout.ESTIMATES)}, got {estimate!r}")
    eye = np.asarray(eye, np.float64)
    rec = layout.light_records(lights, eye)[tree.order]
    for name, a in (
        ("lights (positions relative to the eye)", rec[:, layout.LIGHT_X : layout.LIGHT_Z + 1]),
        ("lights (I·C)", lights.radiance),
        ("light-tree radiance sums", tree.radiance),
    ):  # beyond the kernel precision's range: a clear refusal, not inf
        layout.to_precision(name, a[:0] if a.size == 0 else a, dtype)
    leaves = rec.astype(dtype)
    kind = tree.node_kind
    nodes = np.zeros((tree.n_internal, NODE_STRIDE), dtype=dtype)
    positional = np.isin(kind, layout.POSITIONAL_KINDS)
    for col, box, sign in ((NODE_LO, tree.lo, -1.0), (NODE_HI, tree.hi, 1.0)):
        rel = box.copy()
        rel[positional] -= eye
        nodes[:, col : col + 3] = _outward(rel, sign, dtype)
    nodes[:, NODE_RADIANCE : NODE_RADIANCE + 3] = tree.radiance
    nodes[:, NODE_RATIO] = tree.ratio
    nodes[:, NODE_KIND] = kind
    if lights.radius is not None:
        nodes[:, NODE_MIN_INV_RADIUS] = _outward(tree.min_inv_radius, -1.0, dtype)
        nodes[:, NODE_MAX_INV_RADIUS] = _outward(tree.max_inv_radius, 1.0, dtype)
    nodes[:, NODE_STRATA_SPREAD] = _outward(strata_spread(tree, strata), 1.0, dtype)
    if estimate == "centroid":
        cen = get_centroids(tree, lights)
        rel = cen.position.copy()
        rel[positional] -= eye
        lo, hi = nodes[:, NODE_LO : NODE_LO + 3], nodes[:, NODE_HI : NODE_HI + 3]
        nodes[:, NODE_CENTROID : NODE_CENTROID + 3] = np.clip(rel.astype(dtype), lo, hi)
        if lights.radius is not None:
            nodes[:, NODE_CENTROID_INV_RADIUS] = np.clip(
                cen.inv_radius.astype(dtype),
                nodes[:, NODE_MIN_INV_RADIUS],
                nodes[:, NODE_MAX_INV_RADIUS],
            )
    rep = leaves[tree.rep]
    nodes[:, NODE_REP_POS : NODE_REP_POS + 3] = rep[:, layout.LIGHT_X : layout.LIGHT_Z + 1]
    nodes[:, NODE_REP_RGB : NODE_REP_RGB + 3] = rep[:, layout.LIGHT_R : layout.LIGHT_B + 1]
    nodes[:, NODE_REP_INV_RADIUS] = rep[:, layout.LIGHT_INV_RADIUS]
    ints = nodes.view(np.int32) if np.dtype(dtype) == np.float32 else nodes
    ints[:, NODE_CHILD_A : NODE_CHILD_B + 1] = tree.child
    ints[:, NODE_REP] = tree.rep
    ints[:, NODE_GRANDCHILD : NODE_GRANDCHILD + 4] = grandchildren(tree)
    return nodes, leaves


def get_packed(
    lights: Lights,
    eye: np.ndarray,
    dtype,
    seed: int = 0,
    strata: int = 0,
    estimate: str = "representative",
) -> tuple:
    """``(tree, records, timings)``: the cached tree and its records for this eye, dtype,
    strata and estimate (:func:`packed_nodes`).

    ``timings`` has ``tree_build_s`` (0 when cached), ``tree_pack_s``, ``tree_cached``.
    """
    t0 = time.perf_counter()
    tree, cached = get_tree(lights, seed)
    t1 = time.perf_counter()
    key = (tuple(np.asarray(eye, np.float64).tolist()), np.dtype(dtype).name, strata, estimate)
    entry = _packed.get(tree)
    if entry is None or entry[0] != key:
        entry = (key, packed_nodes(tree, lights, eye, dtype, strata, estimate))
        _packed[tree] = entry
    t2 = time.perf_counter()
    times = {"tree_build_s": 0.0 if cached else t1 - t0, "tree_pack_s": t2 - t1}
    return tree, entry[1], {**times, "tree_cached": cached}


_packed: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
