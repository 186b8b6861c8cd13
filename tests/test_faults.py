"""Faults (issue 6): failed builds, no device, no fp64, device memory, Ctrl-C mid-write.

Each fault must end in a clear error (device named, build log, what to do) or be handled
(chunked input, untouched files), never a raw driver error or a half-written file.
"""

from __future__ import annotations

import os
import re

import numpy as np
import pyopencl as cl
import pytest

import manylights as ml
from conftest import random_gbuffer, random_lights, random_materials
from manylights import cli, reference, shading
from manylights.device import layout, runtime
from manylights.io import image
from manylights.methods import brute
from manylights.metrics import max_rel_error
from manylights.stability import run as stability_run

# ------------------------------------------------------------------ builds and devices


def test_failed_build_names_device_options_and_log():
    dc = runtime.get_context()
    with pytest.raises(RuntimeError) as info:
        dc.program("brute.cl", ("-DSPEC_POWER=3",))  # SPEC_POWER_CONSTANT without SHININESS
    msg = str(info.value)
    assert "building kernels/brute.cl with -DSPEC_POWER=3 failed on" in msg
    assert dc.device.name in msg and dc.device.platform.name in msg
    assert "undeclared identifier 'SHININESS'" in msg  # the build log itself
    assert ("brute.cl", ("-DSPEC_POWER=3",)) not in dc.programs  # a failure is not cached


def test_bad_build_option_is_reported_with_the_option():
    with pytest.raises(RuntimeError, match=r"(?s)failed on .*-cl-no-such-option"):
        runtime.get_context().program("brute.cl", ("-cl-no-such-option",))


def test_failed_build_says_what_to_do():
    with pytest.raises(RuntimeError) as info:
        runtime.get_context().program("brute.cl", ("-DSPEC_POWER=3",))
    assert runtime.BUILD_FAILURE_HINT in str(info.value)


def _no_platform(*args, **kwargs):
    raise cl.LogicError("clGetPlatformIDs failed: PLATFORM_NOT_FOUND_KHR")


def test_no_platform_names_what_to_install(monkeypatch):
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    monkeypatch.setattr(cl, "get_platforms", _no_platform)
    gb = random_gbuffer(np.random.default_rng(0), h=2, w=2)
    lights = random_lights(np.random.default_rng(0), n=2)
    with pytest.raises(RuntimeError, match="no OpenCL platform found.*pocl-opencl-icd"):
        ml.shade(gb, lights, random_materials(np.random.default_rng(0)))
    assert runtime.info_lines()[0].startswith("no usable OpenCL device: no OpenCL platform")


class _EmptyPlatform:
    name, version = "Empty Platform", "OpenCL 3.0"

    def get_devices(self):
        return []


def test_empty_platform_list(monkeypatch, capsys):
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    monkeypatch.setattr(cl, "get_platforms", lambda: [])
    with pytest.raises(
        RuntimeError, match="no OpenCL platform found; " + re.escape(runtime.INSTALL_HINT)
    ):
        runtime.choose_device(None)
    rc = cli.main(["stability", "--quick", "--no-chart", "--case", "single-pixel"])
    assert rc == 1
    assert "pocl-opencl-icd" in capsys.readouterr().err


def test_platform_without_devices(monkeypatch):
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    monkeypatch.setattr(cl, "get_platforms", lambda: [_EmptyPlatform()])
    with pytest.raises(RuntimeError, match="none has a device; " + re.escape(runtime.INSTALL_HINT)):
        runtime.choose_device(None)


def test_float64_without_fp64_is_refused_clearly(monkeypatch):
    monkeypatch.setattr(runtime.DeviceContext, "has_fp64", property(lambda self: False))
    rng = np.random.default_rng(1)
    gb, lights, mats = random_gbuffer(rng, h=2, w=3), random_lights(rng, 4), random_materials(rng)
    with pytest.raises(
        ValueError, match=r"precision='float64' needs fp64, which .* lacks; use precision='float32'"
    ):
        ml.shade(gb, lights, mats, precision="float64")
    assert ml.shade(gb, lights, mats).dtype == np.float32  # float32 still works


