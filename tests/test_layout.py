"""The host layout module and kernels/layout.h agree, and packing does what it says."""

from __future__ import annotations

import re

import numpy as np

import manylights as ml
from manylights import conventions, layout
from manylights.runtime import kernel_source


def header_defines() -> dict[str, int]:
    text = kernel_source("layout.h")
    return {m[1]: int(m[2]) for m in re.finditer(r"^#define (\w+) (\d+)\s*$", text, re.M)}


def test_header_matches_layout_module():
    defines = header_defines()
    names = [n for n in dir(layout) if n.isupper() and isinstance(getattr(layout, n), int)]
    assert len(names) >= 15
    for name in names:
        assert defines[name] == getattr(layout, name), name
    for name, code in layout.OPTION_CODES.items():
        assert defines[name] == code, name
    # every integer define in the header has its twin on the host
    host = set(names) | set(layout.OPTION_CODES)
    assert set(defines) - {"MANYLIGHTS_LAYOUT_H"} <= host


def test_option_codes_cover_conventions():
    assert set(conventions.ATTENUATION_CODES) == set(conventions.ATTENUATIONS)
    assert set(conventions.SPECULAR_CODES) == set(conventions.SPECULARS)


def test_pack_pixels_eye_relative_and_normalized():
    pos = np.float64([[[1e6 + 0.5, 2.0, 3.0], [0.0, 0.0, 0.0]]])
    nrm = np.float64([[[0, 0, 1e-30], [0, 0, 0]]])
    gb = ml.GBuffer(pos, nrm, [[0, -1]], eye=(1e6, 2.0, 4.0))
    pix = layout.pack_pixels(gb, 0, 2, 16, np.float32)
    assert pix.stride == 16
    np.testing.assert_array_equal(pix.position[:, 0], np.float32([0.5, 0.0, -1.0]))
    np.testing.assert_array_equal(pix.normal[:, 0], np.float32([0, 0, 1]))
    assert list(pix.material_id[:3]) == [0, -1, -1]  # background, then padding
    np.testing.assert_array_equal(pix.position[:, 1:], 0)


def test_pack_lights_splits_kinds():
    lights = ml.Lights([[1, 2, 3, 1], [0, 0, 2, 0]], [[1, 1, 1], [0.5, 0.5, 0.5]], [2, 4])
    packed = layout.pack_lights(lights, np.array([1.0, 1.0, 1.0]), np.float64)
    np.testing.assert_array_equal(packed.point[0, :3], [0, 1, 2])
    np.testing.assert_array_equal(packed.point[0, 4:7], [2, 2, 2])
    np.testing.assert_array_equal(packed.directional[0, :3], [0, 0, 1])
    np.testing.assert_array_equal(packed.directional[0, 4:7], [2, 2, 2])
