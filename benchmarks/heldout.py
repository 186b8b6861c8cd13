"""Issue 12's closing table: end-to-end renders of held-out family scenes at 1920x1080.

For every light count (outermost, heaviest first), family and held-out seed: rasterize the
scene (timed), draw the family's lights, shade a seeded sample of foreground pixels exactly
in float64 (the truth), then for each ``--call`` (``method[:key=value,...]``):

1. a warm-up call at full resolution on the same scene with lights of another seed (same
   family and count): PoCL compiles and auto's calibration happen there, and auto's
   decision cache does not carry over (its key is the light set's contents);
2. the timed call on a fresh :class:`~manylights.records.Lights` (tree not cached).

Rows (JSON lines, appended; a rerun skips done keys) carry wall and CPU seconds, the
stats' parts, rel-RMSE, the fraction of sample pixels within 2 %, mean cut, the max_cut
fraction and auto's choice and overhead::

    python benchmarks/heldout.py --out /tmp/heldout --seeds 100,101 --lights 1e6,1e5
    python benchmarks/heldout.py --out /tmp/heldout --report
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import manylights as ml
from manylights import metrics
from manylights.bench import accuracy, families, scenes
from manylights.pixels import select_pixels
from stopping_rules import append, cpu_seconds, done_keys, fresh  # (this folder)


def parse_call(text: str) -> tuple[str, dict]:
    method, _, rest = text.partition(":")
    opts = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        if v in ("True", "False", "None"):
            opts[k] = {"True": True, "False": False, "None": None}[v]
            continue
        for conv in (int, float):
            try:
                v = conv(v)
                break
            except ValueError:
                pass
        opts[k] = v
    return method, opts


def shade(scene, lights, method, opts):
    st: dict = {}
    c0 = cpu_seconds()
    t0 = time.perf_counter()
    img = ml.shade(
        scene.gbuffer,
        lights,
        scene.materials,
        method=method,
        stats=st,
        progress=False,
        **scene.shade_kwargs,
        **opts,
    )
    return img, st, time.perf_counter() - t0, cpu_seconds() - c0


def truth(scene, lights, sample: int, seed: int):
    """``(pixels, ref)``: a seeded sample of ``scene``'s foreground (flat indices) and its
    float64 radiance, ``(k, 3)``."""
    pixels = accuracy.sample_pixels(scene.foreground, sample, seed)
    gb = select_pixels(scene.gbuffer, pixels)
    kw = scene.shade_kwargs
    ref = ml.shade(gb, lights, scene.materials, precision="float64", progress=False, **kw)
    return pixels, ref.reshape(-1, 3).astype(np.float64)


def scene_arguments(description: str, *, out: str, seeds: list[int]) -> argparse.ArgumentParser:
    """The family-scene sweep's options: ``--out``, ``--families``, ``--seeds``,
    ``--lights``, ``--sample``, ``--report``."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--out", default=out)
    p.add_argument("--families", type=lambda t: t.split(","), default=list(families.FAMILIES))
    p.add_argument("--seeds", type=lambda t: [int(v) for v in t.split(",")], default=seeds)
    p.add_argument(
        "--lights", type=lambda t: [int(float(v)) for v in t.split(",")], default=[10**6]
    )
    p.add_argument("--sample", type=int, default=512)
    p.add_argument("--report", action="store_true")
    return p


def summary(method: str, st: dict) -> dict:
    keep = (
        "cut_mean",
        "unmet_fraction",
        "virtual_lights_mean",
        "tree_build_s",
        "tree_pack_s",
        "select_s",
        "shade_s",
        "kernel",
        "criterion",
        "error_threshold",
        "cut_block",
        "strata",
        "strata_threshold",
        "horizon_spread",
    )
    out = {k: st[k] for k in keep if k in st and not isinstance(st[k], dict)}
    auto = st.get("auto")
    if isinstance(auto, dict):
        out["auto"] = {
            k: v for k, v in auto.items() if isinstance(v, (int, float, str, bool, dict, list))
        }
        out["auto"]["candidates"] = [
            {
                k: c.get(k)
                for k in (
                    "method",
                    "options",
                    "prior_s",
                    "predicted_s",
                    "rel_rmse_upper95",
                    "skipped",
                    "refused",
                    "reason",
                )
                if k in c
            }
            for c in auto.get("candidates", [])
        ]
    return out