def test_stability_suite_without_fp64_refuses_float64_rows(monkeypatch):
    monkeypatch.setattr(runtime.DeviceContext, "has_fp64", property(lambda self: False))
    result = stability_run.run_suite(
        quick=True, cases=["single-pixel", "million-lights"], methods=["brute"]
    )
    for row in result["rows"]:
        if row["precision"] == "float64":
            assert row["verdict"] == "refused" and "use precision='float32'" in row["note"]
        else:
            assert row["verdict"] == "ok"
    assert "reference" in result["cases"]["million-lights"]  # truth fell back to the reference


# ------------------------------------------------------------------ device memory


def test_small_tiles_and_launches_give_the_same_image(monkeypatch, rng):
    """Inputs larger than a tile/launch are chunked: many tiny tiles give the same image."""
    gb = random_gbuffer(rng, h=17, w=23)
    lights, mats = random_lights(rng, 150, "inverse_square"), random_materials(rng)
    whole = ml.shade(gb, lights, mats)
    monkeypatch.setattr(shading, "PIXEL_TILE", 37)
    monkeypatch.setattr(shading, "LAUNCH_WORK", 1 << 10)
    stats: dict = {}
    chunked = ml.shade(gb, lights, mats, stats=stats)
    assert stats["launches"] > 20
    assert max_rel_error(chunked, whole) <= 1e-6
    assert max_rel_error(chunked, ml.reference.shade(gb, lights, mats)) <= 1e-4


class _SmallDevice:
    """Emulates a device whose largest buffer is ``limit`` bytes (clCreateBuffer refuses more)."""

    def __init__(self, limit: int):
        self.limit, self.real = limit, cl.Buffer

    def __call__(self, context, flags, size=0, hostbuf=None):
        nbytes = size or (0 if hostbuf is None else np.asarray(hostbuf).nbytes)
        if nbytes > self.limit:
            raise cl.LogicError("clCreateBuffer failed: INVALID_BUFFER_SIZE")
        return self.real(context, flags, size, hostbuf)


def test_more_lights_than_one_buffer_holds_are_chunked(monkeypatch, rng):
    """Brute force splits a light set larger than one device buffer over launches, each with
    buffers of its own (other methods: issue 11 item 5)."""
    gb = random_gbuffer(rng, h=4, w=4)
    lights, mats = random_lights(rng, 20_000, "inverse_square"), random_materials(rng)
    monkeypatch.setattr(cl, "Buffer", _SmallDevice(256 * 1024))  # 20k lights = 640 KB
    monkeypatch.setattr(brute, "max_buffer_bytes", lambda dc: 256 * 1024)
    stats: dict = {}
    out = ml.shade(gb, lights, mats, stats=stats)
    assert stats["launches"] >= 640 // 256 + 1
    assert max_rel_error(out, ml.reference.shade(gb, lights, mats)) <= 1e-5


#: Light sets larger than one device buffer (issue 11 item 5): brute force splits them; the
#: methods that need one buffer refuse with the size, the limit and what to use.
N_LIGHTS = 1000
LIMIT = 128 * layout.LIGHT_STRIDE * 4  # 128 float32 light records


@pytest.fixture
def small_buffers(monkeypatch):
    """A device whose largest buffer holds 128 light records (as POCL_MEMORY_LIMIT would)."""
    monkeypatch.setattr(runtime, "max_buffer_bytes", lambda dc: LIMIT)
    monkeypatch.setattr(brute, "max_buffer_bytes", lambda dc: LIMIT)


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    h, w = 3, 4
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
    gb = ml.GBuffer(pos, np.tile([0.0, 0, 1], (h, w, 1)), np.zeros((h, w), int), (0, 0, 3))
    mats = ml.Materials([[0] * 3], [[0.7] * 3], [[0.2] * 3], [10])
    lp = np.c_[rng.uniform(-2, 2, (N_LIGHTS, 2)), rng.uniform(0.3, 2, N_LIGHTS), np.ones(N_LIGHTS)]
    lights = ml.Lights(lp, rng.uniform(0, 1, (N_LIGHTS, 3)), attenuation="inverse_square")
    return gb, lights, mats


def test_brute_splits_light_sets(small_buffers):
    gb, lights, mats = _scene()
    stats: dict = {}
    img = ml.shade(gb, lights, mats, stats=stats)
    assert stats["launches"] >= N_LIGHTS // 128
    np.testing.assert_allclose(img, reference.shade(gb, lights, mats), rtol=1e-5)


