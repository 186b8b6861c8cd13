"""Shared machinery of the light-tree kernels (``lightcuts.cl``, ``stochastic.cl``).

One work-item shades one *tile* of ``VEC`` lanes (pixels) as one vector: 4×4 screen tiles
in float32, 2×2 in float64. This module lays the tiles out, gets the cached tree records and
the kernel, and launches it over the tiles in work-groups small enough for the work-items'
private cut queues.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pyopencl as cl

from .. import layout, lighttree
from ..kernel_config import kernel_config
from ..shading_inputs import squared_distance_floor

#: Tiles per kernel launch (progress and Ctrl-C granularity).
LAUNCH_TILES = 1 << 13
#: Work-group size: small, so that tiles of very different cost balance over the cores.
LOCAL_SIZE = 16


def tile_side(vec: int) -> int:
    """Tile edge length for ``vec`` pixels per work-item (16 → 4×4, 4 → 2×2)."""
    side = int(round(vec**0.5))
    if side * side != vec:
        raise ValueError(f"VEC={vec} is not a square number of pixels")
    return side


def tile_index(h: int, w: int, side: int) -> np.ndarray:
    """Flat pixel index of every lane, tile after tile (``-1`` for padding lanes)."""
    th, tw = -(-h // side), -(-w // side)
    ty, tx, dy, dx = np.meshgrid(
        np.arange(th), np.arange(tw), np.arange(side), np.arange(side), indexing="ij"
    )
    y, x = ty * side + dy, tx * side + dx
    return np.where((y < h) & (x < w), y * w + x, -1).reshape(-1)


def launches(n_items: int, per_launch: int = LAUNCH_TILES) -> list[tuple[int, int, int]]:
    """``(first, count, group)`` launches covering ``n_items`` work-items.

    Never let PoCL size a group itself: each work-item holds MAX_CUT-entry private cut
    queues, and a large group overflowed the worker thread's stack (a segfault on a 60x80
    image). Whole groups of :data:`LOCAL_SIZE`, the rest of each launch as one small group.
    """
    out = []
    for start in range(0, n_items, per_launch):
        count = min(per_launch, n_items - start)
        whole = count // LOCAL_SIZE * LOCAL_SIZE
        if whole:
            out.append((start, whole, LOCAL_SIZE))
        if count > whole:
            out.append((start + whole, count - whole, count - whole))
    return out


def tree_program(
    dc,
    gbuffer,
    lights,
    materials,
    *,
    precision,
    specular,
    kernel_file: str,
    kernel_name: str,
    options: tuple[str, ...],
    tree_seed: int,
    strata: int,
):
    """``(cfg, tree, nodes, leaves, kernel, times)``: the cached tree, its records, the kernel."""
    cfg = kernel_config(gbuffer, lights, materials, precision=precision, specular=specular)
    tree, (nodes, leaves), times = lighttree.get_packed(
        lights, gbuffer.eye, cfg.dtype, seed=tree_seed, strata=strata
    )
    t0 = time.perf_counter()
    opts = (*cfg.options(), *options)
    kernel = cl.Kernel(dc.program(kernel_file, opts), kernel_name)
    times["build_s"] = time.perf_counter() - t0
    times.update(options=opts, kernel=cfg.describe())
    return cfg, tree, nodes, leaves, kernel, times


def tree_args(tree, lights, dt, roots=None) -> tuple:
    """The kernels' tree arguments: two root references, their count, the directional firsts."""
    roots = list(tree.roots if roots is None else roots)
    padded = roots + [0] * (2 - len(roots))
    return (
        np.int32(padded[0]),
        np.int32(padded[1]),
        np.int32(len(roots)),
        np.int32(tree.first_directional_node),
        np.int32(tree.first_directional_leaf),
        dt(squared_distance_floor(lights.d_min, dt)),
    )


def read_only(dc, a: np.ndarray) -> cl.Buffer:
    """A read-only device copy of ``a`` (OpenCL refuses zero-size buffers: padded)."""
    a = np.ascontiguousarray(a if a.size else np.zeros(8, a.dtype))
    return cl.Buffer(dc.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a)


def progress_bar(progress, n_launches: int, total: int, unit: str, desc: str):
    """A tqdm bar when asked (``progress=None``: on a terminal for long runs), else None."""
    if progress is None:
        progress = n_launches > 32 and sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, unit_scale=True, desc=desc)


def run_tiles(
    dc,
    gbuffer,
    lights,
    materials,
    ambient_light,
    background,
    *,
    precision,
    specular,
    progress,
    kernel_file: str,
    kernel_name: str,
    options: tuple[str, ...],
    args,
    tree_seed: int,
    strata: int = 0,
    n_stats: int,
    desc: str,
    tail_args=(),
):
    """Shade tile by tile with one light-tree kernel; shared by lightcuts and stochastic.

    ``args`` is the kernel's method-specific scalar arguments (after the tree's, before the
    background colour), ``tail_args`` any after the stats buffer. Returns ``(image,
    per-tile stats, foreground lanes per tile, timings)``.
    """
    cfg, tree, nodes, leaves, kernel, times = tree_program(
        dc,
        gbuffer,
        lights,
        materials,
        precision=precision,
        specular=specular,
        kernel_file=kernel_file,
        kernel_name=kernel_name,
        options=options,
        tree_seed=tree_seed,
        strata=strata,
    )
    dt = cfg.dtype
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    side = tile_side(cfg.vec)
    index = tile_index(h, w, side)
    n_tiles = index.size // cfg.vec
    pix = layout.pack_pixel_selection(gbuffer, index, dt)
    mats = layout.pack_materials(materials, ambient_light, dt)
    bufs = [read_only(dc, a) for a in (pix.position, pix.normal, pix.material_id)]
    bufs += [read_only(dc, a) for a in (mats, nodes, leaves)]
    stride = index.size
    out_buf = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, 3 * stride * np.dtype(dt).itemsize)
    st_buf = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, n_stats * n_tiles * 4)
    times["upload_s"] = time.perf_counter() - t0
    plan = launches(n_tiles)
    bar = progress_bar(progress, len(plan), n_tiles, "tile", desc)
    t0 = time.perf_counter()
    try:
        for first, n_items, group in plan:
            kernel(
                dc.queue,
                (n_items,),
                (group,),
                *bufs,
                *tree_args(tree, lights, dt),
                *args,
                dt(background[0]),
                dt(background[1]),
                dt(background[2]),
                np.int32(stride),
                np.int32(first),
                out_buf,
                st_buf,
                *tail_args,
            )
            if bar is not None:
                dc.queue.finish()
                bar.update(n_items)
        dc.queue.finish()
    finally:
        if bar is not None:
            bar.close()
        dc.queue.finish()
    times["shade_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    planes = np.empty((3, stride), dtype=dt)
    cl.enqueue_copy(dc.queue, planes, out_buf)
    tile_stats = np.empty((n_tiles, n_stats), np.int32)
    cl.enqueue_copy(dc.queue, tile_stats, st_buf)
    img = np.empty((h * w, 3), dtype=dt)
    valid = index >= 0
    img[index[valid]] = planes[:, valid].T
    times["download_s"] = time.perf_counter() - t0
    times.update(device=dc.describe(), tile=(side, side))
    fg_per_tile = (pix.material_id.reshape(n_tiles, cfg.vec) >= 0).sum(axis=1)
    return img.reshape(h, w, 3), tile_stats, fg_per_tile, times
