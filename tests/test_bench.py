"""``manylights bench``: the --quick run's outputs, its schema, and its error columns.

One ``--quick`` sweep (module fixture, ~90 s on 2 idle cores) feeds most tests. No test
asserts anything about speed.
"""

from __future__ import annotations

import csv
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import manylights as ml  # noqa: E402
from manylights import metrics  # noqa: E402
from manylights.bench import accuracy, charts, scenes, schema, vtk_peer  # noqa: E402
from manylights.bench.groups import Group  # noqa: E402
from manylights.bench.report import CSV_COLUMNS  # noqa: E402
from manylights.bench.runners import build_runners  # noqa: E402
from manylights.bench.sweep import BenchConfig, Sweep  # noqa: E402
from manylights.bench.timing import (  # noqa: E402
    FLOPS_BLINN_CONST32_POINT,
    FLOPS_DIFFUSE_POINT,
    power_flops,
)
from manylights.cli import main  # noqa: E402
from manylights.pixels import select_pixels  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out, json.loads((out / "results.json").read_text())


def test_results_json_matches_schema(quick):
    _, doc = quick
    assert schema.validate(doc) == []
    assert doc["complete"] is True
    impls = {r["impl"] for r in doc["runs"]}
    assert {"manylights", "reference"} <= impls
    ok = [r for r in doc["runs"] if r["status"] == "ok"]
    assert ok and all(r["timing"]["kernel_s"]["median"] > 0 for r in ok)
    for r in doc["runs"]:
        assert (r["status"] == "ok") == (r["reason"] is None), r["id"]


def test_schema_checker_reports_errors():
    bad = {"schema_version": 1, "runs": [{"id": 3}]}
    errors = schema.validate(bad)
    assert "$: missing key machine" in errors
    assert any(e.startswith("$.runs[0].id: expected string") for e in errors)


def test_csv_has_one_row_per_run(quick):
    out, doc = quick
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(doc["runs"])
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [r["id"] for r in rows] == [r["id"] for r in doc["runs"]]


@pytest.mark.parametrize("name", sorted(charts.TITLES))
def test_chart_is_a_png_of_the_expected_size(quick, name):
    out, _ = quick
    path = out / name
    assert path.stat().st_size > 0
    img = mpimg.imread(path)
    assert img.shape[:2] == (charts.CHART_SIZE[1], charts.CHART_SIZE[0])
    assert img[..., :3].std() > 0  # not blank


def test_report_embeds_every_chart_and_the_table(quick):
    out, doc = quick
    text = (out / "report.md").read_text()
    for name in charts.TITLES:
        assert f"]({name})" in text
    assert text.count("| manylights brute float32 specialized |") == sum(
        r["key"] == "brute/float32/specialized" for r in doc["runs"]
    )
    assert not list(out.glob(".*.tmp*"))  # atomic writes leave no temporary files


def test_brute_force_error_columns_agree_with_direct_reference(quick):
    """Recompute rel-RMSE, max rel error and the >1 %/>2 % fractions of every brute-force
    run at 160x120 (full image and pixel subsets) from ``reference.shade`` directly."""
    _, doc = quick
    runs = [
        r
        for r in doc["runs"]
        if r["method"] == "brute"
        and r["impl"] == "manylights"
        and r["status"] == "ok"
        and r["width"] == 160
    ]
    assert {r["accuracy"]["mode"] for r in runs} == {"full", "subset"}
    seed = doc["config"]["seed"]
    built: dict = {}
    for r in runs:
        key = (r["scene"], r["width"], r["height"])
        if key not in built:
            built[key] = scenes.make_scene(r["scene"], (r["width"], r["height"]), seed)
        scene = built[key]
        lights = scenes.make_lights(r["placement"], r["n_lights"], scene, seed)
        acc = r["accuracy"]
        pixels = scene.foreground
        if acc["mode"] == "subset":
            pixels = accuracy.sample_pixels(scene.foreground, acc["pixels"], seed)
        truth = ml.reference.shade(
            select_pixels(scene.gbuffer, pixels),
            lights,
            scene.materials,
            **scene.shade_kwargs,
        ).reshape(-1, 3)
        img = ml.shade(
            scene.gbuffer,
            lights,
            scene.materials,
            precision=r["precision"],
            specialize=r["specialize"],
            **scene.shade_kwargs,
        )
        got = img.reshape(-1, 3)[pixels]
        assert acc["pixels"] == pixels.size
        np.testing.assert_allclose(
            acc["rel_rmse"], metrics.rel_rmse(got, truth), rtol=1e-6, err_msg=r["id"]
        )
        np.testing.assert_allclose(
            acc["max_rel_error"], metrics.max_rel_error(got, truth), rtol=1e-6, err_msg=r["id"]
        )
        for t, col in ((0.01, "frac_above_1pct"), (0.02, "frac_above_2pct")):
            assert acc[col] == metrics.frac_above(got, truth, t), r["id"]
        assert acc["nan_count"] == acc["inf_count"] == 0
        lo, hi = acc["rel_rmse_ci95"]
        assert lo <= acc["rel_rmse"] * (1 + 1e-9) and hi >= acc["rel_rmse"] * (1 - 1e-9)


