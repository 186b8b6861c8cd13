"""The sample pixels of lightcuts' shared cuts (methods/block_lanes.py): farthest-point
sampling that gives a sliver of another surface a sample of its own."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer
from manylights.methods.block_lanes import (
    block_arrays,
    grid_lanes,
    position_quantum,
    sample_lanes,
    smooth_blocks,
)
from manylights.methods.pixel_lists import group_pixels
from manylights.metrics import per_pixel_rel_error


def floor(h, w, *, eye=(0.0, -3.0, 2.0)):
    """A floor z = 0 seen from above, 0.01 between pixels: ``(position, normal, ids)``."""
    y, x = np.mgrid[0:h, 0:w] * 0.01
    pos = np.stack([x, y, np.zeros_like(x)], axis=-1)
    nrm = np.broadcast_to([0.0, 0.0, 1.0], pos.shape).copy()
    return pos, nrm, np.zeros((h, w), np.int32)


def lanes_of(gb, block_px=16, vec=16):
    return sample_lanes(gb, block_px=block_px, vec=vec)


@pytest.mark.parametrize(("block_px", "vec"), [(16, 16), (8, 4), (12, 16)])
def test_lanes_are_distinct_foreground_pixels_of_their_block(rng, block_px, vec):
    gb = random_gbuffer(rng, h=37, w=53, background=0.4)
    lists = group_pixels(gb, tile_size=block_px, slices=1, vec=vec)
    lanes = lanes_of(gb, block_px=block_px, vec=vec)
    assert lanes.shape[0] == lists.n_pixels.size
    h, w = gb.shape
    ids = gb.material_id.reshape(-1)
    for blk, row in enumerate(lanes):
        members = lists.index[np.repeat(lists.workitem_list, vec) == blk]
        members = members[members >= 0]
        chosen = row[row >= 0]
        assert len(set(chosen)) == len(chosen) == min(vec, members.size)
        assert np.isin(chosen, members).all() and (ids[chosen] >= 0).all()
        # the -1 lanes come last (the select kernel's lanes need no order, but the count does)
        assert (row[: chosen.size] >= 0).all()


def test_a_silhouette_sliver_gets_a_lane():
    """Columns 14-15 of the block show a wall 3 units behind the floor (a sliver a sample
    per 4x4 sub-area never lands on): at least one lane is on it."""
    pos, nrm, ids = floor(16, 16)
    pos[:, 14:] += [0.0, 3.0, 1.0]
    nrm[:, 14:] = [0.0, -1.0, 0.0]
    lanes = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)))
    assert lanes.shape == (1, 16)
    cols = lanes[0] % 16
    assert (cols >= 14).any()


@pytest.mark.parametrize("what", ["material", "normal"])
def test_a_material_or_crease_sliver_gets_a_lane(what):
    """The same positions, a one-pixel column with another material (or a normal 90° off)."""
    pos, nrm, ids = floor(16, 16)
    if what == "material":
        ids[:, 15] = 1
    else:
        nrm[:, 15] = [1.0, 0.0, 0.0]
    lanes = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)))
    assert (lanes[0] % 16 == 15).any()


@pytest.mark.parametrize(("block_px", "vec"), [(16, 16), (8, 4), (12, 16)])
def test_a_smooth_block_keeps_the_grid(block_px, vec):
    """A curved smooth block (a gentle bowl, its normals within 20° of each other, steps
    within 3x of the median) keeps a sample per sub-area, nearest its centre."""
    h = w = block_px
    pos, nrm, ids = floor(h, w)
    y, x = np.mgrid[0:h, 0:w] / (h - 1) - 0.5
    pos[..., 2] = 0.02 * (x**2 + y**2)
    nrm[..., 0], nrm[..., 1] = -0.08 * x, -0.08 * y
    lanes = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)), block_px, vec)[0]
    np.testing.assert_array_equal(lanes, grid_lanes(block_px, vec))
    ly, lx = np.divmod(lanes, w)
    side = int(vec**0.5)
    sub = block_px // side
    np.testing.assert_array_equal(ly // sub * side + lx // sub, np.arange(vec))  # one each
    centre = (np.arange(side) + 0.5) * sub - 0.5
    assert np.abs(ly - np.repeat(centre, side)).max() <= 0.5


def test_farthest_points_cover_a_block_nearly_like_a_grid():
    """A flat block with a one-pixel material sliver (so it is sampled, not gridded): every
    pixel is within 4.3 pixels of a lane (measured 4.0, the sliver taking lanes; the grid:
    2.9), and no two lanes on the floor are neighbours."""
    pos, nrm, ids = floor(16, 16)
    ids[:, 0] = 1
    lanes = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)))[0]
    ly, lx = np.divmod(lanes, 16)
    y, x = np.mgrid[0:16, 0:16]
    d = np.hypot(y[..., None] - ly, x[..., None] - lx).min(axis=2)
    assert d.max() <= 4.3
    on = lx > 0
    ly, lx = ly[on], lx[on]
    gap = np.hypot(ly[:, None] - ly, lx[:, None] - lx) + 99 * np.eye(on.sum())
    assert gap.min() >= 2


def test_unlit_pixels_are_a_lane_only_where_nothing_else_is():
    pos, nrm, ids = floor(16, 32)
    nrm[:, :16] = 0  # the first block is unlit, the second has one lit pixel
    nrm[:, 16:] = 0
    nrm[5, 20] = [0, 0, 1]
    lanes = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)))
    assert (lanes[0] >= 0).sum() == 1  # one sample (any foreground pixel) for the select
    assert lanes[1, 0] == 5 * 32 + 20 and (lanes[1, 1:] == -1).all()


def test_far_from_the_origin_is_the_same_choice():
    """Positions relative to the eye and to the block: translating the scene (and eye) by
    1e5 keeps the lanes."""
    pos, nrm, ids = floor(32, 32)
    pos[:, 14:16] += [0.0, 3.0, 1.0]
    near = lanes_of(ml.GBuffer(pos, nrm, ids, eye=(0, -3, 2)))
    shift = np.array([1e5, -1e5, 1e5])
    far = lanes_of(ml.GBuffer(pos + shift, nrm, ids, eye=shift + (0, -3, 2)))
    np.testing.assert_array_equal(near, far)


def test_float32_rounding_far_away_is_not_an_edge():
    """A float32 floor 1e5 units away whose pixels are one rounding step (0.0078) apart,
    and 4 steps across one column (the jitter of positions interpolated in float32),
    keeps the grid; without the floor at twice the rounding (position_quantum) that
    column was a neighbour step 4x the median, an edge. A step of 0.2 is still one."""
    ulp = float(np.spacing(np.float32(1e5)))
    k = np.arange(32.0)
    cols = k + 3 * (k >= 8)  # (one 4-step jump in every row)
    x, y = np.meshgrid(1e5 + ulp * cols, 1e5 + ulp * k)
    pos = np.stack([x, y, np.zeros_like(x)], axis=-1).astype(np.float32)
    nrm = np.broadcast_to(np.float32([0, 0, 1]), pos.shape)
    ids = np.zeros((32, 32), np.int32)
    eye = (1e5, 1e5 - 3, 2.0)
    gb = ml.GBuffer(pos, nrm, ids, eye=eye)
    arrays = block_arrays(gb, block_px=16)
    assert smooth_blocks(arrays).all()
    local = grid_lanes(16, 16)  # (block 0 of a 32-pixel-wide image)
    np.testing.assert_array_equal(lanes_of(gb)[0], local // 16 * 32 + local % 16)
    quantum = position_quantum(gb, 16)
    np.testing.assert_allclose(quantum, np.sqrt(3) * ulp, rtol=1e-6)
    assert (arrays["steps"][0] > 3.5).sum() == 0 and 4 * ulp / quantum[0] > 2  # (floored)
    stepped = pos.copy()
    stepped[:, 8:, 2] += np.float32(0.2)
    assert not smooth_blocks(block_arrays(ml.GBuffer(stepped, nrm, ids, eye=eye), block_px=16))[0]
    near = ml.GBuffer(pos - np.float32([1e5, 1e5, 0]), nrm, ids, eye=(0, -3, 2))
    assert position_quantum(near, 16).max() < 1e-5


def test_sliver_pixels_shaded_with_shared_cuts():
    """Slivers of a wall two pixels wide at the right edge of every 16x16 block, lit by
    lights that hug the wall, in front of a floor lit from far away: every sliver pixel is
    within 5 % of float64 at a 2 % threshold (measured 0.2 %; with a sample per 4x4
    sub-area, nearest its centre, up to 14 % off: the block's cut was chosen at floor
    pixels only)."""
    rng = np.random.default_rng(7)
    h, w = 32, 64
    pos, nrm, ids = floor(h, w)
    sliver = (np.arange(w) % 16) >= 14
    pos[:, sliver] = pos[:, sliver] + [0.0, 1.0, 0.5]
    nrm[:, sliver] = [0.0, -1.0, 0.0]
    gb = ml.GBuffer(pos, nrm, ids, eye=(0.3, -3, 2))
    n_wall, n_far = 3000, 3000
    wall = np.c_[rng.uniform(0, 0.64, n_wall), rng.uniform(0.9, 0.98, n_wall),
                 rng.uniform(0.45, 0.55, n_wall)]  # fmt: skip
    far = np.c_[rng.uniform(-3, 3, (n_far, 2)), rng.uniform(2, 3, n_far)]
    xyz = np.r_[wall, far]
    lights = ml.Lights(
        np.c_[xyz, np.ones(len(xyz))],
        rng.uniform(0.5, 1, (len(xyz), 3)),
        np.r_[np.full(n_wall, 1e-4), np.full(n_far, 5e-3)],
        attenuation="inverse_square",
    )
    mats = ml.Materials([[0.0] * 3], [[0.7] * 3], [[0.0] * 3], [1.0])
    truth = ml.shade(gb, lights, mats, precision="float64")
    img = ml.shade(gb, lights, mats, method="lightcuts", error_threshold=0.02, cut_block=4)
    err = per_pixel_rel_error(img, truth)
    assert err[:, sliver].max() <= 0.05
    assert np.mean(err <= 0.02) >= 0.99
