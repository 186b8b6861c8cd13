"""What a later call reuses: device copies kept per host array
(:func:`manylights.device.buffers.kept_read_only`) and blocks prepared ahead
(:func:`manylights.methods.block_pixels.prepare_ahead`), as auto uses them for its render."""

from __future__ import annotations

import gc
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.device import buffers, runtime
from manylights.methods import block_pixels
from manylights.methods.block_pixels import BlockPixelsJob, prepare_ahead, sample_blocks


@pytest.fixture
def dc():
    return runtime.get_context()


def test_kept_copy_is_reused_for_the_same_array_only(dc):
    a = np.arange(1000, dtype=np.float32)
    first = buffers.kept_read_only(dc, a)
    assert buffers.kept_read_only(dc, a) is first  # the same array: the same buffer
    assert not a.flags.writeable  # (writing would leave a stale device copy: it raises)
    with pytest.raises(ValueError, match="read-only"):
        a[0] = 1.0
    b = a.copy()  # equal contents, another array: its own copy
    assert buffers.kept_read_only(dc, b) is not first
    # views and temporaries are not kept (their array is not the one cached)
    view = np.arange(10, dtype=np.float32)[::2]
    before = len(buffers.KEPT)
    buffers.kept_read_only(dc, view)
    assert len(buffers.KEPT) == before and view.flags.writeable


def test_kept_copy_goes_with_its_array_and_beyond_the_share(dc, monkeypatch):
    a = np.ones(1000, np.float32)
    buffers.kept_read_only(dc, a)
    key = (id(dc.context), id(a))
    assert key in buffers.KEPT
    del a
    gc.collect()
    assert key not in buffers.KEPT
    # over the share, the least recently used go first (the newest always stays)
    monkeypatch.setattr(buffers, "KEPT_SHARE", 3000 * 4 / dc.device.global_mem_size)
    arrays = [np.full(1000, i, np.float32) for i in range(4)]
    for x in arrays:
        buffers.kept_read_only(dc, x)
    kept = [(id(dc.context), id(x)) in buffers.KEPT for x in arrays]
    assert kept == [False, True, True, True]


def test_a_kept_copy_holds_the_arrays_values(dc):
    import pyopencl as cl

    a = np.random.default_rng(0).random(777).astype(np.float32)
    buf = buffers.kept_read_only(dc, a)
    back = np.empty_like(a)
    cl.enqueue_copy(dc.queue, back, buf)
    np.testing.assert_array_equal(back, a)


def _blocks_equal(got, want):
    assert (got.block_px, got.n_padded) == (want.block_px, want.n_padded)
    for name in ("index", "workitem_list", "n_pixels"):
        np.testing.assert_array_equal(getattr(got.lists, name), getattr(want.lists, name))
    for plane in ("position", "normal", "material_id"):
        np.testing.assert_array_equal(getattr(got.pixels, plane), getattr(want.pixels, plane))
        np.testing.assert_array_equal(getattr(got.samples, plane), getattr(want.samples, plane))


def test_blocks_prepared_ahead_are_taken_once_by_a_matching_job(rng):
    gb = random_gbuffer(rng, h=40, w=56, background=0.3)
    kw = dict(cut_block=2, vec=16, dtype=np.float32)
    want = sample_blocks(gb, **kw, pack_pixels=True)
    with ThreadPoolExecutor(1) as pool:
        prepare_ahead(pool, gb, **kw)
        ahead = block_pixels.AHEAD[id(gb)][2]
        # another block size, another G-buffer: not theirs
        with BlockPixelsJob(gb, cut_block=3, vec=16, dtype=np.float32) as job:
            assert job.result().block_px == 3 * want.block_px // 2
        other = random_gbuffer(rng, h=40, w=56)
        with BlockPixelsJob(other, **kw):
            pass
        assert id(gb) in block_pixels.AHEAD
        with BlockPixelsJob(gb, **kw) as job:
            got = job.result()
        assert got is ahead.result()  # the prepared blocks themselves, equal to a fresh set
        _blocks_equal(got, want)
        assert id(gb) not in block_pixels.AHEAD  # taken: the next job prepares its own
        with BlockPixelsJob(gb, **kw) as job:
            assert job.result() is not got
        prepare_ahead(pool, gb, **kw)
        block_pixels.discard_ahead(gb)  # (what nobody took: dropped, nothing left running)
        assert id(gb) not in block_pixels.AHEAD


def test_auto_renders_with_what_it_prepared_and_leaves_nothing_behind(rng, monkeypatch):
    """auto prepares the lightcuts default's render beside its pilot: the render takes the
    blocks, the image is the chosen method's alone, bit for bit, and nothing is left."""
    from manylights.methods import auto

    gb = random_gbuffer(rng, h=192, w=256, background=0.2)
    mats = random_materials(rng)
    lights = random_lights(rng, n=100_000, attenuation="inverse_square", directional=0.0)
    taken = []
    take = block_pixels.take_ahead
    monkeypatch.setattr(block_pixels, "take_ahead", lambda g, **kw: taken.append(
        (g is gb, take(g, **kw))) or taken[-1][1])  # fmt: skip
    auto.DECISIONS.clear()
    st = {}
    got = ml.shade(gb, lights, mats, method="auto", pilot_pixels=2048, stats=st, progress=False)
    assert block_pixels.AHEAD == {}
    chosen = st["auto"]["chosen"]
    assert chosen["method"] == "lightcuts" and chosen["options"] == {}, chosen
    # the pilot's runs (its mosaic) prepared their own; the render took what was prepared
    assert [mine for mine, _ in taken].count(True) == 1
    assert all((ahead is not None) == mine for mine, ahead in taken)
    alone = ml.shade(gb, lights, mats, method="lightcuts", progress=False)
    np.testing.assert_array_equal(got, alone)
