"""``"tiled"`` and ``"clustered"``: shade each pixel with only the lights that can reach it.

Tiled (Andersson 2009; Olsson & Assarsson 2011) groups pixels into screen tiles;
clustered (Olsson, Billeter & Assarsson 2012) splits each tile further into depth slices
(exponential in the distance to the eye), so a tile that spans a depth discontinuity
gets a tight list per slice. For every group ("list") a kernel (``kernels/cull.cl``)
collects the point lights whose influence sphere reaches the box bounding that list's
G-buffer positions — the axis-aligned box of the actual positions, which is as
conservative as the classical frustum × [min, max] depth test and tighter. The brute-force
kernel, built with ``LIGHT_LIST=1``, then sums each list over its pixels, with every
specialization of :mod:`manylights.device.kernel_config` (``specialize=`` and ``compensated=``
apply as for ``method="brute"``).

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

import numpy as np
import pyopencl as cl

from ..device import layout
from ..device.buffers import output_planes, read_only
from ..device.kernel_config import used_materials, with_position_split
from ..device.kernel_interface import COUNT_LIGHTS, FILL_LIGHTS, SHADE_BRUTE
from ..progress import progress_bar
from ..shading_inputs import eye_relative_light_vectors
from .brute import KERNEL_OPTION_TYPES, enqueue_shade, group_size
from .option_types import Integer, Real
from .pixel_lists import PixelLists, download_lists, group_pixels, padded_to_groups
from .protocol import Method, Preset, Shaded, ShadeRequest, register

DEFAULT_TILE = 16  # tiled: measured best of 8/16/32 (demo scene, 320x240, 1e5 windowed lights)
DEFAULT_CLUSTER_TILE = 32  # clustered: measured best of 16/32/64 on the same scene
DEFAULT_SLICES = 16
#: Padding lists' boxes (``lo = FAR``, ``hi = -FAR``): squared distance ~3·FAR², finite in
#: float32, so only lights of radius >~ 1.7e18 reach them (their entries are discarded).
PAD_BOX_FAR = 1e18


def influence_radii(lights, materials, gbuffer, epsilon) -> np.ndarray:
    """Radius beyond which each point light adds nothing (windowed) or < ``epsilon``."""
    pts = lights.is_point
    if lights.attenuation == "none":
        raise ValueError(
            "tiled/clustered culling needs lights whose influence ends, but attenuation='none'"
            " lights reach every pixel; use attenuation='windowed' or 'inverse_square' (with "
            "epsilon=...), or method='brute'"
        )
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
    """``(offsets, light_index)`` of every list, from ``kernels/cull.cl``.

    The kernels run over whole work-groups (:func:`.brute.group_size`): padding lists
    (boxes out of reach, after the real ones) are counted and filled too, and left out of
    the offsets returned."""
    n_lists = lists.box.shape[0]
    group = group_size(n_lists, dc.device.max_compute_units)
    n_groups = max(1, -(-n_lists // group)) * group
    box = np.empty((n_groups, 6), np.float32)
    box[:n_lists] = lists.box
    box[n_lists:, :3], box[n_lists:, 3:] = PAD_BOX_FAR, -PAD_BOX_FAR
    n = centres.shape[0]
    n_pad = max(16, -(-n // 16) * 16)
    planes = np.zeros((4, n_pad), np.float32)
    planes[3] = -1.0  # padding never hits
    planes[:3, :n] = centres.T
    # widen by a float32 ulp so rounding never drops a light that touches the box
    r = np.nextafter(np.minimum(radii, 1e30).astype(np.float32), np.float32(np.inf))
    planes[3, :n] = r.astype(np.float64) ** 2
    inputs = dict(
        box=read_only(dc, box),
        light_x=read_only(dc, planes[0]),
        light_y=read_only(dc, planes[1]),
        light_z=read_only(dc, planes[2]),
        light_r2=read_only(dc, planes[3]),
        n_blocks=n_pad // 16,
    )
    counts = np.zeros(n_groups, np.int32)
    counts_buf = cl.Buffer(dc.context, cl.mem_flags.WRITE_ONLY, counts.nbytes)
    count = COUNT_LIGHTS.build(dc, ())
    COUNT_LIGHTS.launch(dc.queue, count, (n_groups,), (group,), **inputs, counts=counts_buf)
    cl.enqueue_copy(dc.queue, counts, counts_buf)
    offsets = np.zeros(n_groups + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise ValueError(
            f"light lists would hold {offsets[n_lists]} entries (> 2^31): use a smaller "
            "tile_size, more slices, a larger epsilon, or method='brute'"
        )
    offsets = offsets.astype(np.int32)
    index = np.zeros(max(int(offsets[-1]), 1), np.int32)
    off_buf = read_only(dc, np.c_[offsets[:-1], counts])  # (first, count): brute.cl
    index_buf = cl.Buffer(dc.context, cl.mem_flags.READ_WRITE, index.nbytes)
    fill = FILL_LIGHTS.build(dc, ())
    FILL_LIGHTS.launch(
        dc.queue, fill, (n_groups,), (group,), **inputs, offsets=off_buf, light_index=index_buf
    )
    return offsets[: n_lists + 1], off_buf, index_buf


def _run(request: ShadeRequest, *, tile_size, epsilon, slices, specialize, compensated):
    dc, gbuffer, lights = request.device, request.gbuffer, request.lights
    t_start = time.perf_counter()
    radii = influence_radii(lights, request.materials, gbuffer, epsilon)
    cfg = dataclasses.replace(
        request.kernel_config(specialize=specialize, compensated=compensated), light_list=True
    )
    if specialize:  # as brute force: split positions where rounding them would show
        cfg = with_position_split(cfg, gbuffer, lights)
    described = {"kernel": cfg.describe(), "options": cfg.options()}
    if not gbuffer.foreground.any():  # nothing to light: no lists, no kernels
        stats = dict(
            cull_s=0.0,
            shade_s=0.0,
            lists=0,
            mean_lights_per_pixel=0.0,
            max_list_length=0,
            list_overflow=0,
            pixel_light_evaluations=0,
            error_bound=0.0,
            **described,
        )
        return Shaded(request.background_image(), stats)
    dt = cfg.dtype
    kernel = SHADE_BRUTE.build(dc, cfg.options())
    lists = group_pixels(gbuffer, tile_size=tile_size, slices=slices, vec=cfg.vec)
    centres = eye_relative_light_vectors(lights, gbuffer.eye)[lights.is_point]
    offsets, off_buf, index_buf = _cull(dc, lists, centres, radii)
    t_cull = time.perf_counter() - t_start
    h, w = gbuffer.shape
    out = np.empty((h * w, 3), dt)
    out[:] = request.background.astype(dt)
    n_items = lists.workitem_list.size
    lengths = np.diff(offsets)
    if n_items:
        split = cfg.position_split
        packed = layout.pack_lights(lights, gbuffer.eye, dt, split=split)
        mats = layout.pack_materials(request.materials, request.ambient_light, dt)
        group = group_size(n_items, dc.device.max_compute_units)
        groups = padded_to_groups(lists, cfg.vec, group)
        pix = layout.pack_pixel_selection(gbuffer, groups.index, dt, split=split)
        pixel_bufs = [read_only(dc, a) for a in (pix.position, pix.normal, pix.material_id)]
        out_buf, comp_buf = output_planes(dc, pix.stride, dt)
        record_bufs = dict(
            materials=read_only(dc, mats),
            lights=read_only(
                dc, packed.records, f"the light set ({len(lights):,} lights)", per_light=True
            ),
            light_ranges=read_only(dc, packed.ranges),  # (point lights: from the lists)
        )
        list_bufs = dict(
            light_index=index_buf,
            list_offsets=off_buf,
            workitem_list=read_only(dc, groups.workitem_list),
        )
        n_dir = len(packed.records) - len(packed.of_kind(layout.LIGHT_KIND_POINT))
        # launches over work-item ranges of about launch_work pixel-lights each, cut at
        # whole work-groups (the padding work-items cost nothing)
        per_launch = request.launch_work
        work = (lengths[lists.workitem_list] + n_dir).astype(np.int64) * cfg.vec
        work = np.r_[work, np.zeros(groups.workitem_list.size - n_items, np.int64)]
        cuts = np.searchsorted(
            np.cumsum(work), np.arange(1, 1 + work.sum() // per_launch) * per_launch
        )
        bounds = np.unique(np.r_[0, -(-cuts // group) * group, groups.workitem_list.size])
        bar = progress_bar(
            request.progress,
            int(work.sum()),
            long=bool(work.sum() > 20 * per_launch),
            unit="px·light",
            desc="shade",
        )
        t0 = time.perf_counter()
        try:
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                enqueue_shade(
                    dc,
                    kernel,
                    int(b - a),
                    dt,
                    pixels=(pixel_bufs, pix.stride),
                    d_min=lights.d_min,
                    background=request.background,
                    accumulate=False,
                    offset=int(a),
                    local_size=(group,),
                    out=out_buf,
                    comp=comp_buf,
                    **record_bufs,
                    **list_bufs,
                )
                dc.queue.finish()  # one launch in flight: Ctrl-C is seen between launches
                if bar is not None:
                    bar.update(int(work[a:b].sum()))
            dc.queue.finish()
        finally:
            if bar is not None:
                bar.close()
        t_shade = time.perf_counter() - t0
        download_lists(dc, out_buf, comp_buf, groups, out, compensated=cfg.compensated)
    else:
        t_shade = 0.0
    per_pixel = np.repeat(lengths, lists.n_pixels) if lengths.size else np.zeros(1)
    max_dropped = int(lights.is_point.sum() - per_pixel.min()) if per_pixel.size else 0
    stats = dict(
        cull_s=t_cull,
        shade_s=t_shade,
        lists=int(lengths.size),
        mean_lights_per_pixel=float(per_pixel.mean()) + len(lights) - lights.is_point.sum(),
        max_list_length=int(lengths.max()) if lengths.size else 0,
        list_overflow=0,  # two-pass lists never overflow
        pixel_light_evaluations=int((lengths * lists.n_pixels).sum()),
        error_bound=0.0 if epsilon is None else float(epsilon) * max_dropped,
        **described,
    )
    return Shaded(out.reshape(h, w, 3), stats)


def _run_tiled(request: ShadeRequest, **options):
    return _run(request, slices=1, **options)


#: ``stats`` keys of both methods.
STATS = {
    "cull_s": "seconds grouping pixels and building the light lists",
    "lists": "light lists (tiles, or tile × depth-slice clusters, with foreground)",
    "mean_lights_per_pixel": "lights summed per foreground pixel (directional included)",
    "max_list_length": "point lights in the longest list",
    "list_overflow": "lists cut short (always 0: lists are counted, then filled)",
    "pixel_light_evaluations": "point-light evaluations over all foreground pixels",
    "error_bound": "bound of the radiance lost per channel at any pixel (0 without epsilon)",
}
#: Options both methods share with brute force (they run its kernel over the lists).
KERNEL_OPTIONS = {"specialize": True, "compensated": True}


def _presets(epsilons_rel, epsilons_abs) -> tuple[Preset, ...]:
    """auto: relative epsilons (inverse-square lights; windowed ones are exact without
    one; no fall-off, nothing to cull; 1e-3 left out: 17–60 % rel-RMSE measured on the
    families, never within a target auto is asked for); bench: absolute ones (the
    benchmark scenes' pixels are ~0.05 on average whatever the light count, so at 1e4
    lights epsilon=1e-3 culls nearly everything: rel-RMSE ~0.5); stability: one small
    epsilon."""
    return (
        *(
            Preset(
                {"epsilon": e},
                ("auto",),
                attenuations=("inverse_square",),
                relative=("epsilon",),
            )
            for e in epsilons_rel
        ),
        Preset({}, ("auto",), attenuations=("windowed",)),
        *(Preset({"epsilon": e}, ("bench",)) for e in epsilons_abs),
        Preset({"epsilon": STABILITY_EPSILON}, ("stability",), label=f"ε={STABILITY_EPSILON:g}"),
    )


#: Types of the options of tiled (all but ``slices``) and clustered.
OPTION_TYPES = {
    "tile_size": Integer(1, 4096),
    "epsilon": Real(0, optional=True),
    "slices": Integer(1, 1024),
    **KERNEL_OPTION_TYPES,
}

#: ``epsilon`` (absolute radiance) of the stability suite's extra column.
STABILITY_EPSILON = 1e-6

register(
    Method(
        "tiled",
        _run_tiled,
        {"tile_size": DEFAULT_TILE, "epsilon": None, **KERNEL_OPTIONS},
        option_types={k: v for k, v in OPTION_TYPES.items() if k != "slices"},
        summary="screen tiles, per-tile light lists",
        stats=STATS,
        radiance_options=("epsilon",),
        radiance_stats=("error_bound",),
        presets=_presets((1e-4, 1e-5), (1e-4, 1e-3, 1e-5)),
    )
)
register(
    Method(
        "clustered",
        _run,
        {
            "tile_size": DEFAULT_CLUSTER_TILE,
            "epsilon": None,
            "slices": DEFAULT_SLICES,
            **KERNEL_OPTIONS,
        },
        option_types=OPTION_TYPES,
        summary="tiles × exponential depth slices, per-cluster light lists",
        stats=STATS,
        radiance_options=("epsilon",),
        radiance_stats=("error_bound",),
        presets=_presets((1e-4, 1e-5), (1e-4, 1e-3, 1e-5)),
    )
)
