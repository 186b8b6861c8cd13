"""``"auto"``: the method and setting predicted fastest among those whose error meets
``max_error``, chosen by a cost model, not by timing candidates.

How it chooses (:func:`choose`; the model is :mod:`.auto_cost`):

1. A *calibration* of this device and scene's brute-force kernel build (seconds per
   pixel-light; measured once, kept in memory and on disk) predicts brute force's time
   (foreground pixels × lights). If it is under what a pilot would cost (the truth pixels
   and :data:`.auto_cost.PILOT_RUNS` candidates' runs), brute force is chosen, no pilot.
2. Otherwise a *pilot* (:mod:`.auto_pilot`): about ``pilot_pixels`` pixels in 16-pixel
   windows (24 for windowed lights' blocks, as many: :func:`.auto_pilot.pilot_window`) over the
   image (so tiles and shared-cut blocks keep their size;
   :func:`manylights.pixels.window_mosaic`) and ``truth_pixels`` of its foreground
   pixels, a systematic sample spread over every window, shaded by brute force (float64,
   or the compensated float32 build when ``max_error >= 1e-3``: its error, ~1e-6, is far
   below) in stages, the later ones only where a decision needs them.
3. The candidates — each registered approximate method's ``"auto"`` presets
   (:class:`~.protocol.Preset`, those meant for the lights' attenuation; options marked
   relative are scaled by the pilot's RMS radiance) — are taken in the order of their
   *prior* predicted time (work measures before the pilot: a cut at ``max_cut``, …; ties by
   method name, then preset order; a light list's prior, which samples influence radii, only
   where its cull alone does not rule it out; once a shared-cut lightcuts setting has run,
   its siblings' priors are scaled by its predicted-to-prior ratio:
   :func:`.auto_queue.rescale_siblings`). A candidate runs on the pilot (once) only if
   its prior time plus the run's own cost is under the best predicted time found so far
   (brute force's at first), the pilot's predicted cost stays within its budget
   (:data:`.auto_cost.OVERHEAD_SHARE` of that best, at least
   :data:`.auto_cost.OVERHEAD_FLOOR_S`), and no cheaper setting of the same method erred too
   much for this one to meet the target (:func:`.auto_cost.optimistic_error`). The run gives
   its error (rel-RMSE over the truth pixels, with a 95 % upper bound from resampling the
   pilot's windows) and its work measures (mean cut, list lengths, depth), from which its
   time is predicted again (a light list that would outgrow its int32 offsets on the image
   is refused: :func:`.auto_cost.list_entries`). The best is the candidate with the least
   predicted time that meets ``max_error`` (:func:`.auto_pilot.meets`: its bound, and a
   tail of at most 1 % of truth pixels over 2 × ``max_error`` off); brute force (float32
   rounding only) is the fallback, so auto never fails the target for lack of a method.

Nothing a timer measures during the choice decides it: given the inputs and the
calibration the choice is the same in every process (the calibration file makes it so on
one machine). The decision is also kept per input signature (the records' contents and
the settings) in this process (``stats["auto"]["cached"]``). If every candidate refuses
the scene and brute force does too, auto raises brute force's refusal.

``stats["auto"]``: :data:`AUTO_STATS`.
"""

from __future__ import annotations

import copy
import heapq
import time
from collections import OrderedDict

from . import auto_cost as cost
from .auto_pilot import await_tree, judge, make_pilot, meets, tree_ahead, verdict
from .auto_queue import candidate_prior, candidate_queue, rescale_siblings
from .auto_signature import fingerprint, signature, signature_later
from .block_pixels import discard_ahead
from .option_types import Integer, Real
from .protocol import (
    REGISTRY,
    Method,
    Preset,
    Shaded,
    ShadeRequest,
    register,
    resolve_options,
    run_method,
)

#: The parts of auto's choice timed in ``overhead_parts`` (besides signature and other).
PARTS = ("calibration", "pilot", "truth", "priors", "runs", "tree", "scoring")

