"""Lightcuts refined per tile from a block's cut (``method="lightcuts"``, ``cut_reuse="refine"``).

Neighbouring tiles need nearly the same cut. Summing one block's cut at every pixel
(``cut_reuse="sum"``, :mod:`manylights.methods.shared_cuts`) keeps the stopping rule at the
block's sample pixels only; refining every tile from the roots (``cut_block=1``) pays at
every tile for the same top of the tree. Here the block's cut is the *start*:

1. *select* (``kernels/lightcuts.cl``, ``WRITE_CUT=1``, ``WRITE_STRATA=0``): one
   work-item per block of ``cut_block × cut_block`` tiles refines a cut at the block's
   sample pixels (:mod:`~manylights.methods.block_pixels`) to
   ``block_threshold`` (default: ``error_threshold``; a coarser one starts the tiles
   higher in the tree) and writes its members as tree references;
2. *refine* (``kernels/refine_cuts.cl``): one work-item per tile starts from its block's
   cut (plus the roots of the directional trees, which the select pass does not cover),
   evaluates every member at the tile's own pixels and refines with the usual stopping
   rule at ``error_threshold`` until every pixel of the tile meets it (or ``max_cut``).

Each tile pays for the block's cut once and then only for the refinements its own pixels
need, and the stopping rule, with what it guarantees (:mod:`manylights.methods.lightcuts`),
holds at every pixel whose tile did not stop at ``max_cut``, as with per-tile cuts. The
estimator is the same (a cut of the tree, each inner node by its strata); only the cut
reached differs. With ``cut_block=1`` and ``block_threshold=error_threshold`` the select
pass computes the tile's own lightcut and the refine pass reproduces per-tile lightcuts
(``"hoeffding"``: within float rounding; ``"walter"``: a few tiles refine a few nodes
further, its bucketed test being re-keyed afresh; ``tests/test_refine_cuts.py``).

Measured (``benchmarks/refine_cuts.md``): 0.5–0.9× the CPU time of per-tile cuts at their
error or lower, 0.9–2× that of ``cut_reuse="sum"`` at about its error.
"""

from __future__ import annotations

import time

import numpy as np
import pyopencl as cl

from ..device import layout
from ..device.buffers import read_only
from ..device.kernel_interface import SHADE_LIGHTCUTS, SHADE_REFINE_CUTS
from .block_pixels import sample_blocks, whole_groups
from .protocol import ShadeRequest
from .shared_cuts import CUT_BUFFER_BYTES, launch_select, nothing_to_light
from .tree_driver import (
    LOCAL_SIZE,
    launch_tiles,
    pixel_buffers,
    read_tiles,
    tile_index,
    tile_side,
    tree_args,
    tree_buffers,
    tree_program,
)

#: ``cut_reuse`` choices: sum the block's cut at every pixel (shared_cuts.py) or refine from it.
CUT_REUSE = ("sum", "refine")
#: ``stats`` of ``cut_reuse="refine"`` (the lightcuts method's ``extra_stats``).
REFINE_STATS = {
    "block_threshold": "(cut_reuse='refine') the select pass's threshold for the block cuts",
    "block_cut_mean": "(cut_reuse='refine') nodes of the starting (block) cut, averaged "
    "over foreground pixels",
    "block_unmet_fraction": "(cut_reuse='refine') foreground pixels whose block cut "
    "stopped at max_cut",
}
#: The default ``block_threshold``: this many times ``error_threshold`` (at most
#: :data:`MAX_BLOCK_THRESHOLD`). Measured on the 480x256 mosaics of clusters, vpl and glossy
#: (seeds 0-1, 1e5 and 1e6 lights, walter 2 %): 1 (start at the block's own cut at the
#: target) cost 0.8-0.9x the CPU time of 4 in 7 of 8 rows and had the lower rel-RMSE in
#: 6 of 8 (a coarse start leaves each tile's cut smaller, and refining costs more per node
#: than evaluating a given member).
BLOCK_THRESHOLD_FACTOR = 1.0
MAX_BLOCK_THRESHOLD = 0.5


