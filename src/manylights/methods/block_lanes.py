"""The sample pixels (lanes) at which lightcuts' shared cuts are selected, one set per block.

A block's cut is refined until its stopping rule holds at the block's ``vec`` sample pixels
(:mod:`manylights.methods.shared_cuts`), then used at all of its pixels. A pixel unlike
every sample can therefore get a cut nobody checked: issue 12's outliers (pixels 30–250 %
off, about 1 in 800 on the bench families at 1e5 lights) were all thin silhouette slivers,
one or two pixels wide along a block edge, of a surface the block's other pixels do not
show (a floor seen beside a sphere), which a sample per sub-area never lands on.

So the samples are spread by *farthest-point sampling* in a feature space where a jump in
the surface is far: pixel ``i`` of a block has features

    ``(u_i, v_i, x_i / f, c · n_i, c · m_i)``

with ``(u, v)`` its pixel coordinates in the block, ``x`` its world position over the
block's *footprint* ``f`` (the median world distance between horizontally adjacent
foreground pixels of the block, so one step along a smooth surface is about one pixel),
``n`` its normal and ``c`` = :data:`NORMAL_WEIGHT` × the block side (a 90° crease is as far
as ``c · √2`` pixels). The first sample is the lit pixel nearest the block's centre; each next
one is the lit pixel farthest from all chosen so far, until ``vec`` are chosen or every lit
pixel is (then the remaining lanes are ``-1``). On a smooth block this spreads the samples
over the block about as a grid would; a sliver of another surface is farther than any pixel
of the block's own surface, so it gets a sample before the smooth part gets a second one
nearby. Pixels with a zero normal (unlit) are a sample only when the block has no other.
"""

from __future__ import annotations

import numpy as np

#: Weight of the normal in the features, as a fraction of the block's side in pixels.
NORMAL_WEIGHT = 0.5


def tiled(image: np.ndarray, block_px: int, fill) -> np.ndarray:
    """``(tiles_y * tiles_x, block_px**2, ...)``: an ``(h, w, ...)`` image cut into
    row-major tiles of ``block_px × block_px`` (edge tiles padded with ``fill``)."""
    h, w = image.shape[:2]
    ty, tx = -(-h // block_px), -(-w // block_px)
    rest = image.shape[2:]
    pad = np.full((ty * block_px, tx * block_px, *rest), fill, image.dtype)
    pad[:h, :w] = image
    pad = pad.reshape(ty, block_px, tx, block_px, *rest).swapaxes(1, 2)
    return pad.reshape(ty * tx, block_px * block_px, *rest)


def block_features(gbuffer, *, block_px: int):
    """``(grid, features)`` of the blocks with a foreground pixel, in row-major block order
    (the order of :func:`~manylights.methods.pixel_lists.group_pixels` lists of one block
    each): ``grid`` ``(n_blocks, block_px**2)`` flat pixel index of each block pixel
    (row-major within the block, ``-1``: background or outside the image) and ``features``
    ``(n_blocks, block_px**2, 9)`` float32 (module docstring; zeros where ``grid`` is
    ``-1``), positions relative to the block's first foreground pixel so that float32
    keeps the small differences that matter."""
    h, w = gbuffer.shape
    ids = gbuffer.material_id.reshape(-1)
    flat = np.where(ids >= 0, np.arange(h * w), -1).reshape(h, w)
    grid = tiled(flat, block_px, -1)
    keep = np.flatnonzero((grid >= 0).any(axis=1))
    grid = grid[keep]
    valid = grid >= 0
    n_blocks, size = grid.shape
    rel = gbuffer.position - np.asarray(gbuffer.eye, np.float64)
    rel = tiled(rel.astype(np.float32), block_px, 0)[keep]
    rel -= rel[np.arange(n_blocks), np.argmax(valid, axis=1)][:, None, :]
    p = rel.reshape(n_blocks, block_px, block_px, 3)
    both = valid.reshape(n_blocks, block_px, block_px)
    both = (both[:, :, 1:] & both[:, :, :-1]).reshape(n_blocks, -1)
    d = (p[:, :, 1:] - p[:, :, :-1]).reshape(n_blocks, -1, 3)
    step = np.sqrt(np.einsum("bpk,bpk->bp", d, d))
    step = np.sort(np.where(both, step, np.inf), axis=1)  # (the median of the finite ones)
    n_steps = both.sum(axis=1)
    footprint = step[np.arange(n_blocks), n_steps // 2]
    # (no two neighbours, or neighbours that coincide: any positive scale will do)
    footprint = np.where((n_steps > 0) & (footprint > 0), footprint, 1).astype(np.float32)
    weight = np.float32(NORMAL_WEIGHT * block_px)
    feat = np.empty((n_blocks, size, 9), np.float32)
    local = np.arange(size)
    feat[:, :, 0] = local % block_px
    feat[:, :, 1] = local // block_px
    np.divide(rel, footprint[:, None, None], out=feat[:, :, 2:5])
    normal = tiled(gbuffer.normal.astype(np.float32), block_px, 0)[keep]
    length2 = np.einsum("bpk,bpk->bp", normal, normal)
    scale = weight / np.sqrt(np.maximum(length2, np.float32(1e-30)))  # (a zero normal stays 0)
    np.multiply(normal, scale[:, :, None], out=feat[:, :, 5:8])
    feat[:, :, 8] = weight * tiled(gbuffer.material_id, block_px, -1)[keep]
    feat[~valid] = 0
    return grid, feat


def farthest_samples(gbuffer, *, block_px: int, vec: int) -> np.ndarray:
    """``(n_blocks, vec)`` flat pixel index of the sample lanes of each block with a
    foreground pixel (row-major block order; ``-1``: none), by farthest-point sampling
    (module docstring)."""
    grid, feat = block_features(gbuffer, block_px=block_px)
    n_blocks = grid.shape[0]
    lanes = np.full((n_blocks, vec), -1, np.int64)
    if n_blocks == 0:
        return lanes
    lit = feat[:, :, 5:8].any(axis=2)
    valid = grid >= 0
    rows = np.arange(n_blocks)
    # the first: the lit pixel nearest the centre (any foreground one where none is lit)
    centre = (block_px - 1) / 2
    r2 = (feat[:, :, 0] - centre) ** 2 + (feat[:, :, 1] - centre) ** 2
    pool = np.where(lit.any(axis=1, keepdims=True), lit, valid)
    pick = np.argmin(np.where(pool, r2, np.inf), axis=1)
    lanes[:, 0] = grid[rows, pick]
    # |a - b|^2 = |a|^2 + min over chosen b of (|b|^2 - 2 a.b), the min as one product
    # per lane: (-2 a, 1) . (b, |b|^2)
    sq = np.einsum("bpk,bpk->bp", feat, feat)
    left = np.concatenate([-2 * feat, np.ones_like(feat[:, :, :1])], axis=2)
    right = np.concatenate([feat, sq[:, :, None]], axis=2)
    closest = np.full(sq.shape, np.inf, np.float32)
    dead = np.where(lit, np.float32(0), np.float32(-np.inf))  # (never chosen but first)
    for lane in range(1, vec):
        np.minimum(closest, np.matmul(left, right[rows, pick][:, :, None])[:, :, 0], out=closest)
        closest[rows, pick] = -sq[rows, pick]  # (exactly 0 from itself)
        score = sq + closest
        score += dead
        pick = np.argmax(score, axis=1)
        far = score[rows, pick] > 0
        lanes[:, lane] = np.where(far, grid[rows, pick], -1)
    return lanes
