"""Lightcuts with one cut per block of tiles (``method="lightcuts"``, ``cut_block > 1``).

Per-tile lightcuts (``cut_block=1``) spends most of its time on the bounds that pick the
cut, evaluated at every pixel. Neighbouring tiles pick nearly the same cut, so here a
block of ``cut_block × cut_block`` tiles shares one:

1. *select* (``kernels/lightcuts.cl`` built with ``WRITE_CUT=1``): one work-item per block
   refines a cut exactly as per-tile lightcuts does, with the block's *sample pixels* as
   its lanes (:mod:`~manylights.methods.block_pixels`: ``vec`` lit pixels, on a grid over
   a smooth block, spread by farthest-point sampling over any other,
   :mod:`manylights.methods.block_lanes`), and writes the final cut as
   *virtual lights*: each inner cut node's strata as their representatives with the
   stratum's radiance (leaves as themselves), as entries of the :func:`virtual_lights`
   table: ``2**strata`` of them, or fewer for a node whose bound is small at every sample
   pixel and which lies outside the lanes' near field (``strata_threshold`` ``t``: a
   node of val below ``t · ε · ‖E‖`` at every lane, whose box is farther from every lane
   than the diagonal of the lanes' bounding box, is written one level shallower per
   halving below, down to its two children; ``kernels/cut_refine.h`` ``write_levels``;
   :data:`~.shared_cut_options.STRATA_THRESHOLD`);
2. *shade*: the brute-force kernel (``LIGHT_LIST=1``, every specialization) sums the
   block's virtual lights at every pixel of the block; lights of the other kinds
   (directional) are summed exactly, from the same table (the select pass uses the
   point-light tree only). With ``horizon_spread`` (the default for node centroids) the
   table's records carry each node's position covariance and box
   (:mod:`manylights.lighttree_spread`, ``LIGHT_SPREAD``), and a node that straddles a
   pixel's tangent plane is shaded with the spread of its lights across it
   (``kernels/lights.h`` ``spread_weights``) instead of as one light at its centroid,
   which is biased low there (the whole flat top of a box a light cluster straddles came
   out 2-3 % low); the select pass flags the members that may (``kernels/cut_refine.h``
   ``lane_straddle``, ``WRITE_SPREAD``). Windowed lights' nodes are shaded instead with
   their windows' mixtures (:func:`window_mixture`, ``kernels/lights.h`` ``mixture_weights``).

The image is the same estimator as per-tile lightcuts (representatives, unbiased over the
tree's random choice), with the cut of the block. What is lost: the stopping rule holds at
the sample pixels only, so the guarantee is a measured one, not a per-pixel one
(``tests/test_shared_cuts.py``); a node no sample pixel sees (below all their horizons,
beyond their windows) is not refined, so it stands for every pixel of the block by its
strata, unbiased but unrefined; a light near a pixel between samples may be left in a
coarse node (on the demo scene the errors above 2 % sit where a light is within 0.1 of the
surface). A surface only a sliver of the block shows gets a sample of its own (with one
sample per 4×4 sub-area it had none, and such pixels were 30–250 % off, about 1 in 800 on
the bench families at 1e5 lights: issue 12). The select pass estimates nodes by their
representatives alone (``SELECT_STRATA``), which only steers its stopping rule and order.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pyopencl as cl

from ..device import layout
from ..device.buffers import output_planes, read_only
from ..device.kernel_interface import SHADE_BRUTE, SHADE_LIGHTCUTS
from ..lighttree_moments import get_centroids
from ..lighttree_spread import get_covariances, get_variances
from ..progress import progress_bar
from .block_pixels import BlockPixelsJob
from .brute import enqueue_shade
from .pixel_lists import download_lists
from .protocol import ShadeRequest
from .shared_cut_options import window_mixture
from .tree_driver import (
    LOCAL_SIZE,
    pixel_buffers,
    tile_side,
    tree_args,
    tree_buffers,
    tree_program,
)
from .virtual_lights import get_virtual_lights, table_buffers

#: ``stats`` of ``cut_block > 1, cut_reuse="sum"`` (in the lightcuts method's ``extra_stats``).
SHARED_CUT_STATS = {
    "strata_threshold": "(cut_block > 1, cut_reuse='sum') the strata_threshold used "
    "(the option, or its default for the lights)",
    "horizon_spread": "(cut_block > 1, cut_reuse='sum') whether virtual lights were "
    "shaded with their nodes' spread (the option, or its default)",
    "window_mixture": "(cut_block > 1, cut_reuse='sum') whether with their window mixtures",
    "pixels_s": "(cut_block > 1, cut_reuse='sum') seconds from starting the pixels' "
    "preparation (block lanes, lists, packing: two host threads alongside the tree's "
    "build) to having them",
}
#: Device memory for one launch's cut lists (blocks × max_cut × 2^strata int32).
CUT_BUFFER_BYTES = 1 << 25
#: Strata of the select pass's own estimates: they only steer its stopping rule, and one
#: representative per node made the pass 1.8x cheaper (demo 960x540, 1e6 lights: 0.27 s
#: against 0.48 s); the written cut has ``strata`` levels (-D WRITE_STRATA).
SELECT_STRATA = 0
#: Newton steps of 1/d in the shade pass (real.h DISTANCE_STEPS): 2 leave relative errors
#: < 1e-5 per virtual light, far below the estimate's own; the pass ran ~10 % faster.
SHADE_DISTANCE_STEPS = 2


def launch_select(request, select, bufs, stats, *, first, last, smp, vec, dtype, **arguments):
    """Run the select pass (``kernels/lightcuts.cl``, ``WRITE_CUT=1``) over padded blocks
    ``first`` to ``last`` (whole work-groups) at their sample lanes ``smp`` (``vec`` each); their
    LIGHTCUTS_STATS into ``stats[first:last]``. ``bufs`` and ``arguments``: the kernel's
    other arguments by name (``tile_stats``, ``cut_out``, ``cut_stride``, ``eps``, ...)."""
    dc = request.device
    no_image = cl.Buffer(dc.context, cl.mem_flags.READ_WRITE, 3 * vec * np.dtype(dtype).itemsize)
    SHADE_LIGHTCUTS.launch(
        dc.queue,
        select,
        (last - first,),
        (LOCAL_SIZE,),
        dtype=dtype,
        **bufs,
        **arguments,
        bg_r=0,
        bg_g=0,
        bg_b=0,
        plane_stride=smp.stride,
        first_tile=first,
        out=no_image,  # (WRITE_CUT writes the cut instead)
    )
    n_stats = layout.LIGHTCUTS_STATS
    cl.enqueue_copy(
        dc.queue, stats[first:last], arguments["tile_stats"], src_offset=n_stats * 4 * first
    )


def nothing_to_light(request: ShadeRequest, options: tuple[str, ...]):
    """What the block-cut drivers return for an image with no foreground pixel: the
    background, no blocks, and the build the kernels would have had."""
    cfg = request.kernel_config()
    times = {"shade_s": 0.0, "kernel": cfg.describe(), "options": (*cfg.options(), *options)}
    empty = np.zeros((0, layout.LIGHTCUTS_STATS), np.int32), np.zeros(0, np.int64)
    return request.background_image(), *empty, times


def run_blocks(
    request: ShadeRequest,
    *,
    cut_block: int,
    options: tuple[str, ...],
    args: dict,
    max_cut: int,
    strata: int,
    tree_seed: int,
    estimate: str = "representative",
    strata_threshold: float = 0.0,
    horizon_spread: bool = False,
):
    """Shade with block-shared cuts. Returns ``(image, per-block stats, fg pixels, times)``;
    ``strata_threshold``: the module docstring (0: every member ``strata`` levels down);
    ``horizon_spread`` (centroids only): virtual lights with their nodes' spread."""
    dc, gbuffer, lights, background = (
        request.device,
        request.gbuffer,
        request.lights,
        request.background,
    )
    if not gbuffer.foreground.any():  # nothing to light: no tree, no kernels
        return nothing_to_light(request, options)
    cfg = request.kernel_config()
    dt, vec = cfg.dtype, cfg.vec
    t_pixels = time.perf_counter()  # (the pixels on two host threads, alongside the tree)
    spread = bool(horizon_spread)
    mixture = window_mixture(lights, estimate, spread)
    covariances = []  # (their future: the table waits for it rather than computing again)
    with BlockPixelsJob(gbuffer, cut_block=cut_block, vec=vec, dtype=dt) as job:

        def on_tree(tree):  # the covariances (spread; mixture: their traces) meanwhile
            if spread or mixture:
                get_centroids(tree, lights)  # (the pack's too: computed once, here)
                moments = get_covariances if spread else get_variances
                covariances.append(job.submit(moments, tree, lights))

        cfg, tree, nodes, leaves, select, times = tree_program(
            request,
            kernel=SHADE_LIGHTCUTS,
            options=(
                *options,
                f"-DSTRATA={SELECT_STRATA}",
                f"-DWRITE_STRATA={int(strata)}",
                "-DWRITE_CUT=1",
                f"-DWRITE_FINE={float(strata_threshold)!r}f",
                f"-DWRITE_SPREAD={int(bool(horizon_spread))}",
                f"-DWRITE_MIN_LEVELS={0 if mixture else 1}",
                f"-DWINDOW_STRADDLE={int(mixture)}",
            ),
            tree_seed=tree_seed,
            strata=strata,
            estimate=estimate,
            on_tree=on_tree,
            cfg=cfg,
        )
        t0 = time.perf_counter()
        brute_cfg = dataclasses.replace(
            cfg, light_list=True, light_spread=spread, light_mixture=mixture
        )
        shade = SHADE_BRUTE.build(
            dc, (*brute_cfg.options(), f"-DDISTANCE_STEPS={SHADE_DISTANCE_STEPS}")
        )
        times["build_s"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        for future in covariances:
            future.result()
        vls = get_virtual_lights(tree, lights, nodes, leaves, dt, estimate, spread, mixture)
        blocks = job.result()
    times.update(pixels_s=time.perf_counter() - t_pixels, window_mixture=mixture)
    lists, smp, pix = blocks.lists, blocks.samples, blocks.pixels
    block_px, n_padded = blocks.block_px, blocks.n_padded
    n_blocks = lists.n_pixels.size
    cut_stride = max_cut << strata
    per_launch = max(1, CUT_BUFFER_BYTES // (4 * cut_stride) // LOCAL_SIZE) * LOCAL_SIZE
    select_bufs = {**pixel_buffers(dc, smp), **tree_buffers(request, nodes, leaves, dt)}
    mats = select_bufs["materials"]
    table, spread_table = table_buffers(dc, vls)  # (spread_table: spread, window mixtures)
    # the shade pass: the blocks' cuts from the point tree, every other kind's leaves whole
    ranges = np.zeros((layout.LIGHT_KINDS, 2), np.int32)
    for kind in range(layout.LIGHT_KINDS):
        if kind != layout.LIGHT_KIND_POINT:
            leaves_k = tree.leaves_of(kind)
            ranges[kind] = tree.n_internal + leaves_k.start, leaves_k.stop - leaves_k.start
    pix_bufs = list(pixel_buffers(dc, pix).values())
    wi_list = read_only(dc, lists.workitem_list)
    ranges_buf = read_only(dc, ranges)
    mf = cl.mem_flags
    out_buf, comp_buf = output_planes(dc, pix.stride, dt)
    cut_buf = cl.Buffer(dc.context, mf.READ_WRITE, 4 * cut_stride * min(per_launch, n_padded))
    n_stats = layout.LIGHTCUTS_STATS
    st_buf = cl.Buffer(dc.context, mf.READ_WRITE, n_stats * 4 * n_padded)
    first_count = np.zeros((n_blocks, 2), np.int32)
    fc_buf = cl.Buffer(dc.context, mf.READ_ONLY, first_count.nbytes)
    # work-items of each block (group_pixels orders them block by block)
    wi_start = np.searchsorted(lists.workitem_list, np.arange(n_blocks + 1))
    times["upload_s"] = time.perf_counter() - t0
    point_root = tree.roots_of((layout.LIGHT_KIND_POINT,))
    select_bufs.update(tree_args(dc, tree, lights, dt, roots=point_root))
    stats = np.zeros((n_padded, n_stats), np.int32)
    times["select_s"] = times["shade_s"] = 0.0
    plan = [(a, min(a + per_launch, n_padded)) for a in range(0, n_padded, per_launch)]
    bar = progress_bar(
        request.progress, n_blocks, long=len(plan) * 4 > 32, unit="block", desc="lightcuts"
    )
    try:
        for a, b in plan:
            t0 = time.perf_counter()
            if point_root:
                launch_select(
                    request, select, select_bufs, stats, first=a, last=b, smp=smp, vec=vec,
                    dtype=dt, **args, tile_stats=st_buf, cut_out=cut_buf,
                    cut_stride=cut_stride, n_internal=tree.n_internal,
                )  # fmt: skip
            t1 = time.perf_counter()
            b = min(b, n_blocks)
            first_count[a:b, 0] = (np.arange(a, b) - a) * cut_stride
            first_count[a:b, 1] = stats[a:b, layout.LIGHTCUTS_STAT_MEMBERS]
            cl.enqueue_copy(dc.queue, fc_buf, first_count)
            enqueue_shade(
                dc,
                shade,
                int(wi_start[b] - wi_start[a]),
                dt,
                pixels=(pix_bufs, pix.stride),
                d_min=lights.d_min,
                background=background,
                accumulate=False,
                offset=int(wi_start[a]),
                local_size=(1,),  # (any launch size, one compiled work-group size)
                materials=mats,
                lights=table,
                light_ranges=ranges_buf,
                out=out_buf,
                comp=comp_buf,
                light_index=cut_buf,
                list_offsets=fc_buf,
                workitem_list=wi_list,
                **spread_table,
            )
            dc.queue.finish()
            times["select_s"] += t1 - t0
            times["shade_s"] += time.perf_counter() - t0
            if bar is not None:
                bar.update(b - a)
    finally:
        if bar is not None:
            bar.close()
        dc.queue.finish()
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    img = np.empty((h * w, 3), dt)
    img[:] = background.astype(dt)
    download_lists(dc, out_buf, comp_buf, lists, img, compensated=brute_cfg.compensated)
    times["download_s"] = time.perf_counter() - t0
    side = tile_side(vec)
    times.update(tile=(side, side), block=(block_px, block_px))
    return img.reshape(h, w, 3), stats[:n_blocks], lists.n_pixels, times
