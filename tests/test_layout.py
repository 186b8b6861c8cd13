"""The host layout module and kernels/layout.h agree, and packing does what it says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import manylights as ml
from manylights import conventions, lighttree, lighttree_pack
from manylights.device import layout
from manylights.device.runtime import kernel_dir, kernel_source
from manylights.peers import c_brute


def header_defines(text: str | None = None) -> dict[str, int]:
    """Integer ``#define NAME value`` lines; a value may be ``(-a - b)`` (digits, spaces,
    parentheses and minus signs only, evaluated as such)."""
    text = kernel_source("layout.h") if text is None else text
    lines = re.finditer(r"^#define (\w+) ([-\d ()]+?)\s*(?:/\*.*\*/)?$", text, re.M)
    return {m[1]: int(eval(m[2], {"__builtins__": {}})) for m in lines}  # noqa: S307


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


def test_light_kind_is_a_field_with_the_conventions_codes():
    assert layout.LIGHT_KINDS == len(conventions.LIGHT_KINDS)
    for code, name in enumerate(conventions.LIGHT_KINDS):
        assert getattr(layout, f"LIGHT_KIND_{name.upper()}") == code
    kinds = re.search(r"#define FOR_EACH_LIGHT_KIND\(X\) (.*)", kernel_source("layout.h"))[1]
    assert kinds.split() == [f"X(LIGHT_KIND_{n.upper()})" for n in conventions.LIGHT_KINDS]
    lights = ml.Lights([[0, 0, 1, 0], [1, 2, 3, 1], [0, 1, 0, 0]], np.ones((3, 3)))
    packed = layout.pack_lights(lights, np.zeros(3), np.float32)
    assert packed.records[:, layout.LIGHT_KIND].tolist() == [0, 1, 1]  # sorted by kind
    assert packed.ranges.tolist() == [[0, 1], [1, 2]]
    np.testing.assert_array_equal(packed.of_kind(layout.LIGHT_KIND_POINT)[0, :3], [1, 2, 3])


def test_layout_names_are_defined_in_layout_h_only():
    """No kernel source nor the C peer re-#defines a layout name: they include layout.h."""
    names = set(header_defines())
    sources = [*Path(kernel_dir()).glob("*.[ch]*"), c_brute.SOURCE]
    for path in sources:
        if path.name == "layout.h":
            continue
        text = path.read_text()
        redefined = names & set(re.findall(r"^\s*#define (\w+)", text, re.M))
        assert not redefined, (path.name, redefined)
    assert '#include "layout.h"' in c_brute.SOURCE.read_text()


def test_tree_records_follow_the_node_layout():
    """packed_nodes writes each field where layout.h says the kernels read it."""
    rng = np.random.default_rng(4)
    n = 40
    w = (rng.uniform(size=n) < 0.7).astype(float)
    lights = ml.Lights(
        np.c_[rng.uniform(-3, 3, (n, 3)) + 0.1, w],
        rng.uniform(0, 1, (n, 3)),
        attenuation="windowed",
        radius=rng.uniform(0.5, 2, n),
    )
    eye = np.array([0.5, -1.0, 2.0])
    tree = lighttree.build_tree(lights)
    nodes, leaves = lighttree_pack.packed_nodes(tree, lights, eye, np.float64, strata=2)
    assert nodes.shape[1] == layout.NODE_STRIDE and leaves.shape[1] == layout.LIGHT_STRIDE
    point = tree.node_kind == layout.LIGHT_KIND_POINT
    lo = nodes[:, layout.NODE_LO : layout.NODE_LO + 3]
    np.testing.assert_allclose(lo[point], tree.lo[point] - eye)
    np.testing.assert_allclose(lo[~point], tree.lo[~point])
    np.testing.assert_array_equal(nodes[:, layout.NODE_KIND], tree.node_kind)
    np.testing.assert_array_equal(leaves[:, layout.LIGHT_KIND], lights.kind[tree.order])
    np.testing.assert_allclose(
        nodes[:, layout.NODE_RADIANCE : layout.NODE_RADIANCE + 3], tree.radiance
    )
    np.testing.assert_array_equal(nodes[:, layout.NODE_RATIO], tree.ratio)
    np.testing.assert_array_equal(nodes[:, layout.NODE_REP], tree.rep)
    np.testing.assert_array_equal(
        nodes[:, layout.NODE_CHILD_A : layout.NODE_CHILD_B + 1], tree.child
    )
    rep = leaves[tree.rep]
    for col, field in (
        (layout.NODE_REP_POS, layout.LIGHT_X),
        (layout.NODE_REP_RGB, layout.LIGHT_R),
    ):
        np.testing.assert_array_equal(nodes[:, col : col + 3], rep[:, field : field + 3])
    np.testing.assert_array_equal(
        nodes[:, layout.NODE_REP_INV_RADIUS], rep[:, layout.LIGHT_INV_RADIUS]
    )
    np.testing.assert_allclose(nodes[:, layout.NODE_MIN_INV_RADIUS], tree.min_inv_radius)
    grand = nodes[:, layout.NODE_GRANDCHILD : layout.NODE_GRANDCHILD + 4]
    assert np.all((grand == layout.NO_STRATUM) | (grand < tree.n_internal))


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
    point = packed.of_kind(layout.LIGHT_KIND_POINT)
    directional = packed.of_kind(layout.LIGHT_KIND_DIRECTIONAL)
    np.testing.assert_array_equal(point[0, :3], [0, 1, 2])
    np.testing.assert_array_equal(point[0, 4:7], [2, 2, 2])
    np.testing.assert_array_equal(directional[0, :3], [0, 0, 1])
    np.testing.assert_array_equal(directional[0, 4:7], [2, 2, 2])