def refine_threshold(cut_reuse: str, error_threshold: float, block_threshold) -> float:
    """The select pass's threshold: ``block_threshold``, or by default
    :data:`BLOCK_THRESHOLD_FACTOR` × ``error_threshold`` (at most
    :data:`MAX_BLOCK_THRESHOLD`). ``ValueError`` if it is finer than ``error_threshold``,
    or given without ``cut_reuse="refine"`` (it would be ignored).

    >>> refine_threshold("refine", 0.02, None)
    0.02
    >>> refine_threshold("refine", 0.02, 0.05)
    0.05
    """
    if cut_reuse != "refine":
        raise ValueError(
            f"block_threshold={block_threshold!r} applies to cut_reuse='refine' only (got "
            f"cut_reuse={cut_reuse!r}, which sums the block's cut as selected at "
            "error_threshold): use cut_reuse='refine' or leave block_threshold=None"
        )
    if block_threshold is None:
        return max(
            min(BLOCK_THRESHOLD_FACTOR * error_threshold, MAX_BLOCK_THRESHOLD), error_threshold
        )
    if block_threshold < error_threshold:
        raise ValueError(
            f"block_threshold={block_threshold!r} is finer than error_threshold="
            f"{error_threshold!r}: the block's cut is only the start of each tile's "
            "refinement to error_threshold; use block_threshold >= error_threshold"
        )
    return float(block_threshold)


