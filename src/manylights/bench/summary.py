"""The summary block at the top of ``report.md``: per scene, resolution and light count,
the fastest manylights setting within 1 % rel-RMSE, brute force and auto beside it."""

from __future__ import annotations

from .accuracy import lower_bound


def _g(v, fmt: str, none: str = "-") -> str:
    return none if v is None else format(v, fmt)


def _groups(runs: list[dict]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in runs:
        key = (r["scene"], r["width"], r["height"], r["placement"], r["n_lights"])
        out.setdefault(key, []).append(r)
    return out


#: The summary's accuracy target: rel-RMSE against the float64 reference.
SUMMARY_MAX_ERROR = 0.01


def _seconds(run: dict | None) -> str:
    if run is None:
        return "-"
    if run["status"] == "ok":
        return f"{run['timing']['total_s']['median']:,.2f}"
    if run.get("predicted_s") is not None:
        return f"{run['predicted_s']:,.0f} (predicted)"
    return run["status"]


def _bound(acc: dict) -> str:
    """The 95 % lower bound of the fraction within 2 % and the pixels it was seen on."""
    n = acc.get("pixels")
    if not n:
        return "-"
    return f"{lower_bound(1 - acc['frac_above_2pct'], n):.2%} ({n:,})"


def _cut_cells(run: dict) -> list[str]:
    st = run.get("method_stats") or {}
    return [_g(st.get("cut_mean"), ",.0f"), _g(st.get("unmet_fraction"), ".3f")]


def summary_lines(doc: dict) -> list[str]:
    """The summary block: per scene, resolution and light count, the fastest manylights
    setting within 1 % rel-RMSE (warm seconds per call, the first call with the light tree
    and kernel builds, its accuracy, mean cut and max_cut fraction where the method
    reports them), brute force (measured or predicted) and auto; then the light-tree
    settings' cuts."""
    head = [
        "scene",
        "px",
        "lights",
        f"fastest within {SUMMARY_MAX_ERROR:.0%}",
        "s/call",
        "first call s",
        "rel-RMSE",
        "within 2 %",
        "its 95 % lower bound (ref px)",
        "mean cut",
        "max_cut frac",
        "brute s",
        "auto s",
        "auto chose",
    ]
    lines = ["## Summary", ""]
    if (doc.get("config") or {}).get("warmup") == "if_built":
        lines += [
            "s/call: warm (kernels built, light tree cached); auto s: auto's first call on "
            "the light set, run first in its group (tree build and choice included; last in "
            "a scene's first group; where that call compiled a kernel, the second call, its "
            "tree and choice then cached).",
            "",
        ]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    cuts: dict[str, dict[tuple, str]] = {}
    for (scene, w, h, placement, n), rows in _groups(doc["runs"]).items():
        ours = [r for r in rows if r["impl"] == "manylights"]
        good = [
            r
            for r in ours
            if r["status"] == "ok"
            and (r.get("accuracy") or {}).get("rel_rmse") is not None
            and r["accuracy"]["rel_rmse"] <= SUMMARY_MAX_ERROR
        ]
        best = min(good, key=lambda r: r["timing"]["total_s"]["median"], default=None)
        brute = next((r for r in ours if r["key"] == "brute/float32/specialized"), None)
        auto = next((r for r in ours if r["method"] == "auto"), None)
        chose = ((auto or {}).get("method_stats") or {}).get("auto_chosen") or {}
        chose_text = " ".join(
            [chose.get("method") or ""]
            + [f"{k}={v}" for k, v in sorted((chose.get("options") or {}).items())]
        ).strip()
        name = scene if placement == "family" else f"{scene} ({placement})"
        cells = [name, f"{w}x{h}", f"{n:,}"]
        if best is None:
            cells += ["none", "-", "-", "-", "-", "-", "-", "-"]
        else:
            acc = best["accuracy"]
            cells += [
                best["label"].removeprefix("manylights "),
                _seconds(best),
                _g(best["timing"].get("first_call_s"), ",.2f"),
                f"{acc['rel_rmse']:.2e}",
                f"{1 - acc['frac_above_2pct']:.2%}",
                _bound(acc),
                *_cut_cells(best),
            ]
        cells += [_seconds(brute), _seconds(auto), chose_text or "-"]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
        for r in ours:
            if r["method"] == "lightcuts":
                if r["status"] == "ok":
                    mean, unmet = _cut_cells(r)
                    err = (r.get("accuracy") or {}).get("rel_rmse")  # None: no reference fit
                    text = f"{mean} / {unmet} ({'no reference' if err is None else f'{err:.1e}'})"
                else:
                    text = "-"
                key = r["label"].removeprefix("manylights lightcuts ")
                cuts.setdefault(key, {})[name, f"{w}x{h}", f"{n:,}"] = text
    if cuts:
        groups = list(dict.fromkeys(g for col in cuts.values() for g in col))
        lines += [
            "",
            "Light-tree cuts: mean cut / max_cut fraction (rel-RMSE) of each lightcuts setting.",
            "",
            "| scene | px | lights | " + " | ".join(cuts) + " |",
            "|" + "---|" * (3 + len(cuts)),
        ]
        for g in groups:
            lines.append("| " + " | ".join([*g, *(cuts[k].get(g, "-") for k in cuts)]) + " |")
    return [*lines, ""]
