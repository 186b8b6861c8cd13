"""auto's pilot against the whole image: its error estimate, its overhead and its choice.

For every light count, family and (tuning) seed: rasterize at 1920x1080, shade a seeded
sample of foreground pixels in float64 (the truth), warm the kernels up on lights of
another seed, then time auto (and, with ``--baseline``, the lightcuts default) on fresh
lights (tree built inside each call). The lightcuts default and the candidate auto chose
get their error on the sample where auto ran them on its pilot (from those calls, or a
render of the default's own). Rows are JSON lines (appended; a rerun skips done keys)::

    python benchmarks/auto_pilot.py --out /tmp/auto_pilot --seeds 0,1 --lights 1e6
    python benchmarks/auto_pilot.py --out /tmp/auto_pilot --report
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from heldout import scene_arguments, truth  # (this folder)
from heldout import shade as timed_shade
from manylights import metrics
from manylights.bench import scenes
from stopping_rules import append, done_keys, fresh, pending_scenes


def shade(scene, lights, method, opts, pixels, ref):
    img, st, wall, cpu = timed_shade(scene, lights, method, opts)
    got = np.asarray(img, np.float64).reshape(-1, 3)[pixels]
    per = metrics.per_pixel_rel_error(got, ref)
    err = {"rel_rmse": metrics.rel_rmse(got, ref), "within_2pct": float(np.mean(per <= 0.02))}
    return st, wall, cpu, err


def one(fam, seed, n, sample, baseline) -> dict:
    scene = scenes.make_scene(fam, (1920, 1080), seed)
    lights = scenes.make_lights("family", n, scene, seed)
    other = scenes.make_lights("family", n, scene, seed + 1000)
    pixels, ref = truth(scene, lights, sample, seed)
    calls = [("auto", {"max_error": 0.01})] + [("lightcuts", {})] * baseline
    for method, opts in calls:  # warm-up
        timed_shade(scene, fresh(other), method, opts)
    st_l, wall_l, cpu_l, err_l = {}, None, None, None
    if baseline:
        st_l, wall_l, cpu_l, err_l = shade(scene, fresh(lights), "lightcuts", {}, pixels, ref)
    st_a, wall_a, cpu_a, err_a = shade(
        scene, fresh(lights), "auto", {"max_error": 0.01}, pixels, ref
    )
    a = st_a["auto"]
    chosen = a["chosen"]
    cands = []
    for c in a["candidates"]:
        if "rel_rmse" not in c:
            continue
        if c["method"] == chosen["method"] and c["options"] == chosen["options"]:
            actual = err_a
        elif baseline and c["method"] == "lightcuts" and not c["options"]:
            actual = err_l
        elif c["method"] == "lightcuts" and not c["options"]:  # (others: not rendered)
            actual = shade(scene, fresh(lights), c["method"], c["options"], pixels, ref)[3]
        else:
            actual = None
        cands.append(
            {
                k: c.get(k)
                for k in (
                    "method",
                    "options",
                    "predicted_s",
                    "rel_rmse",
                    "rel_rmse_upper95",
                    "truth_pixels",
                    "windows",
                )
            }
            | {"actual": actual}
        )
    return dict(
        family=fam,
        seed=seed,
        n=n,
        load=os.getloadavg()[0],
        lightcuts={
            "wall_s": wall_l,
            "cpu_s": cpu_l,
            **(err_l or {}),
            "tree_s": st_l.get("tree_build_s", 0) + st_l.get("tree_pack_s", 0),
        },
        auto={
            "wall_s": wall_a,
            "cpu_s": cpu_a,
            **err_a,
            "overhead_s": a["overhead_s"],
            "overhead_cpu_s": a.get("overhead_cpu_s"),
            "render_build_s": st_a.get("build_s"),
            "parts": a.get("overhead_parts"),
            "tree_build_s": a.get("tree_build_s"),
            "chosen": {"method": chosen["method"], "options": chosen["options"]},
            "truth_pixels": a.get("truth_pixels"),
            "pilot_shape": a.get("pilot_shape"),
        },
        candidates=cands,
    )


def run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "auto_pilot.jsonl"
    done = done_keys(path)
    for key, fam, seed, n in pending_scenes(done, args.lights, args.families, args.seeds):
        row = {"key": key, **one(fam, seed, n, args.sample, args.baseline)}
        append(path, row)
        a = row["auto"]
        print(
            f"{key}: auto {a['wall_s']:.2f} s (cpu {a['cpu_s']:.2f}) {a['rel_rmse']:.2%} "
            f"overhead {a['overhead_s']:.2f} -> {a['chosen']} load {row['load']:.1f}",
            flush=True,
        )


def _f(x, fmt) -> str:
    return "—" if x is None else format(x, fmt)


def report(args) -> None:
    rows = [json.loads(x) for x in (Path(args.out) / "auto_pilot.jsonl").read_text().splitlines()]
    rows.sort(key=lambda r: (-r["n"], r["family"], r["seed"]))
    print(
        "| family | seed | lights | candidate | pilot rel-RMSE | pilot bound | truth px "
        "(windows) | image rel-RMSE | within 2 % | meets 1 %? | auto accepted? |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        for c in r["candidates"]:
            ok = c["rel_rmse_upper95"] <= 0.01
            if c["actual"] is None:
                continue
            meets = c["actual"]["rel_rmse"] <= 0.01
            print(
                f"| {r['family']} | {r['seed']} | {r['n']:.0e} | {c['method']} "
                f"{c['options'] or 'default'} | {c['rel_rmse']:.2%} | "
                f"{c['rel_rmse_upper95']:.2%} | {_f(c['truth_pixels'], 'd')} "
                f"({_f(c['windows'], 'd')}) | "
                f"{c['actual']['rel_rmse']:.2%} | {c['actual']['within_2pct']:.1%} | "
                f"{'yes' if meets else 'no'} | {'yes' if ok else 'no'} |"
            )
    print()
    parts = ("signature", "truth", "runs", "tree", "priors", "pilot", "scoring", "other")
    print(
        "| family | seed | lights | lightcuts s (cpu) | auto s (cpu) | auto − lightcuts cpu s "
        "| overhead s less tree (cpu incl. tree) | overhead / render | "
        + " | ".join(parts)
        + " | auto chose | auto rel-RMSE | load |"
    )
    print("|---|---|---|---|---|---|---|---|" + "---|" * len(parts) + "---|---|---|")
    for r in rows:
        a, lc = r["auto"], r["lightcuts"]
        p = a.get("parts") or {}
        tree = p.get("tree", a.get("tree_build_s") or 0.0)
        extra = a["overhead_s"] - tree
        render = a["wall_s"] - a["overhead_s"] + tree
        diff = None if lc.get("cpu_s") is None else a["cpu_s"] - lc["cpu_s"]
        print(
            f"| {r['family']} | {r['seed']} | {r['n']:.0e} | {_f(lc.get('wall_s'), '.2f')} "
            f"({_f(lc.get('cpu_s'), '.2f')}) | {a['wall_s']:.2f} ({a['cpu_s']:.2f}) | "
            f"{_f(diff, '.2f')} | {extra:.2f} ({_f(a.get('overhead_cpu_s'), '.2f')}) | "
            f"{extra / render:.0%} | "
            + " | ".join(f"{p.get(k, 0):.2f}" for k in parts)
            + f" | {a['chosen']['method']} {a['chosen']['options'] or 'default'} | "
            f"{a['rel_rmse']:.2%} | {r['load']:.1f} |"
        )


def main() -> None:
    p = scene_arguments(__doc__.splitlines()[0], out="/tmp/auto_pilot", seeds=[0, 1])
    p.add_argument("--baseline", action="store_true", help="also time the lightcuts default")
    args = p.parse_args()
    report(args) if args.report else run(args)


if __name__ == "__main__":
    main()
