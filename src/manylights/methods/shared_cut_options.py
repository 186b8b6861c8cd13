"""The options of shared cuts (``method="lightcuts"``, ``cut_block > 1``, ``cut_reuse="sum"``,
:mod:`manylights.methods.shared_cuts`): what each option left at ``None`` means for a light
set, and the checks of options given where they do not apply. Each default here was
measured; the figures are beside it."""

from __future__ import annotations

from .. import lighttree

#: The default ``strata_threshold`` (``None`` in the options), measured with
#: benchmarks/strata_threshold.py (1920x1080, 1e6 lights, tuning seed 0, 1024 sample
#: pixels against float64, lightcuts defaults otherwise): 0.5 wrote 0.74-0.75x the virtual
#: lights per pixel of 0 (vpl, glossy, clusters, volume), for rel-RMSE 0.27-0.37 % ->
#: 0.30-0.44 %, every scene 100 % within 2 %; the shade pass's time follows the count
#: (0.9 ns per pixel and virtual light here, whatever the setting). Without the near-field
#: guard it wrote 0.6x, but at 160x120 (blocks far larger in space) vpl went from 2.0 %
#: to 4.2 % rel-RMSE (pixels up to 82 % off between the samples); with it, 160x120 keeps
#: its errors (clusters/glossy/vpl/volume seeds 3-5: rel-RMSE within +0.0004, no new pixel
#: over 5 %) at 0.9x the virtual lights. Down to one level, never none: before the guard,
#: writing small nodes as themselves left 20-50 % outliers (1 in 300 pixels at 160x120).
STRATA_THRESHOLD = 0.5
#: ... and with ``horizon_spread`` (the default), whose virtual lights are better
#: estimates where they straddle a pixel's horizon: 1.0, measured (1920x1080, 1e6 lights,
#: 2048 sample pixels against float64; tuning seeds 0/1 of clusters, vpl, volume,
#: directional, materials, windowed, far, glossy; clusters/far/directional 300): 0.67-0.80x
#: the virtual lights of 0.5 for rel-RMSE +0.01-0.13 points (0.25-0.40 %), every scene
#: 100 % within 2 %. Not for windowed lights: seed 0 went from 100 % to 99.9 % within 2 %
#: (0.56 -> 0.70 %), held-out seed 401 to 98.9 % (0.92 %; 99.8 % at 0.5). Held-out volume
#: seed 1204 misses with it (96.9 % within 2 %; 99.85 % at 0.5, for 1.29x the virtual
#: lights): auto's ladder has 0.5 (``benchmarks/results/heldout_1080p_s14.md``).
STRATA_THRESHOLD_SPREAD = 1.0
#: ... and with window mixtures (windowed lights' centroids): 0.75. Measured with the
#: mixtures' quadrature radii (:func:`~.virtual_lights.radius_points`; 1920x1080, 1e6
#: lights, 1024 sample pixels against float64, windowed seeds 401 / 1100 / 700; rel-RMSE,
#: within 2 %, virtual lights per pixel): 0.5: 0.41 / 0.53 / 0.37 %, 100 %, 2322 / 2499 /
#: 2297; 0.75: 0.50 / 0.63 / 0.45 %, 99.9 / 100 / 100 %, 0.84-0.87x; 1.0: 0.61 / 0.72 /
#: 0.51 %, 99.71 / 99.61 / 100 %, 0.75-0.80x (seeds 1206 / 0 / 601 / 1 at 1.0: 0.48-0.63 %,
#: 100 %; shade call 0.85x). With the children's representatives' radii before, 1.0 took
#: seed 401 to 98.9 % (0.5 was the default).
STRATA_THRESHOLD_WINDOWED = 0.75


#: Tiles per block side of shared cuts by default (``cut_block=None``) ...
CUT_BLOCK = 4
#: ... and for windowed lights: 6 (blocks of 24×24 pixels in float32). Their cuts are
#: 1.7-2x the other families' (three radius bands), so the select pass cost them 2x as
#: much; a block 2.25x the area selects about as many virtual lights per pixel for
#: 0.45x the select pass, and more accurately (the union of a larger block's needs).
#: Measured (1920x1080, 1e6 lights of the windowed family, 2048 sample pixels against
#: float64, tuning seeds 0 / 601 / 700 / 1100 / 1104; within 2 %, virtual lights per
#: pixel): cut_block 4: 100 / 99.95 / 99.71 / 98.63 / 99.66 %, 2234 / 2060 / 1776 / 1995
#: / 1843; cut_block 6: 100 / 100 / 99.90 / 99.12 / 99.76 %, 2582 / 2371 / 2104 / 2314 /
#: 2139, select pass 2.0 -> 0.9-1.1 s, the call's time within the box's noise of it.
#: Not for the other families: glossy and vpl seed 601 spent 1.3x in the shade pass at
#: cut_block 6 (``benchmarks/results/heldout_1080p_s13.md``).
CUT_BLOCK_WINDOWED = 6


