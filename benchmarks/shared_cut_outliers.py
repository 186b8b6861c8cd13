"""Rare pixels far off under lightcuts' shared cuts (issue 12): the lightcuts default
(``cut_reuse="sum"``) against ``cut_reuse="refine"`` on a bench family scene, at the
pixels ``manylights bench`` samples for its reference (``bench.accuracy.sample_pixels``).

Usage: ``python benchmarks/shared_cut_outliers.py FAMILY LIGHTS SAMPLE`` (for example
``glossy 1e5 786``, the sample size of the ``--preset many`` run in issue 12's note);
prints the time, the sample's rel-RMSE and its three worst pixels per setting.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import manylights as ml
from manylights.bench import accuracy, scenes
from manylights.pixels import select_pixels


def family_sample(family: str, n: int, seed: int, k: int, sample_seed: int):
    """``(scene, lights, pix, kw, ref)``: a bench family scene at 1920x1080 with ``n`` of
    its lights (``seed``), ``k`` seeded foreground pixels (``sample_seed``), the shade
    keywords and those pixels' float64 truth (``(k, 3)``)."""
    scene = scenes.make_scene(family, (1920, 1080), seed)
    lights = scenes.make_lights("family", n, scene, seed)
    pix = accuracy.sample_pixels(scene.foreground, k, sample_seed)
    kw = dict(progress=False, **scene.shade_kwargs)
    gb = select_pixels(scene.gbuffer, pix)
    ref = ml.shade(gb, lights, scene.materials, precision="float64", **kw).reshape(-1, 3)
    return scene, lights, pix, kw, ref


def timed_lightcuts(scene, lights, pix, kw, **options):
    """``(seconds, (k, 3) float64 image at pix)`` of one lightcuts call on ``scene``."""
    t0 = time.perf_counter()
    img = ml.shade(scene.gbuffer, lights, scene.materials, method="lightcuts", **kw, **options)
    seconds = time.perf_counter() - t0
    return seconds, img.reshape(-1, 3)[pix].astype(np.float64)


def main(family: str, n: int, k: int, seed: int = 0) -> None:
    scene, lights, pix, kw, ref = family_sample(family, n, seed, k, seed)
    ref_norm = np.linalg.norm(ref, axis=1)
    for opts in ({}, {"cut_reuse": "refine"}):
        seconds, got = timed_lightcuts(scene, lights, pix, kw, **opts)
        rel = np.linalg.norm(got - ref, axis=1) / np.maximum(ref_norm, 1e-30)
        rmse = np.sqrt(np.sum((got - ref) ** 2) / np.sum(ref**2))
        worst = np.argsort(rel)[-3:]
        print(
            f"{opts or 'default'}: {seconds:.2f} s, rel-RMSE {rmse:.4f}, worst pixels "
            f"{pix[worst].tolist()} off by {np.round(rel[worst], 3).tolist()} "
            f"(|ref| {np.round(ref_norm[worst], 4).tolist()}, median {np.median(ref_norm):.4f})"
        )


if __name__ == "__main__":
    main(sys.argv[1], int(float(sys.argv[2])), int(sys.argv[3]))
