"""``method="lightcuts"``: Lightcuts (Walter et al. 2005) over a cached binary light tree.

Design (``kernels/lightcuts.cl``; measured alternatives in the issue reports):

* The tree (:mod:`manylights.lighttree`) is built once per light set, in NumPy.
* One OpenCL work-item shades a screen tile of ``VEC`` pixels (4×4 in float32, 2×2 in
  float64) as one vector: the tile shares one cut, every node evaluation (estimate and
  bounds) runs for all its pixels at once, and the cut is refined until the stopping rule
  holds for *every pixel separately* (a pixel's rule uses that pixel's own bounds and
  estimate). The tile's cut is the union of what its pixels need.
* Each inner cut node is bounded by ``L <= contribution <= U`` per pixel (attenuation at
  the box's nearest/farthest point, cosine and Blinn-Phong/Phong lobe cones; see
  ``kernels/lighttree.h``) and estimated by its ``2**strata`` descendants ``strata``
  levels down, each as (``estimate``):

  ``"centroid"`` (default)
      one light of the node's summed radiance at its intensity-weighted centroid
      (:mod:`manylights.lighttree_moments`): deterministic, colour sum exact, the
      first-order Taylor term zero for one-coloured nodes;
  ``"representative"``
      a random light of the node (chosen ∝ intensity when the tree is built, seeded by
      ``tree_seed``) scaled by ``I_node / I_rep``: unbiased over that choice.

  Either estimate lies in ``[L, U]`` like the truth ``T``: per pixel and
  deterministically, ``‖E_node − T_node‖₁ <= U − L``.

Stopping rules (``criterion``), per pixel, ``E`` its estimate (RGB norm, ambient included),
``ε`` = ``error_threshold``, ``ε' = ε / (1 + ε)``, sums over the cut's inner nodes:

``"walter"`` (default)
    the paper's rule: every inner cut node has ``U <= ε · ‖E‖``, and ``2.5 · U <= ε · ‖E‖``
    where the node straddles the pixel's horizon (``L = 0``; windowed lights' summed shared
    cuts: where its box straddles the pixel's tangent plane; ``kernels/lighttree.h``
    ``walter_val``). Guarantees nothing per pixel (the sum of the
    nodes' errors is not bounded); its error is measured (table).
``"bound"``
    ``Σ (U − L) <= ε' · ‖E‖``. **Deterministic**, per pixel, for either estimate:
    ``‖E − T‖₂ <= ‖E − T‖₁ <= Σ (U − L) <= ε'‖E‖``, hence ``‖E − T‖ <= ε‖T‖``, at every
    pixel whose tile did not stop at ``max_cut`` (up to float rounding:
    ``tests/test_lightcuts.py``). Costly: ``U − L`` shrinks only linearly with a node's
    size, and the specular lobe's lower bound is 0, so glossy nodes refine to the leaves
    (at 1e6 lights every tile stops at ``max_cut``).
``"hoeffding"``
    ``Σ (spread · (U − L))² <= (ε' · max(‖E‖, 1e-15) / 2)²``, ``spread`` the strata's
    (:func:`manylights.lighttree_pack.strata_spread`). **In probability**, with
    ``estimate="representative"`` only: for a fixed cut, Hoeffding's inequality over the
    tree's random representatives gives ``P(|ΣE − ΣT| >= ε'‖E‖) <= 2e⁻⁸ < 7e-4`` per
    pixel (L1 colour sums); the cut is chosen adaptively, so this is not a theorem:
    ``tests/test_lightcuts.py`` checks the fraction of pixels above ε against 7e-4 on
    random scenes and on two scene families. With centroids it is a heuristic (no
    randomness to average over: use ``"bound"`` for a bound).

Per tile, per pixel, in probability: every rule is checked per pixel (never on a tile's
mean). ``stats["unmet_fraction"]`` is the fraction of foreground pixels whose tile (or
block) stopped at ``max_cut``, where no rule holds. With shared cuts (``cut_block=k > 1``,
:mod:`manylights.methods.shared_cuts`: one cut per block of k×k tiles, refined at 16
sample pixels of the block and summed at every pixel as virtual lights) the rule holds at
the sample pixels only; elsewhere the error is measured, not bounded.

Defaults (``estimate="centroid"``, ``criterion="walter"``, ``error_threshold=0.03``,
``cut_block=4`` (6 for windowed lights, below), ``strata=2``, ``max_cut=1000``; since then
2000 for summed shared cuts, below), chosen with
``benchmarks/stopping_rules.py`` on the 8 scene families (:mod:`manylights.bench.families`,
tuning seeds 0–1) at 1e6 lights on the 480×256 mosaic of the 1920×1080 frame (1024
seeded pixels against float64), worst of the two seeds for
rel-RMSE, within 2 % and the fraction of pixels whose block stopped at ``max_cut``; mean
over them for the mean cut and the shade call's CPU seconds (``cpu_s``, 2-core box shared
by 7 jobs: compare within a row). *new*: the defaults; *old*: the best setting before
(``estimate="representative", criterion="walter", error_threshold=0.02, cut_block=4,
strata=3``). The new one meets the target (rel-RMSE ≤ 1 %, ≥ 99 % of pixels within 2 %)
on every family but ``windowed``, with cuts 0.65–0.75× as large, 1.3–4.4× less error and
0.4–0.6× the CPU; the old one misses rel-RMSE on ``glossy``. ``windowed`` (radii varying
100×) misses the target on seed 0 with either (new: 1.50 %, 72 % within 2 %; seed 1:
0.90 %, 99.1 %): the window's cutoff is what the estimate and the bounds handle worst (the
representative's radius keeps the window unbiased, not accurate).

=============  ==============  ==============  =========  =============  ==========
family         rel-RMSE        within 2 %      mean cut   max_cut frac.  cpu_s
               new / old       new / old       new / old  new / old      new / old
=============  ==============  ==============  =========  =============  ==========
clusters       0.48 / 1.00 %   100.0 / 100.0   438 / 645   2.1 / 13.1 %   0.51 / 1.08
volume         0.34 / 1.00 %    99.8 /  99.3   362 / 560   0.8 /  7.7 %   0.51 / 0.89
vpl            0.62 / 0.82 %   100.0 / 100.0   414 / 552   3.8 / 43.8 %   0.45 / 0.84
directional    0.35 / 0.69 %   100.0 / 100.0   454 / 666   2.1 /  6.9 %   0.53 / 1.05
glossy         0.25 / 1.11 %   100.0 /  99.9   476 / 710   2.5 /  9.0 %   1.08 / 2.81
materials      0.21 / 0.76 %   100.0 / 100.0   479 / 708   3.1 / 18.5 %   0.56 / 1.13
windowed       1.50 / 1.48 %    72.0 /  90.4   623 / 866   5.0 / 55.4 %   0.61 / 1.23
far            0.48 / 0.98 %   100.0 / 100.0   437 / 644   2.1 / 12.9 %   0.56 / 1.06
=============  ==============  ==============  =========  =============  ==========

Mean cut at 1e4 / 1e5 / 1e6 lights (seed 0, defaults): 228–335 / 320–474 / 376–566 per
family (``benchmarks/stopping_rules.py grid --lights 10000,100000,1000000``): the cut grows
by about 1.4× per decade of lights.

Written levels (``benchmarks/strata_threshold.py``, 1920×1080, 1e6 lights): with the
``strata`` and ``strata_threshold`` defaults (below) block-cut members small at every
sample pixel and outside their near field get fewer levels: 0.74–0.75× the virtual lights
for +0.03–0.07 points of rel-RMSE. Windowed lights' virtual lights shade a mixture of
two window radii with a second-order term over the node's spread (``kernels/lights.h``
``mixture_weights``), which let them drop from strata 3 to 2 (0.61× the virtual lights).

Refined block cuts (``cut_reuse="refine"``, :mod:`manylights.methods.refined_cuts`): the
block's cut, selected at ``block_threshold`` (default ``error_threshold``), is the
starting cut of every tile's own refinement, so the rule holds at every pixel as per
tile. Measured (``cut_block=4``, walter 2 %, representative estimate, clusters/vpl/glossy,
1e5 and 1e6 lights: ``benchmarks/refine_cuts.md``): 0.5–0.9× the CPU time of per-tile cuts
at their error or lower (10 of 12 rows), 0.9–2× that of ``cut_reuse="sum"`` at about its
error (fewer ``max_cut`` stops); so ``"sum"`` stays the default for ``cut_block > 1``.

Windowed lights whose radii span 10× or more get a tree split into radius bands (2 for
10×, 3 for 100×: :func:`manylights.lighttree.band_edges`), and ``max_cut`` counts per
band (a cut of up to ``bands · max_cut`` nodes, at most :data:`MAX_CUT`): each band is
refined in space on its own. On the ``windowed`` family (1920×1080, 1e6 lights, tuning seeds 0–3,
``benchmarks/heldout.py``) this took the default from 0.98–2.09 % rel-RMSE and 59–95 % of
pixels within 2 % to 0.62–0.72 % and ≥ 99.8 %, for cuts 1.2–1.3× as large (589–636 →
753–813 nodes) and 1.3× the CPU seconds of the call; other light sets are unchanged (the
same trees, bit for bit).

Options: ``error_threshold`` (0.03), ``max_cut`` (``None``: 2000 for summed shared cuts of a
tree in one radius band, else 1000, :func:`~.shared_cut_options.effective_max_cut`; per
band, above; at most :data:`MAX_CUT` in all), ``criterion``, ``estimate``, ``strata`` (0–4;
``None``: 2, or 3 for windowed lights' shared cuts of representatives; their centroids'
windows are mixtures, :func:`~.shared_cut_options.window_mixture`), ``tree_seed``
(representatives), ``cut_block`` (``None``: 4, or 6 for windowed lights' summed shared
cuts, :data:`~manylights.methods.shared_cut_options.CUT_BLOCK_WINDOWED`; 1: a cut per tile;
at most :data:`MAX_CUT_BLOCK`), ``cut_reuse`` (``"sum"``: with ``cut_block > 1`` sum the
block's cut; ``"refine"``: refine each tile from it), ``block_threshold``
(``cut_reuse="refine"`` only; ``None``: the target ``error_threshold``),
``strata_threshold`` (``cut_block > 1`` with ``cut_reuse="sum"``: a member of the block's
cut whose val is below ``strata_threshold · ε · ‖E‖`` at every sample pixel is written one
level shallower than ``strata`` per halving below; 0: every member ``strata`` levels down;
``None``: 1.0 with ``horizon_spread`` (not for windowed lights), 0.75 with window mixtures,
else 0.5, or 0 with ``criterion="hoeffding"``, whose range assumes every level and which
refuses any other; :func:`~.shared_cut_options.effective_strata_threshold`),
``horizon_spread`` (shared cuts of centroids: shade each virtual light with its node's
spread across the pixel's tangent plane, :mod:`manylights.lighttree_spread`; ``None``: on
with ``estimate="centroid"``, not for windowed lights,
:func:`~manylights.methods.shared_cut_options.effective_horizon_spread`).
``stats``: ``cut_mean``, ``cut_max``, ``cut_min`` (nodes per cut, averaged over foreground
pixels), ``unmet_fraction``, ``rekeys_mean``, ``tiles`` (tiles or blocks with foreground),
``tile``, ``tree_build_s`` (0 when cached), ``tree_pack_s``, ``tree_cached``, ``build_s``,
``upload_s``, ``shade_s``, ``download_s``, ``device``, ``options``, ``kernel``; with
``cut_block > 1`` also ``block`` (its size in pixels), ``select_s`` (the cut-selection
pass, part of ``shade_s``) and ``virtual_lights_mean`` (virtual lights summed per pixel).
"""

