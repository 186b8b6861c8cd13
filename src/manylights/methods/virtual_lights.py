"""The virtual-light table of shared cuts: one light record per light-tree reference.

The select pass (``kernels/lightcuts.cl``, ``WRITE_CUT=1``) writes each block's cut as
entries of this table (``kernels/cutnodes.h`` ``write_member``: internal node ``q`` is
row ``q``, leaf ``l`` row ``n_internal + l``), and the shade pass
(:mod:`manylights.methods.shared_cuts`) sums a block's rows at each of its pixels.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..device import layout
from ..lighttree_moments import get_centroids
from ..lighttree_spread import get_covariances


def virtual_lights(
    tree, lights, nodes, leaves, dt, estimate="representative", spread=False
) -> np.ndarray:
    """Light records of every tree reference (``cutnodes.h`` ``write_member`` numbering).

    Row ``q < n_internal``: internal node ``q`` as its representative with the node's
    estimate ``radiance[rep] · I_node / I_rep`` (``estimate="centroid"``: at its centroid,
    ``NODE_CENTROID*``, with its summed radiance); row ``n_internal + l``: leaf ``l``.
    ``spread`` (centroids only): ``LIGHT_SPREAD_STRIDE`` records with each node's position
    covariance (:mod:`manylights.lighttree_spread`), its box relative to the centroid and
    a bound on its spread across any plane (``kernels/layout.h``; all 0 for leaves).
    """
    stride = layout.LIGHT_SPREAD_STRIDE if spread else layout.LIGHT_STRIDE
    table = np.zeros((tree.n_internal + leaves.shape[0], stride), dt)
    inner = table[: tree.n_internal]
    inner[:, : layout.LIGHT_STRIDE] = leaves[tree.rep]
    if spread:
        cov = slice(layout.LIGHT_COV_XX, layout.LIGHT_COV_YZ + 1)
        covariance = get_covariances(tree, lights)
        inner[:, cov] = covariance
        box = slice(layout.LIGHT_BOX_DX, layout.LIGHT_BOX_DZ + 1)
        inner[:, box] = 0.5 * (tree.lo + tree.hi) - get_centroids(tree, lights).position
        half = 0.5 * (tree.hi - tree.lo)
        inner[:, layout.LIGHT_BOX_HX : layout.LIGHT_BOX_HZ + 1] = half
        # (a bound on the spread a along any unit normal, widened past float32 rounding)
        trace = covariance[:, :3].sum(axis=1)
        bound = np.minimum(np.sqrt(3 * trace), np.sqrt((half * half).sum(axis=1)))
        inner[:, layout.LIGHT_SPREAD_MAX] = bound * (1 + 1e-5)
    rgb = slice(layout.LIGHT_R, layout.LIGHT_B + 1)
    if estimate == "centroid":
        xyz = slice(layout.LIGHT_X, layout.LIGHT_Z + 1)
        inner[:, xyz] = nodes[:, layout.NODE_CENTROID : layout.NODE_CENTROID + 3]
        inner[:, layout.LIGHT_INV_RADIUS] = nodes[:, layout.NODE_CENTROID_INV_RADIUS]
        inner[:, rgb] = tree.radiance.astype(dt)
    else:
        inner[:, rgb] = tree.estimate_radiance(lights).astype(dt)
    table[tree.n_internal :, : layout.LIGHT_STRIDE] = leaves
    return table


def get_virtual_lights(tree, lights, nodes, leaves, dt, estimate, spread) -> np.ndarray:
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
