"""The benchmark's peers (Numba, C OpenMP) against the float64 reference, and the FMA peak."""

from __future__ import annotations

import math
import shutil
import sys

import numpy as np
import pytest

import manylights as ml
from manylights.peers import c_brute, numba_brute

ATTENUATIONS = ("none", "inverse_square", "windowed")
SPECULARS = ("blinn-phong", "phong", "none")
#: Observed rel-RMSE against the float64 reference: up to 5.5e-7 for both peers over 8 seeds
#: x 9 modes (float32 inputs and arithmetic; -ffast-math's rsqrt/reciprocal refinements stay
#: within a few ulp; shininess up to 100 amplifies the lobe's relative error by s), the
#: brute kernel's ~1e-7 claim times that amplification: 1.5e-6 is 2.7x the worst measured,
#: so a 10x regression fails.
REL_RMSE = 1.5e-6
#: The edge scene's exact conventions: measured 1.1e-7 relative, allowed 1e-6.
EDGE_RTOL = 1e-6
SHADE_KW = dict(ambient_light=(0.1, 0.2, 0.3), background=(0.5, -1.0, 2.0))

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


def rel_rmse(got: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref**2)))


def random_scene(
    attenuation: str,
    *,
    seed: int = 0,
    h: int = 9,
    w: int = 11,
    n_point: int = 24,
    n_dir: int = 6,
    shininess=(0.0, 1.0, 7.5, 32.0, 100.0),
):
    """Surface points near z = 0 (some background, one zero normal); point lights >= 0.8 away."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    pos = np.stack([xx / w * 4 - 2, yy / h * 3 - 1.5, 0.2 * np.sin(xx + yy)], -1) + 1e3
    nrm = rng.normal(size=(h, w, 3)) * 0.5 + np.float64([0, 0, 1])
    nrm[1, 2] = 0.0  # zero normal: ambient only
    ids = rng.integers(0, len(shininess), size=(h, w)).astype(np.int32)
    ids[rng.random((h, w)) < 0.2] = -1
    point = np.c_[
        rng.uniform(-2.5, 2.5, (n_point, 2)) + 1e3,
        rng.uniform(1.0, 2.0, n_point) + 1e3,
        np.ones(n_point),
    ]
    direc = np.c_[rng.normal(size=(n_dir, 3)), np.zeros(n_dir)]
    n = n_point + n_dir
    kw = {"radius": rng.uniform(1.0, 3.0, n)} if attenuation == "windowed" else {}
    lights = ml.Lights(
        np.r_[point, direc],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.5, 2, n),
        attenuation=attenuation,
        **kw,
    )
    m = len(shininess)
    mats = ml.Materials(
        rng.uniform(0, 0.2, (m, 3)), rng.uniform(0, 1, (m, 3)), rng.uniform(0, 1, (m, 3)), shininess
    )
    return ml.GBuffer(pos, nrm, ids, eye=(1e3 + 0.1, 1e3 + 0.2, 1e3 + 3.0)), lights, mats


def edge_scene(attenuation: str):
    """Exact conventions: a light at the shaded point (d = 0), L = -V (|L + V| = 0), and
    N·L > 0 with N·H <= 0 and R·V <= 0 at shininess 0 (pow(0, 0) = 1)."""
    pos = np.float64([[[0, 0, 0], [1, 0, 0], [2, 0, 0]]])
    nrm = np.float64([[[0, 0, 1], [0, 0, -1], [0, 0, 1]]])
    lights = ml.Lights(
        [[0, 0, 0, 1], [0, 0, 1, 0], [1, 0, 0.1, 0], [2, 0, 2, 1]],
        [[1, 1, 1], [0.5, 0.4, 0.3], [0.2, 0.3, 0.4], [1, 0.5, 0.25]],
        attenuation=attenuation,
        radius=[1, 1, 1, 3] if attenuation == "windowed" else None,
    )
    mats = ml.Materials([[0.1] * 3], [[0.6, 0.5, 0.4]], [[0.3, 0.4, 0.5]], [0.0])
    return ml.GBuffer(pos, nrm, [[0, 0, 0]], eye=(0, 0, -1)), lights, mats


@pytest.fixture(scope="module")
def shade_numba():
    pytest.importorskip("numba")
    return numba_brute.shade_numba


@pytest.fixture(scope="module")
def shade_c():
    if not c_brute.is_available():
        pytest.skip("gcc with OpenMP not available")
    return c_brute.shade_c


@pytest.fixture(params=["numba", "c"])
def peer(request):
    return request.getfixturevalue(f"shade_{request.param}")


@pytest.mark.parametrize("specular", SPECULARS)
@pytest.mark.parametrize("attenuation", ATTENUATIONS)
def test_peer_matches_reference(peer, attenuation, specular):
    gb, lights, mats = random_scene(attenuation)
    ref = ml.reference.shade(gb, lights, mats, specular=specular, **SHADE_KW)
    got = peer(gb, lights, mats, specular=specular, **SHADE_KW)
    assert got.dtype == np.float32 and got.shape == ref.shape
    assert rel_rmse(got, ref) <= REL_RMSE
    bg = gb.material_id < 0
    np.testing.assert_array_equal(got[bg], np.broadcast_to(np.float32([0.5, -1, 2]), got[bg].shape))


@pytest.mark.parametrize("specular", SPECULARS)
@pytest.mark.parametrize("attenuation", ATTENUATIONS)
def test_peer_edge_conventions(peer, attenuation, specular):
    gb, lights, mats = edge_scene(attenuation)
    ref = ml.reference.shade(gb, lights, mats, specular=specular, **SHADE_KW)
    got = peer(gb, lights, mats, specular=specular, **SHADE_KW)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=EDGE_RTOL, atol=EDGE_RTOL * np.abs(ref).max())


def test_peer_stats(peer):
    gb, lights, mats = edge_scene("none")
    stats: dict = {}
    peer(gb, lights, mats, stats=stats)
    assert stats.keys() == {"pack_s", "shade_s"} and min(stats.values()) >= 0


def test_peers_only_directional_or_only_point(peer):
    gb, lights, mats = random_scene("inverse_square", n_point=0, n_dir=5)
    ref = ml.reference.shade(gb, lights, mats, **SHADE_KW)
    assert rel_rmse(peer(gb, lights, mats, **SHADE_KW), ref) <= REL_RMSE
    gb, lights, mats = random_scene("inverse_square", n_point=5, n_dir=0)
    ref = ml.reference.shade(gb, lights, mats, **SHADE_KW)
    assert rel_rmse(peer(gb, lights, mats, **SHADE_KW), ref) <= REL_RMSE


@pytest.mark.parametrize("specular", ["blinn-phong", "phong"])
def test_c_constant_shininess_equals_runtime(shade_c, specular):
    gb, lights, mats = random_scene("windowed", shininess=(32.0, 32.0))
    runtime = shade_c(gb, lights, mats, specular=specular, **SHADE_KW)
    const = shade_c(gb, lights, mats, specular=specular, constant_shininess=32, **SHADE_KW)
    np.testing.assert_allclose(const, runtime, rtol=2e-6, atol=1e-7)
    ref = ml.reference.shade(gb, lights, mats, specular=specular, **SHADE_KW)
    assert rel_rmse(const, ref) <= REL_RMSE


def test_c_constant_shininess_rejects_other_materials(shade_c):
    gb, lights, mats = random_scene("none", shininess=(32.0, 8.0))
    with pytest.raises(ValueError, match="constant_shininess"):
        shade_c(gb, lights, mats, constant_shininess=32)


def test_c_peer_leaves_denormals_alone(shade_c):
    """The .so must not switch the process to flush-to-zero (gcc's crtfastmath.o would)."""
    gb, lights, mats = random_scene("none")
    shade_c(gb, lights, mats)
    tiny = np.float32(1e-40)
    assert tiny * np.float32(1) != 0


def test_c_build_without_gcc_says_so(monkeypatch):
    monkeypatch.setattr(c_brute.shutil, "which", lambda name: None)
    with pytest.raises(RuntimeError, match="gcc not found"):
        c_brute.build()


def test_numba_missing_says_pip_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # makes `import numba` fail
    monkeypatch.setattr(numba_brute, "_kernel", None)
    assert not numba_brute.is_available()
    gb, lights, mats = edge_scene("none")
    with pytest.raises(ImportError, match="pip install numba"):
        numba_brute.shade_numba(gb, lights, mats)


def test_fma_peak_positive_and_finite():
    from manylights.device.fma_peak import measure_fma_peak

    result = measure_fma_peak(seconds=0.05)
    assert math.isfinite(result["float32_gflops"]) and result["float32_gflops"] > 0
    if result["float64_gflops"] is not None:
        assert math.isfinite(result["float64_gflops"]) and result["float64_gflops"] > 0
    with pytest.raises(ValueError, match="seconds"):
        measure_fma_peak(seconds=0)
