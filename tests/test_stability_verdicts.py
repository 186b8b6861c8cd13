"""The stability verdicts fail when the answer is wrong (issue 15).

A refusal counts only when :mod:`manylights.stability.refusals` lists it (type, message,
reason); tolerances are fixed before the run, never scaled by a method's own
``stats["error_bound"]``; a stated bound the error exceeds is a FAIL, one far above the
error a finding; a verdict agrees with the number beside it. The method is replaced by a
stub (``manylights.shading.shade``, which ``run_case`` calls) that returns chosen
answers, so each rule is checked on an answer known to be right or wrong.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

import manylights as ml
from manylights import shading
from manylights.stability import refusals, run
from manylights.stability.cases import get

VARIANTS = {v.label: v for v in run.variants()}


@functools.cache
def scene_and_truth(name: str):
    scene = get(name).build(True)
    return scene, run.truth_of(scene)[0]


def judged(monkeypatch, case: str, label: str, answer):
    """The row of ``case × label`` when the method's answer is ``answer(truth, stats)``
    (an array to return, or an exception to raise)."""
    scene, truth = scene_and_truth(case)

    def stub(gb, lights, mats, *, stats=None, **kwargs):
        got = answer(truth, stats)
        if isinstance(got, BaseException):
            raise got
        return got

    monkeypatch.setattr(shading, "shade", stub)
    return run.run_case(get(case), VARIANTS[label], scene, truth)


def test_the_right_answer_is_ok(monkeypatch):
    row = judged(monkeypatch, "single-pixel", "brute f32", lambda t, s: t.astype(np.float32))
    assert row.verdict == "ok" and row.max_rel_error < 1e-7


@pytest.mark.parametrize(
    "exc",
    [
        ValueError("min() arg is an empty sequence"),  # what auto raised on overflow cases
        ValueError("background has values up to 1e+39, beyond the float32 range"),
        TypeError("unsupported operand"),
        RuntimeError("clEnqueueNDRangeKernel failed"),
    ],
    ids=["other-ValueError", "refusal-for-another-input", "TypeError", "RuntimeError"],
)
def test_an_unlisted_exception_is_a_failure(monkeypatch, exc):
    """single-pixel is valid for brute f32: no refusal is listed, any exception fails."""
    row = judged(monkeypatch, "single-pixel", "brute f32", lambda t, s: exc)
    assert row.verdict == "FAIL" and type(exc).__name__ in row.note


def test_the_listed_refusal_is_accepted_and_names_its_reason(monkeypatch):
    exc = ValueError("background has values up to 1e+39, beyond the float32 range (±3.4e+38)")
    row = judged(monkeypatch, "overflow-background", "brute f32", lambda t, s: exc)
    assert row.verdict == "refused"
    assert "[expected: beyond-float32:" in row.note and "precision='float64'" in row.note


@pytest.mark.parametrize(
    "exc",
    [
        ValueError("lights (I·C) has values up to 1e+39, beyond the float32 range"),  # wrong arg
        ValueError("min() arg is an empty sequence"),
        TypeError("background has values up to 1e+39, beyond the float32 range"),  # wrong type
    ],
    ids=["other-argument", "crash", "wrong-type"],
)
def test_a_refusal_must_be_the_listed_one(monkeypatch, exc):
    """overflow-background: only the background's float32 range error is the refusal."""
    row = judged(monkeypatch, "overflow-background", "brute f32", lambda t, s: exc)
    assert row.verdict == "FAIL"


def test_a_listed_refusal_that_does_not_happen_fails(monkeypatch):
    """Returning an image where the rules say the method refuses: the list must stay true."""
    row = judged(monkeypatch, "overflow-background", "brute f32", lambda t, s: t)
    assert row.verdict == "FAIL" and "expected a refusal (beyond-float32)" in row.note


def test_tolerance_is_not_scaled_by_the_stated_error_bound(monkeypatch):
    """A black image with a huge stated bound (million-lights at ε = 1e-6 did this) fails."""

    def black(truth, stats):
        stats["error_bound"] = 1e9
        return np.zeros_like(truth, np.float32)

    row = judged(monkeypatch, "single-pixel", "tiled f32 ε=1e-06", black)
    assert row.verdict == "FAIL" and row.max_rel_error == pytest.approx(1.0)
    assert row.tolerance == VARIANTS["tiled f32 ε=1e-06"].tolerance == run.APPROXIMATE_DEFAULT


def test_an_error_beyond_the_stated_bound_fails(monkeypatch):
    def off(truth, stats):
        stats["error_bound"] = 1e-6
        return (truth * (1 + 1e-3)).astype(np.float32)  # within 5e-2, beyond the bound

    row = judged(monkeypatch, "single-pixel", "tiled f32 ε=1e-06", off)
    assert row.verdict == "FAIL" and "exceeds the stated error_bound" in row.note


