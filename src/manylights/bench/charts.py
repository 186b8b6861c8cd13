"""The four PNG charts of a sweep (matplotlib, Agg backend), each ``CHART_SIZE`` pixels.

1. ``speed_vs_error.png``    speed-up over brute force (log) against rel-RMSE (log), one
   marker per method/setting (geometric-mean speed-up, worst rel-RMSE), Pareto front.
2. ``time_vs_lights.png``    time per frame against the light count (log–log), every
   method and peer, one panel per scene and resolution, slope 1 marked.
3. ``throughput_vs_peak.png`` best GFLOP/s of every exact implementation against the
   measured FMA peak (bars).
4. ``error_heatmap.png``     per-pixel relative error of the worst setting of each
   approximate method (of brute force while no approximate method exists).

rel-RMSE of exact float64 results can be ~1e-16 or exactly 0: values are clipped to
``ERROR_FLOOR`` on the log axes (the axis label says so).
"""

from __future__ import annotations

import io
import math
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..files import write_text  # noqa: E402

DPI = 100
FIGSIZE = (12.0, 7.5)
#: (width, height) in pixels of every chart.
CHART_SIZE = (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))
ERROR_FLOOR = 1e-17
TITLES = {
    "speed_vs_error.png": "Speed against error",
    "time_vs_lights.png": "Time against light count",
    "throughput_vs_peak.png": "Throughput against the FMA peak",
    "error_heatmap.png": "Per-pixel error of the worst setting",
}


