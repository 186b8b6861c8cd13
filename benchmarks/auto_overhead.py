"""What ``method="auto"`` costs over the render it chooses: issue 12's "≤ 15 % of the render
it chooses", measured as a user sees it.

For every light count, family and seed: rasterize at 1920x1080, warm up (auto, then the
setting it chose, on lights of another seed: the kernels' builds and auto's calibration
stay out), then ``--rounds`` rounds, each timing auto and then the chosen setting called
directly, in alternating order, on fresh copies of the same lights (each call builds its
tree; auto's per-process decision cache is cleared before each of its calls, so every one
runs its pilot). On a shared machine single calls swing ±20 %: the figure is the best
call of each against the best of the other, and their medians beside it. Rows are JSON
lines (appended; a rerun skips done keys)::

    python benchmarks/auto_overhead.py --out /tmp/auto_overhead --seeds 1002,1003
    python benchmarks/auto_overhead.py --out /tmp/auto_overhead --report

``overhead_s`` (auto's own stat) is the time before its render, which includes the light
tree and the render's other preparation made beside the pilot and reused by the render
(``overhead_parts["tree"]``); the difference of wall times here is what auto adds.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path

import manylights as ml
from heldout import scene_arguments  # (this folder)
from manylights.bench import scenes
from manylights.methods import auto
from stopping_rules import append, done_keys, fresh, pending_scenes


def timed(scene, lights, method: str, opts: dict) -> tuple[float, dict]:
    st: dict = {}
    if method == "auto":
        auto.DECISIONS.clear()  # (a pilot every time: the cost measured is the choice's)
    t0 = time.perf_counter()
    ml.shade(scene.gbuffer, lights, scene.materials, method=method, stats=st, progress=False,
             **scene.shade_kwargs, **opts)  # fmt: skip
    return time.perf_counter() - t0, st


def one(fam: str, seed: int, n: int, rounds: int) -> dict:
    scene = scenes.make_scene(fam, (1920, 1080), seed)
    lights = scenes.make_lights("family", n, scene, seed)
    other = scenes.make_lights("family", n, scene, seed + 1000)
    _, st = timed(scene, fresh(other), "auto", {})  # warm-up: kernels, calibration
    chosen = st["auto"]["chosen"]
    method, opts = chosen["method"], dict(chosen["options"])
    timed(scene, fresh(other), method, opts)
    walls = {"auto": [], "alone": []}
    overheads, choices = [], []
    for r in range(rounds):
        for which in ("auto", "alone") if r % 2 == 0 else ("alone", "auto"):
            m, o = ("auto", {}) if which == "auto" else (method, opts)
            wall, st = timed(scene, fresh(lights), m, o)
            walls[which].append(wall)
            if which == "auto":
                a = st["auto"]
                overheads.append(a["overhead_s"])
                choices.append({"method": a["chosen"]["method"], "options": a["chosen"]["options"]})
    best_a, best_c = min(walls["auto"]), min(walls["alone"])
    med_a, med_c = statistics.median(walls["auto"]), statistics.median(walls["alone"])
    return dict(
        family=fam, seed=seed, n=n, rounds=rounds, load=os.getloadavg()[0],
        chosen={"method": method, "options": opts}, same_choice=all(
            c == {"method": method, "options": opts} for c in choices),
        auto_s=walls["auto"], alone_s=walls["alone"], overhead_s=overheads,
        extra_best_s=best_a - best_c, extra_best=(best_a - best_c) / best_c,
        extra_median_s=med_a - med_c, extra_median=(med_a - med_c) / med_c,
    )  # fmt: skip


def run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "auto_overhead.jsonl"
    done = done_keys(path)
    scenes.make_scene(args.families[0], (64, 36), 0)  # (starts the renderer)
    for key, fam, seed, n in pending_scenes(done, args.lights, args.families, args.seeds):
        row = {"key": key, **one(fam, seed, n, args.rounds)}
        append(path, row)
        print(
            f"{key}: auto {min(row['auto_s']):.2f} s, {row['chosen']['method']} "
            f"{row['chosen']['options'] or 'default'} alone {min(row['alone_s']):.2f} s: "
            f"{row['extra_best_s']:+.2f} s ({row['extra_best']:+.0%}), median "
            f"{row['extra_median_s']:+.2f} s; load {row['load']:.1f}",
            flush=True,
        )


def report(args) -> None:
    lines = (Path(args.out) / "auto_overhead.jsonl").read_text().splitlines()
    rows = sorted((json.loads(x) for x in lines), key=lambda r: (-r["n"], r["family"], r["seed"]))
    print(
        "| family | seed | lights | auto chose | auto s (best, median) | alone s (best, median) "
        "| auto − alone, best | median | overhead_s stat (median) | same choice |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = r["chosen"]
        a, s = r["auto_s"], r["alone_s"]
        print(
            f"| {r['family']} | {r['seed']} | {r['n']:.0e} | {c['method']} "
            f"{c['options'] or 'default'} | {min(a):.2f}, {statistics.median(a):.2f} | "
            f"{min(s):.2f}, {statistics.median(s):.2f} | {r['extra_best_s']:+.2f} s "
            f"({r['extra_best']:+.0%}) | {r['extra_median_s']:+.2f} s ({r['extra_median']:+.0%}) "
            f"| {statistics.median(r['overhead_s']):.2f} | {'yes' if r['same_choice'] else 'no'} |"
        )


def main() -> None:
    p = scene_arguments(__doc__.splitlines()[0], out="/tmp/auto_overhead", seeds=[1002, 1003])
    p.add_argument("--rounds", type=int, default=3, help="timed calls of each, interleaved")
    args = p.parse_args()
    report(args) if args.report else run(args)


if __name__ == "__main__":
    main()
