"""The stability report: a Markdown table (case × variant), its JSON, written atomically."""

from __future__ import annotations

from pathlib import Path

from ..io.files import write_json, write_text

VERDICT_TEXT = {"ok": "ok", "limit": "limit", "refused": "refused", "FAIL": "**FAIL**"}


def _cell(row: dict) -> str:
    err = row["max_rel_error"]
    text = VERDICT_TEXT[row["verdict"]]
    if row["verdict"] == "refused":
        return text
    if row["nonfinite"]:
        return f"{text} ({row['nonfinite']} NaN/Inf)"
    return text if err is None else f"{err:.1e} {text}"


def _table(result: dict) -> list[str]:
    labels = [v["label"] for v in result["variants"]]
    by_case: dict[str, dict[str, dict]] = {}
    for row in result["rows"]:
        by_case.setdefault(row["case"], {})[row["variant"]] = row
    lines = [
        "| case | input | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for case, cells in by_case.items():
        summary = next(iter(cells.values()))["summary"]
        body = " | ".join(_cell(cells[v]) if v in cells else "" for v in labels)
        lines.append(f"| {case} | {summary} | {body} |")
    return lines


def _limits(result: dict) -> list[str]:
    seen: dict[tuple[str, str], dict] = {}
    for row in result["rows"]:
        if row["verdict"] == "limit":
            key = (row["case"], row["precision"])
            worst = seen.get(key)
            if worst is None or row["max_rel_error"] > worst["max_rel_error"]:
                seen[key] = row
    return [
        f"- **{case}** ({prec}): measured {r['max_rel_error']:.2g} ({r['variant']}); {r['note']}"
        for (case, prec), r in seen.items()
    ]


def to_markdown(result: dict, summation: dict | None = None) -> str:
    """The report as Markdown (see :func:`write_report`)."""
    tol = result["tolerance"]
    sources = {v["label"]: v["tolerance_source"] for v in result["variants"]}
    lines = [
        "# Stability: where each method stops being right",
        "",
        f"Device: {result['device']}; {'quick' if result['quick'] else 'full'} mode; "
        f"{len(result['rows'])} runs in {result['seconds']:.1f} s "
        "(`manylights stability`).",
        "",
        "Each cell: the largest per-pixel relative error against float64 truth "
        "(`metrics.max_rel_error`: ‖c − r‖ / max(‖r‖, floor · RMS‖r‖), floor "
        f"{result['floor']:g}) and the verdict. Tolerances: float32 {tol['float32']:g}, "
        f"float64 {tol['float64']:g}; approximate methods: the float32 tolerance plus the "
        "relative error asked for through their option, else a default; fixed before the "
        "run, never scaled by what a method reports "
        "(per column: " + "; ".join(f"{k}: {v}" for k, v in sources.items()) + ").",
        "",
        "Verdicts: **ok** within tolerance; **limit** beyond it but within a documented "
        "limit (listed below); **refused** the refusal `stability/refusals.py` lists for this "
        "input (type and message; listed below); **FAIL** NaN/Inf, a crash, an unexpected "
        "refusal, a listed refusal that did not happen, an error beyond tolerance and limit, "
        "or beyond the method's own stated `error_bound`.",
        "",
        *_table(result),
        "",
        "## Documented limits (measured)",
        "",
        *(_limits(result) or ["- none reached"]),
        "",
        "## Failures",
        "",
    ]
    fails = [r for r in result["rows"] if r["verdict"] == "FAIL"]
    lines += [f"- **{r['case']}** × {r['variant']}: {r['note']}" for r in fails] or ["- none"]
    refusals: dict[tuple[str, str], list[str]] = {}
    for r in result["rows"]:
        if r["verdict"] == "refused":
            refusals.setdefault((r["method"], r["note"]), []).append(r["case"])
    lines += ["", "## Refusals (expected: type, message and reason listed)", ""]
    lines += [
        f"- {m}: {note} — cases: {', '.join(sorted(set(cases)))}"
        for (m, note), cases in sorted(refusals.items())
    ] or ["- none"]
    loose = [r for r in result["rows"] if r.get("finding")]
    lines += ["", "## Findings: stated error bounds far above the measured error", ""]
    lines += [f"- **{r['case']}** × {r['variant']}: {r['finding']}" for r in loose] or ["- none"]
    notes = {k: v for k, v in result["cases"].items() if v}
    if notes:
        lines += ["", "## Truth", ""] + [f"- {k}: {v}" for k, v in notes.items()]
    if summation is not None:
        lines += [
            "",
            "## Summation (`summation.png`)",
            "",
            "rel-RMSE over 32 pixels against the float64 kernel (itself vs the reference "
            "on 4 pixels: last column).",
            "",
            "| lights | float32 naive | float32 compensated | float64 naive | truth vs ref |",
            "|---:|---:|---:|---:|---:|",
        ]
        for i, n in enumerate(summation["counts"]):
            vals = [
                summation[k][i] for k in ("float32_naive", "float32_compensated", "float64_naive")
            ]
            vals.append(summation["truth_vs_reference"][i])
            lines.append(f"| {n:.0e} | " + " | ".join(f"{v:.2e}" for v in vals) + " |")
    return "\n".join(lines) + "\n"


def write_report(out_dir, result: dict, summation: dict | None = None) -> list[Path]:
    """Write ``stability.md`` and ``stability.json`` to ``out_dir``; return their paths."""
    out = Path(out_dir)
    md, js = out / "stability.md", out / "stability.json"
    payload = {**result, "summation": summation}
    write_json(js, payload)
    write_text(md, to_markdown(result, summation))
    return [md, js]
