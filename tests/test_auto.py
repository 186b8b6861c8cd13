"""method="auto": a cost model picks the candidate predicted fastest among those whose pilot
error meets max_error, and that choice meets max_error against float64 (random scenes and
two scene families); small renders skip the pilot; no timer decides (fresh decision caches,
the same calibration: equal decisions); the calibration's disk cache; the model's ordering
with made-up calibrations; stats["auto"] as documented; clear refusals of bad options.

Calibrations are made up where a test depends on which side of the pilot's cost brute
force falls (a measured one depends on the machine): ``fixed_calibration``."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_materials
from manylights.bench.families import AMBIENT_LIGHT, family_lights
from manylights.bench.scenes import family_bench_scene
from manylights.methods import auto, auto_cost
from manylights.methods.protocol import ShadeRequest
from manylights.metrics import rel_rmse

#: Seconds per brute-force pixel-light on this project's 2-core box (measured ~1.1e-9):
#: a made-up calibration near it keeps decisions independent of the machine running tests.
BOX = 1.5e-9


def made_up(s_per_unit: float) -> auto_cost.Calibration:
    return auto_cost.Calibration(s_per_unit, "made up", "any", 1, "2026-12-15T00:00:00Z",
                                 source="given")  # fmt: skip


@pytest.fixture
def fixed_calibration(monkeypatch):
    """auto calibrates to ``BOX`` (or what the test sets) with empty decision caches."""
    monkeypatch.setattr(auto, "DECISIONS", type(auto.DECISIONS)())
    cal = {"s": BOX}
    monkeypatch.setattr(auto_cost, "calibrate", lambda request: made_up(cal["s"]))
    return cal


def held_out_lights(rng, attenuation, n=3000):
    xyz = np.c_[rng.uniform(-1.2, 1.2, (n, 2)), rng.uniform(0.3, 1.5, n)]
    radius = rng.uniform(0.2, 0.6, n) if attenuation == "windowed" else None
    return ml.Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.5, 1.5, n) / n,
        attenuation=attenuation,
        radius=radius,
    )


@pytest.fixture(scope="module")
def many_lights():
    """48×64 pixels × 20,000 dim inverse-square lights, a seed not used while developing
    auto; on a slow machine (2e-8 s per pixel-light) brute force is predicted at ~1 s,
    several times a light-tree method, so auto must trade."""
    rng = np.random.default_rng(2024)
    gb = random_gbuffer(rng, h=48, w=64)
    mats = random_materials(rng)
    lights = held_out_lights(rng, "inverse_square", n=20_000)
    return gb, lights, mats, ml.shade(gb, lights, mats, precision="float64")


TARGET = 0.03


def test_auto_chooses_an_approximate_method_near_the_target(many_lights, fixed_calibration):
    """Not brute force; the whole image within the target against float64, and near it:
    auto spends the error it is allowed."""
    fixed_calibration["s"] = 2e-8
    gb, lights, mats, truth = many_lights
    stats = {}
    img = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=stats)
    a = stats["auto"]
    chosen = a["chosen"]
    assert chosen["method"] != "brute" and chosen["rel_rmse"] > 1e-4, chosen
    err = rel_rmse(img, truth)
    assert TARGET / 20 <= err <= TARGET
    assert chosen["rel_rmse_upper95"] <= TARGET
    assert err <= 2 * chosen["rel_rmse_upper95"]  # the pilot's estimate stood for the image
    assert a["pilot"] and a["pilot_scale"] == 1.0  # the pilot was the whole image
    assert [c for c in a["candidates"] if "refused" in c] == []  # (epsilon given)
    brute_s = gb.foreground.sum() * len(lights) * 2e-8
    assert chosen["predicted_s"] < brute_s


@pytest.mark.parametrize("family", ["clusters", "glossy"])
def test_auto_meets_max_error_on_scene_families(family, fixed_calibration):
    """Two families (lights hugging the surfaces; shininess up to 1000 and non-integer),
    seed 3 (not tuned on), 160×120 × 1e4 lights: the image within max_error of float64,
    whatever auto chose, and a pilot that ran (a slow machine's calibration: brute force
    predicted above the pilot's cost)."""
    fixed_calibration["s"] = 2e-8
    scene = family_bench_scene(family, (160, 120), 3)
    lights = family_lights(scene.family, 10_000).lights
    args = (scene.gbuffer, lights, scene.materials)
    truth = ml.shade(*args, ambient_light=AMBIENT_LIGHT, precision="float64")
    stats = {}
    img = ml.shade(*args, ambient_light=AMBIENT_LIGHT, method="auto", max_error=0.02,
                   stats=stats)  # fmt: skip
    assert stats["auto"]["pilot"], stats["auto"]["chosen"]["reason"]
    assert rel_rmse(img, truth) <= 0.02, stats["auto"]["chosen"]


def test_same_inputs_same_decision_in_fresh_caches(many_lights, fixed_calibration):
    """No timer decides: two decisions from empty caches with one calibration are equal,
    candidate by candidate (predictions, errors, skips), and so are the images."""
    fixed_calibration["s"] = 2e-8
    gb, lights, mats, _ = many_lights
    runs = []
    for _ in range(2):
        auto.DECISIONS.clear()
        stats = {}
        image = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=stats)
        assert not stats["auto"]["cached"]
        timing = ("overhead_s", "overhead_cpu_s", "tree_build_s", "overhead_parts")
        runs.append((image, {k: v for k, v in stats["auto"].items() if k not in timing}))
    (a, first), (b, second) = runs
    assert first == second
    assert sum("predicted_s" in c for c in first["candidates"]) >= 1
    np.testing.assert_array_equal(a, b)


