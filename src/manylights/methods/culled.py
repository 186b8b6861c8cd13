"""``"tiled"`` and ``"clustered"``: shade each pixel with only the lights that can reach it.

Tiled (Andersson 2009; Olsson & Assarsson 2011) groups pixels into screen tiles;
clustered (Olsson, Billeter & Assarsson 2012) splits each tile further into depth slices
(exponential in the distance to the eye), so a tile that spans a depth discontinuity
gets a tight list per slice. For every group ("list") a kernel (``kernels/cull.cl``)
collects the point lights whose influence sphere reaches the box bounding that list's
G-buffer positions — the axis-aligned box of the actual positions, which is as
conservative as the classical frustum × [min, max] depth test and tighter. The brute-force
kernel, built with ``LIGHT_LIST=1``, then sums each list over its pixels, with every
specialization of :mod:`manylights.kernel_config`.

Influence radius of a point light:

* ``"windowed"``: its ``radius`` (finite support): culling is exact, the image equals
  brute force within float32 rounding.
* ``"inverse_square"``: the distance beyond which it adds less than ``epsilon`` to any
  channel of any pixel: ``r = sqrt(max_c(I·C_c) · K / epsilon)``, with ``K`` the largest
  ``Cd_c + Cs_c`` of the materials in view (diffuse and lobe are both ≤ 1, attenuation
  ≤ 1/d²). ``epsilon`` must be given: the error is the user's choice, and
  ``stats["error_bound"]`` reports ``epsilon ×`` (most lights dropped at one pixel), an
  upper bound of the per-channel radiance lost at any pixel.
* ``"none"``: no fall-off, so no light can be culled: refused (use ``method="brute"``).

Directional lights reach every pixel and are never culled. Lists are built in two
passes (count, then fill), so they never overflow; ``stats`` reports their lengths.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .. import layout
from ..kernel_config import kernel_config, used_materials
from ..shading import LAUNCH_WORK, enqueue_shade
from ..shading_inputs import eye_relative_light_vectors
from . import Method, register

DEFAULT_TILE = 16  # tiled: measured best of 8/16/32 (demo scene, 320x240, 1e5 windowed lights)
DEFAULT_CLUSTER_TILE = 32  # clustered: measured best of 16/32/64 on the same scene
DEFAULT_SLICES = 16


@dataclass(frozen=True)
class PixelLists:
    """Foreground pixels grouped into lists, each padded to a multiple of ``vec``."""

    index: np.ndarray  # (stride,) flat pixel index per packed slot, -1 = padding
    workitem_list: np.ndarray  # (stride // vec,) int32 list of each work-item
    box: np.ndarray  # (n_lists, 6) float32 lo xyz, hi xyz (eye-relative, rounded outward)
    n_pixels: np.ndarray  # (n_lists,) foreground pixels per list


def group_pixels(gbuffer, *, tile_size: int, slices: int, vec: int) -> PixelLists:
    """Group foreground pixels by screen tile (and depth slice when ``slices > 1``)."""
    h, w = gbuffer.shape
    flat_ids = gbuffer.material_id.reshape(-1)
    fg = np.flatnonzero(flat_ids >= 0)
    rows, cols = np.divmod(fg, w)
    tiles_x = -(-w // tile_size)
    key = (rows // tile_size) * tiles_x + cols // tile_size
    x = gbuffer.position.reshape(-1, 3)[fg].astype(np.float64) - gbuffer.eye
    if slices > 1 and fg.size:
        depth = np.maximum(np.linalg.norm(x, axis=1), 1e-30)
        lo, hi = depth.min(), depth.max()
        span = np.log(hi / lo) if hi > lo else 1.0
        sl = np.clip((slices * np.log(depth / lo) / span).astype(np.int64), 0, slices - 1)
        key = key * slices + sl
    order = np.argsort(key, kind="stable")
    key, fg, x = key[order], fg[order], x[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if fg.size else np.zeros(0, int)
    counts = np.diff(np.r_[starts, fg.size])
    padded = -(-counts // vec) * vec
    pad_start = np.r_[0, np.cumsum(padded)[:-1]] if counts.size else np.zeros(0, int)
    index = np.full(int(padded.sum()), -1, dtype=np.int64)
    dest = np.repeat(pad_start - starts, counts) + np.arange(fg.size)
    index[dest] = fg
    workitem_list = np.repeat(np.arange(counts.size, dtype=np.int32), padded // vec)
    if counts.size:
        lo = np.minimum.reduceat(x, starts, axis=0)
        hi = np.maximum.reduceat(x, starts, axis=0)
    else:
        lo = hi = np.zeros((0, 3))
    # round outward so the float32 box still contains every float64 position
    box = np.c_[
        np.nextafter(lo.astype(np.float32), np.float32(-np.inf)),
        np.nextafter(hi.astype(np.float32), np.float32(np.inf)),
    ]
    return PixelLists(index, workitem_list, np.ascontiguousarray(box), counts)


def download_lists(dc, out_buf, comp_buf, lists: PixelLists, out: np.ndarray, *, compensated):
    """Copy the brute kernel's list-ordered output planes into ``out`` (``(h*w, 3)``), taking
    off the Kahan compensation when the build kept one (true sum = total - compensation)."""
    stride = lists.index.size
    planes = np.empty((3, stride), out.dtype)
    cl.enqueue_copy(dc.queue, planes, out_buf)
    if compensated:
        comp = np.empty_like(planes)
        cl.enqueue_copy(dc.queue, comp, comp_buf)
        planes = (planes.astype(np.float64) - comp).astype(out.dtype)
    valid = lists.index >= 0
    out[lists.index[valid]] = planes[:, valid].T


def influence_radii(lights, materials, gbuffer, epsilon) -> np.ndarray:
    """Radius beyond which each point light adds nothing (windowed) or < ``epsilon``."""
    pts = lights.is_point
    if lights.attenuation == "none":
        raise ValueError(
            "tiled/clustered culling needs lights whose influence ends, but attenuation='none'"
            " lights reach every pixel; use attenuation='windowed' or 'inverse_square' (with "
            "epsilon=...), or method='brute'"
        )
    if epsilon is not None and not (np.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon must be a finite number > 0, got {epsilon!r}")
    if lights.attenuation == "inverse_square" and epsilon is None:
        raise ValueError(
            "attenuation='inverse_square' lights never reach zero: give epsilon=..., the "
            "radiance below which a light is ignored (an error you choose; stats reports "
            "its bound), or use windowed lights or method='brute'"
        )
    radius = np.full(int(pts.sum()), np.inf)
    if lights.radius is not None:
        radius = lights.radius[pts].astype(np.float64)
    if epsilon is not None:
        used = used_materials(gbuffer)
        k = float(np.max(materials.diffuse[used] + materials.specular[used])) if used.size else 0
        peak = np.max(lights.radiance[pts], axis=1) * k
        radius = np.minimum(radius, np.sqrt(peak / epsilon))
    return radius


def _cull(dc, lists: PixelLists, centres: np.ndarray, radii: np.ndarray):
    """``(offsets, light_index)`` of every list, from ``kernels/cull.cl``."""
    n_lists = lists.box.shape[0]
    n = centres.shape[0]
    n_pad = max(16, -(-n // 16) * 16)
    planes = np.zeros((4, n_pad), np.float32)
    planes[3] = -1.0  # padding never hits
    planes[:3, :n] = centres.T
    # widen by a float32 ulp so rounding never drops a light that touches the box
    r = np.nextafter(np.minimum(radii, 1e30).astype(np.float32), np.float32(np.inf))
    planes[3, :n] = r.astype(np.float64) ** 2
    prog = dc.program("cull.cl", ())
    mf = cl.mem_flags
    ro = mf.READ_ONLY | mf.COPY_HOST_PTR
    box_buf = cl.Buffer(dc.context, ro, hostbuf=lists.box)
    light_bufs = [cl.Buffer(dc.context, ro, hostbuf=np.ascontiguousarray(p)) for p in planes]
    counts = np.zeros(max(n_lists, 1), np.int32)
    counts_buf = cl.Buffer(dc.context, mf.WRITE_ONLY, counts.nbytes)
    cl.Kernel(prog, "count_lights")(
        dc.queue, (n_lists,), None, box_buf, *light_bufs, np.int32(n_pad // 16), counts_buf
    )
    cl.enqueue_copy(dc.queue, counts, counts_buf)
    offsets = np.zeros(n_lists + 1, np.int64)
    np.cumsum(counts[:n_lists], out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise ValueError(
            f"light lists would hold {offsets[-1]} entries (> 2^31): use a smaller "
            "tile_size, more slices, a larger epsilon, or method='brute'"
        )
    offsets = offsets.astype(np.int32)
    index = np.zeros(max(int(offsets[-1]), 1), np.int32)
    first_count = np.ascontiguousarray(np.c_[offsets[:-1], counts[:n_lists]])  # brute.cl
    if first_count.size == 0:  # (OpenCL refuses zero-size buffers)
        first_count = np.zeros((1, 2), np.int32)
    off_buf = cl.Buffer(dc.context, ro, hostbuf=first_count)
    index_buf = cl.Buffer(dc.context, mf.READ_WRITE, index.nbytes)
    cl.Kernel(prog, "fill_lights")(
        dc.queue,
        (n_lists,),
        None,
        box_buf,
        *light_bufs,
        np.int32(n_pad // 16),
        off_buf,
        index_buf,
    )
    return offsets, off_buf, index_buf


def _check_int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")
    return int(value)


def _run(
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
    tile_size,
    epsilon,
    slices,
):
    tile_size = _check_int("tile_size", tile_size, 1, 4096)
    slices = _check_int("slices", slices, 1, 1024)
    t_start = time.perf_counter()
    radii = influence_radii(lights, materials, gbuffer, epsilon)
    if not gbuffer.foreground.any():  # nothing to light: no lists, no kernels
        if stats is not None:
            stats.update(
                cull_s=0.0,
                shade_s=0.0,
                device=dc.describe(),
                lists=0,
                mean_lights_per_pixel=0.0,
                max_list_length=0,
                list_overflow=0,
                pixel_light_evaluations=0,
                error_bound=0.0,
            )
        dt = np.dtype(precision).type
        return np.broadcast_to(background.astype(dt), gbuffer.shape + (3,)).copy()
    cfg = dataclasses.replace(
        kernel_config(gbuffer, lights, materials, precision=precision, specular=specular),
        light_list=True,
    )
    dt = cfg.dtype
    kernel = cl.Kernel(dc.program("brute.cl", cfg.options()), "shade_brute")
    lists = group_pixels(gbuffer, tile_size=tile_size, slices=slices, vec=cfg.vec)
    centres = eye_relative_light_vectors(lights, gbuffer.eye)[lights.is_point]
    offsets, off_buf, index_buf = _cull(dc, lists, centres, radii)
    t_cull = time.perf_counter() - t_start
    h, w = gbuffer.shape
    out = np.empty((h * w, 3), dt)
    out[:] = background.astype(dt)
    n_items = lists.workitem_list.size
    lengths = np.diff(offsets)
    if n_items:
        packed = layout.pack_lights(lights, gbuffer.eye, dt)
        mats = layout.pack_materials(materials, ambient_light, dt)
        pix = layout.pack_pixel_selection(gbuffer, lists.index, dt)
        mf = cl.mem_flags
        ro = mf.READ_ONLY | mf.COPY_HOST_PTR

        def buf(a):  # OpenCL refuses zero-size buffers
            return cl.Buffer(dc.context, ro, hostbuf=a if a.size else np.zeros(8, a.dtype))

        pixel_bufs = [buf(pix.position), buf(pix.normal), buf(pix.material_id)]
        out_buf = cl.Buffer(dc.context, mf.READ_WRITE, 3 * pix.stride * dt().itemsize)
        comp_buf = cl.Buffer(dc.context, mf.READ_WRITE, 3 * pix.stride * dt().itemsize)
        lists_bufs = [index_buf, off_buf, buf(lists.workitem_list)]
        n_dir = len(packed.directional)
        # launches over work-item ranges of about LAUNCH_WORK pixel-lights each
        work = (lengths[lists.workitem_list] + n_dir).astype(np.int64) * cfg.vec
        cuts = np.searchsorted(
            np.cumsum(work), np.arange(1, 1 + work.sum() // LAUNCH_WORK) * LAUNCH_WORK
        )
        bounds = np.unique(np.r_[0, cuts, n_items])
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=int(work.sum()), unit="px·light", unit_scale=True, desc="shade")
        t0 = time.perf_counter()
        try:
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                enqueue_shade(
                    dc,
                    kernel,
                    int(b - a),
                    dt,
                    pixel_bufs,
                    buf(mats),
                    buf(packed.point),
                    buf(packed.directional),
                    (0, 0, 0, n_dir),
                    lights.d_min,
                    background,
                    accumulate=False,
                    stride=pix.stride,
                    out=out_buf,
                    comp=comp_buf,
                    lists=lists_bufs,
                    offset=int(a),
                )
                if bar is not None:
                    dc.queue.finish()
                    bar.update(int(work[a:b].sum()))
            dc.queue.finish()
        finally:
            if bar is not None:
                bar.close()
        t_shade = time.perf_counter() - t0
        download_lists(dc, out_buf, comp_buf, lists, out, compensated=cfg.compensated)
    else:
        t_shade = 0.0
    if stats is not None:
        per_pixel = np.repeat(lengths, lists.n_pixels) if lengths.size else np.zeros(1)
        max_dropped = int(lights.is_point.sum() - per_pixel.min()) if per_pixel.size else 0
        stats.update(
            cull_s=t_cull,
            shade_s=t_shade,
            device=dc.describe(),
            kernel=cfg.describe(),
            options=cfg.options(),
            lists=int(lengths.size),
            mean_lights_per_pixel=float(per_pixel.mean()) + len(lights) - lights.is_point.sum(),
            max_list_length=int(lengths.max()) if lengths.size else 0,
            list_overflow=0,  # two-pass lists never overflow
            pixel_light_evaluations=int((lengths * lists.n_pixels).sum()),
            error_bound=0.0 if epsilon is None else float(epsilon) * max_dropped,
        )
    return out.reshape(h, w, 3)


def _run_tiled(dc, *args, tile_size, epsilon, **kw):
    return _run(dc, *args, tile_size=tile_size, epsilon=epsilon, slices=1, **kw)


register(
    Method(
        "tiled",
        _run_tiled,
        {"tile_size": DEFAULT_TILE, "epsilon": None},
        summary="screen tiles, per-tile light lists",
    )
)
register(
    Method(
        "clustered",
        _run,
        {"tile_size": DEFAULT_CLUSTER_TILE, "epsilon": None, "slices": DEFAULT_SLICES},
        summary="tiles × exponential depth slices, per-cluster light lists",
    )
)