from __future__ import annotations

import numpy as np

from .. import lighttree
from ..device import layout
from ..device.kernel_interface import SHADE_LIGHTCUTS
from .option_types import Choice, Flag, Integer, Real
from .protocol import Method, Preset, Shaded, ShadeRequest, register
from .refined_cuts import CUT_REUSE, REFINE_STATS, refine_threshold, run_refined
from .shared_cut_options import (
    check_shared_options,
    effective_cut_block,
    effective_horizon_spread,
    effective_max_cut,
    effective_strata,
    effective_strata_threshold,
)
from .shared_cuts import SHARED_CUT_STATS, run_blocks
from .tree_driver import TREE_STATS, run_tiles

#: Largest max_cut: the cut lives in the work-item's private memory (about 80 bytes per node,
#: on the OpenCL worker's stack; PoCL crashed at 8000 here).
MAX_CUT = 4096
#: Stopping rules (``kernels/lightcuts.cl``, -D CRITERION).
CRITERIA = {"hoeffding": 0, "walter": 1, "bound": 2}
#: Largest cut_block (tiles per block side).
MAX_CUT_BLOCK = 64
#: The default options (chosen from benchmarks/stopping_rules.py: see the docstring).
DEFAULTS = {
    "error_threshold": 0.03,
    "max_cut": None,
    "criterion": "walter",
    "strata": None,
    "tree_seed": 0,
    "cut_block": None,
    "estimate": "centroid",
    "cut_reuse": "sum",
    "block_threshold": None,
    "strata_threshold": None,
    "horizon_spread": None,
}
#: The previous defaults: per-tile cuts, random representatives, the Hoeffding rule (its
#: probable per-pixel bound); the presets that meant them name them.
PER_TILE_HOEFFDING = {"criterion": "hoeffding", "estimate": "representative", "cut_block": 1}
OLD = {"estimate": "representative"}
OLD_PER_TILE = {"estimate": "representative", "cut_block": 1}


