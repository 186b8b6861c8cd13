"""The shading protocol: one registry of methods, refused options, presets, the stats schema."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import methods
from manylights.conventions import ATTENUATIONS
from manylights.methods.protocol import COMMON_STATS, PRESET_USES
from manylights.metrics import rel_rmse

#: Options that make each method run on inverse-square lights.
RUNNABLE = {"tiled": {"epsilon": 1e-3}, "clustered": {"epsilon": 1e-3}}


def test_registry_is_the_one_list_of_methods():
    names = methods.names()
    assert names[0] == "brute" and len(set(names)) == len(names) >= 6
    for name in names:
        m = methods.get(name)
        assert m.name == name and callable(m.run)
        # a method is one module of the methods package
        assert m.run.__module__.startswith("manylights.methods.")


def test_unknown_method_lists_valid_ones():
    gb = ml.GBuffer([[[0.0, 0, 0]]], [[[0.0, 0, 1]]], [[0]], (0, 0, 1))
    lights = ml.Lights([[0, 0, 1, 1]], [[1, 1, 1]])
    mats = ml.Materials([[0] * 3], [[1] * 3], [[0] * 3], [1])
    with pytest.raises(ValueError, match="expected one of " + ", ".join(methods.names())):
        ml.shade(gb, lights, mats, method="photon-mapping")
    with pytest.raises(ValueError, match="expected one of " + ", ".join(methods.names())):
        ml.reference.shade(gb, lights, mats, method="photon-mapping")


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(21)
    gb = random_gbuffer(rng, h=16, w=24)
    return gb, random_lights(rng, n=80, attenuation="inverse_square"), random_materials(rng)


@pytest.mark.parametrize("name", ["lightcuts", "stochastic", "auto"])
@pytest.mark.parametrize("option", ["specialize", "compensated"])
def test_brute_kernel_options_refused_where_they_do_not_apply(scene, name, option):
    with pytest.raises(
        TypeError,
        match=rf"method='{name}' takes no option '{option}'; its options are: .*"
        rf"\('{option}' is an option of brute, tiled, clustered\)",
    ):
        ml.shade(*scene, method=name, **{option: False})


@pytest.mark.parametrize("name", ["tiled", "clustered"])
def test_light_lists_take_the_brute_kernel_options(scene, name):
    """tiled/clustered run brute force's kernel over their lists: its build options apply."""
    gb, lights, mats = scene
    opts = RUNNABLE[name]
    base_stats, general_stats, naive_stats = {}, {}, {}
    base = ml.shade(gb, lights, mats, method=name, stats=base_stats, **opts)
    general = ml.shade(gb, lights, mats, method=name, specialize=False, stats=general_stats, **opts)
    naive = ml.shade(gb, lights, mats, method=name, compensated=False, stats=naive_stats, **opts)
    assert "-DSUM_COMPENSATED=0" in naive_stats["options"]
    assert "-DSUM_COMPENSATED=1" in base_stats["options"]
    assert general_stats["kernel"] != base_stats["kernel"]  # the general build ran
    assert rel_rmse(general, base) <= 1e-6 and rel_rmse(naive, base) <= 1e-6
    with pytest.raises(TypeError, match="specialize must be True or False, got 'no'"):
        ml.shade(gb, lights, mats, method=name, specialize="no", **opts)


def test_presets_name_real_options():
    for m in methods.REGISTRY.values():
        for p in m.presets:
            assert set(p.options) <= set(m.options) | {"precision"}, (m.name, p)
            assert p.uses and set(p.uses) <= set(PRESET_USES), (m.name, p)
            assert set(p.attenuations) <= set(ATTENUATIONS), (m.name, p)
            assert set(p.relative) <= set(p.options), (m.name, p)
            if p.relative:
                assert p.uses == ("auto",), "only auto knows a radiance to scale by"
            methods.resolve_options(m, {k: v for k, v in p.options.items() if k != "precision"})
    assert methods.get("brute").presets_for("auto"), "auto's fallback"
    with pytest.raises(ValueError, match="use='nope' is not valid"):
        methods.get("brute").presets_for("nope")


def check_schema(name: str, stats: dict, *, lit: bool) -> None:
    """``stats`` of method ``name`` has the common keys, all of its own (lit images), and
    nothing undocumented."""
    m = methods.get(name)
    assert set(COMMON_STATS) <= set(stats), set(COMMON_STATS) - set(stats)
    assert stats["method"] == name
    assert isinstance(stats["device"], str) and isinstance(stats["kernel"], str)
    assert isinstance(stats["options"], tuple) and all(isinstance(o, str) for o in stats["options"])
    assert isinstance(stats["shade_s"], float) and stats["shade_s"] >= 0
    documented = set(COMMON_STATS) | set(m.stats) | set(m.extra_stats)
    if name == "auto":  # auto reports the chosen method's stats, and its own
        chosen = stats["auto"]["chosen"]["method"] if "auto" in stats else "brute"
        own = {k: v for k, v in stats.items() if k not in m.stats}
        check_schema(chosen, {**own, "method": chosen}, lit=lit)
        other = methods.get(chosen)
        documented |= set(other.stats) | set(other.extra_stats)
    assert set(stats) <= documented, set(stats) - documented
    if lit:
        assert set(m.stats) <= set(stats), set(m.stats) - set(stats)


@pytest.mark.parametrize("name", methods.names())
def test_stats_schema_of_every_method(scene, name):
    stats: dict = {}
    ml.shade(*scene, method=name, stats=stats, **RUNNABLE.get(name, {}))
    check_schema(name, stats, lit=True)


@pytest.mark.parametrize("name", methods.names())
def test_stats_schema_with_nothing_to_light(scene, name):
    gb, lights, mats = scene
    empty = ml.GBuffer(gb.position, gb.normal, np.full(gb.shape, -1), gb.eye)
    stats: dict = {}
    opts = RUNNABLE.get(name, {})
    img = ml.shade(empty, lights, mats, method=name, stats=stats, background=(0.5, 0, 1), **opts)
    np.testing.assert_array_equal(img, np.broadcast_to(np.float32([0.5, 0, 1]), img.shape))
    check_schema(name, stats, lit=False)


def test_stats_schema_of_shared_cuts(scene):
    seen: set = set()
    for reuse in ("sum", "refine"):
        stats: dict = {}
        ml.shade(*scene, method="lightcuts", cut_block=2, cut_reuse=reuse, stats=stats)
        check_schema("lightcuts", stats, lit=True)
        seen |= set(stats)
    assert set(methods.get("lightcuts").extra_stats) <= seen


def test_request_is_validated_once_where_it_is_made(scene):
    gb, lights, mats = scene
    req = methods.ShadeRequest(gb, lights, mats, ambient_light=(0.1, 0.2, 0.3))
    assert req.ambient_light.dtype == np.float64 and req.dtype is np.float32
    assert req.device.describe()
    with pytest.raises(ValueError, match="precision='half' is not valid"):
        req.derive(precision="half")
    with pytest.raises(ValueError, match="ambient_light"):
        methods.ShadeRequest(gb, lights, mats, ambient_light=(1, 2))
    image, stats = methods.run_method(req, "brute", {})
    np.testing.assert_array_equal(image, ml.shade(gb, lights, mats, ambient_light=(0.1, 0.2, 0.3)))
    assert stats["method"] == "brute"
