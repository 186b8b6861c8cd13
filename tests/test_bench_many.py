"""``manylights bench --preset many``: its configuration, and the summary block of report.md."""

from __future__ import annotations

import pytest

from manylights.bench import summary
from manylights.bench.cli import config_from_args
from manylights.bench.sweep import MANY
from manylights.cli import build_parser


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
        run["accuracy"] = {"rel_rmse": rel, "frac_above_2pct": 1 - within}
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
    best = ["lightcuts float32 b", "5.00", "10.00", "9.00e-03", "99.50%", "412", "0.013"]
    assert cells[3:10] == best
    assert cells[10:] == ["1,234 (predicted)", "9.00", "lightcuts cut_block=4"]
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