def run(
    request: ShadeRequest,
    *,
    error_threshold,
    max_cut,
    criterion,
    strata,
    tree_seed,
    cut_block,
    cut_reuse,
    block_threshold,
    estimate,
    strata_threshold,
    horizon_spread,
) -> Shaded:
    """Shade with Lightcuts; see :mod:`manylights.methods.lightcuts`."""
    # option types and ranges: checked by the registry (option_types below)
    lights = request.lights
    cut_block = effective_cut_block({"cut_block": cut_block, "cut_reuse": cut_reuse}, lights)
    n_roots = np.unique(lights.kind).size  # one tree per light kind
    if max_cut is not None and max_cut < n_roots and (cut_block == 1 or cut_reuse == "refine"):
        raise ValueError(
            f"max_cut={max_cut} is less than {n_roots}, the number of light trees (point and "
            "directional lights have one each): use max_cut >= 2"
        )
    shared = {
        "cut_block": cut_block,
        "cut_reuse": cut_reuse,
        "criterion": criterion,
        "estimate": estimate,
        "strata_threshold": strata_threshold,
        "horizon_spread": horizon_spread,
    }
    check_shared_options(shared)
    strata = effective_strata({**shared, "strata": strata}, lights)
    max_cut = min(effective_max_cut({**shared, "max_cut": max_cut}, lights), MAX_CUT)
    options = (
        f"-DMAX_CUT={int(max_cut)}",
        f"-DCRITERION={CRITERIA[criterion]}",
        f"-DESTIMATE={layout.ESTIMATES[estimate]}",
    )
    args = {"eps": error_threshold, "max_cut": max_cut}
    blocks = dict(
        cut_block=int(cut_block),
        options=options,
        args=args,
        max_cut=int(max_cut),
        strata=int(strata),
        tree_seed=tree_seed,
        estimate=estimate,
    )
    if cut_reuse == "refine" or block_threshold is not None:
        threshold = refine_threshold(cut_reuse, error_threshold, block_threshold)
        img, unit_stats, fg, times = run_refined(request, **blocks, block_threshold=threshold)
    elif cut_block > 1:
        strata_threshold = effective_strata_threshold(shared, lights)
        spread = effective_horizon_spread(shared, lights)
        img, unit_stats, fg, times = run_blocks(
            request, **blocks, strata_threshold=strata_threshold, horizon_spread=spread
        )
        times.update(strata_threshold=strata_threshold, horizon_spread=spread)
    else:
        img, unit_stats, fg, times = run_tiles(
            request,
            kernel=SHADE_LIGHTCUTS,
            options=(*options, f"-DSTRATA={int(strata)}"),
            strata=int(strata),
            estimate=estimate,
            args=args,
            tree_seed=tree_seed,
            n_stats=layout.LIGHTCUTS_STATS,
            desc="lightcuts",
        )
    stats = dict(
        times,
        **_cut_stats(unit_stats, fg),
        max_cut=int(max_cut),
        error_threshold=float(error_threshold),
        criterion=criterion,
        strata=int(strata),
        cut_block=int(cut_block),
        cut_reuse=cut_reuse,
        estimate=estimate,
    )
    return Shaded(img, stats)


