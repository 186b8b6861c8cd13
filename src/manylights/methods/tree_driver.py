"""The light-tree kernels' driver (``lightcuts.cl``, ``stochastic.cl``): tiles, tree, launches.

One work-item shades one *tile* of ``VEC`` lanes (pixels) as one vector: 4×4 screen tiles
in float32, 2×2 in float64. This module lays the tiles out, gets the cached tree records and
the kernel, and launches it over the tiles in work-groups small enough for the work-items'
private cut queues.
"""

from __future__ import annotations

import time

import numpy as np
import pyopencl as cl

from ..device import layout
from ..device.buffers import kept_read_only, read_only
from ..device.kernel_interface import KernelInterface
from ..lighttree_pack import get_packed
from ..progress import progress_bar
from ..shading_inputs import squared_distance_floor
from .protocol import ShadeRequest

#: Most tiles per kernel launch.
LAUNCH_TILES = 1 << 13
#: Seconds a launch aims at: launches are sized from the last one's rate, so that progress
#: moves and Ctrl-C is seen within about this long (a tile's cost varies 1000-fold with
#: its cut: a fixed count of tiles ran 11 s per launch at 1e6 lights).
LAUNCH_TARGET_S = 0.25
#: Work-group size: small, so that tiles of very different cost balance over the cores.
LOCAL_SIZE = 16

#: ``stats`` keys shared by the light-tree methods (the tree, the tiles, the timings).
#: How the light tree's buffers are named when too large
#: (:func:`manylights.device.buffers.check_size`).
TREE = "the light tree"
LEAVES = "the light tree's leaves"

TREE_STATS = {
    "tree_build_s": "seconds building the light tree (0 when cached)",
    "tree_pack_s": "seconds packing its records for this eye and precision",
    "tree_cached": "the tree came from the cache (bool)",
    "build_s": "seconds building the kernels (0 when cached)",
    "upload_s": "seconds packing and uploading pixels and materials",
    "download_s": "seconds reading the image back",
    "tile": "pixels per work-item's tile, (rows, columns)",
    "tiles": "tiles (or blocks) with foreground pixels",
}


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


def sized_launches(dc, n_items: int):
    """:func:`launches` over ``n_items`` tiles, each launch sized from the previous one's
    rate to take about :data:`LAUNCH_TARGET_S` (the first: :data:`LOCAL_SIZE` × 16 tiles).

    A generator: each launch's tuples are yielded, then the queue is finished (one launch
    in flight), timed, and the next launch sized.
    """
    first, per = 0, LOCAL_SIZE * 16
    while first < n_items:
        count = min(per, n_items - first)
        t0 = time.perf_counter()
        for start, n, group in launches(count, count):
            yield first + start, n, group
        dc.queue.finish()
        took = max(time.perf_counter() - t0, 1e-4)
        per = int(min(max(count * LAUNCH_TARGET_S / took, LOCAL_SIZE), LAUNCH_TILES))
        per = max(LOCAL_SIZE, per // LOCAL_SIZE * LOCAL_SIZE)
        first += count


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
    request: ShadeRequest,
    *,
    kernel: KernelInterface,
    options: tuple[str, ...],
    tree_seed: int,
    strata: int,
    estimate: str = "representative",
    on_tree=None,
    cfg=None,
):
    """``(cfg, tree, nodes, leaves, kernel, times)``: the cached tree, its records (with
    ``estimate``'s fields: :func:`manylights.lighttree_pack.packed_nodes`), the kernel built
    with the scene's options and ``options``; ``on_tree``: :func:`get_packed`'s; ``cfg``:
    ``request.kernel_config()`` where the caller has it already."""
    cfg = request.kernel_config() if cfg is None else cfg
    tree, (nodes, leaves), times = get_packed(
        request.lights,
        request.gbuffer.eye,
        cfg.dtype,
        seed=tree_seed,
        strata=strata,
        estimate=estimate,
        on_tree=on_tree,
    )
    t0 = time.perf_counter()
    opts = (*cfg.options(), *options)
    kernel = kernel.build(request.device, opts)
    times["build_s"] = time.perf_counter() - t0
    times.update(options=opts, kernel=cfg.describe())
    return cfg, tree, nodes, leaves, kernel, times


def tree_args(dc, tree, lights, dtype, roots=None) -> dict:
    """The kernels' tree arguments by name: the root references (one tree per light kind;
    ``roots``: only these), their count, the distance floor."""
    roots = np.asarray(tree.roots if roots is None else roots, np.int32)
    return dict(
        roots=read_only(dc, roots),
        n_roots=roots.size,
        d_min2=squared_distance_floor(lights.d_min, dtype),
    )


#: The pixel planes the light-tree kernels read (a packed pixel selection's fields).
PIXEL_PLANES = ("position", "normal", "material_id")


def pixel_buffers(dc, pix) -> dict:
    """The kernels' pixel-plane buffers by name, from a packed pixel selection ``pix``
    (:func:`manylights.device.layout.pack_pixel_selection`)."""
    return {k: read_only(dc, getattr(pix, k)) for k in PIXEL_PLANES}