def test_auto_same_inputs_same_choice_same_image(many_lights):
    """Issue 11 item 7: the same call twice (also with new records holding the same
    values) is served from the decision cache: the same choice and image."""
    gb, lights, mats, _ = many_lights
    first, second, copied = {}, {}, {}
    a = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=first)
    b = ml.shade(gb, lights, mats, method="auto", max_error=TARGET, stats=second)
    same = ml.Lights(
        np.array(lights.position), np.array(lights.color), np.array(lights.intensity),
        attenuation=lights.attenuation,
    )  # fmt: skip
    c = ml.shade(gb, same, mats, method="auto", max_error=TARGET, stats=copied)
    assert second["auto"]["cached"] and copied["auto"]["cached"]
    assert second["auto"]["chosen"] == first["auto"]["chosen"] == copied["auto"]["chosen"]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_auto_decides_again_when_the_inputs_change():
    """A light moved in place of a copy: a new decision, not the one kept for the old set."""
    rng = np.random.default_rng(11)
    gb, mats = random_gbuffer(rng, h=8, w=8), random_materials(rng)
    lights = held_out_lights(rng, "windowed", n=50)
    first, again, moved_stats = {}, {}, {}
    ml.shade(gb, lights, mats, method="auto", stats=first)
    ml.shade(gb, lights, mats, method="auto", stats=again)
    moved = lights.position.copy()
    moved[0, 2] += 0.5
    other = ml.Lights(moved, lights.color, lights.intensity, "windowed", lights.radius)
    ml.shade(gb, other, mats, method="auto", stats=moved_stats)
    assert [s["auto"]["cached"] for s in (first, again, moved_stats)] == [False, True, False]


def test_small_renders_skip_the_pilot():
    """32×32 × 500 lights (1.6e7 pixel-lights, measured calibration): brute force is
    predicted under what a pilot costs, so it runs with no pilot, no candidate, and gives
    brute force's image; stats["auto"] has every documented key."""
    rng = np.random.default_rng(5)
    gb, mats = random_gbuffer(rng, h=32, w=32), random_materials(rng)
    lights = held_out_lights(rng, "inverse_square", n=500)
    stats = {}
    img = ml.shade(gb, lights, mats, method="auto", stats=stats)
    a = stats["auto"]
    assert set(a) == set(auto.AUTO_STATS)
    assert not a["pilot"] and a["candidates"] == [] and a["chosen"]["method"] == "brute"
    assert a["predicted_s"] < auto_cost.EVAL_FIXED_S, a["chosen"]["reason"]
    assert a["calibration"]["s_per_unit"] > 0
    np.testing.assert_array_equal(img, ml.shade(gb, lights, mats, method="brute"))


def request_of(gb, lights, mats):
    return ShadeRequest(gb, lights, mats)


