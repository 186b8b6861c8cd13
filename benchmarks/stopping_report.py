"""Markdown tables of the stopping-rule study (``stopping_rules.py report``).

Reads ``grid.jsonl`` and ``e2e.jsonl`` from the study folder and writes:

* per light count, every setting over all families and seeds: CPU cost relative to the
  lightcuts default (geometric mean of per-scene ratios, so scenes of different cost weigh
  the same), worst rel-RMSE, worst within-2 %, mean cut, worst max_cut fraction, worst
  bound-violation fraction, and how many scenes meet the target;
* per family and light count, the cheapest setting meeting the target on every seed, and
  the default beside it;
* the full families × settings table at the largest light count;
* the end-to-end runs with their time split.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

DEFAULT = "hoeffding:0.02:1:2"
TARGET_RMSE, TARGET_WITHIN = 0.01, 0.99


def load(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def meets(r: dict) -> bool:
    return r["rel_rmse"] <= TARGET_RMSE and r["within_2pct"] >= TARGET_WITHIN


def _f(v, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return out + ["| " + " | ".join(r) + " |" for r in rows] + [""]


def _by(rows, *keys):
    out = defaultdict(list)
    for r in rows:
        out[tuple(r[k] for k in keys)].append(r)
    return out


def _agg(rs: list[dict]) -> dict:
    """Over seeds: mean times, worst errors."""
    return {
        "cpu_s": sum(r["cpu_s"] for r in rs) / len(rs),
        "time_s": sum(r["time_s"] for r in rs) / len(rs),
        "rel_rmse": max(r["rel_rmse"] for r in rs),
        "within_2pct": min(r["within_2pct"] for r in rs),
        "cut_mean": sum(r.get("cut_mean", 0.0) for r in rs) / len(rs),
        "unmet_fraction": max(r.get("unmet_fraction", 0.0) for r in rs),
        "above_bound": max(r["above_bound"] for r in rs),
        "meets": all(meets(r) for r in rs),
        "seeds": len(rs),
    }


def _cells(a: dict) -> list[str]:
    return [
        _f(a["cpu_s"], ".2f"),
        _f(a["time_s"], ".2f"),
        _f(a["rel_rmse"], ".2e"),
        _f(a["within_2pct"], ".2%"),
        _f(a["cut_mean"], ".0f"),
        _f(a["unmet_fraction"], ".3f"),
        _f(a["above_bound"], ".3f"),
    ]


CELLS = ["CPU s", "wall s", "rel-RMSE (worst)", "within 2 % (worst)", "mean cut"]
CELLS += ["max_cut frac (worst)", "above bound (worst)"]


def settings_table(grid: list[dict], n: int) -> list[str]:
    rows = [r for r in grid if r["n"] == n]
    scenes = _by(rows, "family", "seed")
    ratios = defaultdict(list)
    for rs in scenes.values():
        base = next((r for r in rs if r["setting"] == DEFAULT), None)
        for r in rs:
            if base is not None:
                ratios[r["setting"]].append(r["cpu_s"] / base["cpu_s"])
    out = []
    for setting, rs in sorted(_by(rows, "setting").items()):
        a = _agg(rs)
        rel = ratios.get(setting[0])
        geo = math.exp(sum(map(math.log, rel)) / len(rel)) if rel else float("nan")
        ok = sum(meets(r) for r in rs)
        out.append([setting[0], _f(geo, ".2f"), *_cells(a)[2:], f"{ok}/{len(rs)}"])
    out.sort(key=lambda c: float(c[1]) if c[1] != "-" else 1e9)
    head = ["setting", f"CPU vs {DEFAULT}", *CELLS[2:], "scenes meeting target"]
    return [f"### {n:,} lights: every setting over all families and seeds", "", *_table(head, out)]


def best_table(grid: list[dict], n: int) -> list[str]:
    out = []
    for (family,), rs in _by([r for r in grid if r["n"] == n], "family").items():
        per = {s[0]: _agg(v) for s, v in _by(rs, "setting").items()}
        ok = {s: a for s, a in per.items() if a["meets"]}
        best = min(ok, key=lambda s: ok[s]["cpu_s"], default=None)
        for label, s in (("best", best), ("default", DEFAULT)):
            if s is None or s not in per:
                out.append([family, label, "none meets the target", *["-"] * len(CELLS)])
            else:
                out.append([family, label, s, *_cells(per[s])])
    head = ["family", "", "setting", *CELLS]
    title = f"### {n:,} lights: cheapest setting meeting the target per family"
    return [title, "", *_table(head, out)]


def full_table(grid: list[dict], n: int) -> list[str]:
    out = []
    groups = _by([r for r in grid if r["n"] == n], "family", "setting")
    for (family, setting), rs in sorted(groups.items()):
        a = _agg(rs)
        out.append([family, setting, *_cells(a), "yes" if a["meets"] else "no"])
    head = ["family", "setting", *CELLS, "meets"]
    title = f"### {n:,} lights: families × settings (mean over seeds, worst errors)"
    return [title, "", *_table(head, out)]


def e2e_table(rows: list[dict]) -> list[str]:
    out = []
    for r in sorted(rows, key=lambda r: (r["family"], r["n"], r["seed"], r["setting"])):
        select = r.get("select_s") or 0.0
        out.append(
            [
                r["family"],
                str(r["seed"]),
                f"{r['n']:,}",
                r["setting"],
                _f(r["end_to_end_s"], ".1f"),
                _f(r.get("end_to_end_idle_s"), ".1f"),
                _f(r["raster_s"], ".2f"),
                _f(r.get("tree_build_s"), ".2f"),
                _f(r.get("tree_pack_s"), ".2f"),
                _f(select, ".2f"),
                _f(r.get("shade_s", 0.0) - select, ".2f"),
                _f(r.get("cpu_s"), ".1f"),
                _f(r.get("host_cpu_s"), ".1f"),
                _f(r["rel_rmse"], ".2e"),
                _f(r["within_2pct"], ".2%"),
                _f(r.get("cut_mean"), ".0f"),
                _f(r.get("unmet_fraction"), ".3f"),
                _f(r["above_bound"], ".3f"),
            ]
        )
    head = ["family", "seed", "lights", "setting", "end to end s", "idle estimate s"]
    head += ["raster s", "tree build s", "pack s", "select s", "shade s", "CPU s", "host CPU s"]
    head += ["rel-RMSE", "within 2 %", "mean cut"]
    head += ["max_cut frac", "above bound"]
    note = (
        "Wall seconds on the shared box (raster, tree build, pack, select and shade are "
        "the parts of the end-to-end wall time); 'idle estimate': the calling thread's CPU "
        "seconds (tree build, packing, NumPy preparation) + the kernels' CPU seconds / "
        "cores + rasterization CPU seconds / cores, i.e. the wall time of an idle machine "
        "if the kernels scale over the cores."
    )
    return ["## End to end at full resolution", "", note, "", *_table(head, out)]


def write_report(folder: Path, md: str | None, command: str) -> None:
    grid, e2e = load(folder / "grid.jsonl"), load(folder / "e2e.jsonl")
    counts = sorted({r["n"] for r in grid}, reverse=True)
    res = sorted({f"{r.get('image')} ({r['width']}x{r['height']})" for r in grid})
    lines = [
        "# Lightcuts stopping rules across the scene families (issue 12)",
        "",
        f"Generated by `{command}` from `{folder}` (grid at {', '.join(res) or '-'}; "
        f"settings `criterion:error_threshold:cut_block:strata`, max_cut 1000). Target per "
        f"scene: rel-RMSE <= {TARGET_RMSE:.0%} and >= {TARGET_WITHIN:.0%} of the sampled "
        "pixels within 2 % of float64. 'above bound': fraction of sampled pixels whose "
        "relative error exceeds the setting's error_threshold. CPU s: the shade call's CPU "
        "seconds over all threads (the box was shared: wall times are noisy).",
        "",
    ]
    if e2e:
        lines += e2e_table(e2e)
    for n in counts:
        lines += settings_table(grid, n)
    for n in counts:
        lines += best_table(grid, n)
    if counts:
        lines += full_table(grid, counts[0])
    text = "\n".join(lines) + "\n"
    if md:
        Path(md).parent.mkdir(parents=True, exist_ok=True)
        Path(md).write_text(text)
    else:
        print(text)
