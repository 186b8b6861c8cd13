"""``method="auto"``'s queue of candidates (:mod:`.auto`): a heap of items
``(prior_s, name, index, opts, full, prior, refusal)`` in the order of their prior
predicted time (:func:`.auto_cost.prior_measures`), ties by method name, then preset order.

A prior is a guess made before the pilot. Once a shared-cut lightcuts setting has run on
the pilot, its measured work stands for its siblings' (:func:`rescale_siblings`): their
priors are scaled by that run's predicted-to-prior ratio. Measured on volume seed 1204
(1920x1080, 1e6 lights): the default's prior was 11.9 s and its run predicted 5.6 s, and
``error_threshold=0.02`` measured 7.0 s against the same prior. With the raw priors,
``error_threshold=0.02, strata=3`` (prior 19.8 s, run 9.0 s) waited behind per-tile
Hoeffding (prior 17.2 s) and stochastic (prior 18.0 s), whose pilot runs took 6 s."""

from __future__ import annotations

import heapq

import numpy as np

from ..pixels import foreground_index
from . import auto_cost as cost
from .protocol import REGISTRY, resolve_options
from .shared_cut_options import shares_cuts

#: Pilot pixels whose positions estimate light-list lengths before the pilot.
LIST_SAMPLE = 64


def preset_options(preset, level: float) -> dict:
    """A preset's options, those given relative to the scene's RMS radiance scaled by the
    pilot's ``level``."""
    opts = dict(preset.options)
    for k in preset.relative:
        opts[k] = opts[k] * max(level, 1e-30)
    return opts


def candidate_queue(listed, ctx) -> list:
    """The candidates ``listed`` (``(method, preset)``) as a heap; light-list methods enter
    with a lower bound (their cull; ``prior`` None): their prior, which samples influence
    radii, is computed only if the bound does not rule them out."""
    queue = []
    for index, (name, preset) in enumerate(listed):
        opts = preset_options(preset, ctx["level"])
        full = resolve_options(REGISTRY[name], opts)
        if name in cost.LIST_METHODS:
            bound = cost.work_units(name, full, {"mean_lights_per_pixel": 0.0}, ctx["request"],
                                    pixels=ctx["pixels"], scale=ctx["scale"])  # fmt: skip
            queue.append((float(bound * ctx["s"]), name, index, opts, full, None, None))
        else:
            queue.append(candidate_prior(name, opts, full, index, ctx))
    heapq.heapify(queue)
    return queue


def candidate_prior(name, opts, full, index, ctx):
    """A candidate's heap item with its prior (or its refusal)."""
    on_pilot = ctx["on_pilot"]
    if name in cost.LIST_METHODS and "xyz" not in ctx:  # pixels estimate list lengths
        fg = foreground_index(on_pilot.gbuffer)
        rng = np.random.default_rng(ctx["seed"] + 1)
        pick = np.sort(rng.choice(fg, min(LIST_SAMPLE, fg.size), replace=False))
        ctx["xyz"] = on_pilot.gbuffer.position.reshape(-1, 3)[pick].astype(np.float64)
    try:
        prior = cost.prior_measures(name, full, on_pilot, sample_xyz=ctx.get("xyz"),
                                    radii=ctx["radii"])  # fmt: skip
    except ValueError as exc:  # the method refuses these lights before any run
        return (np.inf, name, index, opts, full, {}, str(exc))
    units = cost.work_units(name, full, prior, ctx["request"], pixels=ctx["pixels"],
                            scale=ctx["scale"])  # fmt: skip
    return (float(units * ctx["s"]), name, index, opts, full, prior, None)


def siblings(name: str, full: dict, other_name: str, other_full: dict) -> bool:
    """Whether two candidates' priors err alike: lightcuts settings that both sum shared
    cuts with the same stopping rule and estimate (they differ in the threshold, strata or
    the like, which the prior models)."""
    if name != "lightcuts" or other_name != "lightcuts":
        return False
    if not (shares_cuts(full) and shares_cuts(other_full)):
        return False
    return all(full[k] == other_full[k] for k in ("criterion", "estimate"))


def rescale_siblings(queue: list, name: str, full: dict, prior_s: float, predicted_s: float):
    """``queue`` with the priors of the waiting siblings (:func:`siblings`) of the candidate
    ``name`` / ``full`` that ran scaled by its ``predicted_s / prior_s``, re-heaped. Items
    with a lower bound for a prior, a refusal, or no prior yet keep theirs."""
    if not (prior_s > 0 and np.isfinite(prior_s) and np.isfinite(predicted_s)):
        return queue
    ratio = predicted_s / prior_s
    out = []
    for item in queue:
        item_s, item_name, index, opts, item_full, prior, refusal = item
        if (prior is not None and refusal is None and not prior.get("bound")
                and siblings(item_name, item_full, name, full)):  # fmt: skip
            item = (item_s * ratio, item_name, index, opts, item_full,
                    {**prior, "rescaled_by": ratio}, refusal)  # fmt: skip
        out.append(item)
    heapq.heapify(out)
    return out