def _cut_stats(unit_stats: np.ndarray, fg: np.ndarray) -> dict:
    """Cut statistics over tiles (or blocks) weighted by their foreground pixels."""
    lit = fg > 0
    weights = fg[lit].astype(np.float64)
    n_fg = max(float(weights.sum()), 1.0)
    field = {
        name: unit_stats[lit, getattr(layout, f"LIGHTCUTS_STAT_{name.upper()}")]
        for name in ("cut", "unmet", "rekeys", "members")
    }
    cut = field["cut"]
    return dict(
        cut_mean=float((cut * weights).sum() / n_fg),
        cut_max=int(cut.max()) if lit.any() else 0,
        cut_min=int(cut.min()) if lit.any() else 0,
        unmet_fraction=float((field["unmet"] * weights).sum() / n_fg),
        rekeys_mean=float(field["rekeys"].mean()) if lit.any() else 0.0,
        virtual_lights_mean=float((field["members"] * weights).sum() / n_fg),
        tiles=int(lit.sum()),
    )


STATS = {
    **TREE_STATS,
    "cut_mean": "nodes per cut, averaged over foreground pixels",
    "cut_max": "nodes in the largest cut",
    "cut_min": "nodes in the smallest cut",
    "unmet_fraction": "foreground pixels whose cut stopped at max_cut",
    "rekeys_mean": "re-keyings of the refinement queue per tile",
    "virtual_lights_mean": "virtual lights summed per pixel (0 with cut_block=1)",
    "max_cut": "the cut's capacity (the max_cut option or its default, per radius band)",
    "error_threshold": "the error_threshold option",
    "criterion": "the criterion option",
    "strata": "the strata option",
    "cut_block": "the cut_block option",
    "cut_reuse": "the cut_reuse option",
    "estimate": "the estimate option",
}
EXTRA_STATS = {
    "block": "(cut_block > 1 or cut_reuse='refine') pixels per block sharing a cut, "
    "(rows, columns)",
    "select_s": "(cut_block > 1 or cut_reuse='refine') seconds of the cut-selection pass "
    "(part of shade_s)",
    **SHARED_CUT_STATS,
    **REFINE_STATS,
}

