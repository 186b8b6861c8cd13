"""Foreground pixels grouped into lists (screen tiles × depth slices), packed for the
brute-force kernel's ``LIGHT_LIST`` build: shared by the light-list methods
(:mod:`manylights.methods.light_lists`) and lightcuts' block-shared cuts
(:mod:`manylights.methods.shared_cuts`, :mod:`manylights.methods.refined_cuts`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..device.buffers import download_planes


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
    positions = gbuffer.position.reshape(-1, 3)
    if slices > 1 and fg.size:
        x = positions[fg].astype(np.float64) - gbuffer.eye
        depth = np.maximum(np.linalg.norm(x, axis=1), 1e-30)
        lo, hi = depth.min(), depth.max()
        span = np.log(hi / lo) if hi > lo else 1.0
        sl = np.clip((slices * np.log(depth / lo) / span).astype(np.int64), 0, slices - 1)
        key = key * slices + sl
    order = np.argsort(key, kind="stable")
    key, fg = key[order], fg[order]
    x = np.take(positions, fg, axis=0).astype(np.float64) - gbuffer.eye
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
    # round outward so the float32 box still contains every float64 position (beyond
    # float32: inf here, and the pixels' pack refuses it, naming it)
    with np.errstate(over="ignore"):
        box = np.c_[
            np.nextafter(lo.astype(np.float32), np.float32(-np.inf)),
            np.nextafter(hi.astype(np.float32), np.float32(np.inf)),
        ]
    return PixelLists(index, workitem_list, np.ascontiguousarray(box), counts)


def download_lists(dc, out_buf, comp_buf, lists: PixelLists, out: np.ndarray, *, compensated):
    """Copy the brute kernel's list-ordered output planes into ``out`` (``(h*w, 3)``)."""
    planes = download_planes(
        dc, out_buf, comp_buf, lists.index.size, out.dtype, compensated=compensated
    )
    valid = lists.index >= 0
    rows = lists.index[valid]
    for c in range(3):  # (channel by channel: 0.1 s at 1920x1080, the (n, 3) rows 0.2 s)
        out[rows, c] = planes[c][valid]


def padded_to_groups(lists: PixelLists, vec: int, group: int) -> PixelLists:
    """``lists`` with background work-items appended up to a whole number of work-groups
    of ``group`` (the kernel only writes the background there)."""
    pad = -lists.workitem_list.size % group
    if not pad:
        return lists
    last = lists.workitem_list[-1:] if lists.workitem_list.size else np.zeros(1, np.int32)
    return dataclasses.replace(
        lists,
        index=np.r_[lists.index, np.full(pad * vec, -1, lists.index.dtype)],
        workitem_list=np.r_[lists.workitem_list, np.repeat(last, pad)],
    )