def _save(fig, path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    write_text(path, buf.getvalue())


def _ok(runs):
    return [r for r in runs if r["status"] == "ok" and r.get("timing")]


def _colours(labels):
    cmap = plt.get_cmap("tab20")
    return {lab: cmap(i % 20) for i, lab in enumerate(sorted(labels))}


def pareto(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Points not dominated (higher speed-up *and* lower error), by decreasing speed-up."""
    front, best = [], math.inf
    for x, y in sorted(points, key=lambda p: (-p[0], p[1])):
        if y < best:
            front.append((x, y))
            best = y
    return front


def speed_vs_error(runs: list[dict], path) -> None:
    usable = [
        r
        for r in _ok(runs)
        if (r.get("accuracy") or {}).get("comparable") and r.get("speedup_vs_brute")
    ]
    # markers: the heaviest light count of each scene/resolution/placement, where the
    # methods differ most; small dots: every run
    heaviest: dict[tuple, int] = {}
    for r in usable:
        g = (r["scene"], r["width"], r["height"], r["placement"])
        heaviest[g] = max(heaviest.get(g, 0), r["n_lights"])
    per: dict[str, list] = defaultdict(list)
    every: dict[str, list] = defaultdict(list)
    for r in usable:
        pt = (r["speedup_vs_brute"], max(r["accuracy"]["rel_rmse"], ERROR_FLOOR))
        every[r["label"]].append(pt)
        if r["n_lights"] == heaviest[(r["scene"], r["width"], r["height"], r["placement"])]:
            per[r["label"]].append(pt)
    fig, ax = plt.subplots(figsize=FIGSIZE, constrained_layout=True)
    colours = _colours(every)
    markers = []
    for label, pts in every.items():
        xs, ys = np.array(pts).T
        ax.scatter(xs, ys, s=12, alpha=0.3, color=colours[label])
    for label, pts in per.items():
        xs, ys = np.array(pts).T
        x, y = float(np.exp(np.mean(np.log(xs)))), float(ys.max())
        markers.append((x, y))
        ax.scatter(
            [x],
            [y],
            s=90,
            marker="o",
            edgecolor="k",
            color=colours[label],
            label=f"{label} (×{x:.3g}, worst {y:.1e})",
        )
    front = pareto(markers)
    if front:
        fx, fy = zip(*front, strict=True)
        ax.step(fx, fy, where="post", color="k", lw=1.2, ls="--", label="Pareto front")
    if not per:
        ax.text(
            0.5,
            0.5,
            "no run with both a speed-up and an error",
            ha="center",
            transform=ax.transAxes,
        )
    else:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=7, loc="best")
    ax.set_xlabel(
        "speed-up over manylights brute float32 specialized (same scene and lights; log); "
        "markers: geometric mean at the largest light count of each scene/resolution"
    )
    ax.set_ylabel(f"rel-RMSE vs float64 reference (worst; clipped at {ERROR_FLOOR:g}, log)")
    ax.set_title(
        "Speed against error (small dots: every run; VTK left out: another lighting model)"
    )
    _save(fig, path)


def time_vs_lights(runs: list[dict], path) -> None:
    panels: dict[tuple, list] = defaultdict(list)
    for r in _ok(runs):
        panels[(r["scene"], r["width"], r["height"])].append(r)
    keys = sorted(panels)[:6]
    cols = min(3, max(1, len(keys)))
    rows = max(1, math.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=FIGSIZE, squeeze=False, constrained_layout=True)
    colours = _colours({r["label"] for r in _ok(runs)})
    for ax, key in zip(axes.flat, keys, strict=False):
        lines: dict[str, list] = defaultdict(list)
        for r in panels[key]:
            t = r["timing"]
            scale = r["n_foreground"] / t.get("pixels_timed", r["n_foreground"])
            lines[r["label"]].append((r["n_lights"], t["total_s"]["median"] * scale, scale != 1))
        for label, pts in sorted(lines.items()):
            pts.sort()
            n, s, extrap = (np.array(v) for v in zip(*pts, strict=True))
            ax.plot(n, s, marker="o", ms=3, color=colours[label], label=label)
            if extrap.any():  # timed on a pixel subset, scaled to the frame
                ax.plot(n[extrap], s[extrap], "o", ms=6, mfc="white", color=colours[label])
        brute = sorted(lines.get("manylights brute float32 specialized", []))
        if brute:
            n1, s1, _ = brute[-1]
            n_all = np.array(sorted({p[0] for pts in lines.values() for p in pts}), float)
            ax.plot(
                n_all,
                s1 * n_all / n1,
                color="k",
                lw=0.8,
                ls="--",
                label="slope 1 (brute force: time ∝ lights)",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{key[0]} {key[1]}x{key[2]}", fontsize=9)
        ax.set_xlabel("lights")
        ax.set_ylabel("s per frame (median)")
        ax.grid(True, which="major", alpha=0.3)
    spare = list(axes.flat)[len(keys) :]
    for ax in spare:
        ax.axis("off")
    if keys:
        handles: dict = {}
        for ax in list(axes.flat)[: len(keys)]:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
        (spare[0] if spare else axes.flat[0]).legend(
            list(handles.values()), list(handles), fontsize=7 if spare else 5, loc="center"
        )
    fig.suptitle(
        "Time against light count (hollow: timed on a pixel subset, scaled to the frame; "
        "VTK: end-to-end frame incl. rasterization)",
        fontsize=10,
    )
    _save(fig, path)


def throughput_vs_peak(runs: list[dict], device: dict, path) -> None:
    best: dict[str, tuple[float, float | None]] = {}
    for r in _ok(runs):
        if r.get("gflops") and r["gflops"] > best.get(r["label"], (0, None))[0]:
            best[r["label"]] = (r["gflops"], r.get("fraction_of_peak"))
    fig, ax = plt.subplots(figsize=FIGSIZE, constrained_layout=True)
    labels = sorted(best, key=lambda k: best[k][0])
    y = np.arange(len(labels))
    ax.barh(y, [best[k][0] for k in labels], color="tab:blue")
    for i, k in enumerate(labels):
        frac = best[k][1]
        ax.text(
            best[k][0],
            i,
            f" {best[k][0]:,.1f}" + (f" ({100 * frac:.1f} %)" if frac else ""),
            va="center",
            fontsize=8,
        )
    ax.set_yticks(y, labels, fontsize=8)
    for key, ls in (("float32_gflops", "--"), ("float64_gflops", ":")):
        if device.get(key):
            ax.axvline(
                device[key],
                color="r",
                ls=ls,
                label=f"{key.split('_')[0]} FMA peak {device[key]:,.0f} GFLOP/s",
            )
    if device.get("float32_gflops") or device.get("float64_gflops"):
        ax.legend(loc="lower right")
    ax.set_xscale("log")
    ax.set_xlabel("GFLOP/s (log): best pixel-light rate × nominal flops per evaluation")
    ax.set_title("Throughput against the measured FMA peak (flop counts: manylights.bench.timing)")
    if not labels:
        ax.text(0.5, 0.5, "no throughput measured", ha="center", transform=ax.transAxes)
    _save(fig, path)


def error_heatmap(heatmaps: dict[str, tuple], path) -> None:
    approx = {k: v for k, v in heatmaps.items() if k != "brute"}
    shown = approx or heatmaps
    fig, axes = plt.subplots(
        1, max(1, len(shown)), figsize=FIGSIZE, squeeze=False, constrained_layout=True
    )
    for ax, (_method, (err, run_id, label, img)) in zip(
        axes.flat, sorted(shown.items()), strict=False
    ):
        with np.errstate(divide="ignore"):
            log_err = np.log10(np.maximum(img, ERROR_FLOOR))
        im = ax.imshow(log_err, cmap="magma", interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.7, label="log10 per-pixel relative error")
        ax.set_title(f"{label}\n{run_id}\nrel-RMSE {err:.2e}", fontsize=8)
        ax.axis("off")
    if not shown:
        axes.flat[0].text(
            0.5,
            0.5,
            "no full-image comparison in this run",
            ha="center",
            transform=axes.flat[0].transAxes,
        )
        axes.flat[0].axis("off")
    fig.suptitle(
        "Worst setting (of those compared on the full image) of each approximate method"
        if approx
        else "No approximate method yet: the worst brute-force setting (full-image "
        "comparison) instead",
        fontsize=11,
    )
    _save(fig, path)


def write_charts(doc: dict, heatmaps: dict[str, tuple], out_dir) -> dict[str, str]:
    """Write the four charts into ``out_dir``; returns ``{file name: title}``."""
    from pathlib import Path

    out = Path(out_dir)
    runs = doc["runs"]
    speed_vs_error(runs, out / "speed_vs_error.png")
    time_vs_lights(runs, out / "time_vs_lights.png")
    throughput_vs_peak(runs, doc["device"], out / "throughput_vs_peak.png")
    error_heatmap(heatmaps, out / "error_heatmap.png")
    return dict(TITLES)
