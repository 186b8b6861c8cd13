"""Shared fixtures: seeded random scenes that keep float32 input rounding out of the way."""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest

import manylights as ml


def random_gbuffer(rng, h=24, w=40, n_materials=3, background=0.15, dtype=np.float32):
    """Points in the slab |z| <= 0.2 with random normals; a fraction of background pixels."""
    pos = np.empty((h, w, 3))
    pos[..., 0] = rng.uniform(-1, 1, (h, w))
    pos[..., 1] = rng.uniform(-1, 1, (h, w))
    pos[..., 2] = rng.uniform(-0.2, 0.2, (h, w))
    nrm = rng.normal(size=(h, w, 3)) * rng.uniform(0.5, 2.0, (h, w, 1))
    nrm[..., 2] = np.abs(nrm[..., 2])  # mostly facing the eye
    ids = rng.integers(0, n_materials, (h, w))
    ids[rng.uniform(size=(h, w)) < background] = -1
    return ml.GBuffer(pos.astype(dtype), nrm.astype(dtype), ids, eye=(0.3, 0.2, 4.0))


def random_materials(rng, m=3, shininess=(0.0, 8.5, 64.0)):
    return ml.Materials(
        rng.uniform(0, 0.3, (m, 3)),
        rng.uniform(0, 1, (m, 3)),
        rng.uniform(0, 1, (m, 3)),
        np.asarray(shininess[:m], float),
    )


def random_lights(rng, n=64, attenuation="none", directional=0.2):
    """Point lights at 0.8 <= |z| <= 3 (>= 0.6 from every surface point), some directional."""
    xyz = rng.uniform(-2, 2, (n, 3))
    xyz[:, 2] = rng.choice([-1, 1], n) * rng.uniform(0.8, 3.0, n)
    w = (rng.uniform(size=n) >= directional).astype(float)
    radius = rng.uniform(0.5, 4.0, n) if attenuation == "windowed" else None
    return ml.Lights(
        np.c_[xyz, w],
        rng.uniform(0, 1, (n, 3)),
        rng.uniform(0.1, 2, n),
        attenuation=attenuation,
        radius=radius,
    )


def assert_specialized_matches(gb, lights, mats):
    """The scene-specialized kernel's image equals the general kernel's within float32
    rounding (rel-RMSE <= 2e-6, per pixel <= 1e-4) and the float64 NumPy reference's
    (rel-RMSE <= 1e-5)."""
    from manylights.metrics import max_rel_error, rel_rmse

    general = ml.shade(gb, lights, mats, specialize=False)
    special = ml.shade(gb, lights, mats)
    ref = ml.reference.shade(gb, lights, mats)
    assert rel_rmse(special, general) <= 2e-6
    assert max_rel_error(special, general) <= 1e-4
    assert rel_rmse(special, ref) <= 1e-5


def plane_scene(n=20, seed=0):
    """A 6x8 plane facing the eye with one material, and ``n`` seeded point lights above
    it: ``(gbuffer, materials, lp, col)``, ``lp`` homogeneous positions (w = 1), ``col``
    their colours."""
    rng = np.random.default_rng(seed)
    h, w = 6, 8
    pos = np.zeros((h, w, 3))
    pos[..., 0], pos[..., 1] = np.meshgrid(np.linspace(-1, 1, w), np.linspace(-1, 1, h))
    nrm = np.tile([0.0, 0.0, 1.0], (h, w, 1))
    gb = ml.GBuffer(pos, nrm, np.zeros((h, w), np.int32), eye=(0, 0, 4))
    mats = ml.Materials([[0] * 3], [[0.6] * 3], [[0.3] * 3], [8])
    lp = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(0.5, 2, n), np.ones(n)]
    col = rng.uniform(0.2, 1, (n, 3))
    return gb, mats, lp, col


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True, scope="session")
def calibration_cache_of_this_session(tmp_path_factory):
    """auto's device calibrations (``methods/auto_cost.py``) go to a folder of this test
    session, not the user's cache: a run never reads another machine's or run's timings."""
    saved = os.environ.get("MANYLIGHTS_CACHE_DIR")
    os.environ["MANYLIGHTS_CACHE_DIR"] = str(tmp_path_factory.mktemp("manylights-cache"))
    yield
    if saved is None:
        os.environ.pop("MANYLIGHTS_CACHE_DIR", None)
    else:
        os.environ["MANYLIGHTS_CACHE_DIR"] = saved