def tree_buffers(request: ShadeRequest, nodes, leaves, dtype) -> dict:
    """The light-tree kernels' material, node and leaf buffers by name."""
    dc = request.device
    mats = layout.pack_materials(request.materials, request.ambient_light, dtype)
    return dict(
        materials=read_only(dc, mats),
        nodes=kept_read_only(dc, nodes, TREE, per_light=True),
        leaves=kept_read_only(dc, leaves, LEAVES, per_light=True),
    )


def read_tiles(
    request: ShadeRequest, out_buf, st_buf, lanes: np.ndarray, *, n_tiles, n_stats, dtype
):
    """``(image, per-tile stats)`` read back from a tile kernel's outputs: ``out_buf``, three
    planes over ``lanes`` (each lane's flat pixel index, ``-1``: padding), and ``st_buf``,
    ``n_stats`` int32 for each of ``n_tiles`` tiles; pixels no lane covers are the
    background."""
    dc, (h, w) = request.device, request.gbuffer.shape
    planes = np.empty((3, lanes.size), dtype=dtype)
    cl.enqueue_copy(dc.queue, planes, out_buf)
    tile_stats = np.empty((n_tiles, n_stats), np.int32)
    cl.enqueue_copy(dc.queue, tile_stats, st_buf)
    img = np.empty((h * w, 3), dtype=dtype)
    img[:] = request.background.astype(dtype)
    valid = lanes >= 0
    img[lanes[valid]] = planes[:, valid].T
    return img.reshape(h, w, 3), tile_stats


def launch_tiles(
    request: ShadeRequest,
    iface: KernelInterface,
    kernel,
    bufs: dict,
    *,
    n_tiles: int,
    n_real: int,
    stride: int,
    desc: str,
    **arguments,
) -> None:
    """Run ``kernel`` (declared by ``iface``) over ``n_tiles`` tiles in sized launches
    (:func:`sized_launches`), with a progress bar over the first ``n_real`` (the rest are
    padding); ``bufs`` and ``arguments`` are its arguments by name, besides the background,
    the plane stride and the launch's first tile."""
    dc, background = request.device, request.background
    long = n_real > 32 * LAUNCH_TILES
    bar = progress_bar(request.progress, n_real, long=long, unit="tile", desc=desc)
    try:
        for first, n_items, group in sized_launches(dc, n_tiles):
            iface.launch(
                dc.queue,
                kernel,
                (n_items,),
                (group,),
                **bufs,
                **arguments,
                bg_r=background[0],
                bg_g=background[1],
                bg_b=background[2],
                plane_stride=stride,
                first_tile=first,
            )
            if bar is not None:
                bar.update(max(0, min(first + n_items, n_real) - first))
        dc.queue.finish()
    finally:
        if bar is not None:
            bar.close()
        dc.queue.finish()


def run_tiles(
    request: ShadeRequest,
    *,
    kernel: KernelInterface,
    options: tuple[str, ...],
    args: dict,
    tree_seed: int,
    strata: int = 0,
    estimate: str = "representative",
    n_stats: int,
    desc: str,
):
    """Shade tile by tile with one light-tree kernel; shared by lightcuts and stochastic.

    ``args`` is the kernel's method-specific arguments by name. Returns ``(image,
    per-tile stats, foreground lanes per tile, timings)``.
    """
    iface = kernel
    dc, gbuffer, lights = request.device, request.gbuffer, request.lights
    cfg, tree, nodes, leaves, kernel, times = tree_program(
        request,
        kernel=iface,
        options=options,
        tree_seed=tree_seed,
        strata=strata,
        estimate=estimate,
    )
    dt = cfg.dtype
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    side = tile_side(cfg.vec)
    index = tile_index(h, w, side)
    n_real = index.size // cfg.vec
    # background tiles up to whole work-groups: every launch then has LOCAL_SIZE groups, one
    # PoCL work-group build per kernel (a remainder group was another build per size); a
    # single tile stays one group of one (the cheapest build)
    pad = -n_real % LOCAL_SIZE if n_real > 1 else 0
    index = np.r_[index, np.full(pad * cfg.vec, -1, index.dtype)]
    n_tiles = index.size // cfg.vec
    pix = layout.pack_pixel_selection(gbuffer, index, dt)
    bufs = {**pixel_buffers(dc, pix), **tree_buffers(request, nodes, leaves, dt)}
    stride = index.size
    out_buf = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, 3 * stride * np.dtype(dt).itemsize)
    st_buf = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, n_stats * n_tiles * 4)
    bufs.update(tree_args(dc, tree, lights, dt))
    times["upload_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    launch_tiles(
        request, iface, kernel, bufs, n_tiles=n_tiles, n_real=n_real, stride=stride,
        out=out_buf, tile_stats=st_buf, desc=desc, dtype=dt, **args,
    )  # fmt: skip
    times["shade_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    img, tile_stats = read_tiles(
        request, out_buf, st_buf, index, n_tiles=n_tiles, n_stats=n_stats, dtype=dt
    )
    times["download_s"] = time.perf_counter() - t0
    times.update(tile=(side, side))
    fg_per_tile = (pix.material_id.reshape(n_tiles, cfg.vec) >= 0).sum(axis=1)
    return img, tile_stats[:n_real], fg_per_tile[:n_real], times