#: ``stats["auto"]``'s keys.
AUTO_STATS = {
    "chosen": "dict: method, options, predicted_s, rel_rmse, rel_rmse_upper95, tail_pixels "
    "on the pilot (None where not run: brute force is exact), reason (why it, in words)",
    "predicted_s": "predicted seconds of the chosen render (float)",
    "overhead_s": "seconds before the render: calibration, pilot, truth, pilot runs (a "
    "cached decision: the signature only) (float)",
    "overhead_cpu_s": "process CPU seconds (all threads) of overhead_s (float): steadier than "
    "wall time on a shared machine",
    "tree_build_s": "of overhead_s, seconds waiting for what the render then reuses: the "
    "light tree, its virtual lights and their device copies (float; overhead_parts['tree'])",
    "overhead_parts": "dict: overhead_s by part, seconds: signature (the cache key), "
    "calibration, pilot (the mosaic and truth pixel choice), truth (brute-force truth "
    "pixels), priors, runs (pilot runs less their tree), tree (the wait for the tree, its "
    "virtual lights and device copies, prepared beside the truth, reused by the render), "
    "scoring (errors and bounds), other",
    "pilot": "whether a pilot ran (bool)",
    "pilot_shape": "the pilot mosaic's (rows, columns) (None without a pilot)",
    "pilot_scale": "foreground pixels of the image per foreground pixel of the pilot (float)",
    "truth_pixels": "pilot pixels shaded by brute force to measure errors (int; the first "
    "stage only where every bound on it was decisive: auto_pilot.STAGES)",
    "candidates": "list of dicts in the order considered (prior order): method, options, "
    "prior_s, prior_measures ({'bound': True}: prior_s is a lower bound, the prior was "
    "not needed); if run on the pilot also predicted_s, rel_rmse, rel_rmse_upper95 (95th "
    "percentile over window resamples), tail_pixels (over TAIL_FACTOR x max_error off), "
    "truth_pixels, windows and measures (its work); else skipped (why) or refused (why)",
    "calibration": "dict: s_per_unit (seconds per brute-force pixel-light), device, build, "
    "px_lights, measured_at, clock, source ('measured', 'memory', 'disk' or 'given'), path "
    "(None with nothing to light)",
    "max_error": "the max_error option (float)",
    "cached": "the decision came from this process's cache (bool)",
}


def candidates(attenuation: str) -> list[tuple[str, Preset]]:
    """``(method, preset)``: the approximate methods' ``"auto"`` presets for lights of
    ``attenuation``, by method name, in preset order."""
    ordered = sorted((m for m in REGISTRY.values() if m.name != "auto" and not m.exact),
                     key=lambda m: m.name)  # fmt: skip
    return [
        (m.name, p) for m in ordered for p in m.presets_for("auto") if attenuation in p.attenuations
    ]


#: Recent decisions by input signature (:func:`.auto_signature.signature`).
DECISIONS: OrderedDict[str, dict] = OrderedDict()
#: The fingerprint of each kept decision's inputs (:func:`.auto_signature.fingerprint`).
FINGERPRINTS: dict[str, str] = {}
MAX_DECISIONS = 32


def _run(request: ShadeRequest, **settings) -> Shaded:
    try:
        return _choose_and_render(request, **settings)
    finally:  # blocks prepared for a render that did not take them (auto_pilot.tree_ahead)
        discard_ahead(request.gbuffer)


