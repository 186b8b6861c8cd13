"""The pixels of the block-cut drivers (:mod:`~manylights.methods.shared_cuts`,
:mod:`~manylights.methods.refined_cuts`): the blocks, their sample lanes and the packed
planes, prepared on host threads while the light tree is built.

Every step here is NumPy over the whole image, on one core at a time: at 1920×1080 the
blocks' lanes take 0.25–0.35 s, grouping and packing every foreground pixel 0.25 s, and the
light tree's build and pack (1e6 lights) 0.6–1.2 s, one after another before this module.
The kernels use every core, but these steps ran on one while the other waited.
:class:`BlockPixelsJob` runs the lanes and the lists on two threads of their own (NumPy
releases the GIL in its array loops), so that the tree, the kernels' build and the
virtual-light table overlap them; their results are the same arrays as those of the
sequential :func:`sample_blocks`. The shared-cut driver also hands the spread's covariances
(0.5 s at 1e6 lights) to these threads while the tree is packed.

Measured (1920×1080, seed 1 of clusters, windowed, glossy and far, best of 3, the same
images bit for bit; "before the shade pass" is the call's wall time less ``shade_s`` and
``download_s``): 2.07–2.42 s before → 1.30–1.95 s at 1e6 lights, 0.75–0.87 → 0.36–0.53 s at
1e5 (with the leaner packing and normalizing of the same commit).

A caller that knows which blocks a later call will need (auto, for the render it will most
likely choose, while its pilot runs) prepares them ahead (:func:`prepare_ahead`): the
next :class:`BlockPixelsJob` of that G-buffer object and those blocks takes them instead of
starting its threads, once; :func:`discard_ahead` drops what no call took.
"""

from __future__ import annotations

import weakref
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..device import layout
from .block_lanes import sample_lanes
from .pixel_lists import PixelLists, group_pixels
from .tree_driver import LOCAL_SIZE, tile_side


@dataclass(frozen=True)
class BlockPixels:
    """One image's blocks of ``block_px × block_px`` pixels (``cut_block × cut_block``
    tiles): ``lists`` (:func:`group_pixels`, one list per block with a foreground pixel),
    ``n_padded`` (their count padded up to whole work-groups: padding blocks have no
    lanes, so PoCL compiles one work-group size), ``samples`` (every padded block's
    sample lanes packed, ``vec`` each) and ``pixels`` (every listed pixel packed in list
    order; None where not asked for)."""

    block_px: int
    lists: PixelLists
    n_padded: int
    samples: layout.PackedPixels
    pixels: layout.PackedPixels | None


