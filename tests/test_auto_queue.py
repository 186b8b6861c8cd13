"""auto's candidate queue (methods/auto_queue.py): a run of a shared-cut lightcuts setting
rescales the priors of its waiting siblings (the same stopping rule and estimate) by its
predicted-to-prior ratio, and no one else's; the heap stays ordered."""

from __future__ import annotations

import heapq

import pytest

from manylights.methods import lightcuts  # noqa: F401  (registers the method)
from manylights.methods.auto_queue import rescale_siblings, siblings
from manylights.methods.protocol import REGISTRY, resolve_options

PER_TILE = {"criterion": "hoeffding", "estimate": "representative", "cut_block": 1}


def item(prior_s, name, index, opts, prior=None, refusal=None):
    full = resolve_options(REGISTRY[name], opts)
    prior = {"cut_mean": 100.0} if prior is None else prior
    return (prior_s, name, index, opts, full, prior, refusal)


def test_siblings_share_cuts_rule_and_estimate():
    full = resolve_options(REGISTRY["lightcuts"], {})
    finer = resolve_options(REGISTRY["lightcuts"], {"error_threshold": 0.02, "strata": 3})
    per_tile = resolve_options(REGISTRY["lightcuts"], PER_TILE)
    hoeffding = resolve_options(REGISTRY["lightcuts"], {"criterion": "hoeffding"})
    assert siblings("lightcuts", finer, "lightcuts", full)
    assert not siblings("lightcuts", per_tile, "lightcuts", full)  # its own cut per tile
    assert not siblings("lightcuts", hoeffding, "lightcuts", full)  # another rule
    stochastic = resolve_options(REGISTRY["stochastic"], {"samples": 64})
    assert not siblings("stochastic", stochastic, "lightcuts", full)


def test_a_run_rescales_only_its_siblings():
    ran = resolve_options(REGISTRY["lightcuts"], {})
    queue = [
        item(7.0, "lightcuts", 1, {"error_threshold": 0.02}),
        item(19.8, "lightcuts", 2, {"error_threshold": 0.02, "strata": 3}),
        item(17.2, "lightcuts", 3, {**PER_TILE, "error_threshold": 0.05}),
        item(18.0, "stochastic", 4, {"samples": 64}),
        item(30.0, "lightcuts", 5, {"strata": 4}, prior={"bound": True}),
        item(float("inf"), "lightcuts", 6, {"strata": 1}, prior={}, refusal="refused"),
    ]
    heapq.heapify(queue)
    out = rescale_siblings(queue, "lightcuts", ran, prior_s=11.9, predicted_s=5.95)
    by_index = {it[2]: it for it in out}
    assert by_index[1][0] == pytest.approx(3.5)
    assert by_index[2][0] == pytest.approx(9.9)
    assert by_index[2][5]["rescaled_by"] == pytest.approx(0.5)
    assert by_index[2][5]["cut_mean"] == 100.0  # the prior's measures are kept
    for index, prior_s in ((3, 17.2), (4, 18.0), (5, 30.0), (6, float("inf"))):
        assert by_index[index][0] == prior_s
    popped = [heapq.heappop(out)[2] for _ in range(len(out))]
    assert popped == [1, 2, 3, 4, 5, 6]  # the finer setting now comes before Hoeffding


@pytest.mark.parametrize("predicted_s", [float("nan"), float("inf")])
def test_no_rescale_from_a_run_without_a_finite_prediction(predicted_s):
    ran = resolve_options(REGISTRY["lightcuts"], {})
    queue = [item(19.8, "lightcuts", 2, {"error_threshold": 0.02, "strata": 3})]
    out = rescale_siblings(queue, "lightcuts", ran, prior_s=11.9, predicted_s=predicted_s)
    assert out[0][0] == 19.8