def _choose_and_render(request, *, max_error, pilot_pixels, truth_pixels, seed) -> Shaded:
    t0, c0 = time.perf_counter(), time.process_time()
    settings = dict(
        max_error=max_error, pilot_pixels=pilot_pixels, truth_pixels=truth_pixels, seed=seed
    )
    # a fingerprint no kept decision has: none can match, the signature is not awaited
    finger = fingerprint(request, **settings)
    known = finger in FINGERPRINTS.values()
    key = signature(request, **settings) if known else signature_later(request, **settings)
    parts = {"signature": time.perf_counter() - t0}
    decision = DECISIONS.get(key) if known else None
    cached = decision is not None
    pilot_result = None
    if cached:
        DECISIONS.move_to_end(key)
    else:
        decision, pilot_result, chose = choose(request, **settings)
        parts.update(chose)
        t1 = time.perf_counter()
        key = key if known else key.result()
        parts["signature"] += time.perf_counter() - t1  # (what the choice did not hide)
        DECISIONS[key] = decision
        while len(DECISIONS) > MAX_DECISIONS:
            DECISIONS.popitem(last=False)
        FINGERPRINTS[key] = finger
        for gone in [k for k in FINGERPRINTS if k not in DECISIONS]:
            del FINGERPRINTS[gone]
    overhead, overhead_cpu = time.perf_counter() - t0, time.process_time() - c0
    parts["other"] = max(overhead - sum(parts.values()), 0.0)
    choice = decision["chosen"]
    if pilot_result is not None:  # the pilot was the whole image: its run is the render
        image, stats = pilot_result
    else:
        image, stats = run_method(request, choice["method"], choice["options"])
    stats["auto"] = {
        **copy.deepcopy(decision),  # (the cached decision stays as it was made)
        "overhead_s": overhead,
        "overhead_cpu_s": overhead_cpu,
        "tree_build_s": parts.get("tree", 0.0),
        "overhead_parts": parts,
        "cached": cached,
    }
    return Shaded(image, stats)