def whole_groups(n_blocks: int) -> int:
    """``n_blocks`` rounded up to whole work-groups of ``LOCAL_SIZE``."""
    return -(-n_blocks // LOCAL_SIZE) * LOCAL_SIZE


def padded_samples(lanes: np.ndarray, vec: int) -> np.ndarray:
    """``(n_padded * vec,)`` flat pixel index of each block's sample lanes (``-1``: none),
    ``lanes`` ``(n_blocks, vec)`` (:func:`~manylights.methods.block_lanes.sample_lanes`)
    and padding blocks of none up to a whole number of work-groups."""
    n_padded = whole_groups(lanes.shape[0])
    samples = np.full(n_padded * vec, -1, np.int64)
    samples[: lanes.size] = lanes.reshape(-1)
    return samples


def packed_samples(gbuffer, *, block_px: int, vec: int, dtype) -> layout.PackedPixels:
    """The blocks' sample lanes (a grid on smooth blocks, farthest-point sampling on the
    others, :mod:`manylights.methods.block_lanes`, so that a sliver of another surface
    gets a sample of its own), padded (:func:`padded_samples`) and packed."""
    lanes = sample_lanes(gbuffer, block_px=block_px, vec=vec)
    return layout.pack_pixel_selection(gbuffer, padded_samples(lanes, vec), dtype)


def listed_pixels(gbuffer, *, block_px: int, vec: int, dtype, pack: bool):
    """``(lists, packed)``: the blocks' pixel lists and (``pack``) their pixels packed."""
    lists = group_pixels(gbuffer, tile_size=block_px, slices=1, vec=vec)
    return lists, layout.pack_pixel_selection(gbuffer, lists.index, dtype) if pack else None


def assembled(block_px: int, lists: PixelLists, samples, pixels, vec: int) -> BlockPixels:
    """The :class:`BlockPixels` of the two halves, checked to describe the same blocks."""
    n_blocks = lists.n_pixels.size
    n_padded = samples.stride // vec
    if n_padded != whole_groups(n_blocks):
        raise ValueError(f"lists has {n_blocks} blocks, the sample lanes {n_padded} padded")
    return BlockPixels(block_px, lists, n_padded, samples, pixels)


def sample_blocks(gbuffer, *, cut_block: int, vec: int, dtype, pack_pixels: bool = False):
    """:class:`BlockPixels` of blocks of ``cut_block × cut_block`` tiles, on this thread."""
    block_px = cut_block * tile_side(vec)
    samples = packed_samples(gbuffer, block_px=block_px, vec=vec, dtype=dtype)
    lists, pixels = listed_pixels(
        gbuffer, block_px=block_px, vec=vec, dtype=dtype, pack=pack_pixels
    )
    return assembled(block_px, lists, samples, pixels, vec)


#: Blocks prepared ahead (:func:`prepare_ahead`): the G-buffer's id to ``(weak reference
#: to it, (block_px, vec, dtype, pack_pixels), future of its BlockPixels)``.
AHEAD: dict[int, tuple[weakref.ref, tuple, Future]] = {}


def _ahead_key(cut_block: int, vec: int, dtype, pack_pixels: bool) -> tuple:
    return cut_block * tile_side(vec), vec, np.dtype(dtype).str, bool(pack_pixels)


def prepare_ahead(pool, gbuffer, *, cut_block: int, vec: int, dtype, pack_pixels=True) -> None:
    """Start :func:`sample_blocks` of ``gbuffer`` on ``pool`` (an executor) for the next
    :class:`BlockPixelsJob` of this G-buffer object with these options to take; replaces
    any earlier one of the same G-buffer."""
    discard_ahead(gbuffer)
    kw = dict(cut_block=cut_block, vec=vec, dtype=dtype, pack_pixels=pack_pixels)
    future = pool.submit(sample_blocks, gbuffer, **kw)
    AHEAD[id(gbuffer)] = (weakref.ref(gbuffer), _ahead_key(**kw), future)


def take_ahead(gbuffer, *, cut_block: int, vec: int, dtype, pack_pixels: bool) -> Future | None:
    """The future :func:`prepare_ahead` started for ``gbuffer`` with these options (it is
    taken: a later call prepares its own), else None."""
    got = AHEAD.get(id(gbuffer))
    if got is None or got[0]() is not gbuffer:
        return None
    if got[1] != _ahead_key(cut_block, vec, dtype, pack_pixels):
        return None
    del AHEAD[id(gbuffer)]
    return got[2]


def discard_ahead(gbuffer) -> None:
    """Drop what :func:`prepare_ahead` started for ``gbuffer`` and no call took: cancelled
    if not started, else waited for (nothing keeps running after the caller returns)."""
    got = AHEAD.pop(id(gbuffer), None)
    if got is not None and not got[2].cancel():
        try:
            got[2].result()
        except Exception:  # (no call takes it: what it raised concerns no one)
            pass


class BlockPixelsJob:
    """:func:`sample_blocks` started on two host threads (the lanes on one, the lists and
    their packing on the other); :meth:`result` waits for them. A context manager: leaving
    it waits for both threads (an interrupted call leaves nothing running behind it)."""

    def __init__(self, gbuffer, *, cut_block: int, vec: int, dtype, pack_pixels: bool = True):
        self._block_px = block_px = cut_block * tile_side(vec)
        self._vec = vec
        self._pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="manylights-pixels")
        self._ahead = take_ahead(
            gbuffer, cut_block=cut_block, vec=vec, dtype=dtype, pack_pixels=pack_pixels
        )
        if self._ahead is None:
            kw = dict(block_px=block_px, vec=vec, dtype=dtype)
            self._samples = self._pool.submit(packed_samples, gbuffer, **kw)
            self._lists = self._pool.submit(listed_pixels, gbuffer, **kw, pack=pack_pixels)

    def submit(self, fn, /, *args):
        """Run ``fn(*args)`` on the job's threads too, after the pixels' work (a future)."""
        return self._pool.submit(fn, *args)

    def result(self) -> BlockPixels:
        """The blocks (waits for both threads; re-raises what either raised)."""
        if self._ahead is not None:
            return self._ahead.result()
        lists, pixels = self._lists.result()
        return assembled(self._block_px, lists, self._samples.result(), pixels, self._vec)

    def __enter__(self) -> BlockPixelsJob:
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self._ahead is not None and not self._ahead.cancel():
            self._ahead.exception()  # (waits: nothing of this call runs on after it)