def test_vtk_peer_is_stopped_or_marked_not_comparable(quick):
    _, doc = quick
    vtk = [r for r in doc["runs"] if r["impl"] == "vtk"]
    if not any(r["status"] == "ok" for r in vtk):
        pytest.skip("VTK did not run on this machine")
    for r in vtk:
        if r["status"] == "ok":
            assert r["accuracy"]["comparable"] is False
            assert r["model_check"]["pixels"] > 0
            assert r["timing"]["first_frame_s"] > 0
        elif r["scene"] == "random":
            assert "no meshes" in r["reason"]


def test_budget_skips_brute_force_at_1080p_and_a_million_lights():
    """The predictor alone decides: nothing at this size is shaded."""
    cfg = BenchConfig(
        scenes=("random",),
        resolutions=((1920, 1080),),
        lights=(10**6,),
        methods=("brute",),
        precisions=("float32",),
        kernels=("specialized",),
        budget_s=60.0,
    )
    sweep = Sweep(cfg, progress=False)
    scene = scenes.make_scene("random", (1920, 1080), 0)
    lights = scenes.make_lights("uniform", 10**6, scene, 0)
    group = Group(scene, "uniform", lights, scene.foreground[:1], np.zeros((1, 3)), True)
    rec = sweep._run(group, sweep.runners[0])
    assert rec["status"] == "skipped"
    assert "over budget" in rec["reason"] and "--budget-s 60" in rec["reason"]


def test_runners_follow_methods_and_filters():
    runners, _ = build_runners(
        ("brute",),
        ("float32", "float64"),
        ("specialized", "general"),
        only=("*/float32/*", "brute/float64/specialized"),
    )
    assert [r.key for r in runners] == [
        "brute/float32/specialized",
        "brute/float32/general",
        "brute/float64/specialized",
    ]
    with pytest.raises(ValueError, match="unknown --methods"):
        build_runners(("nope",), ("float32",), ("specialized",))


@pytest.mark.parametrize("placement", scenes.PLACEMENTS)
def test_light_placements_are_seeded(placement):
    scene = scenes.make_scene("random", (16, 12), 0)
    a = scenes.make_lights(placement, 50, scene, seed=3)
    b = scenes.make_lights(placement, 50, scene, seed=3)
    c = scenes.make_lights(placement, 50, scene, seed=4)
    assert len(a) == 50
    np.testing.assert_array_equal(a.position, b.position)
    assert not np.array_equal(a.position, c.position)
    assert (~a.is_point).any() == (placement == "mixed")
    if placement != "mixed":  # total intensity is the scene's, split over the lights
        np.testing.assert_allclose(a.intensity.sum(), scene.total_intensity, rtol=0.3)


def test_subset_interval_covers_the_full_image_value():
    rng = np.random.default_rng(1)
    truth = rng.uniform(0.1, 1, (20000, 3))
    image = truth * (1 + rng.normal(0, 0.01, truth.shape))
    full = metrics.rel_rmse(image, truth)
    pixels = accuracy.sample_pixels(np.arange(truth.shape[0]), 800, seed=2)
    acc = accuracy.compare(image[pixels], truth[pixels], subset=True, seed=2)
    lo, hi = acc["rel_rmse_ci95"]
    assert lo < full < hi and hi - lo < 0.2 * full


