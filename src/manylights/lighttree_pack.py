"""The light tree's kernel records (``kernels/layout.h`` NODE_*): nodes and leaves for an eye.

Boxes are rounded outwards to the kernel precision, so a rounded box still contains every
light of its node; the records of the last eye, precision and strata are cached per tree
(weakly, as the trees themselves in :mod:`manylights.lighttree`).
"""

from __future__ import annotations

import time
import weakref
from collections import OrderedDict

import numpy as np

from .device import layout
from .device.layout import (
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


def _outward(a: np.ndarray, sign: float, dtype, out: np.ndarray | None = None) -> np.ndarray:
    """``a`` rounded to ``dtype`` so the result is <= a (``sign = -1``) or >= a (``+1``);
    written into ``out`` when given."""
    if out is None:
        out = np.empty(a.shape, dtype)
    if np.dtype(dtype) == np.float64:
        out[...] = a
        return out
    t = np.abs(a)
    t *= _WIDEN_REL
    t += _WIDEN_ABS
    (np.add if sign > 0 else np.subtract)(a, t, out=out, casting="same_kind")
    return out


def strata_spread(tree: LightTree, depth: int) -> np.ndarray:
    """``sqrt(Σ_d I_d² / I_node²)`` over each node's inner descendants ``depth`` levels down.

    A node estimated as the sum of its descendants' estimates (the *strata*; leaves among
    them are exact) has a Hoeffding range term this factor times the node's own
    (``kernels/lightcuts.cl``); 1 for ``depth = 0``.
    """
    n = tree.n_internal
    rad = tree.radiance
    w = (rad[:, 0] + rad[:, 1]) + rad[:, 2]  # as rad.sum(axis=1), in fewer passes
    if depth == 0 or n == 0:
        return np.ones(n)
    # s_k(node) = sum of I_d^2 over inner descendants d exactly k levels down (leaves: 0)
    s = w * w
    a, b = tree.child[:, 0], tree.child[:, 1]
    ia, ib = np.maximum(a, 0), np.maximum(b, 0)
    leaf_a, leaf_b = a < 0, b < 0
    sa, sb = np.empty(n), np.empty(n)
    for _ in range(depth):
        s.take(ia, out=sa, mode="clip")  # indices in range: no buffered copy
        s.take(ib, out=sb, mode="clip")
        np.copyto(sa, 0.0, where=leaf_a)
        np.copyto(sb, 0.0, where=leaf_b)
        np.add(sa, sb, out=s)
    np.sqrt(s, out=s)
    s /= np.where(w > 0, w, 1.0)
    return s


def _grandchildren_of(child: np.ndarray, rows: slice) -> np.ndarray:
    """:func:`grandchildren` of the nodes ``rows``."""
    part = child[rows]
    out = np.empty((part.shape[0], 4), np.int32)
    for k in range(2):
        c = part[:, k]
        inner = c >= 0
        below = np.take(child, np.maximum(c, 0), axis=0)
        out[:, 2 * k] = np.where(inner, below[:, 0], c)
        out[:, 2 * k + 1] = np.where(inner, below[:, 1], NO_STRATUM)
    return out


def grandchildren(tree: LightTree) -> np.ndarray:
    """``(n_internal, 4)`` references: children of child a, then of child b.

    Under a leaf child, its two slots hold the leaf and :data:`NO_STRATUM`.
    """
    return _grandchildren_of(tree.child, slice(None))


#: Nodes packed per block: a block's records (and their sources) stay in the cache while
#: its columns are written one by one.
_BLOCK = 8192


def _check_ranges(tree: LightTree, rec: np.ndarray, eye: np.ndarray, dtype) -> None:
    """Refuse records beyond ``dtype``'s range (:func:`layout.to_precision`): eye-relative
    light positions, lights' ``I·C``, the tree's radiance sums.

    Decided on the roots when they are in range: a root's box bounds its lights' positions
    exactly (rounded subtraction is monotone) and its radiance sum every ``I·C`` and sum
    under it (all non-negative). Otherwise every record is checked, in that order, so that
    the message names the first culprit.
    """
    extremes = [np.zeros(1)]
    for r, k in zip(tree.roots, tree.root_kinds, strict=True):
        if r < 0:  # a kind with one light: its record
            row = rec[tree.order[-1 - r]]
            extremes += [row[layout.LIGHT_X : layout.LIGHT_Z + 1], row[layout.LIGHT_R :]]
            continue
        extremes.append(tree.radiance[r])
        if k in layout.POSITIONAL_KINDS:
            extremes += [tree.lo[r] - eye, tree.hi[r] - eye]
    if np.abs(np.concatenate(extremes)).max() <= np.finfo(dtype).max:
        return
    for name, a in (
        ("lights (positions relative to the eye)", rec[:, layout.LIGHT_X : layout.LIGHT_Z + 1]),
        ("lights (I·C)", rec[:, layout.LIGHT_R : layout.LIGHT_B + 1]),
        ("light-tree radiance sums", tree.radiance),
    ):
        layout.to_precision(name, a, dtype)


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
    order (:func:`manylights.device.layout.light_records`: positions eye-relative). With
    ``estimate="centroid"`` the ``NODE_CENTROID*`` fields hold
    :func:`manylights.lighttree_moments.node_centroids` (eye-relative, clipped to the
    rounded box); otherwise they are 0.
    """
    if estimate not in layout.ESTIMATES:
        raise ValueError(f"estimate must be one of {tuple(layout.ESTIMATES)}, got {estimate!r}")
    eye = np.asarray(eye, np.float64)
    rec = layout.light_records(lights, eye)
    _check_ranges(tree, rec, eye, dtype)  # beyond the kernel precision: a clear refusal
    leaves = np.take(rec.astype(dtype, copy=False), tree.order, axis=0)
    del rec
    kind = tree.node_kind
    positional = np.isin(kind, layout.POSITIONAL_KINDS)[:, None]
    spread = strata_spread(tree, strata)
    n = tree.n_internal
    nodes = np.zeros((n, NODE_STRIDE), dtype=dtype)
    cen = get_centroids(tree, lights) if estimate == "centroid" else None
    ints = nodes.view(np.int32) if np.dtype(dtype) == np.float32 else nodes
    for s in range(0, n, _BLOCK):
        rows = slice(s, min(s + _BLOCK, n))
        out = nodes[rows]
        shift = positional[rows]
        for col, box, sign in ((NODE_LO, tree.lo, -1.0), (NODE_HI, tree.hi, 1.0)):
            rel = box[rows] - eye if shift.all() else np.where(shift, box[rows] - eye, box[rows])
            _outward(rel, sign, dtype, out=out[:, col : col + 3])
        out[:, NODE_RADIANCE : NODE_RADIANCE + 3] = tree.radiance[rows]
        out[:, NODE_RATIO] = tree.ratio[rows]
        out[:, NODE_KIND] = kind[rows]
        if lights.radius is not None:
            _outward(tree.min_inv_radius[rows], -1.0, dtype, out=out[:, NODE_MIN_INV_RADIUS])
            _outward(tree.max_inv_radius[rows], 1.0, dtype, out=out[:, NODE_MAX_INV_RADIUS])
        _outward(spread[rows], 1.0, dtype, out=out[:, NODE_STRATA_SPREAD])
        if cen is not None:  # (eye-relative, clipped into the rounded box)
            rel = cen.position[rows]
            rel = rel - eye if shift.all() else np.where(shift, rel - eye, rel)
            lo, hi = out[:, NODE_LO : NODE_LO + 3], out[:, NODE_HI : NODE_HI + 3]
            out[:, NODE_CENTROID : NODE_CENTROID + 3] = np.clip(rel.astype(dtype), lo, hi)
            if lights.radius is not None:
                out[:, NODE_CENTROID_INV_RADIUS] = np.clip(
                    cen.inv_radius[rows].astype(dtype),
                    out[:, NODE_MIN_INV_RADIUS],
                    out[:, NODE_MAX_INV_RADIUS],
                )
        rep = np.take(leaves, tree.rep[rows], axis=0)
        out[:, NODE_REP_POS : NODE_REP_POS + 3] = rep[:, layout.LIGHT_X : layout.LIGHT_Z + 1]
        out[:, NODE_REP_RGB : NODE_REP_RGB + 3] = rep[:, layout.LIGHT_R : layout.LIGHT_B + 1]
        out[:, NODE_REP_INV_RADIUS] = rep[:, layout.LIGHT_INV_RADIUS]
        block = ints[rows]
        block[:, NODE_CHILD_A : NODE_CHILD_B + 1] = tree.child[rows]
        block[:, NODE_REP] = tree.rep[rows]
        block[:, NODE_GRANDCHILD : NODE_GRANDCHILD + 4] = _grandchildren_of(tree.child, rows)
    return nodes, leaves


def get_packed(
    lights: Lights,
    eye: np.ndarray,
    dtype,
    seed: int = 0,
    strata: int = 0,
    estimate: str = "representative",
    on_tree=None,
) -> tuple:
    """``(tree, records, timings)``: the cached tree and its records for this eye, dtype,
    strata and estimate (:func:`packed_nodes`); ``on_tree(tree)``, when given, is called
    between the build and the pack (to start work on the tree elsewhere meanwhile).

    ``timings`` has ``tree_build_s`` (0 when cached), ``tree_pack_s``, ``tree_cached``.
    """
    t0 = time.perf_counter()
    tree, cached = get_tree(lights, seed)
    t1 = time.perf_counter()
    if on_tree is not None:
        on_tree(tree)
    key = (tuple(np.asarray(eye, np.float64).tolist()), np.dtype(dtype).name, strata, estimate)
    entries = _packed.setdefault(tree, OrderedDict())
    if key in entries:
        entries.move_to_end(key)
    else:  # (auto's pilot tries several strata and estimates on one tree)
        entries[key] = packed_nodes(tree, lights, eye, dtype, strata, estimate)
        while len(entries) > PACKED_PER_TREE:
            entries.popitem(last=False)
    records = entries[key]
    t2 = time.perf_counter()
    times = {"tree_build_s": 0.0 if cached else t1 - t0, "tree_pack_s": t2 - t1}
    return tree, records, {**times, "tree_cached": cached}


#: Packed records kept per tree (most recently used): about 176 bytes per light each in
#: float32.
PACKED_PER_TREE = 3
_packed: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
