"""The four PNG charts of a sweep (matplotlib, Agg backend), each ``CHART_SIZE`` pixels.

1. ``speed_vs_error.png``    speed-up over brute force (log) against rel-RMSE (log), one
   marker per method/setting (geometric-mean speed-up, worst rel-RMSE), Pareto front.
2. ``time_vs_lights.png``    time per frame against the light count (log–log), every
   method and peer, one panel per scene and resolution, slope 1 marked.
3. ``throughput_vs_peak.png`` best GFLOP/s of every exact implementation against the
   measured FMA peak (bars).
4. ``error_heatmap.png``     per-pixel relative error of the worst setting of each
   approximate method (of brute force while no approximate method exists).

Errors below float32 rounding (``ERROR_FLOOR``, 2^-24; exact float64 results are ~1e-16
or exactly 0) are clipped to it on the log axes, and exact methods are marked as such.
Colours: one hue per method (``METHOD_COLOURS``), one marker shape per setting.
"""

from __future__ import annotations

import io
import math
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io.files import write_text  # noqa: E402

DPI = 100
FIGSIZE = (12.0, 7.5)
#: (width, height) in pixels of every chart.
CHART_SIZE = (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))
#: float32 unit roundoff: errors below it are plotted at it ("at float32 rounding").
ERROR_FLOOR = 2.0**-24
#: Heatmaps of approximate methods whose worst full-image rel-RMSE is below this show
#: only float32 rounding noise: they are named, not drawn.
NOISE_RMSE = 1e-5
LEGEND_FONT = 10
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")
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


