"""The sample pixels (lanes) at which lightcuts' shared cuts are selected, one set per block.

A block's cut is refined until its stopping rule holds at the block's ``vec`` sample pixels
(:mod:`manylights.methods.shared_cuts`), then used at all of its pixels. A pixel unlike
every sample can therefore get a cut nobody checked: issue 12's outliers (pixels 30–250 %
off, about 1 in 800 on the bench families at 1e5 lights) were all thin silhouette slivers,
one or two pixels wide along a block edge, of a surface the block's other pixels do not
show (a floor seen beside a sphere), which a sample per sub-area never lands on.

So a block whose pixels are not one smooth surface gets its samples by *farthest-point
sampling* in a feature space where a jump in the surface is far: pixel ``i`` has features

    ``(u_i, v_i, x_i / f, c · n_i, c · m_i)``

with ``(u, v)`` its pixel coordinates in the block, ``x`` its world position over the
block's *footprint* ``f`` (the median world distance between horizontally adjacent
foreground pixels of the block, so one step along a smooth surface is about one pixel;
at least twice the rounding of the G-buffer's positions there, below),
``n`` its unit normal, ``m`` its material id and ``c`` = :data:`NORMAL_WEIGHT` × the block
side (a 90° crease is as far as ``c · √2`` pixels, another material at least ``c``). The
first sample is the lit pixel nearest the block's centre; each next one is the lit pixel
farthest from all chosen so far, until ``vec`` are chosen or every lit pixel is (then the
remaining lanes are ``-1``). A sliver of another surface is farther than any pixel of the
block's own surface, so it gets a sample before the smooth part gets a second one nearby.
Pixels with a zero normal (unlit) are a sample only when the block has no other.

A *smooth* block (:func:`smooth_blocks`: every pixel foreground and lit, one material, no
neighbour step over :data:`SMOOTH_STEP` times its direction's median, no neighbouring
normals over :data:`SMOOTH_ANGLE` apart: most blocks of an image) keeps a grid: per
sub-area of a ``√vec × √vec`` grid, the pixel nearest its centre (every pixel within 2.9
pixels of a sample at 16 lanes, where farthest-point sampling leaves 3.6) and costs only
the test (on 1080p bench scenes 87–89 % of blocks are smooth; all lanes take 0.18–0.20 s,
against 0.4 s with farthest-point sampling on every block and 0.15 s for the sub-area grid
alone).
"""

from __future__ import annotations

import numpy as np

from .tree_driver import tile_side

#: Weight of the normal (and the material) in the features, as a fraction of the block's
#: side in pixels.
NORMAL_WEIGHT = 0.5
#: A smooth block's largest neighbour step, over the median step of its direction.
SMOOTH_STEP = 3.0
#: A smooth block's largest angle between neighbouring normals, in degrees.
SMOOTH_ANGLE = 20.0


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


def block_arrays(gbuffer, *, block_px: int) -> dict:
    """The blocks with a foreground pixel, in row-major block order (the order of
    :func:`~manylights.methods.pixel_lists.group_pixels` lists of one block each), as
    ``(n_blocks, block_px**2, ...)`` arrays (row-major within the block): ``grid`` (flat
    pixel index, ``-1``: background or outside the image), ``rel`` (float32 position
    relative to the block's first foreground pixel, so that float32 keeps the small
    differences that matter), ``unit`` (unit normal, 0 where unlit), ``ids`` (material);
    and per block ``footprint`` (module docstring) and ``steps`` (the largest horizontal
    and vertical neighbour distance over the median of each, ``(n_blocks, 2)``). Medians
    are floored at twice the block's position quantum (:func:`position_quantum`): a
    float32 G-buffer 1e5 units from the origin rounds positions to 0.0078, more than a
    pixel's footprint at 1080p, and its steps of 0, 1 or 2 roundings are not edges (the
    ``far`` family: 76 % of blocks smooth without the floor, against 89 % for the same
    geometry at the origin)."""
    h, w = gbuffer.shape
    ids = gbuffer.material_id
    flat = np.where(ids >= 0, np.arange(h * w).reshape(h, w), -1)
    grid = tiled(flat, block_px, -1)
    keep = np.flatnonzero((grid >= 0).any(axis=1))
    grid = grid[keep]
    valid = grid >= 0
    n_blocks = grid.shape[0]
    rel = np.where((ids >= 0)[..., None], gbuffer.position - np.asarray(gbuffer.eye), 0.0)
    with np.errstate(over="ignore"):  # (beyond float32: the pack refuses it, naming it)
        rel = tiled(rel.astype(np.float32), block_px, 0)[keep]
    rel -= rel[np.arange(n_blocks), np.argmax(valid, axis=1)][:, None, :]
    normal = tiled(gbuffer.normal.astype(np.float32), block_px, 0)[keep]
    length2 = np.einsum("bpk,bpk->bp", normal, normal)
    unit = normal / np.sqrt(np.maximum(length2, np.float32(1e-30)))[:, :, None]  # (0 stays 0)
    side = (n_blocks, block_px, block_px)
    p, ok = rel.reshape(*side, 3), valid.reshape(side)
    floor = 2 * position_quantum(gbuffer, block_px)[keep]
    pairs = ((p[:, :, 1:], p[:, :, :-1], ok[:, :, 1:] & ok[:, :, :-1]),
             (p[:, 1:], p[:, :-1], ok[:, 1:] & ok[:, :-1]))  # fmt: skip
    (footprint, across), (_, down) = (neighbour_steps(*pair, floor) for pair in pairs)
    return {
        "grid": grid,
        "rel": rel,
        "unit": unit,
        "ids": tiled(ids, block_px, -1)[keep],
        "footprint": footprint,
        "steps": np.stack([across, down], axis=1),
    }


