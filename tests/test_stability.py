"""The stability suite: every degenerate-but-valid case × every method variant.

Each (case, variant) is one test: no NaN/Inf, no crash, error within tolerance or within
the case's documented limit, or a clear refusal. Known bugs (reported, kernel not ours to
fix here) are strict xfails naming the failure; they turn into failures once fixed, so
the xfail is removed with the fix.
"""

from __future__ import annotations

import functools
import json
import os
import re

import numpy as np
import pytest

import manylights as ml
from manylights import cli
from manylights.stability import CASES, run, summation
from manylights.stability.cases import get
from manylights.stability.report import to_markdown, write_report
from manylights.stability.scenes import Limit

VARIANTS = run.variants()
#: auto on these cases: 3-7 s each first on a cold PoCL cache (every candidate's kernels
#: built for the case's shininess or view; measured: this file 94 s -> 78 s cold without
#: them), slow only. By default auto runs the other 33 cases, and every candidate method
#: runs these cases in its own column.
AUTO_SLOW = {
    "shininess-0",
    "shininess-1",
    "shininess-8.5",
    "shininess-1023",
    "shininess-mixed",
    "opposite-view-rounded",
    "grazing-1e-3",
    "light-on-point-windowed",
}


def _params():
    for case in CASES:
        for v in VARIANTS:
            bug = run.known_bug(case, v.label)
            marks = [pytest.mark.xfail(strict=True, reason=bug)] if bug else []
            if v.method == "auto" and case.name in AUTO_SLOW:
                marks.append(pytest.mark.slow)
            yield pytest.param(case.name, v, marks=marks, id=f"{case.name}-{v.label}")


@functools.cache
def _scene_and_truth(name: str):
    scene = get(name).build(True)
    truth, _ = run.truth_of(scene)
    return scene, truth


@pytest.mark.parametrize(("name", "variant"), list(_params()))
def test_case(name, variant):
    scene, truth = _scene_and_truth(name)
    row = run.run_case(get(name), variant, scene, truth)
    assert row.verdict in ("ok", "limit", "refused"), row.note
    if row.verdict == "refused":
        assert row.note, "a refusal must say why"
    else:
        assert row.nonfinite == 0


def test_every_issue_case_is_in_the_table():
    names = {c.name for c in CASES}
    for required in (
        "opposite-view-exact",
        "grazing-1e-7",
        "grazing-zero",
        "light-on-point-none",
        "light-on-point-inverse_square",
        "light-on-point-windowed",
        "shininess-0",
        "shininess-1",
        "shininess-1e4",
        "shininess-8.5",
        "normal-1e-20",
        "normal-1e20",
        "normal-zero",
        "offset-1e6-float64",
        "million-lights",
        "dynamic-range-1e8",
        "all-background",
        "single-pixel",
        "one-light",
        "tiled-image",
        "denormal-inputs",
    ):
        assert required in names


def test_variants_follow_methods():
    labels = [v.label for v in VARIANTS]
    assert labels[:5] == [
        "brute f32",
        "brute f32 general",
        "brute f32 naive",
        "brute f64",
        "brute f64 general",
    ]
    for m in ml.methods.names():
        assert any(v.method == m for v in VARIANTS)


def test_judge_verdicts():
    lim = Limit(1e-3, "why")
    assert run.judge(1e-5, 0, 1e-4, None, None)[0] == "ok"
    assert run.judge(5e-4, 0, 1e-4, lim, None)[:2] == ("limit", "why (bound 0.001)")
    assert run.judge(5e-3, 0, 1e-4, lim, None)[0] == "FAIL"
    assert run.judge(0.0, 2, 1e-4, lim, "bug")[1] == "2 NaN/Inf values; known bug: bug"
    absolute = Limit(1e-38, "flushed", absolute=True)  # relative error 100 %, absolute tiny
    assert run.judge(1.0, 0, 1e-4, absolute, None, abs_err=5e-39)[0] == "limit"
    assert run.judge(1.0, 0, 1e-4, absolute, None, abs_err=2e-38)[0] == "FAIL"


def test_limits_are_where_the_issue_says(tmp_path):
    """The documented float32 limits are reached, and stay within their bounds."""
    result = run.run_suite(
        quick=True,
        cases=["light-unresolvable", "shininess-1e4", "denormal-results"],
        methods=["brute"],
    )
    rows = {(r["case"], r["variant"]): r for r in result["rows"]}
    for case in ("light-unresolvable", "shininess-1e4", "denormal-results"):
        assert rows[case, "brute f32"]["verdict"] == "limit"
        assert rows[case, "brute f64"]["verdict"] == "ok"
    assert 1e-4 < rows["shininess-1e4", "brute f32"]["max_rel_error"] < 2 * 1e4 * 2**-24
    md = to_markdown(result)
    assert "| shininess-1e4 | s = 1e4 |" in md and "## Documented limits" in md