def method_styles(runs: list[dict]) -> dict[str, tuple]:
    """``label → (colour, marker)``: one distinct hue per method (brute force's
    variants, peers and each approximate method apart), one marker per setting of it."""
    cmap = plt.get_cmap("tab10")
    by_method: dict[str, list[str]] = defaultdict(list)
    for r in runs:
        group = r["method"] if r["impl"] == "manylights" else r["impl"]
        if r["label"] not in by_method[group]:
            by_method[group].append(r["label"])
    styles = {}
    for i, (_group, labels) in enumerate(sorted(by_method.items())):
        for j, label in enumerate(sorted(labels)):
            styles[label] = (cmap(i % 10), MARKERS[j % len(MARKERS)])
    return styles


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
    # markers: each setting at the heaviest light count it was measured at in each
    # scene/resolution/placement (where the methods differ most); small dots: every run
    heaviest: dict[tuple, int] = {}
    for r in usable:
        g = (r["scene"], r["width"], r["height"], r["placement"], r["label"])
        heaviest[g] = max(heaviest.get(g, 0), r["n_lights"])
    per: dict[str, list] = defaultdict(list)
    every: dict[str, list] = defaultdict(list)
    for r in usable:
        pt = (r["speedup_vs_brute"], max(r["accuracy"]["rel_rmse"], ERROR_FLOOR))
        every[r["label"]].append(pt)
        if r["n_lights"] == heaviest[(r["scene"], r["width"], r["height"], r["placement"],
                                      r["label"])]:  # fmt: skip
            per[r["label"]].append(pt)
    fig, ax = plt.subplots(figsize=FIGSIZE, constrained_layout=True)
    styles = method_styles(usable)
    exact = {r["label"] for r in usable if r.get("exact")}
    markers = []
    for label, pts in every.items():
        xs, ys = np.array(pts).T
        colour, marker = styles[label]
        ax.scatter(xs, ys, s=14, alpha=0.3, color=colour, marker=marker)
    for label, pts in sorted(per.items()):
        xs, ys = np.array(pts).T
        x, y = float(np.exp(np.mean(np.log(xs)))), float(ys.max())
        markers.append((x, y))
        colour, marker = styles[label]
        worst = "at float32 rounding" if y <= ERROR_FLOOR else f"worst {y:.1e}"
        ax.scatter(
            [x],
            [y],
            s=110,
            marker=marker,
            facecolor=colour if label not in exact else "none",  # hollow: an exact method
            edgecolor="k" if label not in exact else colour,
            linewidths=2.2 if label in exact else 0.8,
            label=f"{label}{' (exact)' if label in exact else ''} (×{x:.3g}, {worst})",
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
        ax.axhline(ERROR_FLOOR, color="0.5", lw=0.8, ls=":")
        ax.text(
            ax.get_xlim()[0],
            ERROR_FLOOR,
            " float32 unit roundoff 2^-24: errors below it (float64) are drawn on it",
            va="bottom",
            fontsize=LEGEND_FONT - 1,
            color="0.3",
        )
        ax.set_ylim(bottom=ERROR_FLOOR / 2)
        ax.legend(fontsize=LEGEND_FONT - 1, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlabel(
        "speed-up over manylights brute float32 specialized (same scene and lights; log)\n"
        "large markers: geometric mean over the scenes at the largest light count each was run at",
        fontsize=LEGEND_FONT,
    )
    ax.set_ylabel(
        f"rel-RMSE vs float64 reference (worst; clipped at float32 rounding {ERROR_FLOOR:.1e})",
        fontsize=LEGEND_FONT,
    )
    ax.set_title(
        "Speed against error (small dots: every run; VTK left out: another lighting model)"
    )
    _save(fig, path)


def warmup_only(run: dict) -> bool:
    """True when a run's only sample is its first call (one-off work such as ``auto``'s
    selection or a tree build included): not a steady-state time."""
    return "warm-up is the only sample" in ((run.get("timing") or {}).get("note") or "")


def time_vs_lights(runs: list[dict], path) -> None:
    panels: dict[tuple, list] = defaultdict(list)
    for r in _ok(runs):
        panels[(r["scene"], r["width"], r["height"])].append(r)
    keys = sorted(panels)[:6]
    cols = min(3, max(1, len(keys)))
    rows = max(1, math.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=FIGSIZE, squeeze=False, constrained_layout=True)
    styles = method_styles(_ok(runs))
    for ax, key in zip(axes.flat, keys, strict=False):
        lines: dict[str, list] = defaultdict(list)
        once: dict[str, list] = defaultdict(list)  # the warm-up was the only sample
        for r in panels[key]:
            t = r["timing"]
            scale = r["n_foreground"] / t.get("pixels_timed", r["n_foreground"])
            pt = (r["n_lights"], t["total_s"]["median"] * scale, scale != 1)
            (once if warmup_only(r) else lines)[r["label"]].append(pt)
        for label, pts in sorted(lines.items()):
            pts.sort()
            n, s, extrap = (np.array(v) for v in zip(*pts, strict=True))
            colour, marker = styles[label]
            ax.plot(n, s, marker=marker, ms=4, color=colour, label=label)
            if extrap.any():  # timed on a pixel subset, scaled to the frame
                ax.plot(n[extrap], s[extrap], marker, ms=7, mfc="white", color=colour)
        for label, pts in sorted(once.items()):
            n, s, _ = (np.array(v) for v in zip(*pts, strict=True))
            ax.plot(n, s, "x", ms=7, color=styles[label][0], label="first call only (one-off work)")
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
        if spare:
            spare[0].legend(list(handles.values()), list(handles), fontsize=LEGEND_FONT - 1,
                            loc="center")  # fmt: skip
        else:  # no free panel: beside the panels, never over the curves
            fig.legend(list(handles.values()), list(handles), fontsize=LEGEND_FONT - 1,
                       loc="outside right center")  # fmt: skip
    fig.suptitle(
        "Time against light count\n(hollow: timed on a pixel subset, scaled to the frame; "
        "x: the first call was the only sample; VTK: end-to-end frame incl. rasterization)",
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


def heatmap_panels(heatmaps: dict[str, tuple]) -> tuple[dict[str, tuple], list[str]]:
    """``(shown, noise)``: the approximate methods whose worst full-image error map is
    shown, and those whose worst full-image rel-RMSE is below :data:`NOISE_RMSE` (float32
    rounding only: named, not drawn). Brute force only when no approximate method exists."""
    approx = {k: v for k, v in heatmaps.items() if k != "brute"}
    if not approx:
        return dict(heatmaps), []
    shown = {k: v for k, v in sorted(approx.items()) if v[0] >= NOISE_RMSE}
    return shown, sorted(k for k in approx if k not in shown)


def error_heatmap(heatmaps: dict[str, tuple], path) -> None:
    shown, noise = heatmap_panels(heatmaps)
    n = max(1, len(shown))
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=FIGSIZE, squeeze=False, layout="constrained")
    logs = {}
    for method, (_err, _id, _label, img) in shown.items():
        with np.errstate(divide="ignore", invalid="ignore"):
            logs[method] = np.log10(np.maximum(img, ERROR_FLOOR))
    finite = [v[np.isfinite(v)] for v in logs.values()]
    finite = [v for v in finite if v.size]
    vmax = max((float(np.percentile(v, 99.9)) for v in finite), default=0.0)
    vmin = math.log10(ERROR_FLOOR)
    im = None
    for ax, (method, (err, run_id, label, _img)) in zip(axes.flat, shown.items(), strict=False):
        im = ax.imshow(logs[method], cmap="magma", interpolation="nearest", vmin=vmin, vmax=vmax)
        scene, res, _placement, n_lights = run_id.split("/")[:4]
        setting = label.replace("manylights ", "")
        ax.set_title(
            f"{setting}\n{scene} {res}, {int(n_lights):,} lights: rel-RMSE {err:.1e}",
            fontsize=LEGEND_FONT,
        )
        ax.axis("off")
    for ax in list(axes.flat)[len(shown) :]:
        ax.axis("off")
    if im is not None:
        fig.colorbar(
            im,
            ax=axes,
            shrink=0.8,
            label="log10 per-pixel relative error (one scale for every panel; "
            f"floor {ERROR_FLOOR:.1e} = float32 rounding)",
        )
    else:
        axes.flat[0].text(
            0.5,
            0.5,
            "no full-image comparison of an approximate method in this run",
            ha="center",
            transform=axes.flat[0].transAxes,
        )
    title = "Per-pixel error of each approximate method's worst setting (full-image comparisons)"
    if noise:
        title += f"\nat float32 rounding only (rel-RMSE < {NOISE_RMSE:g}), not drawn: "
        title += ", ".join(noise)
    if shown and all(k == "brute" for k in shown):
        title = "No approximate method compared on the full image: brute force instead"
    fig.suptitle(title, fontsize=LEGEND_FONT + 1)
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
