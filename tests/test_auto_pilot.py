"""auto's pilot (methods/auto_pilot.py) and what keeps its overhead down: truth pixels
spread over every window in proportion to its foreground; a bound that resamples windows
(wide when one window holds the error, tight when the error is spread); truth in stages
(a clear case shades the first only); the fingerprint that lets the signature run behind
the choice never lets a different input reuse a decision; a light list's lower bound is
below its prior (so deciding on the bound first skips nothing the prior would run)."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights.methods import auto, auto_cost, auto_pilot, auto_signature, shared_cut_options
from manylights.methods.protocol import REGISTRY, ShadeRequest, resolve_options

W = auto_pilot.PILOT_WINDOW


def plane_request(h=256, w=256, hole=None, n_lights=40, seed=0, attenuation="none"):
    """A lit plane z = 0 seen from above; ``hole``: (rows, cols) slices of background."""
    yy, xx = np.mgrid[0:h, 0:w]
    pos = np.stack([xx / w - 0.5, yy / h - 0.5, np.zeros((h, w))], axis=-1)
    nrm = np.zeros((h, w, 3))
    nrm[..., 2] = 1
    ids = np.zeros((h, w), int)
    if hole is not None:
        ids[hole] = -1
    gb = ml.GBuffer(pos, nrm, ids, eye=(0, 0, 2))
    rng = np.random.default_rng(seed)
    lights = random_lights(rng, n=n_lights, attenuation=attenuation)
    return ShadeRequest(gb, lights, random_materials(rng))


def windows_of(pilot):
    _, counts = np.unique(pilot.window, return_counts=True)
    return counts


def test_truth_pixels_spread_over_every_window():
    """A 256x256 plane, a mosaic of 64 windows of 16x16: 128 truth pixels are
    exactly 2 per window (equal foreground); with half of the image background, each
    window with foreground gets its share of the foreground within one pixel."""
    pilot = auto_pilot.make_pilot(plane_request(), pilot_pixels=64 * W * W, truth_pixels=128,
                                  seed=3, precision="float32")  # fmt: skip
    assert pilot.request.gbuffer.shape == (8 * W, 8 * W) and not pilot.whole
    assert sorted(windows_of(pilot)) == [2] * 64
    holed = plane_request(hole=(slice(0, 256), slice(0, 100)))
    pilot = auto_pilot.make_pilot(holed, pilot_pixels=64 * W * W, truth_pixels=128, seed=3,
                                  precision="float32")  # fmt: skip
    ids = pilot.request.gbuffer.material_id
    fg_per_window = (ids >= 0).reshape(8, W, 8, W).sum(axis=(1, 3)).reshape(-1)
    share = fg_per_window / fg_per_window.sum() * 128
    got = np.bincount(pilot.window, minlength=64)
    assert np.all(np.abs(got - share) <= 1.0), (got, share)
    assert got.sum() == 128 and np.all(ids.reshape(-1)[pilot.pick] >= 0)
    # the first stage is itself spread: half of every window's share, within one
    first = np.bincount(pilot.window[: pilot.stage_end[0]], minlength=64)
    assert np.all(np.abs(first - share / 2) <= 1.5)


@pytest.mark.parametrize(
    ("attenuation", "precision", "edge"),
    [("inverse_square", "float32", 16), ("windowed", "float32", 24), ("windowed", "float64", 16)],
)
def test_pilot_windows_hold_whole_default_blocks(attenuation, precision, edge):
    """The pilot's windows are 16x16, or the lightcuts default's block where larger
    (windowed lights: 6x6 tiles of 4x4 in float32; float64's 2x2 tiles give 12 < 16), as
    many as pilot_pixels makes 16x16 windows, and the truth pixels' windows are those
    windows: 2 truth pixels in each of 64 on a plane."""
    req = plane_request(attenuation=attenuation)
    req = req.derive(precision=precision) if precision != "float32" else req
    assert auto_pilot.pilot_window(req) == edge
    pilot = auto_pilot.make_pilot(req, pilot_pixels=64 * W * W, truth_pixels=128, seed=3,
                                  precision=precision)  # fmt: skip
    assert pilot.request.gbuffer.shape == (8 * edge, 8 * edge)
    assert sorted(windows_of(pilot)) == [2] * 64
    rows, cols = np.divmod(pilot.pick, 8 * edge)
    np.testing.assert_array_equal(pilot.window, (rows // edge) * 8 + cols // edge)


def fake_pilot(windows: int, per_window: int) -> auto_pilot.Pilot:
    n = windows * per_window
    pilot = auto_pilot.Pilot(None, 1.0, False, np.arange(n), np.repeat(np.arange(windows),
                             per_window), (n,), "float32")  # fmt: skip
    pilot.truth = np.ones((n, 3))
    return pilot


def test_window_bound_wide_when_one_window_holds_the_error():
    """Equal rel-RMSE (2 %) two ways over 64 windows x 4 pixels: all in one window, the
    bound is several times the estimate; spread evenly, it is the estimate (within 2 %).
    Both bounds are at least the estimate."""
    pilot = fake_pilot(64, 4)
    n = 256
    spread = np.full((n, 3), 1.02)
    one = np.ones((n, 3))
    one[:4] = 1 + 0.02 * np.sqrt(n / 4)  # the same squared error, in window 0
    a = auto_pilot.pilot_error(pilot, spread, seed=0, max_error=0.01)
    b = auto_pilot.pilot_error(pilot, one, seed=0, max_error=0.01)
    assert a["rel_rmse"] == pytest.approx(0.02) and b["rel_rmse"] == pytest.approx(0.02)
    assert a["rel_rmse"] <= a["rel_rmse_upper95"] <= 1.02 * a["rel_rmse"]
    assert b["rel_rmse_upper95"] >= 1.5 * b["rel_rmse"]
    assert a["windows"] == b["windows"] == 64 and a["truth_pixels"] == n


@pytest.mark.parametrize(("outliers", "ok"), [(0, True), (2, True), (3, False)])
def test_a_tail_fails_a_low_rel_rmse(outliers, ok):
    """256 truth pixels, max_error 1 %: 0.3 % everywhere but ``outliers`` pixels 5 % off
    (rel-RMSE and its bound stay under 1 %): at most 2 (1 %) of them may be over 2 %."""
    pilot = fake_pilot(64, 4)
    image = np.full((256, 3), 1.003)
    image[:: 256 // max(outliers, 1)][:outliers] = 1.05
    err = auto_pilot.pilot_error(pilot, image, seed=0, max_error=0.01)
    assert err["rel_rmse_upper95"] < 0.01 and err["tail_pixels"] == outliers
    assert auto_pilot.meets(err, 0.01) is ok
    assert not auto_pilot.meets({**err, "rel_rmse_upper95": 0.011}, 0.01)


def test_a_tail_pixel_on_the_first_stage_shades_the_rest():
    """An image exact but at one first-stage truth pixel (5 % off): its bound is decisive,
    its tail is not, so the second stage is shaded before judging."""
    req = plane_request(h=128, w=128, n_lights=30)
    pilot = auto_pilot.make_pilot(req, pilot_pixels=16 * W * W, truth_pixels=64, seed=1,
                                  precision="float64")  # fmt: skip
    exact = ml.shade(pilot.request.gbuffer, req.lights, req.materials, precision="float64")
    pilot.shade_truth(pilot.stage_end[0])
    off = exact.reshape(-1, 3).copy()
    off[pilot.pick[0]] *= 1.05
    err = auto_pilot.judge(pilot, off.reshape(exact.shape), 0.01, seed=0)
    assert pilot.shaded == 64 and err["tail_pixels"] == 1 and err["rel_rmse"] < 0.01


def test_truth_in_stages_clear_cases_shade_the_first_only():
    """The exact image: decided on the first stage (half the truth pixels, error 0). An
    image 5 % off with max_error 1 %: not decisive, every stage is shaded and counted."""
    req = plane_request(h=128, w=128, n_lights=30)
    pilot = auto_pilot.make_pilot(req, pilot_pixels=16 * W * W, truth_pixels=64, seed=1,
                                  precision="float64")  # fmt: skip
    exact = ml.shade(pilot.request.gbuffer, req.lights, req.materials, precision="float64")
    pilot.shade_truth(pilot.stage_end[0])
    err = auto_pilot.judge(pilot, exact, 0.01, seed=0)
    assert pilot.shaded == pilot.stage_end[0] == 32 and err["rel_rmse_upper95"] < 1e-9
    err = auto_pilot.judge(pilot, exact * 1.05, 0.01, seed=0)
    assert pilot.shaded == 64 and err["truth_pixels"] == 64
    assert err["rel_rmse"] == pytest.approx(0.05, rel=1e-6)


def test_fingerprint_match_is_checked_by_the_signature(monkeypatch):
    """Lights differing in one element the fingerprint does not sample: equal
    fingerprints, different signatures, and the second call decides again (not cached);
    the same lights again are cached. overhead_parts add up to the overhead."""
    monkeypatch.setattr(auto, "DECISIONS", type(auto.DECISIONS)())
    monkeypatch.setattr(auto, "FINGERPRINTS", {})
    rng = np.random.default_rng(11)
    gb, mats = random_gbuffer(rng, h=8, w=8), random_materials(rng)
    n = 3 * auto_signature.FINGERPRINT_SAMPLE
    lights = ml.Lights(np.c_[rng.uniform(-1, 1, (n, 2)), rng.uniform(1, 2, n), np.ones(n)],
                       np.ones((n, 3)), np.full(n, 1.0 / n))  # fmt: skip
    step = lights.intensity.size // auto_signature.FINGERPRINT_SAMPLE
    intensity = lights.intensity.copy()
    intensity[step // 2] *= 2  # between two sampled elements
    other = ml.Lights(lights.position, lights.color, intensity)
    ra, rb = ShadeRequest(gb, lights, mats), ShadeRequest(gb, other, mats)
    assert auto_signature.fingerprint(ra) == auto_signature.fingerprint(rb)
    assert auto_signature.signature(ra) != auto_signature.signature(rb)
    stats = [{}, {}, {}]
    for lt, st in zip((lights, other, lights), stats, strict=True):
        ml.shade(gb, lt, mats, method="auto", stats=st)
    assert [s["auto"]["cached"] for s in stats] == [False, False, True]
    for s in stats:
        a = s["auto"]
        assert set(a["overhead_parts"]) >= {"signature", "other"}
        assert sum(a["overhead_parts"].values()) == pytest.approx(a["overhead_s"], rel=1e-6)


@pytest.mark.parametrize("method", sorted(auto_cost.LIST_METHODS))
def test_list_bound_is_below_its_prior(method):
    """The cull-only work auto ranks a light list by before sampling influence radii is
    at most its prior's work (else deciding on the bound could skip a candidate)."""
    req = plane_request(h=64, w=64, n_lights=500, attenuation="inverse_square")
    full = resolve_options(REGISTRY[method], {"epsilon": 1e-3})
    pixels = int(req.gbuffer.foreground.sum())
    bound = auto_cost.work_units(method, full, {"mean_lights_per_pixel": 0.0}, req,
                                 pixels=pixels, scale=1.0)  # fmt: skip
    xyz = req.gbuffer.position.reshape(-1, 3)[:64].astype(np.float64)
    prior = auto_cost.prior_measures(method, full, req, sample_xyz=xyz, radii={})
    units = auto_cost.work_units(method, full, prior, req, pixels=pixels, scale=1.0)
    assert 0 < bound <= units


def test_tree_ahead_builds_the_defaults_records_that_lightcuts_then_reuses():
    from manylights.lighttree_pack import get_packed
    from manylights.methods import lightcuts

    req = plane_request(h=64, w=64, n_lights=300, seed=3)
    listed = auto.candidates(req.lights.attenuation)
    assert any(name in auto_cost.TREE_METHODS for name, _ in listed)
    # no tree method among the candidates: nothing is built
    lists_only = [(name, p) for name, p in listed if name not in auto_cost.TREE_METHODS]
    assert auto_pilot.tree_ahead(req, lists_only) is None
    parts = {"tree": 0.0}
    ahead = auto_pilot.tree_ahead(req, listed)
    auto_pilot.await_tree(ahead, parts)
    assert ahead.done() and ahead.exception() is None and parts["tree"] >= 0.0
    d = lightcuts.DEFAULTS
    _, _, times = get_packed(req.lights, req.gbuffer.eye, np.float32, seed=d["tree_seed"],
                             strata=shared_cut_options.effective_strata(d, req.lights),
                             estimate=d["estimate"])  # fmt: skip
    assert times["tree_cached"] and times["tree_build_s"] == 0.0
    # the records are the ones lightcuts packs: its render finds them cached
    _, stats = ml.shade(req.gbuffer, req.lights, req.materials, method="lightcuts",
                        stats=(st := {}), progress=False), st  # fmt: skip
    assert stats["tree_build_s"] == 0.0


def test_brute_force_packs_a_light_set_once_per_eye_and_dtype(rng):
    """auto's truth stages are brute-force calls with one light set: the second call reuses
    the packed records (the same array), another eye or precision packs again, and the image
    is the same as from fresh records."""
    from manylights.methods import brute

    gb, mats = random_gbuffer(rng, h=8, w=8), random_materials(rng)
    lights = random_lights(rng, n=40, attenuation="inverse_square")
    first = ml.shade(gb, lights, mats)
    kept = brute.PACKED[lights][1].records
    again = ml.shade(gb, lights, mats)
    assert brute.PACKED[lights][1].records is kept
    np.testing.assert_array_equal(first, again)
    moved = ml.GBuffer(gb.position, gb.normal, gb.material_id, eye=(0.5, 0.1, 3.0))
    ml.shade(moved, lights, mats)
    assert brute.PACKED[lights][1].records is not kept
    ml.shade(gb, lights, mats, precision="float64")
    assert brute.PACKED[lights][0][1] == "float64"