def test_model_ordering_with_made_up_calibrations(many_lights):
    """A calibration so fast that brute force beats any pilot: no pilot. One so slow that
    it does not: candidates listed by prior time; each one skipped had a prior above the
    best prediction found; the choice is the least predicted of those meeting the target."""
    gb, lights, mats, _ = many_lights
    request = request_of(gb, lights, mats)
    opts = dict(max_error=TARGET, pilot_pixels=4096, truth_pixels=256, seed=0)
    fast, _, _ = auto.choose(request, **opts, calibration=made_up(1e-13))
    assert not fast["pilot"] and fast["chosen"]["method"] == "brute"
    slow, _, _ = auto.choose(request, **opts, calibration=made_up(2e-8))
    cands = slow["candidates"]
    priors = [c["prior_s"] for c in cands]
    assert priors == sorted(priors)
    best = slow["chosen"]["predicted_s"]
    for c in cands:  # a candidate skipped as too slow was predicted slower than the choice
        if c.get("skipped", "").startswith("prior"):
            assert c["prior_s"] + auto_cost.EVAL_FIXED_S >= best, c
    assert any("skipped" in c for c in cands) and any("predicted_s" in c for c in cands)
    meeting = [c for c in cands if c.get("rel_rmse_upper95", 1) <= TARGET]
    assert best == min(c["predicted_s"] for c in meeting)
    assert slow["calibration"]["source"] == "given"


def test_work_model_orders_settings_as_their_work(many_lights):
    """The work model, on one set of measures: a shared cut is cheaper than per-tile cuts
    of the same size, more strata cost more, more samples cost more; brute force is P·N."""
    gb, lights, mats, _ = many_lights
    request = request_of(gb, lights, mats)
    px = 1000

    def units(method, measures, **options):
        full = ml.methods.resolve_options(ml.methods.get(method), options)
        return auto_cost.work_units(method, full, measures, request, pixels=px, scale=1.0)

    cut = {"cut_mean": 500, "virtual_lights_mean": 2000}
    assert units("lightcuts", cut, cut_block=4) < units("lightcuts", cut, cut_block=1)
    deeper = {"cut_mean": 500, "virtual_lights_mean": 4000}
    assert units("lightcuts", cut, cut_block=4) < units("lightcuts", deeper, cut_block=4, strata=3)
    depth = {"depth_mean": 6.0}
    assert units("stochastic", depth, samples=16) < units("stochastic", depth, samples=64)
    assert units("brute", {}) == px * len(lights)
    # the accuracy ladder: from stochastic's 16 samples at 20 % error, 64 samples give at
    # best 5 %; fewer samples no better than measured; other options differ: no claim
    full = {"samples": 16, "seed": 0, "tree_seed": 0}
    hope = auto_cost.optimistic_error
    assert hope("stochastic", {**full, "samples": 64}, "stochastic", full, 0.2) == 0.05
    assert hope("stochastic", {**full, "samples": 4}, "stochastic", full, 0.2) == 0.2
    assert hope("stochastic", {**full, "seed": 1}, "stochastic", full, 0.2) is None
    assert hope("lightcuts", {}, "stochastic", full, 0.2) is None
    with pytest.raises(ValueError, match="auto has no cost model for method='auto'"):
        auto_cost.work_units("auto", {}, {}, request, pixels=px, scale=1.0)