register(
    Method(
        "lightcuts",
        run,
        options=DEFAULTS,
        option_types={
            "error_threshold": Real(0, 1),
            "max_cut": Integer(1, MAX_CUT, optional=True),
            "criterion": Choice(tuple(CRITERIA)),
            "strata": Integer(0, lighttree.MAX_STRATA, optional=True),
            "tree_seed": Integer(0),
            "cut_block": Integer(1, MAX_CUT_BLOCK, optional=True),
            "cut_reuse": Choice(CUT_REUSE),
            "block_threshold": Real(0, 1, optional=True),
            "estimate": Choice(tuple(layout.ESTIMATES)),
            "strata_threshold": Real(0, optional=True, lo_included=True),
            "horizon_spread": Flag(optional=True),
        },
        summary="Lightcuts: per-tile cuts of a light tree, error bound < threshold × estimate",
        error_option="error_threshold",
        # its cut bounds lose scale invariance past a radiance bound of ~2**84 in float32
        # (tests/test_issue11_range.py): keep the bound within half the exponent range
        exponent_share=0.5,
        stats=STATS,
        extra_stats=EXTRA_STATS,
        presets=(
            # auto (ordered by its cost model; equal predictions keep this order): issue 12's
            # fastest settings within 1 % first (Walter's rule, shared cuts, centroids: the
            # default, then finer), then bounded
            *(
                Preset({**o}, ("auto",), stated_error=False)
                for o in (
                    {},  # the default
                    {"strata_threshold": 0.5},
                    {"error_threshold": 0.02},
                    {"error_threshold": 0.02, "strata": 3},
                )
            ),
            Preset({**PER_TILE_HOEFFDING, "error_threshold": 0.05, "cut_block": 4}, ("auto",)),
            *(
                Preset({**PER_TILE_HOEFFDING, "error_threshold": t}, ("auto",))
                for t in (0.05, 0.02, 0.01, 0.005)
            ),
            Preset({**PER_TILE_HOEFFDING, "error_threshold": 0.02}, ("bench",)),
            Preset({**PER_TILE_HOEFFDING, "error_threshold": 0.02, "cut_block": 4}, ("bench",)),
            Preset(
                {**PER_TILE_HOEFFDING, "error_threshold": 0.02, "cut_block": 4, "strata": 3},
                ("bench",),
            ),
            Preset({**PER_TILE_HOEFFDING, "error_threshold": 0.005}, ("bench",)),
            # Walter et al.'s relative stopping rule (issue 12's --preset many): no bound
            *(
                Preset(o, ("bench",), stated_error=False)
                for o in (
                    {"error_threshold": 0.05, "criterion": "walter", **OLD_PER_TILE},
                    {"error_threshold": 0.02, "criterion": "walter", "cut_block": 4, **OLD},
                    {"error_threshold": 0.03},  # the default
                )
            ),
            # the deterministic rule (criterion="bound"): a real per-pixel bound, per tile
            Preset({"criterion": "bound", "error_threshold": 0.05, "cut_block": 1}, ("bench",)),
            # shared cuts: the stopping rule holds at the sample pixels only
            Preset(
                {**PER_TILE_HOEFFDING, "cut_block": 4},
                ("stability",),
                label="cut_block=4",
                stated_error=False,
            ),
            Preset(PER_TILE_HOEFFDING, ("stability",), label="per tile hoeffding"),
        ),
    )
)