#: ``max_cut`` by default (``None``) per tile, for refined cuts and per radius band ...
DEFAULT_MAX_CUT = 1000
#: ... and for summed shared cuts of a tree in one radius band: 2000. At 1000, 4-16 % of
#: the blocks stopped there at 1e6 lights (vpl, glossy and materials 11-16 %). Measured
#: (1920x1080, 1e6 lights, 512 sample pixels against float64; the 8 families at tuning
#: seed 1401, vpl and glossy at 1400; ``benchmarks/results/max_cut_s16.jsonl``): 0.0-0.7 %
#: at 2000, mean cuts 1.02-1.09x as large, rel-RMSE the same or lower (0.27-0.42 %), every
#: scene 100 % within 2 %, the call's time within the box's noise of it (0.87-1.28x, one
#: call each). Radius-banded trees (windowed lights) keep 1000 per band: their blocks stop
#: there on 0-2 %, and at 2000 per band (4096 in all) windowed seed 1401 took 1.5x as long.
DEFAULT_MAX_CUT_SHARED = 2000


def effective_max_cut(options: dict, lights) -> int:
    """The cut's capacity a lightcuts call with ``options`` (all of them) has on
    ``lights``, before the queue's limit: the option per radius band
    (:func:`manylights.lighttree.radius_bands`), by default :data:`DEFAULT_MAX_CUT_SHARED`
    for summed shared cuts of a tree in one band, else :data:`DEFAULT_MAX_CUT`."""
    bands = lighttree.radius_bands(lights)
    per_band = options["max_cut"]
    if per_band is None:
        shared = shares_cuts(options) and bands == 1
        per_band = DEFAULT_MAX_CUT_SHARED if shared else DEFAULT_MAX_CUT
    return int(per_band) * bands


def shares_cuts(options: dict) -> bool:
    """Whether a lightcuts call with ``options`` (its ``cut_block`` and ``cut_reuse``)
    sums shared block cuts: ``cut_block`` over 1 (None: the default's, always over 1)
    with ``cut_reuse="sum"``."""
    block = options["cut_block"]
    return (block is None or int(block) > 1) and options["cut_reuse"] == "sum"


def effective_cut_block(options: dict, lights) -> int:
    """The ``cut_block`` a lightcuts call with ``options`` uses on ``lights``: the option,
    or by default :data:`CUT_BLOCK_WINDOWED` for windowed lights' summed shared cuts,
    else :data:`CUT_BLOCK`."""
    if options["cut_block"] is not None:
        return int(options["cut_block"])
    if lights.attenuation == "windowed" and options["cut_reuse"] == "sum":
        return CUT_BLOCK_WINDOWED
    return CUT_BLOCK


def effective_strata(options: dict, lights) -> int:
    """The ``strata`` a lightcuts call with ``options`` (all of them, defaults included)
    uses on ``lights``: the option, or by default 2, but 3 for windowed lights' shared
    cuts (``cut_block > 1``, ``cut_reuse="sum"``) of representatives: one light's window
    radius stands for a node, and deeper strata average more of them. Their centroids
    (the default) take 2: with their window mixtures (:func:`window_mixture`) or the
    spread; without, strata 2 was 97.95-99.9 % within 2 % (windowed_strata_s9.md)."""
    if options["strata"] is not None:
        return int(options["strata"])
    if shares_cuts(options) and lights.attenuation == "windowed":
        spread = effective_horizon_spread(options, lights)
        return 2 if spread or window_mixture(lights, options["estimate"], spread) else 3
    return 2


