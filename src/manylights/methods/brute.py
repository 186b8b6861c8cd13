"""``method="brute"``: every light for every pixel (``kernels/brute.cl``).

The kernel is built for what the scene uses (:mod:`manylights.device.kernel_config`:
light kinds, specular or not, shininess as squarings, float32 positions split into high +
low parts where their rounding would show, ``needs_position_split``); ``specialize=False``
runs the general build, ``compensated=False`` sums naively instead of Kahan-compensated blocks.
Device buffers are bounded: pixels go up in tiles of at most ``request.pixel_tile``, lights
too many for one buffer go up per launch, and each launch does about
``request.launch_work`` pixel-light evaluations (progress and Ctrl-C granularity).

:func:`enqueue_shade` is the one launch of ``shade_brute``; the light-list methods
(:mod:`.light_lists`, :mod:`.shared_cuts`) use it too.
"""

from __future__ import annotations

import time
import weakref

import numpy as np

from ..device import layout
from ..device.buffers import download_planes, output_planes, read_only
from ..device.kernel_config import with_position_split
from ..device.kernel_interface import SHADE_BRUTE
from ..device.runtime import max_buffer_bytes
from ..progress import progress_bar
from ..shading_inputs import squared_distance_floor
from .option_types import Flag
from .protocol import Method, Preset, Shaded, ShadeRequest, register

#: Work-items per work-group of ``shade_brute`` launches (here and in :mod:`.light_lists`),
#: launches padded to whole groups: with ``local_size=None`` PoCL chose a size from each
#: launch's length and compiled a work-group function per image size (seconds each, cold).
GROUP = 16


