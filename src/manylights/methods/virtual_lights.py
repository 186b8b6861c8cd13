"""The virtual-light table of shared cuts: one light record per light-tree reference.

The select pass (``kernels/lightcuts.cl``, ``WRITE_CUT=1``) writes each block's cut as
entries of this table (``kernels/cutnodes.h`` ``write_member``: internal node ``q`` is
row ``q``, leaf ``l`` row ``n_internal + l``), and the shade pass
(:mod:`manylights.methods.shared_cuts`) sums a block's rows at each of its pixels.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np

from ..device import layout
from ..device.buffers import kept_read_only
from ..lighttree_moments import get_centroids, leaf_weights
from ..lighttree_spread import get_covariances, get_variances

#: Largest ``4σ²/r²`` of a window mixture's second-order term (σ = 0.16 r): the expansion
#: holds for nodes small against the radius; past it the term overshoots near the window's
#: edge (a Gaussian cluster of σ = 0.3 r at d = 0.9 r: +93 % with it, −71 % without, −25 %
#: capped; tests/test_window_mixture.py). Nodes that big are mostly refined anyway.
MAX_CURVATURE = 0.1


class VirtualLights(NamedTuple):
    """The table as the shade pass reads it: ``records`` ``(rows, LIGHT_STRIDE)`` light
    records, and with the spread ``spread`` ``(rows, LIGHT_SPREAD_STRIDE - LIGHT_STRIDE)``:
    the spread records' other fields, row for row (field ``f`` in column
    ``f - LIGHT_STRIDE``; ``kernels/layout.h``), else None; with the window mixture
    ``mixture`` ``(rows, MIXTURE_STRIDE)`` (:func:`mixture_fields`), else None."""

    records: np.ndarray
    spread: np.ndarray | None
    mixture: np.ndarray | None = None

    def spread_records(self) -> np.ndarray:
        """``(rows, LIGHT_SPREAD_STRIDE)``: whole spread records (the NumPy twin's,
        :func:`manylights.spread_reference.spread_weights`)."""
        if self.spread is None:
            raise ValueError("this table was built without the spread (spread=False)")
        return np.concatenate([self.records, self.spread], axis=1)


def virtual_lights(
    tree, lights, nodes, leaves, dt, estimate="representative", spread=False, mixture=False
) -> VirtualLights:
    """Light records of every tree reference (``cutnodes.h`` ``write_member`` numbering).

    Row ``q < n_internal``: internal node ``q`` as its representative with the node's
    estimate ``radiance[rep] · I_node / I_rep`` (``estimate="centroid"``: at its centroid,
    ``NODE_CENTROID*``, with its summed radiance); row ``n_internal + l``: leaf ``l``.
    ``spread`` (centroids only): the spread fields of each row (:class:`VirtualLights`):
    the node's position covariance (:mod:`manylights.lighttree_spread`), its box relative
    to the centroid and a bound on its spread across any plane (all 0 for leaves).
    ``mixture`` (windowed centroids only, not with ``spread``): each internal row's window
    as the mixture of its children's representatives' (:func:`mixture_fields`), its
    ``LIGHT_INV_RADIUS`` the first child's.
    """
    if mixture and (spread or estimate != "centroid" or lights.attenuation != "windowed"):
        raise ValueError(
            "mixture=True is for windowed lights' centroids without the spread (got "
            f"attenuation={lights.attenuation!r}, estimate={estimate!r}, spread={spread!r})"
        )
    n_rows = tree.n_internal + leaves.shape[0]
    table = np.zeros((n_rows, layout.LIGHT_STRIDE), dt)
    inner = table[: tree.n_internal]
    inner[:] = leaves[tree.rep]
    rgb = slice(layout.LIGHT_R, layout.LIGHT_B + 1)
    if estimate == "centroid":
        xyz = slice(layout.LIGHT_X, layout.LIGHT_Z + 1)
        inner[:, xyz] = nodes[:, layout.NODE_CENTROID : layout.NODE_CENTROID + 3]
        inner[:, layout.LIGHT_INV_RADIUS] = nodes[:, layout.NODE_CENTROID_INV_RADIUS]
        inner[:, rgb] = tree.radiance.astype(dt)
    else:
        inner[:, rgb] = tree.estimate_radiance(lights).astype(dt)
    table[tree.n_internal :] = leaves
    mix = None
    if mixture:
        mix = mixture_fields(tree, lights, leaves[:, layout.LIGHT_INV_RADIUS], dt)
        inner[:, layout.LIGHT_INV_RADIUS] = child_inv_radius(
            tree, leaves[:, layout.LIGHT_INV_RADIUS], 0
        )
    return VirtualLights(table, spread_fields(tree, lights, n_rows, dt) if spread else None, mix)


def child_inv_radius(tree, leaf_inv_radius, side: int) -> np.ndarray:
    """``(n_internal,)``: ``1/r`` of each internal node's child ``side``'s representative
    (a leaf child: its own), from the leaves' ``leaf_inv_radius`` (tree order)."""
    ref = tree.child[:, side]
    leaf = np.where(ref >= 0, tree.rep[np.maximum(ref, 0)], -1 - np.minimum(ref, -1))
    return leaf_inv_radius[leaf]


