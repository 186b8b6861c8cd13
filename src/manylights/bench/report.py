"""Outputs of a sweep: ``results.json``, ``results.csv``, the printed table, ``report.md``.

Every file is written atomically (:mod:`manylights.io.files`), so an interrupted run never
leaves a half-written file.
"""

from __future__ import annotations

import csv
import io
import os
import platform
import shutil
import subprocess
from collections.abc import Iterable

from ..io.files import json_ready, write_text
from .summary import summary_lines
from .verdicts import verdict_lines


def machine_info() -> dict:
    """Host name, platform, processor, CPU count, Python."""
    return {
        "hostname": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count() or 0,
        "python": platform.python_version(),
    }


def versions() -> dict:
    """Versions of manylights and what it was measured with (``None``: not installed)."""
    from importlib import metadata

    out: dict = {}
    for name in ("manylights", "numpy", "pyopencl", "numba", "vtk", "pyvista", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    gcc = shutil.which("gcc")
    out["gcc"] = (
        subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
        if gcc
        else None
    )
    return out


CSV_COLUMNS = (
    "id",
    "scene",
    "width",
    "height",
    "placement",
    "n_lights",
    "n_foreground",
    "impl",
    "method",
    "label",
    "precision",
    "specialize",
    "status",
    "reason",
    "kernel",
    "repeats",
    "first_call_s",
    "build_s",
    "total_median_s",
    "total_min_s",
    "total_max_s",
    "kernel_median_s",
    "kernel_min_s",
    "kernel_max_s",
    "upload_s",
    "download_s",
    "first_frame_s",
    "pixel_lights_per_s",
    "flops_per_eval",
    "gflops",
    "fraction_of_peak",
    "speedup_vs_brute",
    "accuracy_mode",
    "accuracy_pixels",
    "rel_rmse",
    "rel_rmse_ci_lo",
    "rel_rmse_ci_hi",
    "max_rel_error",
    "frac_above_1pct",
    "frac_above_2pct",
    "psnr_db",
    "nan_count",
    "inf_count",
    "comparable",
    "model_check_rel_rmse",
)


def csv_row(run: dict) -> dict:
    """One flat CSV row of a run record (empty cells for what it lacks)."""
    t = run.get("timing") or {}
    a = run.get("accuracy") or {}
    row = {k: run.get(k) for k in CSV_COLUMNS if k in run}
    for part in ("total", "kernel"):
        stat = t.get(f"{part}_s") or {}
        for s in ("median", "min", "max"):
            row[f"{part}_{s}_s"] = stat.get(s)
    for k in ("repeats", "first_call_s", "build_s", "upload_s", "download_s", "first_frame_s"):
        row[k] = t.get(k)
    ci = a.get("rel_rmse_ci95") or [None, None]
    row.update(
        accuracy_mode=a.get("mode"),
        accuracy_pixels=a.get("pixels"),
        rel_rmse_ci_lo=ci[0],
        rel_rmse_ci_hi=ci[1],
        model_check_rel_rmse=(run.get("model_check") or {}).get("rel_rmse"),
    )
    for k in (
        "rel_rmse",
        "max_rel_error",
        "frac_above_1pct",
        "frac_above_2pct",
        "psnr_db",
        "nan_count",
        "inf_count",
        "comparable",
    ):
        row[k] = a.get(k)
    return {k: json_ready(row.get(k)) for k in CSV_COLUMNS}


def write_csv(path: str | os.PathLike[str], runs: Iterable[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for run in runs:
        writer.writerow(csv_row(run))
    write_text(path, buf.getvalue())


def _g(v, fmt: str, none: str = "-") -> str:
    return none if v is None else format(v, fmt)


def run_cells(run: dict) -> list[str]:
    """Table cells: setting, time, rate, % of peak, rel-RMSE [CI], max rel, >1 %, >2 %, PSNR."""
    if run["status"] != "ok":
        return [run["label"], f"{run['status']}: {run['reason']}"]
    t, a = run["timing"], run.get("accuracy") or {}
    k = t["kernel_s"]
    time_s = f"{k['median'] * 1e3:,.2f} ({k['min'] * 1e3:,.2f}–{k['max'] * 1e3:,.2f})"
    rate = _g(run.get("pixel_lights_per_s") and run["pixel_lights_per_s"] / 1e6, ",.1f")
    peak = _g(run.get("fraction_of_peak") and 100 * run["fraction_of_peak"], ".1f")
    ci = a.get("rel_rmse_ci95")
    err = _g(a.get("rel_rmse"), ".2e")
    if a.get("mode") == "subset" and ci:
        err += f" [{ci[0]:.1e}, {ci[1]:.1e}]"
    if a and not a.get("comparable", True):
        err += " (model≠)"
    psnr = "exact" if a and a.get("psnr_db") is None else _g(a.get("psnr_db"), ".1f")
    bad = a.get("nan_count", 0) + a.get("inf_count", 0) if a else 0
    return [
        run["label"],
        time_s,
        rate,
        peak,
        err,
        _g(a.get("max_rel_error"), ".1e"),
        _g(a.get("frac_above_1pct"), ".3f"),
        _g(a.get("frac_above_2pct"), ".3f"),
        psnr,
        str(bad),
    ]


HEADER = [
    "setting",
    "kernel ms median (min–max)",
    "M px·light/s",
    "% peak",
    "rel-RMSE [95% CI]",
    "max rel",
    ">1%",
    ">2%",
    "PSNR dB",
    "NaN/Inf",
]


def _groups(runs: list[dict]):
    out: dict[tuple, list[dict]] = {}
    for r in runs:
        out.setdefault(
            (r["scene"], r["width"], r["height"], r["placement"], r["n_lights"]), []
        ).append(r)
    return out


def format_table(runs: list[dict]) -> str:
    """The table printed at the end of a sweep: one block per group."""
    lines = []
    for (scene, w, h, placement, n), rows in _groups(runs).items():
        ref = next((r for r in rows if r["impl"] == "reference"), None)
        acc = (ref or {}).get("accuracy") or {}
        truth = f"reference on {acc['mode']} ({acc['pixels']:,} px)" if acc else "no reference"
        lines.append(
            f"\n== {scene} {w}x{h}, {placement}, {n} lights: {rows[0]['n_foreground']:,}"
            f" foreground pixels; {truth}"
        )
        cells = [HEADER] + [run_cells(r) for r in rows]
        widths = [
            max(len(c[i]) for c in cells if len(c) > i and len(c) > 2) for i in range(len(HEADER))
        ]
        for c in cells:
            if len(c) == 2:
                lines.append(f"  {c[0]:<{widths[0]}}  {c[1]}")
            else:
                pairs = enumerate(zip(c, widths, strict=True))
                lines.append(
                    "  " + "  ".join(v.rjust(wd) if i else v.ljust(wd) for i, (v, wd) in pairs)
                )
    return "\n".join(lines).lstrip("\n")


def write_report(path: str | os.PathLike[str], doc: dict, charts: dict[str, str]) -> None:
    """``report.md``: machine, peak, notes, the charts and the table (markdown)."""
    dev = doc["device"]
    lines = [
        "# manylights bench",
        "",
        f"- created {doc['created']}, {doc.get('elapsed_s', 0):.0f} s, preset "
        f"`{doc['config'].get('preset')}`, complete: {doc['complete']}",
        f"- command: `{' '.join(doc['command'])}`",
        f"- machine: {doc['machine']['platform']}, {doc['machine']['cpu_count']} CPUs",
        f"- device: {dev['description']}",
        f"- float32 FMA peak: {_g(dev.get('float32_gflops'), ',.0f')} GFLOP/s; float64: "
        f"{_g(dev.get('float64_gflops'), ',.0f')} GFLOP/s",
        f"- schema: `manylights.bench.schema.SCHEMA` (version {doc['schema_version']})",
        "",
    ]
    lines += summary_lines(doc)  # (manylights.bench.summary)
    lines += ["## Notes", ""] + [f"- {n}" for n in doc["notes"]] + [""]
    at = lines.index("## Notes")
    lines[at:at] = verdict_lines(doc)  # the verdict per scene first (manylights.bench.verdicts)
    lines += ["## Charts", ""] + [
        f"### {title}\n\n![{title}]({name})\n" for name, title in charts.items()
    ]
    lines += ["## Results", ""]
    for key, rows in _groups(doc["runs"]).items():
        lines += [
            f"### {key[0]} {key[1]}x{key[2]}, {key[3]}, {key[4]} lights",
            "",
            "| " + " | ".join(HEADER) + " |",
            "|" + "---|" * len(HEADER),
        ]
        for r in rows:
            c = run_cells(r)
            c += [""] * (len(HEADER) - len(c))
            lines.append("| " + " | ".join(v.replace("|", "/") for v in c) + " |")
        lines.append("")
    write_text(path, "\n".join(lines) + "\n")