def run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "heldout.jsonl"
    done = done_keys(path)
    calls = [parse_call(c) for c in args.call]
    # (the first rasterization of a process starts the renderer: 1.5-2 s that a render
    # after it does not pay, as the warm-up calls keep the kernels' builds out)
    scenes.make_scene(args.families[0], (64, 36), 0)
    for n in args.lights:
        for fam in args.families:
            for seed in args.seeds:
                keys = [f"{fam}/{seed}/{n}/{c}" for c in args.call]
                if all(k in done for k in keys):
                    continue
                t0, c0 = time.perf_counter(), cpu_seconds()
                scene = scenes.make_scene(fam, (1920, 1080), seed)
                raster_s, raster_cpu = time.perf_counter() - t0, cpu_seconds() - c0
                lights = scenes.make_lights("family", n, scene, seed)
                other = scenes.make_lights("family", n, scene, seed + 1000)
                pixels, ref = truth(scene, lights, args.sample, seed)
                for key, text, (method, opts) in zip(keys, args.call, calls, strict=True):
                    if key in done:
                        continue
                    shade(scene, fresh(other), method, opts)  # warm-up
                    img, st, wall, cpu = shade(scene, fresh(lights), method, opts)
                    got = np.asarray(img, np.float64).reshape(-1, 3)[pixels]
                    per = metrics.per_pixel_rel_error(got, ref)
                    row = dict(
                        key=key,
                        family=fam,
                        seed=seed,
                        n=n,
                        call=text,
                        method=method,
                        raster_s=raster_s,
                        raster_cpu_s=raster_cpu,
                        time_s=wall,
                        cpu_s=cpu,
                        end_to_end_s=raster_s + wall,
                        rel_rmse=metrics.rel_rmse(got, ref),
                        within_2pct=float(np.mean(per <= 0.02)),
                        max_rel=float(per.max()),
                        nan=int(np.isnan(got).any(axis=1).sum()),
                        sample=int(pixels.size),
                        load=os.getloadavg()[0],
                        **summary(method, st),
                    )
                    append(path, row)
                    print(
                        f"{key}: {wall:.2f} s (+raster {raster_s:.1f}) rel {row['rel_rmse']:.2%} "
                        f"w2 {row['within_2pct']:.3f} cut {row.get('cut_mean', 0):.0f} "
                        f"unmet {row.get('unmet_fraction', 0):.3f} load {row['load']:.1f}",
                        flush=True,
                    )


def report(args) -> None:
    rows = [json.loads(x) for x in (Path(args.out) / "heldout.jsonl").read_text().splitlines()]
    print(
        "| family | seed | lights | call | s (shade) | s (e2e) | rel-RMSE | within 2 % | "
        "mean cut | at max_cut | choice / overhead |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["call"], r["family"], -r["n"], r["seed"])):
        a = r.get("auto") or {}
        choice = ""
        if a:
            c = a.get("chosen", {})
            choice = (
                f"{c.get('method', '')} {c.get('options', '')} / {a.get('overhead_s', 0):.2f} s"
            )
        print(
            f"| {r['family']} | {r['seed']} | {r['n']:.0e} | {r['call']} | {r['time_s']:.2f} | "
            f"{r['end_to_end_s']:.2f} | {r['rel_rmse']:.2%} | {r['within_2pct']:.1%} | "
            f"{r.get('cut_mean', 0):.0f} | {r.get('unmet_fraction', 0):.1%} | {choice} |"
        )


def main() -> None:
    p = scene_arguments(__doc__.splitlines()[0], out="/tmp/heldout", seeds=[100, 101])
    p.add_argument("--call", action="append", default=None)
    args = p.parse_args()
    args.call = args.call or ["auto:max_error=0.01"]
    report(args) if args.report else run(args)


if __name__ == "__main__":
    main()