def tiles_of_blocks(gbuffer, *, block_px: int, vec: int):
    """``(tile lanes, tile_block)``: the flat pixel index of the lanes of every tile with a
    foreground pixel (``(n_tiles * vec,)``, ``-1``: padding), and the index of each tile's
    block among ``group_pixels(gbuffer, tile_size=block_px, ...)``'s lists (blocks with
    foreground pixels, in their key order)."""
    h, w = gbuffer.shape
    side = tile_side(vec)
    index = tile_index(h, w, side).reshape(-1, vec)
    ids = gbuffer.material_id.reshape(-1)
    fg = np.where(index >= 0, ids[np.maximum(index, 0)] >= 0, False).any(axis=1)
    tw = -(-w // side)
    per = block_px // side
    bx = -(-w // block_px)
    ty, tx = np.divmod(np.flatnonzero(fg), tw)
    key = (ty // per) * bx + tx // per
    fg_pix = np.flatnonzero(ids >= 0)
    block_keys = np.unique((fg_pix // w // block_px) * bx + (fg_pix % w) // block_px)
    tile_block = np.searchsorted(block_keys, key).astype(np.int32)
    return index[fg].reshape(-1), tile_block


def select_block_cuts(request, select, lists, bufs, *, smp, vec, dtype, n_internal, **arguments):
    """Run the select pass over every block (at its sample lanes ``smp``, with ``bufs`` and
    ``arguments``: ``eps``, ``max_cut``); ``(members, cut_lists, block stats)``: the blocks'
    cuts back to back (``write_member`` numbering) and each block's ``(offset, count)`` in
    them."""
    dc, max_cut = request.device, arguments["max_cut"]
    n_blocks = lists.n_pixels.size
    n_padded = whole_groups(n_blocks)
    per_launch = max(1, CUT_BUFFER_BYTES // (4 * max_cut) // LOCAL_SIZE) * LOCAL_SIZE
    n_stats = layout.LIGHTCUTS_STATS
    mf = cl.mem_flags
    cut_buf = cl.Buffer(dc.context, mf.READ_WRITE, 4 * max_cut * min(per_launch, n_padded))
    st_buf = cl.Buffer(dc.context, mf.READ_WRITE, n_stats * 4 * n_padded)
    stats = np.zeros((n_padded, n_stats), np.int32)
    parts = []
    for a in range(0, n_padded, per_launch):
        b = min(a + per_launch, n_padded)
        launch_select(
            request, select, bufs, stats, first=a, last=b, smp=smp, vec=vec, dtype=dtype,
            **arguments, tile_stats=st_buf, cut_out=cut_buf, cut_stride=max_cut,
            n_internal=n_internal,
        )  # fmt: skip
        cuts = np.empty((b - a, max_cut), np.int32)
        cl.enqueue_copy(dc.queue, cuts, cut_buf)
        count = stats[a:b, layout.LIGHTCUTS_STAT_MEMBERS]
        parts.append(cuts[np.arange(max_cut) < count[:, None]])
    stats = stats[:n_blocks]
    counts = stats[:, layout.LIGHTCUTS_STAT_MEMBERS].astype(np.int64)
    cut_lists = np.c_[np.r_[0, np.cumsum(counts)[:-1]], counts].astype(np.int32)
    return np.concatenate(parts), cut_lists, stats


def run_refined(
    request: ShadeRequest,
    *,
    cut_block: int,
    options: tuple[str, ...],
    args: dict,
    max_cut: int,
    strata: int,
    tree_seed: int,
    block_threshold: float,
    estimate: str,
):
    """Shade with per-tile cuts refined from block cuts. Returns ``(image, per-tile stats,
    fg pixels per tile, times)``; ``times`` also has ``select_s``, ``block_cut_mean``."""
    dc, gbuffer, lights = request.device, request.gbuffer, request.lights
    if not gbuffer.foreground.any():  # nothing to light: no tree, no kernels
        return nothing_to_light(request, options)
    strata_opt = f"-DSTRATA={int(strata)}"
    cfg, tree, nodes, leaves, select, times = tree_program(
        request,
        kernel=SHADE_LIGHTCUTS,
        options=(*options, strata_opt, "-DWRITE_STRATA=0", "-DWRITE_CUT=1"),
        tree_seed=tree_seed,
        strata=strata,
        estimate=estimate,
    )
    dt, vec = cfg.dtype, cfg.vec
    t0 = time.perf_counter()
    refine = SHADE_REFINE_CUTS.build(dc, (*cfg.options(), *options, strata_opt))
    times["build_s"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    blocks = sample_blocks(gbuffer, cut_block=cut_block, vec=vec, dtype=dt)
    block_px, lists, smp = blocks.block_px, blocks.lists, blocks.samples
    n_blocks = lists.n_pixels.size
    lanes, tile_block = tiles_of_blocks(gbuffer, block_px=block_px, vec=vec)
    pix = layout.pack_pixel_selection(gbuffer, lanes, dt)
    shared = tree_buffers(request, nodes, leaves, dt)
    point_root = tree.roots_of((layout.LIGHT_KIND_POINT,))
    other_roots = [r for r in tree.roots if r not in set(point_root)]
    select_bufs = {**pixel_buffers(dc, smp), **shared}
    select_bufs.update(tree_args(dc, tree, lights, dt, roots=point_root))
    times["upload_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if point_root:
        members, cut_lists, block_stats = select_block_cuts(
            request, select, lists, select_bufs, smp=smp, vec=vec, dtype=dt,
            n_internal=tree.n_internal, eps=block_threshold,
            max_cut=max(1, max_cut - len(other_roots)),  # (room for the other kinds' roots)
        )  # fmt: skip
    else:  # directional lights only: every tile starts at their roots
        members = np.zeros(0, np.int32)
        cut_lists = np.zeros((n_blocks, 2), np.int32)
        block_stats = np.zeros((n_blocks, layout.LIGHTCUTS_STATS), np.int32)
    times["select_s"] = time.perf_counter() - t0
    bufs = {**pixel_buffers(dc, pix), **shared}
    bufs.update(tree_args(dc, tree, lights, dt, roots=np.array(other_roots, np.int32)))
    bufs.update(
        cut_in=read_only(dc, members),
        cut_lists=read_only(dc, cut_lists),
        tile_block=read_only(dc, tile_block),
    )
    n_tiles = tile_block.size
    stride = lanes.size
    mf = cl.mem_flags
    out_buf = cl.Buffer(dc.context, mf.WRITE_ONLY, 3 * stride * np.dtype(dt).itemsize)
    n_stats = layout.LIGHTCUTS_STATS
    st_buf = cl.Buffer(dc.context, mf.WRITE_ONLY, n_stats * n_tiles * 4)
    launch_tiles(
        request, SHADE_REFINE_CUTS, refine, bufs, n_tiles=n_tiles, n_real=n_tiles,
        stride=stride, out=out_buf, tile_stats=st_buf, desc="lightcuts", dtype=dt, **args,
        n_internal=tree.n_internal,
    )  # fmt: skip
    times["shade_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    img, tile_stats = read_tiles(
        request, out_buf, st_buf, lanes, n_tiles=n_tiles, n_stats=n_stats, dtype=dt
    )
    times["download_s"] = time.perf_counter() - t0
    side = tile_side(vec)
    fg_per_tile = (pix.material_id.reshape(n_tiles, vec) >= 0).sum(axis=1)
    start = tile_stats[:, layout.LIGHTCUTS_STAT_MEMBERS]
    n_fg = max(int(fg_per_tile.sum()), 1)
    times.update(
        tile=(side, side),
        block=(block_px, block_px),
        block_threshold=float(block_threshold),
        block_cut_mean=float((start * fg_per_tile).sum() / n_fg),
        block_unmet_fraction=float(
            (block_stats[:, layout.LIGHTCUTS_STAT_UNMET] * lists.n_pixels).sum()
            / max(int(lists.n_pixels.sum()), 1)
        ),
    )
    tile_stats[:, layout.LIGHTCUTS_STAT_MEMBERS] = 0  # (no virtual lights are summed)
    return img, tile_stats, fg_per_tile, times
