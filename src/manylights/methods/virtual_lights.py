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
from ..lighttree_moments import (
    child_columns,
    get_centroids,
    leaf_weights,
    levels_bottom_up,
    sum_bottom_up,
)
from ..lighttree_spread import get_covariances, get_variances

#: Largest ``4σ²/r²`` of a window mixture's second-order term (σ = 0.16 r): the expansion
#: holds for nodes small against the radius; past it the term overshoots near the window's
#: edge (a Gaussian cluster of σ = 0.3 r at d = 0.9 r: +93 % with it, −71 % without, −25 %
#: capped; tests/test_window_mixture.py). Nodes that big are mostly refined anyway.
MAX_CURVATURE = 0.1
#: A windowed node's two radii lie this many standard deviations of its lights' log radii
#: either side of their mean (:func:`radius_points`): √3/2, the quartiles of a log-uniform
#: distribution (the bench's radii within a radius band).
RADIUS_SPREAD = 0.866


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
    as the mixture of two radii of its lights' (:func:`mixture_fields`), its
    ``LIGHT_INV_RADIUS`` the smaller's.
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
        leaf_ir = leaves[:, layout.LIGHT_INV_RADIUS]
        radii = radius_points(tree, lights, leaf_ir)
        mix = mixture_fields(tree, lights, leaf_ir, dt, radii)
        inner[:, layout.LIGHT_INV_RADIUS] = radii[0]
    return VirtualLights(table, spread_fields(tree, lights, n_rows, dt) if spread else None, mix)


def radius_points(tree, lights, leaf_inv_radius) -> tuple[np.ndarray, np.ndarray]:
    """``(inv_a, inv_b)``, each ``(n_internal,)``: ``1/r`` at ``exp(μ ∓ k s)``, ``μ`` and
    ``s`` the intensity-weighted mean and standard deviation of the log radii of each
    internal node's lights, ``k`` = :data:`RADIUS_SPREAD`, kept within the node's radii
    (a node without intensity: its centroid's radius, twice).

    >>> import numpy as np, manylights as ml
    >>> from manylights import lighttree
    >>> lights = ml.Lights([[0, 0, 1, 1], [1, 0, 1, 1]], np.ones((2, 3)), [1.0, 1.0],
    ...                    attenuation="windowed", radius=[1.0, 4.0])
    >>> tree = lighttree.build_tree(lights)
    >>> a, b = radius_points(tree, lights, 1.0 / lights.radius[tree.order])
    >>> (1 / a).round(3).tolist(), (1 / b).round(3).tolist()  # exp(log 2 ∓ 0.866 log 2)
    ([1.097], [3.645])
    """
    n = tree.n_internal
    leaf_ir = np.asarray(leaf_inv_radius, np.float64)
    log_r = -np.log(leaf_ir)
    leaf_w = leaf_weights(tree, lights)
    table = np.zeros((2, n + leaf_ir.size))
    np.multiply(leaf_w, log_r, out=table[0, n:])
    np.multiply(table[0, n:], log_r, out=table[1, n:])
    sum_bottom_up(table, child_columns(tree), levels_bottom_up(tree))
    centroids = get_centroids(tree, lights)
    lit = centroids.weight > 0
    safe = np.where(lit, centroids.weight, 1.0)
    mean = table[0, :n] / safe
    spread = RADIUS_SPREAD * np.sqrt(np.maximum(table[1, :n] / safe - mean * mean, 0.0))
    inv = [np.where(lit, np.exp(-(mean + sign * spread)), centroids.inv_radius)
           for sign in (-1.0, 1.0)]  # fmt: skip
    return tuple(np.clip(v, tree.min_inv_radius, tree.max_inv_radius) for v in inv)


def mixture_fields(tree, lights, leaf_inv_radius, dt, radii) -> np.ndarray:
    """``(n_internal + leaves, MIXTURE_STRIDE)``: each row's window mixture
    (``kernels/layout.h`` MIXTURE_*, ``kernels/lights.h`` ``mixture_weights``) at the
    internal nodes' ``radii``, :func:`radius_points`' ``(inv_a, inv_b)``.

    Internal node ``q``: its lights' window at its centroid, ``Σ w_i W(d, r_i) / Σ w_i``
    over their radii, is taken as ``(W(d, r_a) + W(d, r_b)) / 2`` at the two radii of
    :func:`radius_points` (a two-point quadrature of the node's log-radius distribution):
    the row holds ``1/r_b`` and ``f = 1/2`` (the record ``1/r_a``), and ``4 σ² / r²`` per
    radius for the second-order term over the node's spread, ``σ² = tr C / 3``
    (:mod:`manylights.lighttree_spread`), at most :data:`MAX_CURVATURE`. A leaf's row: its
    own ``1/r``, ``f = 0``, no curvature.

    Why not the children's representatives' radii with the second child's intensity share
    (unbiased over the tree's random choice, the mixture before): on windowed seeds 0 and
    1206 (1920×1080, 1e6 lights, 256 pixels, 8 % of their virtual lights against the sum
    over each node's lights in float64) the quadrature halved the summed absolute error of
    the virtual lights (specular 0.15 → 0.07–0.09 of the specular light, diffuse 0.13–0.15
    → 0.06–0.07); :data:`RADIUS_SPREAD` is the best of 0.674, 0.866 and 1 there."""
    n = tree.n_internal
    leaf_ir = np.asarray(leaf_inv_radius, np.float64)
    out = np.zeros((n + leaf_ir.size, layout.MIXTURE_STRIDE), dt)
    out[n:, layout.MIXTURE_INV_RADIUS_B] = leaf_ir
    ir_a, ir_b = radii
    sigma2 = get_variances(tree, lights) / 3
    out[:n, layout.MIXTURE_INV_RADIUS_B] = ir_b
    out[:n, layout.MIXTURE_FRACTION_B] = 0.5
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