def test_a_loose_stated_bound_is_a_finding(monkeypatch):
    def loose(truth, stats):
        stats["error_bound"] = 1.0
        return truth.astype(np.float32)

    row = judged(monkeypatch, "single-pixel", "tiled f32 ε=1e-06", loose)
    assert row.verdict == "ok" and "stated error_bound 1 is" in row.finding
    tight = judged(monkeypatch, "single-pixel", "tiled f32 ε=1e-06", lambda t, s: t)
    assert tight.finding == ""


def test_fixed_tolerances_come_from_the_user_or_the_default():
    """Exact: the precision's; asked-for error: that option; else the stated default."""
    from manylights import methods

    assert VARIANTS["brute f64"].tolerance == run.TOLERANCE["float64"]
    assert VARIANTS["tiled f32"].tolerance == run.TOLERANCE["float32"]  # exact culling
    for name, option in (("auto", "max_error"), ("lightcuts", "error_threshold")):
        asked = methods.get(name).options[option]
        assert VARIANTS[f"{name} f32"].tolerance == pytest.approx(run.TOLERANCE["float32"] + asked)
    assert VARIANTS["stochastic f32"].tolerance == run.APPROXIMATE_DEFAULT


def test_verdicts_agree_with_the_numbers_beside_them():
    """Issue 11 item 17: every ok is within its tolerance, every limit within its bound;
    tiled/clustered at ε = 1e-6 on million-lights (a black image) are not ok."""
    result = run.run_suite(
        quick=True,
        cases=[
            "million-lights",
            "windowed-edge",
            "overflow-intensity",
            "overflow-position",
            "light-unresolvable",
        ],  # fmt: skip
        methods=["tiled", "clustered", "auto"],
    )
    for r in result["rows"]:
        err = r["max_rel_error"]
        if r["verdict"] == "ok":
            assert err <= r["tolerance"], r
        elif r["verdict"] == "limit":
            assert err > r["tolerance"] and (err <= r["bound"] or "absolute" in r["note"]), r
        elif r["verdict"] == "refused":
            assert "[expected: " in r["note"], r
    rows = {(r["case"], r["variant"]): r for r in result["rows"]}
    for m in ("tiled", "clustered"):
        black = rows["million-lights", f"{m} f32 ε=1e-06"]
        assert black["verdict"] == "FAIL" and black["max_rel_error"] > 0.5
    # auto used to crash where every candidate refuses ("min() arg is an empty sequence");
    # now it raises brute's refusal
    auto = rows["overflow-position", "auto f32"]
    assert auto["verdict"] == "refused" and "beyond-float32" in auto["note"]
    # an intensity of 1e39 is scaled for the kernels now (issue 11): computed, not refused
    auto = rows["overflow-intensity", "auto f32"]
    assert auto["verdict"] == "ok" and auto["max_rel_error"] <= auto["tolerance"], auto


def test_a_result_beyond_float32_is_a_listed_refusal():
    """A light of 1e39 in front of the surface: the pixel's value itself exceeds float32,
    so the scaled run cannot be scaled back: refused, naming the pixel (radiance_range)."""
    case = get("overflow-intensity")
    base = case.build(True)
    lights = ml.Lights([[0, 0, 1, 1]], [[1.0, 1.0, 1.0]], [1e39])
    scene = dataclasses.replace(base, lights=lights)
    [(rule, pattern)] = refusals.expected(scene, "brute f32")
    assert rule.name == "result-beyond-float32" and "the result at pixel" in pattern
    assert refusals.expected(scene, "brute f64") == []
    truth = ml.reference.shade(scene.gbuffer, scene.lights, scene.materials)
    for label in ("brute f32", "lightcuts f32"):
        row = run.run_case(case, VARIANTS[label], scene, truth)
        assert row.verdict == "refused" and "[expected: result-beyond-float32:" in row.note, row
    assert refusals.expected(base, "brute f32") == []  # the light behind: in range


def test_refusal_rules_see_the_offending_argument():
    """The float32 rule names which argument is beyond range, so the match is specific."""
    scene, _ = scene_and_truth("overflow-position")
    [(rule, pattern)] = refusals.expected(scene, "brute f32")
    assert rule.name == "beyond-float32" and pattern.startswith("^(lights)")
    assert refusals.expected(scene, "brute f64") == []
    scene, _ = scene_and_truth("single-pixel")
    assert [r.name for r, _ in refusals.expected(scene, "tiled f32")] == ["culling-needs-epsilon"]
    assert refusals.expected(scene, "tiled f32 ε=1e-06") == []
