"""Every ``__kernel`` in kernels/ matches its one declaration in
manylights.device.kernel_interface."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

from manylights.device.kernel_interface import KERNELS, SHADE_BRUTE, Arg
from manylights.device.runtime import get_context, kernel_dir

QUALIFIERS = {"__global", "global", "restrict", "__restrict"}


def strip_comments(text: str) -> str:
    return re.sub(r"//[^\n]*", "", re.sub(r"/\*.*?\*/", " ", text, flags=re.S))


def parse_param(text: str) -> Arg:
    """One C parameter, e.g. ``__global const real *restrict position`` → an :class:`Arg`."""
    tokens = [t for t in re.findall(r"\w+|\*", strip_comments(text)) if t not in QUALIFIERS]
    pointer = "*" in tokens
    words = [t for t in tokens if t != "*"]
    name, rest = words[-1], words[:-1]
    const = pointer and "const" in tokens[: tokens.index("*")]
    (type_,) = [w for w in rest if w != "const"]
    return Arg(name, type_, pointer=pointer, const=const)


def kernel_signatures() -> dict[str, tuple[str, list[Arg]]]:
    """``name -> (file, arguments)`` of every ``__kernel`` in the shipped sources."""
    out = {}
    for path in sorted(Path(kernel_dir()).glob("*.cl")):
        text = strip_comments(path.read_text())
        for m in re.finditer(r"__kernel\s+void\s+(\w+)\s*\(([^)]*)\)", text):
            assert m[1] not in out, f"two kernels named {m[1]}"
            out[m[1]] = (path.name, [parse_param(p) for p in m[2].split(",")])
    return out


def test_parser_reads_a_signature():
    arg = parse_param(" __global const real *restrict position /* 3 planes */")
    assert arg == Arg("position", "real", pointer=True, const=True)
    assert parse_param("const int n") == Arg("n", "int")
    assert parse_param("__global int *restrict out") == Arg("out", "int", pointer=True)


def test_every_kernel_has_its_declaration():
    found = kernel_signatures()
    assert set(found) == set(KERNELS), set(found) ^ set(KERNELS)
    for name, (file, args) in found.items():
        iface = KERNELS[name]
        assert iface.file == file, name
        declared = [Arg(a.name, a.type, a.pointer, a.const) for a in iface.args]
        assert declared == args, name


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_optional_arguments_belong_to_a_build_option(name):
    """An argument declared ``only=X`` names a build option its file's code tests."""
    iface = KERNELS[name]
    code = strip_comments((Path(kernel_dir()) / iface.file).read_text())
    for a in iface.args:
        if a.only:
            tested = rf"(#if\s+{a.only}\b|\b{a.only}\s*&&|\bif\s*\(\s*{a.only}\b)"
            assert re.search(tested, code), (name, a.name, a.only)


def test_binding_by_name_orders_converts_and_refuses():
    dc = get_context()
    buf = cl.Buffer(dc.context, cl.mem_flags.READ_WRITE, 64)
    values = {a.name: (buf if a.pointer else 1) for a in SHADE_BRUTE.args if not a.only}
    args = SHADE_BRUTE.bind(dc.context, np.float64, values)
    assert len(args) == len(SHADE_BRUTE.args)
    by_name = dict(zip((a.name for a in SHADE_BRUTE.args), args, strict=True))
    assert type(by_name["d_min2"]) is np.float64 and type(by_name["plane_stride"]) is np.int32
    assert by_name["light_index"] is not buf  # a stand-in: LIGHT_LIST builds only
    with pytest.raises(TypeError, match="shade_brute needs argument 'plane_stride'"):
        SHADE_BRUTE.bind(
            dc.context, np.float32, {k: v for k, v in values.items() if k != "plane_stride"}
        )
    with pytest.raises(TypeError, match="shade_brute has no argument 'n_point'"):
        SHADE_BRUTE.bind(dc.context, np.float32, {**values, "n_point": 3})
    with pytest.raises(TypeError, match="argument 'out' must be a buffer"):
        SHADE_BRUTE.bind(dc.context, np.float32, {**values, "out": np.zeros(3)})
