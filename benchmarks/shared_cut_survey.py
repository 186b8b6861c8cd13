"""The lightcuts default's worst pixels per bench family (issue 12): at 1920x1080, per
family and seed, the rel-RMSE, the share within 2 % and the pixels more than 10 % off
(over / under the truth), on a seeded sample of foreground pixels shaded in float64.

Usage: ``python benchmarks/shared_cut_survey.py FAMILIES LIGHTS SEEDS [SAMPLE]``, e.g.
``clusters,vpl,glossy 1e5 0,1 4096``. Times include kernel builds (the first call of a
scene's material set); they are not the benchmark's.
"""

from __future__ import annotations

import sys

import numpy as np

from manylights.metrics import per_pixel_rel_error
from shared_cut_outliers import family_sample, timed_lightcuts  # (this folder)


def survey(family: str, n: int, seed: int, k: int) -> str:
    scene, lights, pix, kw, ref = family_sample(family, n, seed, k, seed + 7)
    seconds, got = timed_lightcuts(scene, lights, pix, kw)
    rel = per_pixel_rel_error(got, ref)
    over = np.linalg.norm(got, axis=1) > np.linalg.norm(ref, axis=1)
    bad = rel > 0.1
    rmse = np.sqrt(np.sum((got - ref) ** 2) / np.sum(ref**2))
    worst = np.argsort(rel)[-3:]
    return (
        f"{family} {seed} {seconds:.1f}s rmse {rmse:.4f} w2 {np.mean(rel <= 0.02):.4f} "
        f">10%: {bad.sum()} over {int((bad & over).sum())} under {int((bad & ~over).sum())} "
        f"worst {np.round(rel[worst], 3).tolist()} pix {pix[worst].tolist()}"
    )


if __name__ == "__main__":
    families, lights, seeds = sys.argv[1].split(","), int(float(sys.argv[2])), sys.argv[3]
    k = int(sys.argv[4]) if len(sys.argv) > 4 else 4096
    for fam in families:
        for s in (int(x) for x in seeds.split(",")):
            print(survey(fam, lights, s, k), flush=True)
