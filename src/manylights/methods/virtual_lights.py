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
from ..lighttree_moments import get_centroids
from ..lighttree_spread import get_covariances


class VirtualLights(NamedTuple):
    """The table as the shade pass reads it: ``records`` ``(rows, LIGHT_STRIDE)`` light
    records, and with the spread ``spread`` ``(rows, LIGHT_SPREAD_STRIDE - LIGHT_STRIDE)``:
    the spread records' other fields, row for row (field ``f`` in column
    ``f - LIGHT_STRIDE``; ``kernels/layout.h``), else None."""

    records: np.ndarray
    spread: np.ndarray | None

    def spread_records(self) -> np.ndarray:
        """``(rows, LIGHT_SPREAD_STRIDE)``: whole spread records (the NumPy twin's,
        :func:`manylights.spread_reference.spread_weights`)."""
        if self.spread is None:
            raise ValueError("this table was built without the spread (spread=False)")
        return np.concatenate([self.records, self.spread], axis=1)


def virtual_lights(
    tree, lights, nodes, leaves, dt, estimate="representative", spread=False
) -> VirtualLights:
    """Light records of every tree reference (``cutnodes.h`` ``write_member`` numbering).

    Row ``q < n_internal``: internal node ``q`` as its representative with the node's
    estimate ``radiance[rep] · I_node / I_rep`` (``estimate="centroid"``: at its centroid,
    ``NODE_CENTROID*``, with its summed radiance); row ``n_internal + l``: leaf ``l``.
    ``spread`` (centroids only): the spread fields of each row (:class:`VirtualLights`):
    the node's position covariance (:mod:`manylights.lighttree_spread`), its box relative
    to the centroid and a bound on its spread across any plane (all 0 for leaves).
    """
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
    return VirtualLights(table, spread_fields(tree, lights, n_rows, dt) if spread else None)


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


def get_virtual_lights(tree, lights, nodes, leaves, dt, estimate, spread) -> VirtualLights:
    """:func:`virtual_lights`, the last table kept per tree (weakly, as the tree itself) and
    reused while the packed ``nodes`` and ``leaves`` are the same arrays: auto's pilot run
    and the render it chooses build it once (1e6 lights with the spread: 0.4-0.6 s)."""
    key = (np.dtype(dt).str, estimate, bool(spread))
    got = _cache.get(tree)
    if got is not None and got[0] == key and got[1] is nodes and got[2] is leaves:
        return got[3]
    table = virtual_lights(tree, lights, nodes, leaves, dt, estimate, spread)
    _cache[tree] = (key, nodes, leaves, table)
    return table


_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
