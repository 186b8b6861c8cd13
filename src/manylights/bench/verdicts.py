"""The verdict at the top of ``report.md``: per scene and resolution, for each light count,
the fastest exact implementation and the fastest one within 1 % and within 0.1 % rel-RMSE
of the float64 reference, with its speed-up over the fastest exact one.

A brute-force setting skipped as over budget counts with its predicted time (marked
"predicted"), so a light count where brute force is too slow to run still has a verdict.
"""

from __future__ import annotations

#: The accuracy levels of the verdict (rel-RMSE against the float64 reference).
VERDICT_LEVELS: tuple[float, ...] = (1e-2, 1e-3)


def _scene_groups(runs: list[dict]) -> dict[tuple, dict[int, list[dict]]]:
    out: dict[tuple, dict[int, list[dict]]] = {}
    for r in runs:
        key = (r["scene"], r["width"], r["height"], r["placement"])
        out.setdefault(key, {}).setdefault(r["n_lights"], []).append(r)
    return out


def seconds(run: dict) -> float | None:
    """Median seconds per call of a measured run, the predicted seconds of one skipped as
    over budget (``predicted_s``), else None."""
    if run["status"] == "ok" and run.get("timing"):
        return run["timing"]["total_s"]["median"]
    return run.get("predicted_s")


def _error(run: dict) -> float | None:
    acc = run.get("accuracy") or {}
    return acc.get("rel_rmse") if acc.get("comparable", True) else None


def fastest(rows: list[dict], *, exact: bool | None = None, max_error: float | None = None):
    """The run with the least :func:`seconds` among ``rows`` (the reference left out): only
    exact ones (``exact=True``), or only measured ones within ``max_error`` rel-RMSE; None
    if there is none. Predicted times count for exact runs only, and only when no exact
    run was measured (a prediction never beats a measurement)."""
    if exact and any(r.get("exact") and r["status"] == "ok" for r in rows):
        rows = [r for r in rows if r["status"] == "ok"]
    best, best_s = None, float("inf")
    for r in rows:
        if r["impl"] == "reference":
            continue
        if exact is not None and bool(r.get("exact")) != exact:
            continue
        s = seconds(r)
        if s is None or (r["status"] != "ok" and not r.get("exact")):
            continue
        if max_error is not None:
            err = _error(r)
            if r["status"] != "ok" or err is None or err > max_error:
                continue
        if s < best_s:
            best, best_s = r, s
    return best


def _pct(level: float) -> str:
    return f"{level * 100:g} %"


def _cell(run: dict | None, base: dict | None) -> str:
    if run is None:
        return "none"
    if run is base:
        return "the exact one"
    s = seconds(run)
    name = run["label"].removeprefix("manylights ")
    text = f"{name}: {s:.3g} s" + (" (predicted)" if run["status"] != "ok" else "")
    if base is not None and run is not base and seconds(base):
        text += f", {seconds(base) / s:.3g}× the exact"
    err = _error(run)
    if err is not None and not run.get("exact"):
        text += f", rel-RMSE {err:.1e}"
    return text


def verdict_rows(runs: list[dict]) -> dict[tuple, list[dict]]:
    """Per ``(scene, width, height, placement)``: one dict per light count with the
    ``"exact"`` winner and the winner at each of :data:`VERDICT_LEVELS` (run records or
    None)."""
    out = {}
    for key, by_n in _scene_groups(runs).items():
        out[key] = [
            {
                "n_lights": n,
                "exact": fastest(rows, exact=True),
                **{lvl: fastest(rows, max_error=lvl) for lvl in VERDICT_LEVELS},
            }
            for n, rows in sorted(by_n.items())
        ]
    return out


def verdict_lines(doc: dict) -> list[str]:
    """The ``## Verdict`` block of ``report.md`` (markdown lines)."""
    head = ["lights", "fastest exact", *(f"fastest within {_pct(lvl)}" for lvl in VERDICT_LEVELS)]
    lines = [
        "## Verdict",
        "",
        "Per scene and light count: the fastest exact implementation and the fastest one "
        "whose rel-RMSE against the float64 reference is within 1 % and 0.1 % (seconds per "
        "call, median; speed-up over the fastest exact one). Details: the tables below.",
        "",
    ]
    for (scene, w, h, placement), rows in verdict_rows(doc["runs"]).items():
        lines += [f"### {scene} {w}x{h}, {placement}", ""]
        wins = [
            r["n_lights"]
            for r in rows
            if r[VERDICT_LEVELS[0]] is not None and not r[VERDICT_LEVELS[0]].get("exact")
        ]
        if wins:
            lines.append(
                f"An approximate method is the fastest within {_pct(VERDICT_LEVELS[0])} at "
                f"{', '.join(f'{n:,}' for n in wins)} lights; exact methods win elsewhere."
            )
        else:
            lines.append(f"Exact methods are the fastest within {_pct(VERDICT_LEVELS[0])} here.")
        lines += ["", "| " + " | ".join(head) + " |", "|---:|" + "---|" * (len(head) - 1)]
        for r in rows:
            cells = [f"{r['n_lights']:,}", _cell(r["exact"], None)]
            cells += [_cell(r[lvl], r["exact"]) for lvl in VERDICT_LEVELS]
            lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
        lines.append("")
    return lines