def mixture_fields(tree, lights, leaf_inv_radius, dt) -> np.ndarray:
    """``(n_internal + leaves, MIXTURE_STRIDE)``: each row's window mixture
    (``kernels/layout.h`` MIXTURE_*, ``kernels/lights.h`` ``mixture_weights``).

    Internal node ``q`` with children ``a``, ``b``: its representative is ``a``'s with
    probability ``w_a / w`` (the intensities the tree picks by), else ``b``'s, so its window
    at its centroid, ``W(d, r_rep)``, has the expectation ``(1 − f) W(d, r_a) + f W(d, r_b)``
    given the children's representatives, ``f = w_b / w``: the row holds ``1/r_b`` and
    ``f`` (the record ``1/r_a``), and ``4 σ² / r²`` per radius for the second-order term
    over the node's spread, ``σ² = tr C / 3`` (:mod:`manylights.lighttree_spread`), at most
    :data:`MAX_CURVATURE`. A leaf's row: its own ``1/r``, ``f = 0``, no curvature."""
    n = tree.n_internal
    leaf_ir = np.asarray(leaf_inv_radius, np.float64)
    out = np.zeros((n + leaf_ir.size, layout.MIXTURE_STRIDE), dt)
    out[n:, layout.MIXTURE_INV_RADIUS_B] = leaf_ir
    leaf_w = leaf_weights(tree, lights)
    node_w = tree.radiance.sum(axis=1)
    ref = tree.child
    w = np.where(ref >= 0, node_w[np.maximum(ref, 0)], leaf_w[-1 - np.minimum(ref, -1)])
    total = w.sum(axis=1)
    f = np.divide(w[:, 1], total, out=np.zeros(n), where=total > 0)
    ir_a, ir_b = child_inv_radius(tree, leaf_ir, 0), child_inv_radius(tree, leaf_ir, 1)
    sigma2 = get_variances(tree, lights) / 3
    out[:n, layout.MIXTURE_INV_RADIUS_B] = ir_b
    out[:n, layout.MIXTURE_FRACTION_B] = f
    out[:n, layout.MIXTURE_CURVATURE_A] = np.minimum(4 * sigma2 * ir_a * ir_a, MAX_CURVATURE)
    out[:n, layout.MIXTURE_CURVATURE_B] = np.minimum(4 * sigma2 * ir_b * ir_b, MAX_CURVATURE)
    return out


def spread_fields(tree, lights, n_rows: int, dt) -> np.ndarray:
    """``(n_rows, LIGHT_SPREAD_STRIDE - LIGHT_STRIDE)``: the spread fields of the internal
    nodes' rows (:func:`virtual_lights`), 0 for the leaves' (one light has no spread)."""
    base = layout.LIGHT_STRIDE
    out = np.zeros((n_rows, layout.LIGHT_SPREAD_STRIDE - base), dt)
    inner = out[: tree.n_internal]
    covariance = get_covariances(tree, lights)
    inner[:, layout.LIGHT_COV_XX - base : layout.LIGHT_COV_YZ + 1 - base] = covariance
    centroid = get_centroids(tree, lights).position
    box = slice(layout.LIGHT_BOX_DX - base, layout.LIGHT_BOX_DZ + 1 - base)
    inner[:, box] = 0.5 * (tree.lo + tree.hi) - centroid
    half = 0.5 * (tree.hi - tree.lo)
    inner[:, layout.LIGHT_BOX_HX - base : layout.LIGHT_BOX_HZ + 1 - base] = half
    # (a bound on the spread a along any unit normal, widened past float32 rounding)
    trace = covariance[:, :3].sum(axis=1)
    bound = np.minimum(np.sqrt(3 * trace), np.sqrt((half * half).sum(axis=1)))
    inner[:, layout.LIGHT_SPREAD_MAX - base] = bound * (1 + 1e-5)
    return out


def get_virtual_lights(
    tree, lights, nodes, leaves, dt, estimate, spread, mixture=False
) -> VirtualLights:
    """:func:`virtual_lights`, the last table kept per tree (weakly, as the tree itself) and
    reused while the packed ``nodes`` and ``leaves`` are the same arrays: auto's pilot run
    and the render it chooses build it once (1e6 lights with the spread: 0.4-0.6 s)."""
    key = (np.dtype(dt).str, estimate, bool(spread), bool(mixture))
    got = _cache.get(tree)
    if got is not None and got[0] == key and got[1] is nodes and got[2] is leaves:
        return got[3]
    table = virtual_lights(tree, lights, nodes, leaves, dt, estimate, spread, mixture)
    _cache[tree] = (key, nodes, leaves, table)
    return table


_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def table_buffers(dc, vls: VirtualLights) -> tuple:
    """``(records, extra)``: the device copies of ``vls``'s records and, by the shade
    kernel's argument name, of its other fields (``light_spread``, ``light_mixture``; those
    it has), kept for as long as the cached table lives (:func:`get_virtual_lights`,
    :func:`manylights.device.buffers.kept_read_only`)."""
    table = kept_read_only(dc, vls.records, "the virtual lights", per_light=True)
    fields = {"light_spread": (vls.spread, "spread"), "light_mixture": (vls.mixture, "mixtures")}
    extra = {
        k: kept_read_only(dc, a, f"the virtual lights' {what}", per_light=True)
        for k, (a, what) in fields.items()
        if a is not None
    }
    return table, extra
