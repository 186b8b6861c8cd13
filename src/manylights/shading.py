"""``manylights.shade``: the lighting sum on an OpenCL device."""

from __future__ import annotations

import sys
import time

import numpy as np
import pyopencl as cl

from . import layout
from .conventions import METHODS, PRECISIONS, SPECULARS, check_choice
from .kernel_config import KernelConfig, kernel_config
from .records import GBuffer, Lights, Materials
from .runtime import DeviceContext, get_context, max_buffer_bytes
from .shading_inputs import check_shade_args, squared_distance_floor

#: Pixel-light evaluations per kernel launch: ~0.1–0.5 s on 2 CPU cores, so a long
#: shade shows progress and stops promptly on Ctrl-C.
LAUNCH_WORK = 1 << 27
#: Pixels per device-side tile; bounds device memory (~48 bytes per pixel in float32).
PIXEL_TILE = 1 << 22


def _launches(n_point: int, n_dir: int, n_pix: int, max_per_launch: int):
    """Light ranges ``(first_point, n_point, first_dir, n_dir)`` of one launch each."""
    per = min(max(64, LAUNCH_WORK // max(1, n_pix)), max_per_launch)
    out = [(s, min(per, n_point - s), 0, 0) for s in range(0, n_point, per)]
    out += [(0, 0, s, min(per, n_dir - s)) for s in range(0, n_dir, per)]
    return out or [(0, 0, 0, 0)]


def shade(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    ambient_light=(0, 0, 0),
    method: str = "brute",
    precision: str = "float32",
    specular: str = "blinn-phong",
    background=(0, 0, 0),
    device=None,
    progress: bool | None = None,
    stats: dict | None = None,
    specialize: bool = True,
    compensated: bool = True,
    **method_options,
) -> np.ndarray:
    """Shade a G-buffer with OpenCL kernels.

    Parameters
    ----------
    gbuffer, lights, materials
        The scene (see :class:`GBuffer`, :class:`Lights`, :class:`Materials`).
    ambient_light : (3,) array_like
        ``A`` in the model (:mod:`manylights.conventions`).
    method : {"brute"}
        Every light for every pixel.
    precision : {"float32", "float64"}
        Kernel arithmetic; float64 needs a device with fp64.
    specular : {"blinn-phong", "phong", "none"}
    background : (3,) array_like
        Colour of pixels with ``material_id < 0``.
    device : None, str or pyopencl.Device
        See :func:`manylights.runtime.choose_device` (``PYOPENCL_CTX`` is honoured).
    progress : bool, optional
        Show a progress bar; default: only for long renders on a terminal.
    stats : dict, optional
        Filled with ``upload_s``, ``shade_s``, ``download_s``, ``build_s``, ``device``,
        ``launches``, ``kernel`` (the build's description) and ``options``.
    specialize : bool
        Build a kernel with only what this scene uses (light kinds, specular or not,
        a constant shininess as squarings); ``False`` runs the general kernel.
    compensated : bool
        Kahan-compensated sums over light blocks and launches (float32 error independent
        of the light count); ``False`` sums naively (for comparison).
    **method_options
        Options of an approximate ``method`` (see :mod:`manylights.methods`); unknown
        names raise ``TypeError`` listing the valid ones.

    Returns
    -------
    (H, W, 3) linear radiance, float32 (float64 with ``precision="float64"``).

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> gb = ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=(0, 0, 1))
    >>> lights = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]], attenuation="inverse_square")
    >>> mats = ml.Materials([[0, 0, 0]], [[0.5, 0.5, 0.5]], [[0, 0, 0]], [1])
    >>> ml.shade(gb, lights, mats)[0, 0]
    array([0.125, 0.125, 0.125], dtype=float32)
    """
    check_choice("method", method, METHODS)
    check_choice("precision", precision, PRECISIONS)
    check_choice("specular", specular, SPECULARS)
    if stats is not None and not isinstance(stats, dict):
        raise TypeError(f"stats must be a dict (it is filled in), got {type(stats).__name__}")
    ambient_light, background = check_shade_args(
        gbuffer, lights, materials, ambient_light, background
    )
    layout.to_precision("background", background, np.dtype(precision).type)
    dc = get_context(device)
    if precision == "float64" and not dc.has_fp64:
        raise ValueError(
            f"precision='float64' needs fp64, which {dc.describe()} lacks; use precision='float32'"
        )
    if method != "brute":
        from . import methods

        m = methods.get(method)
        opts = methods.resolve_options(m, method_options)
        return m.run(
            dc,
            gbuffer,
            lights,
            materials,
            ambient_light,
            background,
            precision=precision,
            specular=specular,
            progress=progress,
            stats=stats,
            **opts,
        )
    if method_options:
        raise TypeError(
            f"method='brute' takes no option {', '.join(map(repr, sorted(method_options)))}"
        )
    cfg = kernel_config(
        gbuffer,
        lights,
        materials,
        precision=precision,
        specular=specular,
        specialize=specialize,
        compensated=compensated,
    )
    return _BruteForce(dc, cfg).run(
        gbuffer, lights, materials, ambient_light, background, progress=progress, stats=stats
    )


def enqueue_shade(
    dc,
    kernel,
    n_items,
    dtype,
    pixel_bufs,
    mat_buf,
    point_buf,
    dir_buf,
    light_range,
    d_min,
    background,
    *,
    accumulate,
    stride,
    out,
    comp,
    lists,
    offset=None,
    local_size=None,
):
    """Enqueue one ``shade_brute`` launch over work-items ``[offset, offset + n_items)``.

    ``light_range`` is ``(first_point, n_point, first_dir, n_dir)``; ``lists`` the three
    buffers ``(light_index, list_offsets, workitem_list)`` of a LIGHT_LIST build (dummies
    otherwise).
    """
    fp, npt, fd, nd = light_range
    kernel(
        dc.queue,
        (n_items,),
        local_size,
        *pixel_bufs,
        mat_buf,
        point_buf,
        np.int32(fp),
        np.int32(npt),
        dir_buf,
        np.int32(fd),
        np.int32(nd),
        dtype(squared_distance_floor(d_min, dtype)),
        dtype(background[0]),
        dtype(background[1]),
        dtype(background[2]),
        np.int32(accumulate),
        np.int32(stride),
        out,
        comp,
        *lists,
        global_offset=None if offset is None else (offset,),
    )


class _BruteForce:
    def __init__(self, dc: DeviceContext, cfg: KernelConfig) -> None:
        self.dc, self.cfg = dc, cfg

    def run(self, gbuffer, lights, materials, ambient_light, background, *, progress, stats):
        dc, cfg, dt = self.dc, self.cfg, self.cfg.dtype
        t0 = time.perf_counter()
        kernel = cl.Kernel(dc.program("brute.cl", cfg.options()), "shade_brute")
        t_build = time.perf_counter() - t0
        mf = cl.mem_flags
        packed = layout.pack_lights(lights, gbuffer.eye, dt)
        mats = layout.pack_materials(materials, ambient_light, dt)

        def const_buf(a):  # OpenCL refuses zero-size buffers: keep one dummy record
            a = a if a.size else np.zeros(layout.LIGHT_STRIDE, dt)
            return cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

        # Device buffers are bounded: lights too many for one buffer go up per launch, and
        # pixel tiles keep each (3, tile) plane within one buffer.
        limit = max_buffer_bytes(dc)
        record = layout.LIGHT_STRIDE * dt().itemsize
        split_lights = max(packed.point.nbytes, packed.directional.nbytes) > limit
        max_per_launch = max(1, limit // record)
        t_up = t_shade = t_down = 0.0
        t0 = time.perf_counter()
        mat_buf = const_buf(mats)
        if not split_lights:
            point_buf, dir_buf = const_buf(packed.point), const_buf(packed.directional)
        no_lists = [const_buf(np.zeros(1, np.int32))] * 3  # LIGHT_LIST=0 ignores them
        t_up += time.perf_counter() - t0
        h, w = gbuffer.shape
        n_total = h * w
        tile_px = max(cfg.vec, min(PIXEL_TILE, limit // (3 * dt().itemsize)) // cfg.vec * cfg.vec)
        out = np.empty((n_total, 3), dtype=dt)
        tiles = [(s, min(s + tile_px, n_total)) for s in range(0, n_total, tile_px)]
        n_pt, n_dir = len(packed.point), len(packed.directional)
        plan = [(t, _launches(n_pt, n_dir, t[1] - t[0], max_per_launch)) for t in tiles]
        n_launches = sum(len(p) for _, p in plan)
        work = n_total * len(lights)
        if progress is None:
            progress = work > 20 * LAUNCH_WORK and sys.stderr.isatty()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=work, unit="px·light", unit_scale=True, desc="shade")
        try:
            for (start, stop), launches in plan:
                t0 = time.perf_counter()
                pix = layout.pack_pixels(gbuffer, start, stop, cfg.vec, dt)
                bufs = [
                    cl.Buffer(dc.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)
                    for a in (pix.position, pix.normal, pix.material_id)
                ]
                out_buf = cl.Buffer(dc.context, mf.READ_WRITE, 3 * pix.stride * dt().itemsize)
                comp_buf = cl.Buffer(dc.context, mf.READ_WRITE, 3 * pix.stride * dt().itemsize)
                dc.queue.finish()
                t_up += time.perf_counter() - t0
                t0 = time.perf_counter()
                for k, (fp, np_, fd, nd) in enumerate(launches):
                    if split_lights:  # this launch's lights in buffers of their own
                        p_buf = const_buf(packed.point[fp : fp + np_])
                        d_buf = const_buf(packed.directional[fd : fd + nd])
                        light_range = (0, np_, 0, nd)
                    else:
                        p_buf, d_buf, light_range = point_buf, dir_buf, (fp, np_, fd, nd)
                    enqueue_shade(
                        dc,
                        kernel,
                        pix.stride // cfg.vec,
                        dt,
                        bufs,
                        mat_buf,
                        p_buf,
                        d_buf,
                        light_range,
                        lights.d_min,
                        background,
                        accumulate=k > 0,
                        stride=pix.stride,
                        out=out_buf,
                        comp=comp_buf,
                        lists=no_lists,
                    )
                    if bar is not None:
                        dc.queue.finish()
                        bar.update((stop - start) * (np_ + nd))
                dc.queue.finish()
                t_shade += time.perf_counter() - t0
                t0 = time.perf_counter()
                planes = np.empty((3, pix.stride), dtype=dt)
                cl.enqueue_copy(dc.queue, planes, out_buf)
                if cfg.compensated:
                    comp = np.empty_like(planes)  # Kahan: true sum = total - compensation
                    cl.enqueue_copy(dc.queue, comp, comp_buf)
                    planes = (planes.astype(np.float64) - comp).astype(dt)
                out[start:stop] = layout.unpack_planes(planes, stop - start)
                t_down += time.perf_counter() - t0
        finally:
            if bar is not None:
                bar.close()
            dc.queue.finish()
        if stats is not None:
            stats.update(
                build_s=t_build,
                upload_s=t_up,
                shade_s=t_shade,
                download_s=t_down,
                device=dc.describe(),
                launches=n_launches,
                options=cfg.options(),
                kernel=cfg.describe(),
            )
        return out.reshape(h, w, 3)