@pytest.mark.parametrize(
    ("method", "options", "rtol"),
    [
        ("tiled", {"epsilon": 1e-9}, 1e-4),
        ("clustered", {"epsilon": 1e-9}, 1e-4),
        ("lightcuts", {"error_threshold": 0.01}, 0.01),
        ("lightcuts", {"cut_block": 2, "error_threshold": 0.01}, 0.05),
        ("stochastic", {"samples": 64}, 0.5),
        ("auto", {}, 0.05),
    ],
)
def test_every_method_splits_light_sets(small_buffers, method, options, rtol):
    """Before: tiled/clustered/lightcuts/stochastic died with INVALID_BUFFER_SIZE."""
    gb, lights, mats = _scene(1)
    stats: dict = {}
    img = ml.shade(
        gb, lights, mats, method=method, stats=stats, ambient_light=(0.1,) * 3, **options
    )
    truth = reference.shade(gb, lights, mats, ambient_light=(0.1,) * 3)
    assert stats["light_chunks"] >= N_LIGHTS // 128 or method == "auto"
    rel = np.abs(img - truth).max() / truth.max()
    assert rel <= rtol, rel


def test_buffers_not_made_of_lights_are_refused_clearly(small_buffers):
    rng = np.random.default_rng(2)
    h, w = 30, 40  # output planes of 3 × 1200 floats: over the 128-record limit
    pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
    gb = ml.GBuffer(pos, np.tile([0.0, 0, 1], (h, w, 1)), np.zeros((h, w), int), (0, 0, 3))
    _, lights, mats = _scene()
    match = rf"needs one device buffer of [\d,]+ bytes.*\({LIMIT:,} bytes.*method='brute'"
    with pytest.raises(ValueError, match=match):
        ml.shade(gb, lights, mats, method="tiled", epsilon=1e-4)
    np.testing.assert_allclose(
        ml.shade(gb, lights, mats), reference.shade(gb, lights, mats), rtol=1e-5
    )


# ------------------------------------------------------------------ Ctrl-C


def _interrupt_mid_write(monkeypatch):
    real = image.write_oiio

    def write_then_interrupt(tmp, final, *args):
        real(tmp, final, *args)  # the temporary file is complete on disk ...
        raise KeyboardInterrupt  # ... when Ctrl-C arrives, before the rename

    monkeypatch.setattr(image, "write_oiio", write_then_interrupt)


@pytest.mark.parametrize("name", ["out.exr", "out.png"])
def test_interrupted_image_write_leaves_old_file_and_no_temp(tmp_path, monkeypatch, name):
    target = tmp_path / name
    image.write_image(target, np.full((2, 2, 3), 0.25))
    before = target.read_bytes()
    _interrupt_mid_write(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        image.write_image(target, np.full((2, 2, 3), 0.75))
    assert os.listdir(tmp_path) == [name] and target.read_bytes() == before


def test_interrupted_gbuffer_write_leaves_nothing(tmp_path, monkeypatch, rng):
    from manylights.io import exr

    monkeypatch.setattr(exr, "write_oiio", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        random_gbuffer(rng, h=2, w=2).to_exr(tmp_path / "gb.exr")
    assert os.listdir(tmp_path) == []


def test_interrupted_shade_leaves_a_working_device(monkeypatch, rng):
    gb = random_gbuffer(rng, h=8, w=8)
    lights, mats = random_lights(rng, 64), random_materials(rng)
    real, calls = layout.pack_pixels, []

    def pack_then_interrupt(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(shading, "PIXEL_TILE", 16)
    monkeypatch.setattr(layout, "pack_pixels", pack_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        ml.shade(gb, lights, mats)
    monkeypatch.setattr(layout, "pack_pixels", real)
    out = ml.shade(gb, lights, mats)
    assert max_rel_error(out, ml.reference.shade(gb, lights, mats)) <= 1e-4


def test_interrupted_stability_command_writes_nothing(tmp_path, monkeypatch, capsys):
    def interrupt(**kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(stability_run, "run_suite", interrupt)
    rc = cli.main(["stability", "--quick", "--out", str(tmp_path / "s")])
    assert rc == 130 and "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
