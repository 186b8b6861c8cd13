"""Inputs no bench family has, built from the families' scenes: do the methods hold there?

Each *variation* starts from a family scene at 1920×1080 and its lights, then changes one
thing a user's scene might:

=========  =====================================================================================
pareto     the clusters family with heavy-tailed intensities (Pareto, a = 1.2; same total)
vplwin     the vpl placement (lights just above the surfaces) with windowed radii log-uniform
           over 100x (2 % to 200 % of the light set's extent)
sheet      every light of the clusters family moved into a thin disc 0.4 extents above the
           floor (an area light made of point lights)
farwin     the windowed family, G-buffer, eye and lights moved by (6e4, 3e4, -7e4)
=========  =====================================================================================

For each variation, seed and method: the truth on a seeded sample of foreground pixels in
float64, a warm-up call on lights of another seed, then one timed call; rel-RMSE, within
2 %, the worst pixel, mean cut, the max_cut fraction and auto's choice. Each timed call
gets a fresh copy of the lights, so it builds its light tree::

    python benchmarks/unseen_inputs.py --seeds 1004 --lights 1e6
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import manylights as ml
from manylights import metrics
from manylights.bench import accuracy, scenes
from manylights.pixels import select_pixels
from stopping_rules import fresh  # (this folder)

#: The family each variation starts from.
BASES = {"pareto": "clusters", "vplwin": "vpl", "sheet": "clusters", "farwin": "windowed"}
FAR_OFFSET = np.array([6e4, 3e4, -7e4])


def varied_lights(kind: str, scene, n: int, seed: int) -> ml.Lights:
    """The family's ``n`` lights of ``seed``, changed as ``kind`` says (module docstring)."""
    base = scenes.make_lights("family", n, scene, seed)
    rng = np.random.default_rng([seed, 77])
    pos, intensity = base.position.copy(), base.intensity.copy()
    attenuation, radius = base.attenuation, base.radius
    extent = float(np.linalg.norm(np.ptp(pos[:, :3], axis=0)))
    if kind == "pareto":
        w = rng.pareto(1.2, n) + 0.01
        intensity = w * (intensity.sum() / w.sum())
    elif kind == "vplwin":
        attenuation = "windowed"
        radius = extent * np.exp(rng.uniform(np.log(0.02), np.log(2.0), n))
    elif kind == "sheet":
        r = np.sqrt(rng.uniform(0, 1, n)) * 0.15 * extent
        a = rng.uniform(0, 2 * np.pi, n)
        centre = pos[:, :3].mean(axis=0)
        pos[:, 0] = centre[0] + r * np.cos(a)
        pos[:, 2] = centre[2] + r * np.sin(a)
        pos[:, 1] = 0.4 * extent + rng.normal(0, 1e-3 * extent, n)
    elif kind == "farwin":
        pos[:, :3] += FAR_OFFSET
    return ml.Lights(pos, base.color, intensity, attenuation=attenuation, radius=radius,
                     d_min=base.d_min)  # fmt: skip


def varied_gbuffer(kind: str, scene) -> ml.GBuffer:
    gb = scene.gbuffer
    if kind != "farwin":
        return gb
    return ml.GBuffer(gb.position.astype(np.float64) + FAR_OFFSET, gb.normal, gb.material_id,
                      eye=np.asarray(gb.eye, np.float64) + FAR_OFFSET)  # fmt: skip


def one(kind: str, seed: int, n: int, methods: list[str], sample: int) -> None:
    scene = scenes.make_scene(BASES[kind], (1920, 1080), seed)
    gb, kw = varied_gbuffer(kind, scene), scene.shade_kwargs
    lights, other = varied_lights(kind, scene, n, seed), varied_lights(kind, scene, n, seed + 1000)
    pixels = accuracy.sample_pixels(scene.foreground, sample, seed)
    ref = ml.shade(select_pixels(gb, pixels), lights, scene.materials, precision="float64",
                   progress=False, **kw).reshape(-1, 3)  # fmt: skip
    for method in methods:
        ml.shade(gb, other, scene.materials, method=method, progress=False, **kw)
        st: dict = {}
        timed = fresh(lights)  # (a new object: its tree is built inside the call)
        t0 = time.perf_counter()
        img = ml.shade(gb, timed, scene.materials, method=method, stats=st, progress=False, **kw)
        wall = time.perf_counter() - t0
        got = np.asarray(img, np.float64).reshape(-1, 3)[pixels]
        per = metrics.per_pixel_rel_error(got, ref)
        chosen = st.get("auto", {}).get("chosen", {})
        choice = f" -> {chosen['method']} {chosen['options'] or 'default'}" if chosen else ""
        print(
            f"{kind} {seed} {n:.0e} {method}: {wall:.2f} s, rel-RMSE "
            f"{metrics.rel_rmse(got, ref):.2%}, within 2 % {np.mean(per <= 0.02):.1%}, max "
            f"{per.max():.1%}, mean cut {st.get('cut_mean', 0):.0f}, at max_cut "
            f"{st.get('unmet_fraction', 0):.1%}{choice}",
            flush=True,
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kinds", type=lambda t: t.split(","), default=list(BASES))
    p.add_argument("--seeds", type=lambda t: [int(v) for v in t.split(",")], default=[1004])
    p.add_argument("--lights", type=lambda t: int(float(t)), default=10**6)
    p.add_argument("--methods", type=lambda t: t.split(","), default=["lightcuts", "auto"])
    p.add_argument("--sample", type=int, default=512)
    args = p.parse_args()
    for kind in args.kinds:
        for seed in args.seeds:
            one(kind, seed, args.lights, args.methods, args.sample)


if __name__ == "__main__":
    main()
