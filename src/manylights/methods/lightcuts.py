"""``method="lightcuts"``: Lightcuts (Walter et al. 2005) over a cached binary light tree.

Design (``kernels/lightcuts.cl``; measured alternatives in the issue report):

* The tree (:mod:`manylights.lighttree`) is built once per light set, in NumPy.
* One OpenCL work-item shades a screen tile of ``VEC`` pixels (4×4 in float32, 2×2 in
  float64) as one vector: the tile shares one cut, every node evaluation (estimate and
  bounds) runs for all its pixels at once, and the cut is refined until the stopping rule
  holds for *every pixel separately* (a pixel's rule uses that pixel's own bounds and
  estimate). The tile's cut is the union of what its pixels need.
* Each inner cut node is estimated by its ``2**strata`` descendants' representatives
  (``strata=2``: 4), each node bounded by ``L <= contribution <= U`` per pixel (attenuation
  at the box's nearest/farthest point, cosine and Blinn-Phong/Phong lobe cones; see
  ``kernels/lighttree.h``).

Stopping rules (``criterion``), per pixel, ``E`` its estimate (RGB norm, ambient included),
``ε`` = ``error_threshold``, ``ε' = ε / (1 + ε)``:

``"hoeffding"`` (default)
    ``Σ (spread · (U − L))² <= (ε' · max(‖E‖, 1e-15) / 2)²`` over the inner cut nodes.
``"walter"``
    the paper's rule: every inner cut node has ``U <= ε · ‖E‖``.

Guarantee. Deterministic: a pixel whose tile did not stop at ``max_cut`` (the fraction of
pixels that did is ``stats["unmet_fraction"]``) satisfies its rule exactly. Probabilistic:
with ``"hoeffding"``, if the cut were fixed, Hoeffding's inequality over the tree's random
representatives gives ``P(‖E − T‖₁ >= ε'‖E‖) <= 2e⁻⁸ < 7e-4`` per pixel, and
``‖E − T‖ < ε'‖E‖`` implies ``‖E − T‖ < ε‖T‖`` (``T`` the truth): the per-pixel relative
error is ``<= error_threshold`` except on about 0.07 % of pixels (the cut is chosen
adaptively, so this is not a theorem; ``tests/test_lightcuts.py`` checks ≥ 99.9 % against
float64 on diffuse and glossy scenes). ``"walter"`` guarantees neither: its errors reach
the threshold (measured: 96 % of pixels within it).

Options: ``error_threshold`` (0.02), ``max_cut`` (1000, at most :data:`MAX_CUT`),
``criterion``, ``strata`` (0–4, default 2), ``tree_seed`` (representatives).
``stats``: ``cut_mean``, ``cut_max``, ``cut_min`` (nodes per tile cut, averaged over
foreground pixels), ``unmet_fraction``, ``rekeys_mean``, ``tiles``, ``tile``,
``tree_build_s`` (0 when cached), ``tree_pack_s``, ``tree_cached``, ``build_s``,
``upload_s``, ``shade_s``, ``download_s``, ``device``, ``options``, ``kernel``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pyopencl as cl

from .. import layout, lighttree
from ..conventions import check_choice
from ..kernel_config import kernel_config
from ..shading_inputs import normalize_or_zero, squared_distance_floor
from . import Method, register

#: Tiles per kernel launch (progress and Ctrl-C granularity).
LAUNCH_TILES = 1 << 13
#: Largest max_cut: the cut lives in the work-item's private memory (about 80 bytes per node,
#: on the OpenCL worker's stack; PoCL crashed at 8000 here).
MAX_CUT = 4096
#: Stopping rules (``kernels/lightcuts.cl``, -D CRITERION).
CRITERIA = {"hoeffding": 0, "walter": 1}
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


def pack_tiles(gbuffer, index: np.ndarray, dtype):
    """SoA planes ``(position (3, n), normal (3, n), material_id (n,))`` for ``index``."""
    valid = index >= 0
    src = np.where(valid, index, 0)
    ids = np.where(valid, gbuffer.material_id.reshape(-1)[src], -1).astype(np.int32)
    fg = (ids >= 0)[:, None]
    p = gbuffer.position.reshape(-1, 3)[src].astype(np.float64) - gbuffer.eye
    q = normalize_or_zero(np.where(fg, gbuffer.normal.reshape(-1, 3)[src], 0.0))
    pos = layout.to_precision("positions relative to the eye", np.where(fg, p, 0.0).T, dtype)
    nrm = np.ascontiguousarray(np.where(fg, q, 0.0).T, dtype=dtype)
    return pos, nrm, ids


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
):
    """Shade tile by tile with one light-tree kernel; shared by lightcuts and stochastic.

    ``args`` is the kernel's method-specific scalar arguments (after ``max_cut``-like ones,
    before the background colour). Returns ``(image, per-tile stats, timings, cfg)``.
    """
    cfg = kernel_config(gbuffer, lights, materials, precision=precision, specular=specular)
    dt = cfg.dtype
    times = {}
    t0 = time.perf_counter()
    tree, (nodes, leaves), tree_times = lighttree.get_packed(
        lights, gbuffer.eye, dt, seed=tree_seed, strata=strata
    )
    times.update(tree_times)
    t0 = time.perf_counter()
    opts = (*cfg.options(), *options)
    kernel = cl.Kernel(dc.program(kernel_file, opts), kernel_name)
    times["build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    side = tile_side(cfg.vec)
    index = tile_index(h, w, side)
    n_tiles = index.size // cfg.vec
    pos, nrm, ids = pack_tiles(gbuffer, index, dt)
    mats = layout.pack_materials(materials, ambient_light, dt)
    mf = cl.mem_flags

    def buf(a):  # OpenCL refuses zero-size buffers
        a = np.ascontiguousarray(a if a.size else np.zeros(8, a.dtype))
        return cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    bufs = [buf(a) for a in (pos, nrm, ids, mats, nodes, leaves)]
    stride = index.size
    out_buf = cl.Buffer(dc.context, mf.WRITE_ONLY, 3 * stride * np.dtype(dt).itemsize)
    st_buf = cl.Buffer(dc.context, mf.WRITE_ONLY, n_stats * n_tiles * 4)
    times["upload_s"] = time.perf_counter() - t0
    roots = list(tree.roots) + [0]
    launches = []  # (first tile, tiles, work-group size)
    for start in range(0, n_tiles, LAUNCH_TILES):
        count = min(LAUNCH_TILES, n_tiles - start)
        whole = count // LOCAL_SIZE * LOCAL_SIZE
        if whole:
            launches.append((start, whole, LOCAL_SIZE))
        if count > whole:  # the rest as one small group. Never let PoCL size a group itself:
            # each work-item holds MAX_CUT-entry private cut queues, and a large group
            # overflowed the worker thread's stack (a segfault on a 60x80 image).
            launches.append((start + whole, count - whole, count - whole))
    if progress is None:
        progress = len(launches) > 32 and sys.stderr.isatty()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_tiles, unit="tile", unit_scale=True, desc=desc)
    t0 = time.perf_counter()
    try:
        for first, n_items, group in launches:
            kernel(
                dc.queue,
                (n_items,),
                (group,),
                *bufs,
                np.int32(roots[0]),
                np.int32(roots[1]),
                np.int32(len(tree.roots)),
                np.int32(tree.first_directional_node),
                np.int32(tree.first_directional_leaf),
                dt(squared_distance_floor(lights.d_min, dt)),
                *args,
                dt(background[0]),
                dt(background[1]),
                dt(background[2]),
                np.int32(stride),
                np.int32(first),
                out_buf,
                st_buf,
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
    times.update(device=dc.describe(), options=opts, kernel=cfg.describe(), tile=(side, side))
    fg_per_tile = (ids.reshape(n_tiles, cfg.vec) >= 0).sum(axis=1)
    return img.reshape(h, w, 3), tile_stats, fg_per_tile, times


def run(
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
    stats,
    error_threshold,
    max_cut,
    criterion,
    strata,
    tree_seed,
):
    """Shade with Lightcuts; see :mod:`manylights.methods.lightcuts`."""
    check_choice("criterion", criterion, tuple(CRITERIA))
    if isinstance(strata, bool) or strata not in range(lighttree.MAX_STRATA + 1):
        raise ValueError(
            f"strata must be an integer in [0, {lighttree.MAX_STRATA}], got {strata!r}"
        )
    if not (isinstance(error_threshold, (int, float)) and 0 < error_threshold < 1):
        raise ValueError(f"error_threshold must be a number in (0, 1), got {error_threshold!r}")
    if isinstance(max_cut, bool) or not isinstance(max_cut, (int, np.integer)):
        raise ValueError(f"max_cut must be an integer in [1, {MAX_CUT}], got {max_cut!r}")
    if not 1 <= max_cut <= MAX_CUT:
        raise ValueError(f"max_cut must be an integer in [1, {MAX_CUT}], got {max_cut!r}")
    n_roots = int(lights.is_point.any()) + int((~lights.is_point).any())
    if max_cut < n_roots:
        raise ValueError(
            f"max_cut={max_cut} is less than {n_roots}, the number of light trees (point and "
            "directional lights have one each): use max_cut >= 2"
        )
    dt = np.float64 if precision == "float64" else np.float32
    img, tile_stats, fg, times = run_tiles(
        dc,
        gbuffer,
        lights,
        materials,
        ambient_light,
        background,
        precision=precision,
        specular=specular,
        progress=progress,
        kernel_file="lightcuts.cl",
        kernel_name="shade_lightcuts",
        options=(
            f"-DMAX_CUT={int(max_cut)}",
            f"-DCRITERION={CRITERIA[criterion]}",
            f"-DSTRATA={int(strata)}",
        ),
        strata=int(strata),
        args=(dt(error_threshold), np.int32(max_cut)),
        tree_seed=tree_seed,
        n_stats=4,
        desc="lightcuts",
    )
    if stats is not None:
        cut = tile_stats[:, 0]
        lit = fg > 0
        weights = fg[lit].astype(np.float64)
        n_fg = max(float(weights.sum()), 1.0)
        stats.update(times)
        stats.update(
            cut_mean=float((cut[lit] * weights).sum() / n_fg),
            cut_max=int(cut[lit].max()) if lit.any() else 0,
            cut_min=int(cut[lit].min()) if lit.any() else 0,
            unmet_fraction=float((tile_stats[lit, 3] * weights).sum() / n_fg),
            rekeys_mean=float(tile_stats[lit, 2].mean()) if lit.any() else 0.0,
            tiles=int(lit.sum()),
            max_cut=int(max_cut),
            error_threshold=float(error_threshold),
            criterion=criterion,
            strata=int(strata),
        )
    return img


register(
    Method(
        "lightcuts",
        run,
        options={
            "error_threshold": 0.02,
            "max_cut": 1000,
            "criterion": "hoeffding",
            "strata": 2,
            "tree_seed": 0,
        },
        exact=False,
        summary="Lightcuts: per-tile cuts of a light tree, error bound < threshold × estimate",
    )
)
