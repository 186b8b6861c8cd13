"""``manylights bench --preset many``: its configuration, and the summary block of report.md."""

from __future__ import annotations

import time

import numpy as np
import pytest

from manylights.bench import accuracy, scenes, summary, timing, truth
from manylights.bench.cli import config_from_args
from manylights.bench.runners import Runner, built_something
from manylights.bench.sweep import MANY, BenchConfig, Sweep
from manylights.cli import build_parser
from manylights.pixels import select_pixels


def _config(*argv):
    return config_from_args(build_parser().parse_args(["bench", *argv]))


def test_preset_many_is_families_1_3_5_at_1080p_with_1e4_to_1e6_lights():
    cfg = _config("--preset", "many")
    assert cfg.preset == "many" and cfg.scenes == ("clusters", "vpl", "glossy")
    assert cfg.resolutions == ((1920, 1080),) and cfg.lights == (10**4, 10**5, 10**6)
    assert set(cfg.methods) == {"brute", "lightcuts", "stochastic", "auto"}
    assert cfg.placements is None  # each family with its own lights
    assert cfg.reference_budget_s == MANY["reference_budget_s"] < cfg.budget_s
    assert _config("--preset", "many", "--lights", "100").lights == (100,)
    with pytest.raises(ValueError, match="--quick and --preset many contradict"):
        _config("--quick", "--preset", "many")


def _run(scene, n, key, label, status="ok", total=None, rel=None, within=1.0, **extra):
    run = {
        "scene": scene,
        "width": 1920,
        "height": 1080,
        "placement": "family",
        "n_lights": n,
        "impl": "manylights",
        "key": key,
        "method": key.split("/")[0],
        "label": f"manylights {label}",
        "status": status,
        "timing": None,
        "accuracy": None,
    }
    if status == "ok":
        run["timing"] = {"total_s": {"median": total}, "first_call_s": 2 * total}
        run["accuracy"] = {"rel_rmse": rel, "frac_above_2pct": 1 - within, "pixels": 1000}
    run.update(extra)
    return run