def group_size(n_items: int, compute_units: int) -> int:
    """Work-group size of a launch over ``n_items`` work-items (padded to a multiple of
    it) on a device of ``compute_units``: :data:`GROUP`, or 1 for a single work-item
    (PoCL's one-item build is the cheapest, measured 0.05-0.25 s less per kernel cold; many
    scenes of the tests are one pixel) and for launches of fewer groups of GROUP than
    compute units, which would leave some idle (auto's 256 truth pixels of a 1e6-light
    scene, 16 work-items, ran on one of 2 cores: 0.78 s; 0.40 s in groups of 1)."""
    return 1 if n_items <= 1 or -(-n_items // GROUP) < compute_units else GROUP


def plan_launches(ranges: np.ndarray, n_pix: int, max_per_launch: int, launch_work: int):
    """The ``light_ranges`` of each launch: one kind's lights ``[first, first + count)``
    each, about ``launch_work`` pixel-lights per launch (one launch when there are none)."""
    per = min(max(64, launch_work // max(1, n_pix)), max_per_launch)
    out = []
    for kind, (first, count) in enumerate(ranges):
        for s in range(0, int(count), per):
            r = np.zeros((layout.LIGHT_KINDS, 2), np.int32)
            r[kind] = first + s, min(per, count - s)
            out.append(r)
    return out or [np.zeros((layout.LIGHT_KINDS, 2), np.int32)]


def enqueue_shade(
    dc,
    kernel,
    n_items: int,
    dtype,
    *,
    pixels,
    d_min: float,
    background,
    accumulate: bool,
    offset: int | None = None,
    local_size=None,
    **buffers,
) -> None:
    """Enqueue one ``shade_brute`` launch over work-items ``[offset, offset + n_items)``.

    ``pixels`` is the packed pixels' ``(position, normal, material_id)`` buffers and their
    stride; ``buffers`` the kernel's buffer arguments by name (``materials``, ``lights``
    sorted by kind, ``light_ranges`` of this launch, ``out``, ``comp`` and, for LIGHT_LIST
    builds, ``light_index``, ``list_offsets``, ``workitem_list``).
    """
    (position, normal, material_id), stride = pixels
    SHADE_BRUTE.launch(
        dc.queue,
        kernel,
        (n_items,),
        local_size,
        dtype=dtype,
        global_offset=None if offset is None else (offset,),
        position=position,
        normal=normal,
        material_id=material_id,
        d_min2=squared_distance_floor(d_min, dtype),
        bg_r=background[0],
        bg_g=background[1],
        bg_b=background[2],
        accumulate=int(accumulate),
        plane_stride=stride,
        **buffers,
    )


#: The last packed records of each light set (:func:`packed_lights`).
PACKED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def packed_lights(lights, eye, dtype, *, split: bool) -> layout.PackedLights:
    """:func:`~manylights.device.layout.pack_lights`, kept for the last ``(eye, dtype,
    split)`` of each light set while it lives (auto's truth pixels come in stages, each a
    brute-force call with the same lights: packing 1e6 lights took 0.3 s each time)."""
    key = (tuple(np.asarray(eye, np.float64).tolist()), np.dtype(dtype).name, bool(split))
    kept = PACKED.get(lights)
    if kept is None or kept[0] != key:
        kept = (key, layout.pack_lights(lights, eye, dtype, split=split))
        PACKED[lights] = kept
    return kept[1]


def run(request: ShadeRequest, *, specialize: bool, compensated: bool) -> Shaded:
    """Shade every pixel with every light; see :mod:`manylights.methods.brute`."""
    dc, gbuffer, lights = request.device, request.gbuffer, request.lights
    cfg = request.kernel_config(specialize=specialize, compensated=compensated)
    if specialize:
        cfg = with_position_split(cfg, gbuffer, lights)
    split = cfg.position_split
    dt = cfg.dtype
    t0 = time.perf_counter()
    kernel = SHADE_BRUTE.build(dc, cfg.options())
    t_build = time.perf_counter() - t0
    packed = packed_lights(lights, gbuffer.eye, dt, split=split)
    mats = layout.pack_materials(request.materials, request.ambient_light, dt)
    # Device buffers are bounded: lights too many for one buffer go up per launch, and
    # pixel tiles keep each (3, tile) plane within one buffer.
    limit = max_buffer_bytes(dc)
    record = packed.records.shape[1] * dt().itemsize
    split_lights = packed.records.nbytes > limit
    max_per_launch = max(1, limit // record)
    t_up = t_shade = t_down = 0.0
    t0 = time.perf_counter()
    mat_buf = read_only(dc, mats)
    if not split_lights:
        light_buf = read_only(dc, packed.records)
    t_up += time.perf_counter() - t0
    h, w = gbuffer.shape
    n_total = h * w
    planes = 6 if split else 3  # position planes (high + low parts when split)
    tile_px = min(request.pixel_tile, limit // (planes * dt().itemsize))
    tile_px = max(cfg.vec, tile_px // cfg.vec * cfg.vec)
    out = np.empty((n_total, 3), dtype=dt)
    tiles = [(s, min(s + tile_px, n_total)) for s in range(0, n_total, tile_px)]
    # planes padded to whole work-groups of background pixels, unless that outgrows a buffer
    group = group_size(-(-n_total // cfg.vec), dc.device.max_compute_units)
    pad_px = cfg.vec * group
    grouped = planes * dt().itemsize * (-(-tile_px // pad_px) * pad_px) <= limit
    pad_px, local_size = (pad_px, (group,)) if grouped else (cfg.vec, None)
    plan = [
        (t, plan_launches(packed.ranges, t[1] - t[0], max_per_launch, request.launch_work))
        for t in tiles
    ]
    n_launches = sum(len(p) for _, p in plan)
    work = n_total * len(lights)
    long = work > 20 * request.launch_work
    bar = progress_bar(request.progress, work, long=long, unit="px·light", desc="shade")
    try:
        for (start, stop), launches in plan:
            t0 = time.perf_counter()
            pix = layout.pack_pixels(gbuffer, start, stop, pad_px, dt, split=split)
            bufs = [read_only(dc, a) for a in (pix.position, pix.normal, pix.material_id)]
            out_buf, comp_buf = output_planes(dc, pix.stride, dt)
            dc.queue.finish()
            t_up += time.perf_counter() - t0
            t0 = time.perf_counter()
            for k, ranges in enumerate(launches):
                if split_lights:  # this launch's lights (one kind's) in a buffer of their own
                    kind = int(np.argmax(ranges[:, 1]))
                    first, count = ranges[kind]
                    lights_buf = read_only(dc, packed.records[first : first + count])
                    ranges = ranges.copy()
                    ranges[kind, 0] = 0
                else:
                    lights_buf = light_buf
                enqueue_shade(
                    dc,
                    kernel,
                    pix.stride // cfg.vec,
                    dt,
                    pixels=(bufs, pix.stride),
                    d_min=lights.d_min,
                    background=request.background,
                    accumulate=k > 0,
                    local_size=local_size,
                    materials=mat_buf,
                    lights=lights_buf,
                    light_ranges=read_only(dc, ranges),
                    out=out_buf,
                    comp=comp_buf,
                )
                # one launch in flight (~launch_work): Ctrl-C is seen between launches
                dc.queue.finish()
                if bar is not None:
                    bar.update((stop - start) * int(ranges[:, 1].sum()))
            dc.queue.finish()
            t_shade += time.perf_counter() - t0
            t0 = time.perf_counter()
            planes = download_planes(
                dc, out_buf, comp_buf, pix.stride, dt, compensated=cfg.compensated
            )
            out[start:stop] = layout.unpack_planes(planes, stop - start)
            t_down += time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.close()
        dc.queue.finish()
    stats = dict(
        build_s=t_build,
        upload_s=t_up,
        shade_s=t_shade,
        download_s=t_down,
        launches=n_launches,
        options=cfg.options(),
        kernel=cfg.describe(),
    )
    return Shaded(out.reshape(h, w, 3), stats)


#: Types of the options of the methods that run the brute-force kernel.
KERNEL_OPTION_TYPES = {"specialize": Flag(), "compensated": Flag()}

#: The stability suite's builds of brute force besides the default (float32, specialized,
#: compensated): each label names what differs.
_STABILITY = (
    Preset({"specialize": False}, ("stability",), label="general"),
    Preset({"compensated": False}, ("stability",), label="naive"),
    Preset({"precision": "float64"}, ("stability",)),
    Preset({"precision": "float64", "specialize": False}, ("stability",), label="general"),
)

register(
    Method(
        "brute",
        run,
        options={"specialize": True, "compensated": True},
        option_types=KERNEL_OPTION_TYPES,
        exact=True,
        summary="every light for every pixel",
        stats={
            "build_s": "seconds building the kernel (0 when cached)",
            "upload_s": "seconds packing and uploading records",
            "download_s": "seconds reading the image back",
            "launches": "kernel launches (pixel tiles × light ranges)",
        },
        presets=(Preset({}, ("auto", "bench")), *_STABILITY),
    )
)
