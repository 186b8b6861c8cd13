"""``"auto"``: the fastest method and setting whose measured error meets ``max_error``.

How it chooses (all on this scene, nothing from tables):

1. A *pilot*: about ``pilot_pixels`` pixels in full-resolution windows of
   :data:`PILOT_WINDOW` pixels spread over the image as a grid (so tiles and shared-cut
   blocks keep their size; :func:`manylights.pixels.window_mosaic`), and a seeded sample
   of ``truth_pixels`` of its foreground pixels shaded exactly in float64.
2. Every candidate — each registered method's ``"auto"`` presets (:class:`~.protocol.Preset`,
   those meant for the lights' attenuation; options marked relative are scaled by the
   pilot's RMS radiance), exact methods last — runs on the pilot. Its error is the
   rel-RMSE over the truth pixels with a bootstrap 95 % upper bound; its predicted
   full-image time is the pilot time × the ratio of foreground pixels (the second of two
   pilot runs: the first builds the kernel).
3. The fastest candidate whose upper bound is ≤ ``max_error`` runs on the full image.
   Brute force (float32 rounding only) is the fallback, so auto never fails the target
   for lack of a method — it just gets slower.

``stats["auto"]`` reports the choice, its pilot error and bound, and every candidate.
"""

from __future__ import annotations

import time

import numpy as np

from ..metrics import rel_rmse
from ..pixels import foreground_index, select_pixels, window_mosaic
from .option_types import Integer, Real
from .protocol import REGISTRY, Method, Preset, Shaded, ShadeRequest, register, run_method

#: Edge of the pilot's windows in pixels: a multiple of every screen tile and block the
#: methods use by default (4x4 tiles, 16x16 shared-cut blocks), so they see full-size ones.
PILOT_WINDOW = 16


def _bootstrap_upper(err2: np.ndarray, ref2: np.ndarray, rng, n_boot: int = 200) -> float:
    """95th percentile of rel-RMSE over bootstrap resamples of the truth pixels."""
    k = err2.size
    idx = rng.integers(0, k, (n_boot, k))
    num, den = err2[idx].sum(axis=1), ref2[idx].sum(axis=1)
    vals = np.sqrt(num / np.where(den > 0, den, 1.0))
    return float(np.percentile(vals, 95))


def candidates(attenuation: str) -> list[tuple[str, Preset]]:
    """``(method, preset)`` pairs auto tries for lights of ``attenuation``: the approximate
    methods by name, then the exact ones (the fallback)."""
    others = [m for m in REGISTRY.values() if m.name != "auto"]
    ordered = sorted((m for m in others if not m.exact), key=lambda m: m.name)
    ordered += [m for m in others if m.exact]
    return [
        (m.name, p) for m in ordered for p in m.presets_for("auto") if attenuation in p.attenuations
    ]


def _run(request: ShadeRequest, *, max_error, pilot_pixels, truth_pixels, seed) -> Shaded:
    rng = np.random.default_rng(seed)
    pilot, scale = window_mosaic(request.gbuffer, int(pilot_pixels), PILOT_WINDOW)
    fg = foreground_index(pilot)
    if fg.size == 0:  # nothing lit: any method gives the background
        image, stats = run_method(request, "brute", {})
        chosen = {"method": "brute", "options": {}, "reason": "no foreground pixels to light"}
        stats["auto"] = {
            "chosen": chosen,
            "max_error": max_error,
            "pilot_shape": pilot.shape,
            "pilot_scale": scale,
            "truth_pixels": 0,
            "candidates": [],
        }
        return Shaded(image, stats)
    pick = np.sort(rng.choice(fg, size=min(int(truth_pixels), fg.size), replace=False))
    sample = select_pixels(pilot, pick)
    exact = request.derive(gbuffer=sample, precision="float64", progress=False)
    truth = run_method(exact, "brute", {}).image[0]
    level = float(np.sqrt(np.mean(np.sum(truth**2, axis=1))))
    on_pilot = request.derive(gbuffer=pilot, progress=False)
    tried = []
    for name, preset in candidates(request.lights.attenuation):
        opts = dict(preset.options)
        for key in preset.relative:
            opts[key] = opts[key] * max(level, 1e-30)
        try:  # the first run also builds the kernel: time the second
            for _ in range(2):
                t0 = time.perf_counter()
                img = run_method(on_pilot, name, opts).image
                t_pilot = time.perf_counter() - t0
        except ValueError as exc:  # the method refuses this scene: say so, move on
            tried.append({"method": name, "options": opts, "refused": str(exc)})
            continue
        got = img.reshape(-1, 3)[pick].astype(np.float64)
        err2 = np.sum((got - truth) ** 2, axis=1)
        ref2 = np.sum(truth**2, axis=1)
        tried.append(
            {
                "method": name,
                "options": opts,
                "pilot_s": t_pilot,
                "predicted_s": t_pilot * scale,
                "rel_rmse": rel_rmse(got, truth),
                "rel_rmse_upper95": _bootstrap_upper(err2, ref2, rng),
            }
        )
    ok = [
        c
        for c in tried
        if "refused" not in c
        and (REGISTRY[c["method"]].exact or c["rel_rmse_upper95"] <= max_error)
    ]
    choice = min(ok, key=lambda c: c["predicted_s"])
    image, stats = run_method(request, choice["method"], choice["options"])
    stats["auto"] = {
        "chosen": choice,
        "max_error": max_error,
        "pilot_shape": pilot.shape,
        "pilot_scale": scale,
        "truth_pixels": int(pick.size),
        "candidates": tried,
    }
    return Shaded(image, stats)


register(
    Method(
        "auto",
        _run,
        {"max_error": 0.01, "pilot_pixels": 4096, "truth_pixels": 256, "seed": 0},
        option_types={
            "max_error": Real(0, 1),
            "pilot_pixels": Integer(1),
            "truth_pixels": Integer(1),
            "seed": Integer(0),
        },
        summary="fastest measured method meeting max_error",
        error_option="max_error",
        stats={"auto": "the choice, its pilot error and bound, and every candidate (dict)"},
        presets=(Preset({"max_error": 0.01}, ("bench",)),),
    )
)
