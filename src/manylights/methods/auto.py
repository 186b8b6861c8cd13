"""``"auto"``: the fastest method and setting whose measured error meets ``max_error``.

How it chooses (all on this scene, nothing from tables):

1. A *pilot*: about ``pilot_pixels`` pixels in full-resolution windows of
   :data:`PILOT_WINDOW` pixels spread over the image as a grid (so tiles and shared-cut
   blocks keep their size), and a seeded sample of ``truth_pixels`` of its foreground
   pixels shaded exactly in float64.
2. Every candidate — each registered method over a ladder of its settings (see
   :data:`LADDERS`), brute force last — runs on the pilot. Its error is the rel-RMSE
   over the truth pixels with a bootstrap 95 % upper bound; its predicted full-image time
   is the pilot time × the ratio of foreground pixels (the second of two pilot runs: the
   first builds the kernel).
3. The fastest candidate whose upper bound is ≤ ``max_error`` runs on the full image.
   Brute force (float32 rounding only) is the fallback, so auto never fails the target
   for lack of a method — it just gets slower.

The decision is kept per input signature (the records' contents and the settings), so
the same call in one process makes the same choice and gives the same image
(``stats["auto"]["cached"]``); the pilot timings it compares vary from run to run.

``stats["auto"]`` reports the choice, its pilot error and bound, and every candidate.
"""

from __future__ import annotations

import copy
import hashlib
import time
from collections import OrderedDict

import numpy as np

from ..metrics import rel_rmse
from ..records import GBuffer
from . import MODULES, REGISTRY, Method, register

#: Settings tried per method, cheapest (least accurate) first. ``epsilon`` ladders are
#: relative to the pilot's mean radiance and made absolute at run time.
LADDERS: dict[str, list[dict]] = {
    "lightcuts": [
        *({"error_threshold": t, "cut_block": 4} for t in (0.05, 0.02)),
        {"error_threshold": 0.02, "cut_block": 4, "strata": 3},
        *({"error_threshold": t} for t in (0.05, 0.02, 0.01, 0.005)),
    ],
    "stochastic": [{"samples": n} for n in (16, 64, 256)],
    "clustered": [{"epsilon_rel": e} for e in (1e-3, 1e-4, 1e-5)],
    "tiled": [{"epsilon_rel": e} for e in (1e-3, 1e-4, 1e-5)],
}


#: Edge of the pilot's windows in pixels: a multiple of every screen tile and block the
#: methods use by default (4x4 tiles, 16x16 shared-cut blocks), so they see full-size ones.
PILOT_WINDOW = 16