def kernel_power_multiplies(n: int) -> int:
    """Multiplies ``power_by_squaring(x, n)`` (kernels/power.h) executes, by running its
    steps: bit b multiplies the result by x^(2^b) (the first such is ``ONE * x``, folded by
    the compiler), and x is squared while higher bits remain."""
    result_is_one, count = True, 0
    for b in range(10):
        if (n >> b) & 1:
            count += 0 if result_is_one else 1
            result_is_one = False
        if (n >> b) > 1:
            count += 1
    return count


def test_power_flops_count_the_kernels_squarings():
    for s in range(1024):
        assert power_flops("constant", s) == kernel_power_multiplies(s), s
    assert power_flops("table", table=(2, 7, 32)) == sum(map(kernel_power_multiplies, (2, 7, 32)))


def test_blinn_phong_flops_from_its_operations():
    """The count in bench/timing.py, rebuilt from the kernel's operations: sub/add/mul 1,
    fma 2, rsqrt 1 (a dot3 is 3 mul + 2 add; an RGB accumulation 3 fma)."""
    dot3, accumulate = 3 + 2, 3 * 2
    diffuse = 3 + dot3 + 1 + 3 + dot3 + 1 + 1 + accumulate  # to_light .. dr,dg,db
    blinn = 3 + dot3 + (dot3 + 1 + 1) + kernel_power_multiplies(32) + 1 + accumulate
    assert FLOPS_DIFFUSE_POINT == diffuse
    assert FLOPS_BLINN_CONST32_POINT == diffuse + blinn


def test_vtk_prediction_passes_through_the_last_measurement():
    """The first-frame model FIRST_BASE + k·n^FIRST_EXPONENT is refitted to the last
    measurement (it returns it at that n), frames scale with n, and neither is predicted
    below what was measured."""
    n0, first0, frame0 = 100, 2.0, 0.1
    history = [(10, 0.5, 0.01), (n0, first0, frame0)]
    assert vtk_peer.predict(n0, history) == pytest.approx((first0, frame0))
    base, exponent = vtk_peer.FIRST_BASE, vtk_peer.FIRST_EXPONENT
    for n in (200, 400, 1000):
        first, frame = vtk_peer.predict(n, history)
        assert first == pytest.approx(base + (first0 - base) * (n / n0) ** exponent)
        assert frame == pytest.approx(frame0 * n / n0)
    first, frame = vtk_peer.predict(10, history)
    assert first >= first0 and frame >= frame0
    nominal = [vtk_peer.predict(n, []) for n in (1, 10, 100, 1000)]
    assert all(a < b for (a, _), (b, _) in zip(nominal, nominal[1:], strict=False))


def test_quick_runs_every_method_up_to_1e5_lights():
    from manylights.bench.sweep import QUICK
    from manylights.methods import names

    cfg = BenchConfig(**QUICK, preset="quick")
    runners, _ = build_runners(cfg.methods, cfg.precisions, cfg.kernels, cfg.only, 1)
    ours = {r.method for r in runners if r.impl == "manylights"}
    assert ours == set(names())  # stochastic's key has no setting part: kept too
    assert max(cfg.lights) >= 10**5


def test_quick_run_measures_every_method_and_a_1e5_group(quick):
    from manylights.methods import names

    _, doc = quick
    measured = {r["method"] for r in doc["runs"] if r["impl"] == "manylights"}
    assert measured == set(names())
    assert {r["method"] for r in doc["runs"] if r["status"] == "ok"} >= {"stochastic", "lightcuts"}
    big = [r for r in doc["runs"] if r["n_lights"] >= 10**5]
    ref = [r for r in big if r["impl"] == "reference"]
    assert len(ref) == len(doc["config"]["scenes"])  # a 1e5 group per scene
    for r in ref:  # sampled at >= min_subset pixels, or skipped saying it is over budget
        assert r["status"] == "ok" or r["reason"].startswith("over budget")
        assert r["status"] != "ok" or r["accuracy"]["pixels"] >= doc["config"]["min_subset"]
    brute = [r for r in big if r["key"] == "brute/float32/specialized"]
    assert brute
    for b in brute:  # measured, or predicted and then every speed-up says it is predicted
        assert b["status"] == "ok" or b["predicted_s"] > 0
        others = [r for r in big if r["id"].rsplit("/", 1)[0] == b["id"].rsplit("/", 1)[0]]
        for r in others:
            if r["status"] == "ok" and r["impl"] != "reference":
                assert r["speedup_vs_brute"] > 0
                assert r["speedup_predicted"] == (b["status"] != "ok")