def choose(request, *, max_error, pilot_pixels, truth_pixels, seed, calibration=None):
    """auto's decision for ``request``: ``(decision, result, parts)``, ``result`` the
    chosen candidate's ``Shaded`` pilot run when the pilot was the whole image (else
    None), ``parts`` the seconds of each part of the choice (:data:`AUTO_STATS`'s
    ``overhead_parts``). The decision holds no timing: the same inputs and calibration
    give an equal one.

    ``calibration`` (a :class:`.auto_cost.Calibration`) replaces the measured one.
    """
    clock = time.perf_counter
    parts = dict.fromkeys(PARTS, 0.0)
    base = {"max_error": max_error, "truth_pixels": 0, "pilot": False}
    fg_pixels = int(request.gbuffer.foreground.sum())
    brute_opts = resolve_options(REGISTRY["brute"], {})
    if fg_pixels == 0 or len(request.lights) == 0:  # nothing to sum: brute force is exact
        chosen = {"method": "brute", "options": brute_opts, "predicted_s": 0.0,
                  "rel_rmse": None, "rel_rmse_upper95": None, "tail_pixels": None}  # fmt: skip
        chosen["reason"] = "no lights: the ambient term only" if fg_pixels else (
            "no foreground pixels to light")  # fmt: skip
        return {**base, "chosen": chosen, "predicted_s": 0.0, "pilot_shape": None,
                "pilot_scale": 1.0, "candidates": [], "calibration": None}, None, parts  # fmt: skip
    t0 = clock()
    cal = calibration if calibration is not None else cost.calibrate(request)
    parts["calibration"] = clock() - t0
    s = cal.s_per_unit
    n = len(request.lights)
    brute_s = fg_pixels * n * s
    f64_truth = request.precision == "float64" or max_error < 1e-3
    truth_s = int(truth_pixels) * n * s * (cost.FLOAT64_UNITS if f64_truth else 1.0)
    best = {"method": "brute", "options": brute_opts, "predicted_s": brute_s,
            "rel_rmse": None, "rel_rmse_upper95": None, "tail_pixels": None}  # fmt: skip
    base.update(calibration=cal.report(), pilot_shape=None, pilot_scale=1.0)
    listed = candidates(request.lights.attenuation)
    pilot_s = truth_s + cost.PILOT_RUNS * cost.eval_seconds(request)
    if not listed or brute_s <= pilot_s:
        why = (f"brute force predicted {brute_s:.3g} s, under a pilot's {pilot_s:.3g} s"
               if listed else "no approximate method takes these lights")  # fmt: skip
        return {**base, "chosen": {**best, "reason": why}, "predicted_s": brute_s,
                "candidates": []}, None, parts  # fmt: skip

    ahead = tree_ahead(request, listed)  # awaited before a tree method runs, and at the end
    t0 = clock()
    pilot = make_pilot(request, pilot_pixels=pilot_pixels, truth_pixels=truth_pixels,
                       seed=seed, precision="float64" if f64_truth else "float32")  # fmt: skip
    if pilot is None:  # the pilot's windows missed every lit pixel: nothing to measure on
        why = "the pilot's windows hold no foreground pixel to measure errors on"
        await_tree(ahead, parts)
        return {**base, "chosen": {**best, "reason": why}, "predicted_s": brute_s,
                "candidates": []}, None, parts  # fmt: skip
    pilot.shade_truth(pilot.stage_end[0])  # (the level scales relative options)
    level = pilot.level()
    on_pilot, scale = pilot.request, pilot.scale
    parts["pilot"] = clock() - t0 - pilot.truth_s
    t0 = clock()
    ctx = dict(request=request, on_pilot=on_pilot, level=level, seed=seed, pixels=fg_pixels,
               scale=scale, s=s, radii={})  # fmt: skip
    queue = candidate_queue(listed, ctx)
    parts["priors"] = clock() - t0

    tried, tree_built, whole = [], False, {}
    tree_s = cost.tree_seconds(request)
    spent, run = truth_s, []  # predicted seconds of the pilot so far; (full options, error)
    while queue:
        prior_s, name, index, opts, full, prior, refusal = heapq.heappop(queue)
        if prior is None:  # a lower bound: skipped on it, else its prior is computed
            if prior_s >= best["predicted_s"]:
                item = (prior_s, name, index, opts, full, {"bound": True}, None)
            else:
                t0 = clock()
                item = candidate_prior(name, opts, full, index, ctx)
                parts["priors"] += clock() - t0
            heapq.heappush(queue, item)
            continue
        entry = {"method": name, "options": opts, "prior_s": prior_s, "prior_measures": prior}
        tried.append(entry)
        if refusal is not None:
            entry["refused"] = refusal
            continue
        if prior.get("bound"):
            entry["skipped"] = (f"its work at least {prior_s:.3g} s >= best predicted "
                                f"{best['predicted_s']:.3g} s")  # fmt: skip
            continue
        needs_tree = name in cost.TREE_METHODS and not tree_built
        total_prior = prior_s + (tree_s if needs_tree else 0.0)
        # a run on a pilot that is the whole image is the render, if chosen: its work is
        # not the pilot's (only a run that is not chosen is lost)
        eval_s = cost.eval_seconds(request) + (0.0 if pilot.whole else prior_s / scale)
        skip = _skip_reason(name, full, total_prior, eval_s + (tree_s if needs_tree else 0.0),
                            spent, best["predicted_s"], run, max_error)  # fmt: skip
        if skip:
            entry["skipped"] = skip
            continue
        spent += eval_s
        if name in cost.TREE_METHODS:
            await_tree(ahead, parts)
        t0 = clock()
        try:
            img, stats = run_method(on_pilot, name, opts)
        except ValueError as exc:  # the method refuses this scene: say so, move on
            entry["refused"] = str(exc)
            continue
        finally:
            parts["runs"] += clock() - t0
        if name in cost.TREE_METHODS:
            tree = float(stats.get("tree_build_s", 0.0)) + float(stats.get("tree_pack_s", 0.0))
            parts["tree"] += tree
            parts["runs"] -= tree
            tree_built = True
        measured = {k: stats[k] for k in cost.MEASURES.get(name, ()) if k in stats}
        if name in cost.LIST_METHODS:  # lists too long for the image: it would refuse it
            entries = cost.list_entries(measured, request, scale=scale)
            if entries >= cost.MAX_LIST_ENTRIES:
                entry["refused"] = (f"its lists would hold ~{entries:.3g} entries on the image "
                                    f"(> 2^31; {measured['mean_lights_per_pixel']:.3g} lights "
                                    "per pixel on the pilot)")  # fmt: skip
                continue
        units = cost.work_units(name, full, measured, request, pixels=fg_pixels, scale=scale)
        t0, truth_before = clock(), pilot.truth_s
        err = judge(pilot, img, max_error, seed)
        parts["scoring"] += clock() - t0 - (pilot.truth_s - truth_before)
        entry.update(predicted_s=float(units * s), **err, measures=measured)
        queue = rescale_siblings(queue, name, full, prior_s, entry["predicted_s"])
        run.append((name, full, entry["rel_rmse"]))
        if pilot.whole:
            whole[len(tried) - 1] = Shaded(img, stats)
        if meets(err, max_error) and entry["predicted_s"] < best["predicted_s"]:
            best = {k: entry[k] for k in ("method", "options", "predicted_s", "rel_rmse",
                                          "rel_rmse_upper95", "tail_pixels")}  # fmt: skip
            best["index"] = len(tried) - 1
    parts["truth"] = pilot.truth_s
    await_tree(ahead, parts)
    run_index = best.pop("index", None)
    if best["method"] == "brute":
        reason = (f"no candidate met max_error={max_error:g} predicted under brute force's "
                  f"{best['predicted_s']:.3g} s")  # fmt: skip
    else:
        reason = (f"predicted {best['predicted_s']:.3g} s (brute force {brute_s:.3g} s), "
                  + verdict(best, max_error, pilot.shaded))  # fmt: skip
    decision = {**base, "chosen": {**best, "reason": reason}, "predicted_s": best["predicted_s"],
                "pilot": True, "pilot_shape": on_pilot.gbuffer.shape, "pilot_scale": scale,
                "truth_pixels": pilot.shaded, "candidates": tried}  # fmt: skip
    return decision, whole.get(run_index), parts


