"""``method="stochastic"``: light-tree importance sampling with a stratifying cut.

Conty Estevez & Kulla (2018) sample one light by descending the light tree, choosing each
child with probability proportional to an importance estimate; stochastic lightcuts
(Yuksel 2019) first cut the tree into strata and draw one sample per stratum. Here, per
screen tile of ``VEC`` pixels (4×4 in float32, one work-item, ``kernels/stochastic.cl``):

1. the cut: the node with the largest bound range ``U − L`` (per pixel, relative to the
   roots' upper bound; ``kernels/lighttree.h``) is refined until the cut has ``samples``
   nodes; leaves in it are added exactly;
2. one sample per inner cut node: each child is taken with probability the mean over the
   tile's pixels of ``I_child / (I_a + I_b)``, ``I`` an importance estimate (intensity ×
   attenuation at the box centre clamped at the box radius × the cosine of the box's most
   forward point × the lobe towards the centre, floored), the leaf reached is evaluated
   exactly and divided by the product of the probabilities taken.

The estimate is unbiased for every pixel: ``I > 0`` wherever a light of the box may be lit,
so every contributing light can be reached (the tile's pixels share the random path). The
uniform numbers are a counter hash of ``(seed, tile, stratum, depth)``: the same seed gives
the same image whatever the scheduling. Error falls faster than ``1/sqrt(samples)``
(stratification); measured on the demo scene with 1e6 lights (480×270, relative RMSE
against float64): 8.4 % at 128 samples, 2.6 % at 512, 1.0 % at 2048.

Options: ``samples`` (128; at least one per light tree), ``seed`` (0), ``tree_seed`` (0).
``stats``: ``samples``, ``seed``, ``cut_mean``, ``strata_mean``, ``depth_mean`` (tree levels
descended per sample), ``tiles`` and the timings of ``method="lightcuts"``.
"""

from __future__ import annotations

import numpy as np

from ..device import layout
from ..device.kernel_interface import SHADE_STOCHASTIC
from .option_types import Integer
from .protocol import Method, Preset, Shaded, ShadeRequest, register
from .tree_driver import TREE_STATS, run_tiles


def run(request: ShadeRequest, *, samples, seed, tree_seed) -> Shaded:
    """Shade with light-tree sampling; see :mod:`manylights.methods.stochastic`."""
    lights = request.lights
    n_roots = np.unique(lights.kind).size  # one tree per light kind
    if samples < n_roots:
        raise ValueError(
            f"samples={samples} is less than {n_roots}, the number of light trees (point and "
            "directional lights are sampled separately): use samples >= 2"
        )
    img, tile_stats, fg, times = run_tiles(
        request,
        kernel=SHADE_STOCHASTIC,
        options=(f"-DMAX_CUT={int(samples)}",),
        args={"seed": seed, "samples": samples},
        tree_seed=tree_seed,
        n_stats=layout.STOCHASTIC_STATS,
        desc="stochastic",
    )
    lit = fg > 0
    cut = tile_stats[lit, layout.STOCHASTIC_STAT_CUT]
    strata = tile_stats[lit, layout.STOCHASTIC_STAT_STRATA]
    depth = tile_stats[lit, layout.STOCHASTIC_STAT_DEPTH]
    stats = dict(
        times,
        samples=int(samples),
        seed=int(seed),
        cut_mean=float(cut.mean()) if lit.any() else 0.0,
        strata_mean=float(strata.mean()) if lit.any() else 0.0,
        depth_mean=float(depth.sum() / max(int(strata.sum()), 1)),
        tiles=int(lit.sum()),
    )
    return Shaded(img, stats)


register(
    Method(
        "stochastic",
        run,
        options={"samples": 128, "seed": 0, "tree_seed": 0},
        # the kernel's counter hash takes a 32-bit seed: larger ones are refused, not folded
        option_types={
            "samples": Integer(1, 1 << 14),
            "seed": Integer(0, 2**32 - 1),
            "tree_seed": Integer(0),
        },
        summary="light-tree importance sampling, one sample per stratum of a per-tile cut",
        stats={
            **TREE_STATS,
            "samples": "the samples option (the cut size)",
            "seed": "the seed option",
            "cut_mean": "nodes per tile's cut",
            "strata_mean": "strata (inner cut nodes, one sample each) per tile",
            "depth_mean": "tree levels descended per sample",
        },
        # auto: 16 samples left out (35–85 % rel-RMSE on every family measured)
        presets=tuple(Preset({"samples": n}, ("auto",)) for n in (64, 256)),
    )
)