def test_unknown_case_is_refused():
    with pytest.raises(ValueError, match="unknown stability case.*expected one of"):
        run.run_suite(cases=["no-such-case"])
    with pytest.raises(ValueError, match="unknown stability case 'x'; expected one of"):
        get("x")


def test_cli_writes_table_json_and_chart(tmp_path, capsys):
    out = tmp_path / "stab"
    rc = cli.main(
        [
            "stability",
            "--quick",
            "--out",
            str(out),
            "--case",
            "single-pixel",
            "--case",
            "no-lights",
            "--method",
            "brute",
            "--progress",
        ]
    )
    assert rc == 0
    assert sorted(os.listdir(out)) == ["stability.json", "stability.md", "summation.png"]
    data = json.loads((out / "stability.json").read_text())
    assert {r["case"] for r in data["rows"]} == {"single-pixel", "no-lights"}
    assert all(r["verdict"] in ("ok", "refused") for r in data["rows"])
    s = data["summation"]
    assert s["counts"] == [100, 1000, 10_000, 100_000]
    assert max(s["truth_vs_reference"]) <= 1e-12
    assert s["float32_compensated"][-1] <= 1e-7
    assert s["float32_naive"][-1] >= 10 * s["float32_compensated"][-1]
    assert max(s["float64_naive"]) <= 1e-13
    printed = capsys.readouterr()
    n_runs = 2 * len(run.variants(["brute"]))
    assert re.search(rf"stability: 100%.*\b{n_runs}(\.0)?/{n_runs}(\.0)?\b", printed.err)  # bar
    lines = printed.out.splitlines()  # a short summary; the table is in the file only
    assert lines[0].startswith(f"stability: {n_runs} runs in ") and len(lines) <= 4
    counts = {v: sum(r["verdict"] == v for r in data["rows"]) for v in ("ok", "refused")}
    assert ", ".join(f"{n} {v}" for v, n in counts.items() if n) in lines[0]
    assert "| single-pixel |" not in printed.out and "wrote " in lines[-1]


def test_cli_exit_status_is_1_on_fail(tmp_path, monkeypatch, capsys):
    args = ["stability", "--quick", "--no-chart", "--out", str(tmp_path), "--method", "brute"]
    assert cli.main([*args, "--case", "overflow-background"]) == 0  # refused: a clear error
    monkeypatch.setattr(run, "judge", lambda *a, **k: ("FAIL", "forced failure", None))
    capsys.readouterr()
    assert cli.main([*args, "--case", "single-pixel"]) == 1
    out = capsys.readouterr().out
    n_runs = len(run.variants(["brute"]))
    assert f"{n_runs} FAIL" in out.splitlines()[0] and f"FAIL ({n_runs}):" in out
    assert "  single-pixel × " in out and ": forced failure" in out
    assert not (tmp_path / "summation.png").exists()
    with pytest.raises(SystemExit):
        cli.main(["stability", "--bogus"])
    assert cli.main([*args, "--method", "magic"]) == 1  # ValueError, printed, listing methods


def test_interrupted_report_leaves_nothing(tmp_path, monkeypatch):
    """Ctrl-C during the rename: no target file and no temporary file remain."""
    result = run.run_suite(quick=True, cases=["single-pixel"], methods=["brute"])

    def interrupt(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_report(tmp_path / "r", result)
    assert os.listdir(tmp_path / "r") == []


def test_interrupted_chart_leaves_nothing(tmp_path, monkeypatch):
    import matplotlib.figure

    def interrupt(self, *a, **k):
        (tmp_path / "partial").write_text("")  # proves the hook ran mid-write
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", interrupt)
    data = {k: [1e-7] for k in ("float32_naive", "float32_compensated", "float64_naive")}
    with pytest.raises(KeyboardInterrupt):
        summation.plot_summation({"counts": [100], **data}, tmp_path / "c" / "summation.png")
    assert os.listdir(tmp_path / "c") == []


@pytest.mark.slow
def test_full_summation_at_a_million_lights():
    """The issue's numbers: at 1e6 lights on 32 pixels, compensated ~4e-8, naive ~1e-5."""
    s = summation.summation_errors((1_000_000,))
    assert s["truth_vs_reference"][0] <= 1e-12
    assert s["float32_compensated"][0] <= 1e-7
    assert s["float32_naive"][0] >= 3e-6


@pytest.mark.slow
def test_full_suite_has_no_unexpected_failure():
    result = run.run_suite(quick=False)
    cases = {c.name: c for c in CASES}
    for r in result["rows"]:
        if r["verdict"] == "FAIL":
            assert run.known_bug(cases[r["case"]], r["variant"]), r
    timing = result["seconds"]  # the report records how long the suite took
    assert np.isfinite(timing)
