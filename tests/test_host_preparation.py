"""Host-side preparation: unit normals on both of normalize_or_zero's paths, and the block
pixels prepared on host threads (methods/block_pixels.py) equal to the sequential ones."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.methods.block_pixels import BlockPixelsJob, sample_blocks
from manylights.shading_inputs import normalize_or_zero


def test_normalize_or_zero_paths_agree(rng):
    """Rows in range take ``v / |v|``; one extreme row sends the whole array through the
    scaled path. Every row comes out the same either way (to 2 float64 ulps), unit, and
    zero rows stay zero."""
    v = rng.normal(size=(500, 3))
    v[::9] = 0.0
    alone = normalize_or_zero(v)  # (the direct path)
    mixed = normalize_or_zero(np.vstack([v, [[1e-200, 3e-201, 0.0]], [[0.0, 2e200, 1e200]]]))
    np.testing.assert_allclose(mixed[:-2], alone, rtol=0, atol=4.5e-16)
    lengths = np.linalg.norm(mixed, axis=1)
    lit = np.any(np.vstack([v, np.ones((2, 3))]) != 0, axis=1)
    np.testing.assert_allclose(lengths[lit], 1.0, rtol=0, atol=4.5e-16)
    assert (mixed[~lit] == 0).all() and (alone[::9] == 0).all()
    extremes = [[0.957826285, 0.287347886, 0], [0, 0.894427191, 0.447213595]]
    np.testing.assert_allclose(mixed[-2:], extremes, atol=1e-9)
    # one row whose squared length underflows to 0 but is not zero
    underflowing = normalize_or_zero([[1e-200, 0, 1e-201]])
    np.testing.assert_allclose(underflowing, [[0.995037, 0, 0.0995037]], rtol=1e-6)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("cut_block", "vec"), [(4, 16), (3, 4)])
def test_block_pixels_on_threads_equal_sequential(rng, dtype, cut_block, vec):
    gb = random_gbuffer(rng, h=45, w=70, background=0.3)
    want = sample_blocks(gb, cut_block=cut_block, vec=vec, dtype=dtype, pack_pixels=True)
    with BlockPixelsJob(gb, cut_block=cut_block, vec=vec, dtype=dtype) as job:
        got = job.result()
    assert (got.block_px, got.n_padded) == (want.block_px, want.n_padded)
    for name in ("index", "workitem_list", "box", "n_pixels"):
        np.testing.assert_array_equal(getattr(got.lists, name), getattr(want.lists, name))
    for packed in ("samples", "pixels"):
        for plane in ("position", "normal", "material_id"):
            a, b = getattr(getattr(got, packed), plane), getattr(getattr(want, packed), plane)
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
    assert got.samples.stride == got.n_padded * vec


def test_block_pixels_job_reraises_what_a_thread_raised(rng):
    gb = random_gbuffer(rng, h=16, w=16, dtype=np.float64)
    position, ids = gb.position.copy(), gb.material_id.copy()
    position[3, 4, 2], ids[3, 4] = 1e39, 0
    gb = ml.GBuffer(position, gb.normal, ids, eye=gb.eye)
    with pytest.raises(ValueError, match=r"^gbuffer\.position .*beyond the float32 range"):
        with BlockPixelsJob(gb, cut_block=2, vec=16, dtype=np.float32) as job:
            job.result()
    lights, mats = random_lights(rng, n=50), random_materials(rng)
    with pytest.raises(ValueError, match=r"^gbuffer\.position .*beyond the float32 range"):
        ml.shade(gb, lights, mats, method="lightcuts", cut_block=2, progress=False)


def test_shared_cuts_are_deterministic_with_host_threads(rng):
    """The pixels and the spread's covariances on host threads: two calls with fresh
    light sets (fresh trees) give the same image, bit for bit."""
    gb = random_gbuffer(rng, h=40, w=64, background=0.2)
    mats = random_materials(rng)
    lights = random_lights(rng, n=3000, attenuation="inverse_square", directional=0.0)

    def fresh():
        return ml.Lights(lights.position.copy(), lights.color.copy(), lights.intensity.copy(),
                         attenuation=lights.attenuation)  # fmt: skip

    opts = dict(method="lightcuts", cut_block=2, horizon_spread=True, progress=False)
    first, again = ml.shade(gb, fresh(), mats, **opts), ml.shade(gb, fresh(), mats, **opts)
    np.testing.assert_array_equal(first, again)
    brute = ml.shade(gb, lights, mats, method="brute")
    assert np.abs(first - brute).max() <= 0.05 * np.abs(brute).max()