def test_summary_picks_the_fastest_setting_within_1_percent():
    cuts = {"cut_mean": 412.0, "unmet_fraction": 0.013}
    runs = [
        _run("vpl", 10**6, "brute/float32/specialized", "brute", "skipped", predicted_s=1234.0),
        _run("vpl", 10**6, "lightcuts/float32/a", "lightcuts float32 a", total=3.0, rel=0.02),
        _run(
            "vpl", 10**6, "lightcuts/float32/b", "lightcuts float32 b", total=5.0, rel=0.009,
            within=0.995, method_stats=cuts,
        ),
        _run("vpl", 10**6, "lightcuts/float32/c", "lightcuts float32 c", total=7.0, rel=0.001),
        _run(
            "vpl", 10**6, "auto/float32/x", "auto", total=9.0, rel=0.004,
            method_stats={"auto_chosen": {"method": "lightcuts", "options": {"cut_block": 4}}},
        ),
        _run("glossy", 10**4, "lightcuts/float32/a", "lightcuts float32 a", total=1.0, rel=0.5),
    ]  # fmt: skip
    lines = summary.summary_lines({"runs": runs})
    assert lines[0] == "## Summary"
    row = next(line for line in lines if line.startswith("| vpl | 1920x1080 | 1,000,000 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # a (3 s) misses 1 %; b is the fastest within it; brute predicted; auto and its choice
    best = ["lightcuts float32 b", "5.00", "10.00", "9.00e-03", "99.50%"]
    assert cells[3:8] == best
    # the Wilson 95 % lower bound of 99.5 % of 1,000 reference pixels within 2 %: 98.98 %
    assert cells[8] == "98.98% (1,000)" and cells[9:11] == ["412", "0.013"]
    assert cells[11:] == ["1,234 (predicted)", "9.00", "lightcuts cut_block=4"]
    glossy = next(line for line in lines if line.startswith("| glossy |"))
    assert "| none |" in glossy  # nothing within 1 %
    vpl_rows = [line for line in lines if line.startswith("| vpl | 1920x1080 | 1,000,000 |")]
    assert len(vpl_rows) == 2  # the summary and the light-tree cuts table
    assert "412 / 0.013 (9.0e-03)" in vpl_rows[1] and "- / - (2.0e-02)" in vpl_rows[1]


def test_summary_takes_a_lightcuts_run_without_a_reference():
    # a timed run whose reference did not fit the budget (or was cut off) has no accuracy
    runs = [_run("clusters", 10**6, "lightcuts/float32/a", "lightcuts float32 a", total=4.0)]
    runs[0]["accuracy"] = None
    lines = summary.summary_lines({"runs": runs})
    row = next(line for line in lines if line.startswith("| clusters | 1920x1080 | 1,000,000 |"))
    assert "| none |" in row  # not within 1 %: its error is unknown
    cuts = [line for line in lines if line.startswith("| clusters |")][1]
    assert "(no reference)" in cuts


# -- what keeps --preset many within its 5 minutes ---------------------------------------


def test_fixed_plus_linear_recovers_fixed_and_per_unit_costs():
    fixed, per = timing.fixed_plus_linear(1e4, 0.5 + 2e-6 * 1e4, 4e4, 0.5 + 2e-6 * 4e4)
    assert fixed == pytest.approx(0.5, rel=1e-12) and per == pytest.approx(2e-6, rel=1e-12)
    assert timing.fixed_plus_linear(4e4, 0.58, 1e4, 0.52) == pytest.approx((fixed, per))
    # a pilot's fixed 0.5 s scaled by the pixel ratio (1.86e6 / 4e4 = 46x) would be 23 s
    assert fixed + per * 1.86e6 == pytest.approx(4.22, rel=1e-9)
    # noise: a time that falls as the size grows is all fixed (the larger time)
    assert timing.fixed_plus_linear(1e4, 0.7, 4e4, 0.6) == (0.7, 0.0)
    # a line crossing zero below n1 keeps its slope, fixed 0: above both points
    fixed, per = timing.fixed_plus_linear(1e4, 0.1, 2e4, 1.1)
    assert fixed == 0.0 and per == pytest.approx(1e-4)
    assert per * 1e4 >= 0.1 and per * 2e4 >= 1.1
    with pytest.raises(ValueError, match="different positive"):
        timing.fixed_plus_linear(1e4, 1.0, 1e4, 2.0)
    with pytest.raises(ValueError, match=">= 0"):
        timing.fixed_plus_linear(1e4, -1.0, 2e4, 2.0)


def test_pilot_prediction_is_the_two_point_fit_at_the_frame(monkeypatch):
    # a fake clock: each call costs 0.3 s + 1e-5 s per foreground pixel it shades
    scene = scenes.make_scene("glossy", (320, 180), 0)
    lights = scenes.make_lights(scenes.default_placement("glossy"), 100, scene, 0)
    now = [0.0]

    def call(sc, _lights):
        now[0] += 0.3 + 1e-5 * int((sc.gbuffer.material_id >= 0).sum())
        return None, {"programs_built": 0}

    monkeypatch.setattr(time, "perf_counter", lambda: now[0])
    runner = Runner("fake", "manylights", "lightcuts", "float32", True, "fake", call)
    fit = runner.pilot(scene, lights, 4)
    n1, n2 = fit["pixels"]
    assert 0 < n1 < n2 < scene.foreground.size  # about 1/64 and 1/16 of the frame
    assert fit["seconds"] == pytest.approx([0.3 + 1e-5 * n1, 0.3 + 1e-5 * n2], rel=1e-9)
    assert fit["fixed_s"] == pytest.approx(0.3) and fit["per_pixel_s"] == pytest.approx(1e-5)
    assert fit["predicted_s"] == pytest.approx(0.3 + 1e-5 * scene.foreground.size, rel=1e-9)


def test_measure_takes_the_first_call_as_a_sample_unless_it_built():
    calls = []

    def fn():
        calls.append(1)
        return np.zeros(1), {"kernel_s": 0.1, "programs_built": int(len(calls) == 1)}

    kw = dict(min_time_s=0.0, budget_s=60.0, max_repeats=1, warmup=built_something)
    _, m = timing.measure(fn, **kw)  # the first call compiled: a warm-up, then one sample
    assert len(calls) == 2 and len(m.total) == 1 and m.note == ""
    _, m = timing.measure(fn, **kw)  # nothing built: the first call is the sample
    assert len(calls) == 3 and len(m.total) == 1 and "first call is a sample" in m.note
    with pytest.raises(TypeError, match="warmup"):
        timing.measure(fn, min_time_s=0.0, budget_s=1.0, warmup="yes")


def test_built_something_reads_kernel_builds_and_tree_builds():
    assert built_something({"programs_built": 2})
    assert built_something({"method_stats": {"tree_build_s": 0.4}})
    assert not built_something({"method_stats": {"tree_build_s": 0.4}}, tree_counts=False)
    assert not built_something({"programs_built": 0, "method_stats": {"tree_build_s": 0.0}})


def test_lower_bound_of_the_fraction_within_2_percent():
    # Wilson, one-sided 95 %: all of n within says >= n / (n + z^2)
    for n in (73, 560, 1024):
        assert accuracy.lower_bound(1.0, n) == pytest.approx(n / (n + 1.645**2), rel=1e-12)
    assert accuracy.lower_bound(1.0, 73) < 0.97 < 0.995 < accuracy.lower_bound(1.0, 560)
    assert accuracy.lower_bound(0.5, 100) == pytest.approx(0.4189, abs=1e-3)
    with pytest.raises(ValueError, match="fraction"):
        accuracy.lower_bound(1.2, 10)


def test_float64_kernel_truth_agrees_with_numpy_and_a_wrong_one_is_caught():
    scene = scenes.make_scene("glossy", (96, 54), 0)
    lights = scenes.make_lights(scenes.default_placement("glossy"), 300, scene, 0)
    pixels = accuracy.sample_pixels(scene.foreground, 32, 0)
    gb = select_pixels(scene.gbuffer, pixels)
    rows = truth.shade_rows("float64-kernel", gb, scene, lights)
    check = truth.checked(scene, lights, pixels, rows, 6)
    assert check["ok"] and check["pixels"] == 6 and check["max_rel_diff"] <= 1e-12
    assert np.allclose(check["numpy_rows"], truth.shade_rows("numpy", gb, scene, lights)[:6])
    wrong = rows.copy()
    wrong[3] *= 1 + 1e-6
    assert not truth.checked(scene, lights, pixels, wrong, 6)["ok"]
    with pytest.raises(ValueError, match="reference engine"):
        truth.shade_rows("float32", gb, scene, lights)


def test_many_style_sweep_runs_auto_first_and_repeats_only_what_built():
    cfg = BenchConfig(
        scenes=("glossy",), resolutions=((96, 54),), lights=(300, 3000),
        methods=("lightcuts", "auto", "stochastic"), precisions=("float32",),
        kernels=("specialized",), only=MANY["only"], budget_s=30.0, min_time_s=0.0,
        max_repeats=1, max_subset=48, min_subset=8, full_reference_s=0.0, peak_s=0.05,
        reference="float64-kernel", reference_check=4, warmup="if_built",
    )  # fmt: skip
    sweep = Sweep(cfg, progress=False)
    assert sweep.runners[0].method == "auto"
    calls: dict[str, list[dict]] = {}
    for r in sweep.runners:

        def counted(scene, lights, call=r.call, key=r.key):
            img, parts = call(scene, lights)
            calls.setdefault(key, []).append(parts)
            return img, parts

        r.call = counted
    sweep.run()
    methods = [r["method"] for r in sweep.runs if r["impl"] == "manylights"]
    assert methods[2] == "auto" and methods[3] == "auto"  # last in the first group, then first
    refs = [r for r in sweep.runs if r["impl"] == "reference"]
    assert len(refs) == 2
    for ref in refs:
        assert ref["status"] == "ok" and ref["accuracy"]["pixels"] == 48
        assert ref["truth_check"]["ok"] and ref["truth_check"]["pixels"] == 4
    ok = [r for r in sweep.runs if r["impl"] == "manylights" and r["status"] == "ok"]
    assert {r["method"] for r in ok} == {"auto", "lightcuts", "stochastic"}
    for r in ok:
        assert r["timing"]["repeats"] == 1 and r["accuracy"]["pixels"] == 48
    for key, parts in calls.items():  # one call per group, and one more after a build
        tree_counts = not key.startswith("auto/")
        built = sum(built_something(p, tree_counts=tree_counts) for p in parts)
        assert len(parts) == 2 + built, key
    with pytest.raises(ValueError, match="warmup"):
        Sweep(BenchConfig(warmup="sometimes"), progress=False)
    with pytest.raises(ValueError, match="reference engine"):
        Sweep(BenchConfig(reference="float32"), progress=False)


def test_a_float64_kernel_truth_that_fails_its_check_leaves_numpys_pixels(monkeypatch):
    monkeypatch.setattr(truth, "CHECK_TOLERANCE", -1.0)  # every check fails
    cfg = BenchConfig(
        scenes=("vpl",), resolutions=((96, 54),), lights=(300,), methods=("lightcuts",),
        precisions=("float32",), kernels=("specialized",), only=MANY["only"],
        budget_s=30.0, min_time_s=0.0, max_repeats=1, max_subset=48, min_subset=8,
        full_reference_s=0.0, peak_s=0.05, reference="float64-kernel", reference_check=5,
    )  # fmt: skip
    sweep = Sweep(cfg, progress=False)
    sweep.run()
    ref, run = sweep.runs
    assert not ref["truth_check"]["ok"] and ref["accuracy"]["pixels"] == 5
    assert run["status"] == "ok" and run["accuracy"]["pixels"] == 5
    assert len(sweep.notes) == 1 and "the truth is NumPy's 5 px only" in sweep.notes[0]