def window_mixture(lights, estimate: str, spread: bool) -> bool:
    """Whether shared cuts shade ``lights``' virtual lights with their window mixtures
    (:func:`~.virtual_lights.mixture_fields`): windowed centroids without the spread; small
    far members then go down to the node itself (``WRITE_MIN_LEVELS=0``: 0.86x the virtual
    lights). 1920x1080, 1e6 lights, 2048 pixels, seeds 0 / 601 / 700 / 800: 100 / 99.95 /
    99.7 / 100 % within 2 % (strata 2 without: 98.5 / 99.3 / 99.6 %); 1.17x s per light."""
    return lights.attenuation == "windowed" and estimate == "centroid" and not spread


def effective_strata_threshold(options: dict, lights) -> float:
    """The ``strata_threshold`` a shared-cut call with ``options`` (all of them) uses on
    ``lights``: the option, or by default :data:`STRATA_THRESHOLD_SPREAD` with
    ``horizon_spread`` but for windowed lights, :data:`STRATA_THRESHOLD_WINDOWED` with
    window mixtures, else :data:`STRATA_THRESHOLD`, and 0 with ``criterion="hoeffding"``
    (its range counts every member's strata)."""
    if options["strata_threshold"] is not None:
        return float(options["strata_threshold"])
    if options["criterion"] == "hoeffding":
        return 0.0
    spread = effective_horizon_spread(options, lights)
    if window_mixture(lights, options["estimate"], spread):
        return STRATA_THRESHOLD_WINDOWED
    coarse = spread and lights.attenuation != "windowed"
    return STRATA_THRESHOLD_SPREAD if coarse else STRATA_THRESHOLD


def check_shared_options(options: dict) -> None:
    """ValueError for a shared-cut option given where it does not apply: ``options`` holds
    the call's ``cut_block``, ``cut_reuse``, ``criterion``, ``estimate``,
    ``strata_threshold`` and ``horizon_spread``."""
    shared = shares_cuts(options)
    got = f"got cut_block={options['cut_block']}, cut_reuse={options['cut_reuse']!r}"
    threshold = options["strata_threshold"]
    if threshold is not None and not shared:
        raise ValueError(
            f"strata_threshold={threshold!r} applies to shared cuts only (cut_block > 1 with "
            f"cut_reuse='sum'; {got}): leave strata_threshold=None"
        )
    if threshold and options["criterion"] == "hoeffding":
        raise ValueError(
            f"strata_threshold={threshold!r} does not apply to criterion='hoeffding' "
            "(its rule's range, the strata spread, assumes every member written `strata` "
            "levels down): use strata_threshold=0 or None, or criterion='walter' or 'bound'"
        )
    if options["horizon_spread"] and (not shared or options["estimate"] != "centroid"):
        raise ValueError(
            "horizon_spread=True applies to shared cuts of node centroids only (cut_block > 1, "
            f"cut_reuse='sum', estimate='centroid'; {got}, estimate={options['estimate']!r}): "
            "leave horizon_spread=None"
        )


def effective_horizon_spread(options: dict, lights) -> bool:
    """Whether a shared-cut call with ``options`` (all of them) shades the virtual lights of
    ``lights`` with their nodes' spread (:mod:`manylights.lighttree_spread`): the option,
    or by default with ``estimate="centroid"`` but for windowed lights
    (:func:`effective_strata`: with it they would need strata 2 to gain, and miss on a
    held-out seed). Measured
    (benchmarks/results/heldout_1080p_s8.md: 1920x1080, 1e6 lights, 2048 sample pixels
    against float64; clusters, far and directional seed 300, whose box tops a light
    cluster straddles): at the same written levels (strata_threshold 1.0), within 2 % from
    98.9 / 98.9 / 98.7 % to 100 %, rel-RMSE 0.35 -> 0.28 %, 0.32 -> 0.25 %, 0.52 -> 0.40 %,
    the worst pixel 4.3 / 3.8 / 3.2 % -> 1.9 / 1.8 / 1.7 %. The shade pass costs
    1.2-1.3x per virtual light with it (the horizon terms only for members the select
    pass flags as straddling a sample pixel's plane or near the samples, about 30 % of
    them, and there only in work-items where some lane's |N.(c - x)| is below the
    record's spread bound; the spread fields in an array of their own, read for those
    rows only: with 21-real rows in one array it cost 1.45x on windowed lights)."""
    if options["horizon_spread"] is not None:
        return bool(options["horizon_spread"])
    return options["estimate"] == "centroid" and lights.attenuation != "windowed"