def _pilot(gbuffer: GBuffer, pilot_pixels: int) -> tuple[GBuffer, float]:
    """A mosaic of full-resolution windows spread over the image, and the factor from its
    foreground pixels to the image's.

    Windows, not every s-th pixel: methods that group pixels (tiles, blocks sharing a cut)
    then work on groups of their real size, so the pilot's error and time are theirs (a
    stride-8 pilot made 16x16-pixel blocks span 128x128 pixels and tripled their error).
    """
    h, w = gbuffer.shape
    win = PILOT_WINDOW
    k = max(1, int(pilot_pixels) // (win * win))
    if h * w <= k * win * win or h < win or w < win:  # small image: the whole of it
        return gbuffer, 1.0
    gy = max(1, min(int(round(np.sqrt(k * h / w))), h // win))
    gx = max(1, min(k // gy, w // win))
    # window origins: the centre of each grid cell, snapped down to the window grid
    oy = ((np.arange(gy) + 0.5) * h / gy - win / 2).astype(int) // win * win
    ox = ((np.arange(gx) + 0.5) * w / gx - win / 2).astype(int) // win * win
    oy, ox = np.clip(oy, 0, h - win), np.clip(ox, 0, w - win)
    rows = (oy[:, None] + np.arange(win)[None, :]).reshape(-1)
    cols = (ox[:, None] + np.arange(win)[None, :]).reshape(-1)
    mosaic = GBuffer(
        gbuffer.position[np.ix_(rows, cols)],
        gbuffer.normal[np.ix_(rows, cols)],
        gbuffer.material_id[np.ix_(rows, cols)],
        gbuffer.eye,
    )
    n_full = int((gbuffer.material_id >= 0).sum())
    n_pilot = int((mosaic.material_id >= 0).sum())
    return mosaic, n_full / max(n_pilot, 1)


def _bootstrap_upper(err2: np.ndarray, ref2: np.ndarray, rng, n_boot: int = 200) -> float:
    """95th percentile of rel-RMSE over bootstrap resamples of the truth pixels."""
    k = err2.size
    idx = rng.integers(0, k, (n_boot, k))
    num, den = err2[idx].sum(axis=1), ref2[idx].sum(axis=1)
    vals = np.sqrt(num / np.where(den > 0, den, 1.0))
    return float(np.percentile(vals, 95))


def _ladder(name: str, attenuation: str) -> list[dict]:
    """The settings of ``name`` worth trying for lights of this attenuation."""
    if name in ("tiled", "clustered"):
        if attenuation == "none":
            return []  # no fall-off: culling cannot drop any light
        if attenuation == "windowed":
            return [{}]  # exact for finite-support lights: one setting
    return LADDERS.get(name, [{}])


def _candidates(lights) -> list[tuple[str, dict]]:
    names = sorted((set(MODULES) | set(REGISTRY)) - {"auto"})
    out = [(n, dict(s)) for n in names for s in _ladder(n, lights.attenuation)]
    return [*out, ("brute", {})]


#: Recent decisions by input signature (:func:`_signature`): the same inputs get the same
#: choice, hence the same image, within a process — the choice compares pilot timings,
#: which vary from run to run (issue 11 item 7). Across processes it may still differ
#: where candidates' timings are within noise (a cost model instead: issue 12).
DECISIONS: OrderedDict[str, dict] = OrderedDict()
MAX_DECISIONS = 32


def _signature(dc, gbuffer, lights, materials, ambient_light, background, **settings) -> str:
    """A digest of everything the decision depends on: the records' contents and settings."""
    h = hashlib.blake2b(digest_size=20)
    arrays = (
        gbuffer.position, gbuffer.normal, gbuffer.material_id, gbuffer.eye,
        lights.position, lights.color, lights.intensity, lights.radius,
        materials.ambient, materials.diffuse, materials.specular, materials.shininess,
        ambient_light, background,
    )  # fmt: skip
    for a in arrays:
        if a is None:
            h.update(b"None")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        if a.size:  # (a memoryview of an empty array cannot be cast)
            h.update(memoryview(a).cast("B"))
    h.update(repr((lights.attenuation, lights.d_min, sorted(settings.items()))).encode())
    h.update(dc.describe().encode())
    return h.hexdigest()


def _run(
    dc,
    gbuffer,
    lights,
    materials,
    ambient_light,
    background,
    *,
    precision,
    specular,
    progress,
    stats,
    max_error,
    pilot_pixels,
    truth_pixels,
    seed,
):
    from ..shading import shade

    if not (isinstance(max_error, (int, float)) and 0 < max_error < 1):
        raise ValueError(f"max_error must be a number in (0, 1), got {max_error!r}")
    common = dict(
        ambient_light=ambient_light, background=background, specular=specular, device=dc.device
    )
    pilot, scale = _pilot(gbuffer, int(pilot_pixels))
    if not pilot.foreground.any():  # nothing lit: any method gives the background
        return shade(gbuffer, lights, materials, precision=precision, **common)
    settings = dict(
        precision=precision, specular=specular, max_error=max_error,
        pilot_pixels=pilot_pixels, truth_pixels=truth_pixels, seed=seed,
    )  # fmt: skip
    key = _signature(dc, gbuffer, lights, materials, ambient_light, background, **settings)
    decision = DECISIONS.get(key)
    cached = decision is not None
    if not cached:
        decision = _decide(shade, pilot, scale, lights, materials, common, **settings)
        DECISIONS[key] = decision
        while len(DECISIONS) > MAX_DECISIONS:
            DECISIONS.popitem(last=False)
    else:
        DECISIONS.move_to_end(key)
    choice = decision["chosen"]
    full_stats: dict = {}
    image = shade(
        gbuffer,
        lights,
        materials,
        method=choice["method"],
        precision=precision,
        stats=full_stats,
        progress=progress,
        **common,
        **choice["options"],
    )
    if stats is not None:
        stats.update(full_stats)
        stats["auto"] = {
            **copy.deepcopy(decision),  # (the cached decision stays as it was made)
            "max_error": max_error,
            "pilot_shape": pilot.shape,
            "pilot_scale": scale,
            "cached": cached,
        }
    return image


def _decide(
    shade, pilot, scale, lights, materials, common, *, precision, max_error, truth_pixels, seed,
    **_,
) -> dict:  # fmt: skip
    """Run every candidate on the pilot; the fastest whose error bound meets ``max_error``."""
    rng = np.random.default_rng(seed)
    fg = np.flatnonzero(pilot.material_id.reshape(-1) >= 0)
    pick = np.sort(rng.choice(fg, size=min(int(truth_pixels), fg.size), replace=False))
    rows, cols = np.divmod(pick, pilot.shape[1])
    sample = GBuffer(
        pilot.position[rows, cols][None],
        pilot.normal[rows, cols][None],
        pilot.material_id[rows, cols][None],
        pilot.eye,
    )
    truth = shade(sample, lights, materials, precision="float64", **common)[0]
    level = float(np.sqrt(np.mean(np.sum(truth**2, axis=1))))
    tried, refusals = [], {}
    for name, setting in _candidates(lights):
        opts = dict(setting)
        if "epsilon_rel" in opts:
            opts["epsilon"] = opts.pop("epsilon_rel") * max(level, 1e-30)
        try:  # the first run also builds the kernel: time the second
            for _ in range(2):
                t0 = time.perf_counter()
                img = shade(
                    pilot, lights, materials, method=name, precision=precision, **common, **opts
                )
                t_pilot = time.perf_counter() - t0
        except ValueError as exc:  # the method refuses this scene: say so, move on
            tried.append({"method": name, "options": opts, "refused": str(exc)})
            refusals[name] = exc
            continue
        got = img[rows, cols].astype(np.float64)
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
        if "refused" not in c and (c["method"] == "brute" or c["rel_rmse_upper95"] <= max_error)
    ]
    if not ok:  # brute force itself refused (e.g. values beyond float32): so does auto
        raise refusals["brute"]
    return {
        "chosen": min(ok, key=lambda c: c["predicted_s"]),
        "truth_pixels": int(pick.size),
        "candidates": tried,
    }


register(
    Method(
        "auto",
        _run,
        {"max_error": 0.01, "pilot_pixels": 4096, "truth_pixels": 256, "seed": 0},
        summary="fastest measured method meeting max_error",
    )
)