def _skip_reason(name, full, prior_s, eval_s, spent, best_s, run, max_error) -> str:
    """Why a candidate is not run on the pilot ("" if it is): it cannot pay for its run,
    the pilot's budget is spent, or a cheaper setting of its accuracy option
    (:data:`.auto_cost.KNOBS`) erred so much that even the optimistic fall-off misses."""
    if prior_s + eval_s >= best_s:
        return f"prior {prior_s:.3g} s + pilot run {eval_s:.3g} s >= best predicted {best_s:.3g} s"
    budget = max(cost.OVERHEAD_SHARE * best_s, cost.OVERHEAD_FLOOR_S)
    if spent + eval_s > budget:
        return f"pilot budget: {spent:.3g} s spent + {eval_s:.3g} s > {budget:.3g} s"
    for other, options, error in run:
        hope = cost.optimistic_error(name, full, other, options, error)
        if hope is not None and hope > max_error:
            return f"a cheaper setting erred {error:.3g}: at best {hope:.3g} here"
    return ""


register(
    Method(
        "auto",
        _run,
        {"max_error": 0.01, "pilot_pixels": 16384, "truth_pixels": 256, "seed": 0},
        option_types={
            "max_error": Real(0, 1),
            "pilot_pixels": Integer(1),
            "truth_pixels": Integer(1),
            "seed": Integer(0),
        },
        summary="the method predicted fastest (cost model) among those meeting max_error",
        error_option="max_error",
        stats={
            "auto": "the choice, why, its predicted time and pilot error, every candidate, "
            "the calibration and auto's overhead (dict: AUTO_STATS)"
        },  # fmt: skip
        presets=(Preset({"max_error": 0.01}, ("bench",)),),
    )
)