def test_calibration_kept_on_disk(monkeypatch, tmp_path):
    """Measured once, then read back from the cache dir by a fresh process (here: an empty
    in-memory table); a damaged file is measured again; "off" writes nothing."""
    rng = np.random.default_rng(9)
    gb, mats = random_gbuffer(rng, h=16, w=16), random_materials(rng)
    request = request_of(gb, held_out_lights(rng, "inverse_square", n=200), mats)
    monkeypatch.setenv("MANYLIGHTS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(auto_cost, "CALIBRATIONS", {})
    first = auto_cost.calibrate(request)
    assert first.source == "measured" and first.s_per_unit > 0 and first.px_lights >= 1e7
    (path,) = tmp_path.glob("calibration-*.json")
    assert first.path == str(path)
    assert auto_cost.calibrate(request).source == "memory"
    auto_cost.CALIBRATIONS.clear()
    again = auto_cost.calibrate(request)
    assert again.source == "disk" and again.s_per_unit == first.s_per_unit
    path.write_text("{not json")
    auto_cost.CALIBRATIONS.clear()
    assert auto_cost.calibrate(request).source == "measured"
    assert json.loads(path.read_text())  # rewritten whole
    monkeypatch.setenv("MANYLIGHTS_CACHE_DIR", "off")
    assert auto_cost.cache_dir() is None


def test_auto_float64_with_directional_lights():
    """float64 and a mix of point and directional lights: the target met against the
    reference; at a target only exact candidates meet, float64 exactness (1e-12)."""
    rng = np.random.default_rng(7)
    gb, mats = random_gbuffer(rng, h=24, w=32), random_materials(rng)
    point = held_out_lights(rng, "inverse_square", n=2000)
    n_dir = 6
    sun = np.c_[rng.normal(size=(n_dir, 3)) + [0, 0, 2], np.zeros(n_dir)]
    lights = ml.Lights(
        np.r_[point.position, sun],
        np.r_[point.color, rng.uniform(0, 1, (n_dir, 3))],
        np.r_[point.intensity, np.full(n_dir, 0.05)],
        attenuation="inverse_square",
    )
    truth = ml.reference.shade(gb, lights, mats)
    for target, tol in ((0.02, 0.02), (1e-9, 1e-12)):
        stats = {}
        img = ml.shade(
            gb, lights, mats, method="auto", precision="float64", max_error=target, stats=stats
        )
        assert img.dtype == np.float64
        assert rel_rmse(img, truth) <= tol, stats["auto"]["chosen"]


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"max_error": 0}, ValueError, r"max_error must be a number in \(0, 1\)"),
        ({"max_error": 1.5}, ValueError, r"max_error must be a number in \(0, 1\)"),
        ({"pilot_pixels": 0}, ValueError, r"pilot_pixels must be an integer >= 1, got 0"),
        ({"truth_pixels": 2.5}, ValueError, r"truth_pixels must be an integer >= 1, got 2.5"),
        ({"epsilon": 1e-3}, TypeError, r"method='auto' takes no option 'epsilon'"),
    ],
)
def test_auto_rejects_bad_options(options, error, match):
    rng = np.random.default_rng(1)
    gb = random_gbuffer(rng, h=8, w=8)
    lights = held_out_lights(rng, "windowed", n=10)
    with pytest.raises(error, match=match):
        ml.shade(gb, lights, random_materials(rng), method="auto", **options)


def test_render_prints_what_auto_chose_and_why(tmp_path, capsys, fixed_calibration):
    """`manylights render --method auto`: the method, its options, the predicted time and
    the pilot's error bound (or that brute force is exact), and why."""
    from manylights import cli

    args = ["render", "--demo", "--resolution", "48x27", "--supersample", "1"]
    args += ["--method", "auto", "--out", str(tmp_path)]
    fixed_calibration["s"] = 1e-12  # brute force is cheaper than any pilot
    assert cli.main([*args, "--lights", "64"]) == 0
    out = capsys.readouterr().out
    assert "auto chose brute (specialize=True, compensated=True): predicted " in out
    assert "exact (float rounding), max_error 0.01" in out
    assert "why: brute force predicted" in out and "no pilot" in out
    fixed_calibration["s"] = 2e-8  # brute force is not: a pilot runs
    args[3] = "96x54"
    assert cli.main([*args, "--lights", "20000", "--option", "max_error=0.05"]) == 0
    out = capsys.readouterr().out
    chose = next(line for line in out.splitlines() if line.startswith("auto chose "))
    if "auto chose brute" in chose:  # (no candidate met the target within the budget)
        assert "why: no candidate met max_error=0.05" in out, out
    else:
        assert re.search(r"predicted \S+ s, pilot rel-RMSE bound \S+, max_error 0.05$", chose)
    assert re.search(r"; [1-9]\d* of \d+ candidates run on the pilot; choosing took", out), out


def test_no_lights_is_the_ambient_term_without_a_calibration():
    """An empty light set (valid: ambient only) needs no pilot and no calibration."""
    rng = np.random.default_rng(5)
    gb, mats = random_gbuffer(rng, h=8, w=8), random_materials(rng)
    lights = ml.Lights(np.zeros((0, 4)), np.zeros((0, 3)), attenuation="inverse_square")
    stats: dict = {}
    img = ml.shade(gb, lights, mats, method="auto", ambient_light=(0.2, 0.1, 0.3), stats=stats)
    expected = ml.reference.shade(gb, lights, mats, ambient_light=(0.2, 0.1, 0.3))
    np.testing.assert_allclose(img, expected, rtol=1e-6, atol=0)
    chosen = stats["auto"]["chosen"]
    assert chosen["method"] == "brute" and "no lights" in chosen["reason"]
    assert stats["auto"]["calibration"] is None
