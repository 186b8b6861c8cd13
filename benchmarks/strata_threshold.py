"""Shared cuts' written levels (lightcuts ``strata`` / ``strata_threshold``) at 1920x1080.

For each family and seed: rasterize the scene, shade a seeded sample of foreground pixels
in float64 (the truth), then for each ``--call`` (``key=value,...`` lightcuts options; an
empty one is the defaults) a warm-up call with another seed's lights and the timed call on
a fresh light set. One JSON line per call: wall and shade seconds, rel-RMSE, within 2 %,
the worst sample pixel, virtual lights per pixel, mean cut and the max_cut fraction::

    python benchmarks/strata_threshold.py --out /tmp/st --families glossy,vpl --seeds 0 \\
        --call "" --call strata_threshold=0
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import manylights as ml
from heldout import parse_call, scene_arguments, truth  # (this folder)
from manylights import metrics
from manylights.bench import scenes
from stopping_rules import fresh  # (this folder)


def main() -> None:
    p = scene_arguments(__doc__.splitlines()[0], out="/tmp/strata_threshold", seeds=[0])
    p.add_argument("--call", action="append", default=[])
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    calls = [parse_call("lightcuts:" + c)[1] for c in args.call or [""]]
    for n in args.lights:
        for fam in args.families:
            for seed in args.seeds:
                scene = scenes.make_scene(fam, (1920, 1080), seed)
                lights = scenes.make_lights("family", n, scene, seed)
                other = scenes.make_lights("family", n, scene, seed + 1000)
                pixels, ref = truth(scene, lights, args.sample, seed)
                kw = dict(method="lightcuts", progress=False, **scene.shade_kwargs)
                for text, opts in zip(args.call or [""], calls, strict=True):
                    ml.shade(scene.gbuffer, fresh(other), scene.materials, **kw, **opts)
                    st: dict = {}
                    t0 = time.perf_counter()
                    img = ml.shade(
                        scene.gbuffer, fresh(lights), scene.materials, stats=st, **kw, **opts
                    )
                    wall = time.perf_counter() - t0
                    got = np.asarray(img, np.float64).reshape(-1, 3)[pixels]
                    per = metrics.per_pixel_rel_error(got, ref)
                    row = dict(
                        family=fam, seed=seed, n=n, call=text, wall_s=wall,
                        shade_s=st["shade_s"], rel_rmse=metrics.rel_rmse(got, ref),
                        within_2pct=float(np.mean(per <= 0.02)), max_rel=float(per.max()),
                        virtual_lights_mean=st["virtual_lights_mean"],
                        cut_mean=st["cut_mean"], unmet_fraction=st["unmet_fraction"],
                        strata=st["strata"], strata_threshold=st.get("strata_threshold"),
                    )  # fmt: skip
                    with (out / "strata_threshold.jsonl").open("a") as f:
                        f.write(json.dumps(row) + "\n")
                    print(
                        f"{fam}/{seed}/{n} [{text}] {wall:.2f} s rel {row['rel_rmse']:.3%} "
                        f"w2 {row['within_2pct']:.4f} max {row['max_rel']:.3f} "
                        f"vl {row['virtual_lights_mean']:.0f} cut {row['cut_mean']:.0f}",
                        flush=True,
                    )


if __name__ == "__main__":
    main()