def position_quantum(gbuffer, block_px: int) -> np.ndarray:
    """``(tiles,)`` float32, every row-major block of ``block_px`` pixels: the length of
    one rounding step of the G-buffer's positions in each axis, ``√3 · spacing(max |x|)``
    over the block's foreground pixels in the G-buffer's own precision (0 for a block
    without any)."""
    x = gbuffer.position
    # (elementwise over the three planes: a reduction over an axis of 3 is 15x slower)
    largest = np.maximum(np.maximum(np.abs(x[..., 0]), np.abs(x[..., 1])), np.abs(x[..., 2]))
    largest[gbuffer.material_id < 0] = 0
    largest = tiled(largest, block_px, 0).max(axis=1).astype(gbuffer.position.dtype)
    return (np.sqrt(3) * np.spacing(largest)).astype(np.float32)


def neighbour_steps(a: np.ndarray, b: np.ndarray, both: np.ndarray, floor=None):
    """``(median, ratio)`` per block of the distances between neighbouring positions ``a``
    and ``b`` (``(n_blocks, ..., 3)``) where ``both`` are foreground: the median (1 where
    there are none, or they coincide: any positive scale will do; at least ``floor``
    ``(n_blocks,)`` where given) and the largest over it (inf where there are none)."""
    n_blocks = a.shape[0]
    both = both.reshape(n_blocks, -1)
    d = (a - b).reshape(n_blocks, -1, 3)
    step = np.sort(np.where(both, np.sqrt(np.einsum("bpk,bpk->bp", d, d)), np.inf), axis=1)
    n = both.sum(axis=1)
    rows = np.arange(n_blocks)
    median = step[rows, n // 2]
    median = np.where((n > 0) & (median > 0), median, 1).astype(np.float32)
    if floor is not None:
        median = np.maximum(median, floor)
    top = step[rows, np.maximum(n - 1, 0)]
    return median, np.where(n > 0, top / median, np.inf)


def smooth_blocks(arrays: dict) -> np.ndarray:
    """Blocks a grid of samples covers (module docstring): every pixel foreground and lit,
    one material, no neighbour step over :data:`SMOOTH_STEP` times the median step of its
    direction, no two neighbouring normals over :data:`SMOOTH_ANGLE` degrees apart."""
    grid, unit, ids = arrays["grid"], arrays["unit"], arrays["ids"]
    n_blocks, size = grid.shape
    block_px = int(round(size**0.5))
    smooth = (grid >= 0).all(axis=1) & (ids == ids[:, :1]).all(axis=1)
    smooth &= (arrays["steps"] <= SMOOTH_STEP).all(axis=1)
    u = unit.reshape(n_blocks, block_px, block_px, 3)
    cos = np.float32(np.cos(np.radians(SMOOTH_ANGLE)))
    for a, b in ((u[:, :, 1:], u[:, :, :-1]), (u[:, 1:], u[:, :-1])):
        smooth &= (np.einsum("bijk,bijk->bij", a, b) >= cos).reshape(n_blocks, -1).all(axis=1)
    return smooth


def grid_lanes(block_px: int, vec: int) -> np.ndarray:
    """``(vec,)`` local index of a smooth block's lanes: per sub-area of a ``√vec × √vec``
    grid over the block, the pixel nearest its centre (the upper left of a tie)."""
    side = tile_side(vec)
    sub = block_px / side
    at = np.floor((np.arange(side) + 0.5) * sub - 0.5 + 1e-9).astype(np.int64)
    return (at[:, None] * block_px + at[None, :]).reshape(-1)


def block_features(arrays: dict, block_px: int) -> np.ndarray:
    """``(n_blocks, block_px**2, 9)`` float32 features of each block pixel (module
    docstring; zeros where ``grid`` is ``-1``)."""
    grid = arrays["grid"]
    n_blocks, size = grid.shape
    weight = np.float32(NORMAL_WEIGHT * block_px)
    feat = np.empty((n_blocks, size, 9), np.float32)
    local = np.arange(size)
    feat[:, :, 0] = local % block_px
    feat[:, :, 1] = local // block_px
    np.divide(arrays["rel"], arrays["footprint"][:, None, None], out=feat[:, :, 2:5])
    np.multiply(arrays["unit"], weight, out=feat[:, :, 5:8])
    feat[:, :, 8] = weight * arrays["ids"]
    feat[grid < 0] = 0
    return feat


def farthest(grid: np.ndarray, feat: np.ndarray, vec: int, block_px: int) -> np.ndarray:
    """``(n_blocks, vec)`` lanes by farthest-point sampling over ``feat`` (module
    docstring; ``-1`` where every lit pixel is chosen)."""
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


def sample_lanes(gbuffer, *, block_px: int, vec: int) -> np.ndarray:
    """``(n_blocks, vec)`` flat pixel index of the sample lanes of each block with a
    foreground pixel (row-major block order; ``-1``: none): a grid on smooth blocks,
    farthest-point sampling on the others (module docstring)."""
    arrays = block_arrays(gbuffer, block_px=block_px)
    grid = arrays["grid"]
    lanes = np.empty((grid.shape[0], vec), np.int64)
    smooth = smooth_blocks(arrays)
    lanes[smooth] = grid[smooth][:, grid_lanes(block_px, vec)]
    rough = {k: v[~smooth] for k, v in arrays.items()}
    lanes[~smooth] = farthest(rough["grid"], block_features(rough, block_px), vec, block_px)
    return lanes