def test_report_starts_with_a_verdict_per_scene(quick):
    out, doc = quick
    text = (out / "report.md").read_text()
    verdict = text[text.index("## Verdict") : text.index("## Results")]
    assert text.index("## Verdict") < text.index("## Charts")
    groups = {(r["scene"], r["width"], r["height"], r["placement"]) for r in doc["runs"]}
    for scene, w, h, placement in groups:
        assert f"### {scene} {w}x{h}, {placement}" in verdict
    n_rows = len({(*g, r["n_lights"]) for g in groups for r in doc["runs"]})
    assert verdict.count("\n| ") >= len(groups) and n_rows > 0


def run_record(label, n, seconds, err, *, exact=False, status="ok", predicted=None):
    return {
        "scene": "s", "width": 4, "height": 3, "placement": "uniform", "n_lights": n,
        "impl": "manylights", "label": label, "exact": exact, "status": status,
        "timing": {"total_s": {"median": seconds}} if status == "ok" else None,
        "predicted_s": predicted, "accuracy": None if err is None else
        {"rel_rmse": err, "comparable": True},
    }  # fmt: skip


def test_verdicts_pick_the_fastest_at_each_accuracy():
    from manylights.bench import verdicts

    runs = [
        run_record("brute", 10, 1.0, 1e-7, exact=True),
        run_record("c", 10, 0.5, 1e-7, exact=True),
        run_record("tree", 10, 0.1, 5e-3),  # within 1 %, not 0.1 %
        run_record("fine tree", 10, 0.3, 5e-4),
        run_record("coarse", 10, 0.01, 0.2),  # fastest, but 20 % off: never a winner
        run_record("numba", 10, 0, None, exact=True, status="skipped", predicted=0.1),
        run_record("brute", 10**5, 0, None, exact=True, status="skipped", predicted=40.0),
        run_record("tree", 10**5, 2.0, 8e-3),
        run_record("c", 10**5, 0, None, exact=True, status="skipped", predicted=30.0),
        run_record("stale", 10**5, 0.1, None),  # no accuracy: not a winner
    ]
    (rows,) = verdicts.verdict_rows(runs).values()
    small, big = rows
    assert small["exact"]["label"] == "c"
    assert small[1e-2]["label"] == "tree" and small[1e-3]["label"] == "fine tree"
    assert big["exact"]["label"] == "c" and big[1e-2]["label"] == "tree"
    assert big[1e-3] is None
    text = "\n".join(verdicts.verdict_lines({"runs": runs}))
    assert "c: 30 s (predicted)" in text and "tree: 2 s, 15× the exact" in text
    assert "| 10 | c: 0.5 s | tree: 0.1 s, 5× the exact, rel-RMSE 5.0e-03 |" in text
    assert "at 10, 100,000 lights" in text


def test_chart_styles_heatmap_panels_and_warmup_marks():
    runs = [
        {"impl": "manylights", "method": m, "label": f"{m} {k}"}
        for m in ("brute", "tiled", "lightcuts", "stochastic")
        for k in ("a", "b")
    ] + [{"impl": "c-omp", "method": "brute", "label": "C"}]
    styles = charts.method_styles(runs)
    by_method: dict = {}
    for r in runs:
        by_method.setdefault(r["method"] if r["impl"] == "manylights" else r["impl"], set()).add(
            styles[r["label"]]
        )
    colours = [next(iter(v))[0] for v in by_method.values()]
    assert len(set(colours)) == len(by_method)  # one distinct hue per method
    assert all(len({m for _, m in v}) == len(v) for v in by_method.values())  # marker/setting
    assert charts.ERROR_FLOOR == np.finfo(np.float32).eps / 2
    img = np.zeros((2, 2))
    maps = {"brute": (1e-7, "i", "b", img), "tiled": (3e-8, "i", "t", img),
            "lightcuts": (2e-3, "i", "l", img), "stochastic": (0.05, "i", "s", img)}  # fmt: skip
    shown, noise = charts.heatmap_panels(maps)
    assert list(shown) == ["lightcuts", "stochastic"] and noise == ["tiled"]
    assert charts.heatmap_panels({"brute": maps["brute"]}) == ({"brute": maps["brute"]}, [])
    note = "warm-up is the only sample (no repeat fits the budget)"
    assert charts.warmup_only({"timing": {"note": note}})
    assert not charts.warmup_only({"timing": {"note": None}})
