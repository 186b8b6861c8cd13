"""The kernels' interfaces: one declaration per ``__kernel`` (name, file, typed arguments).

The host binds arguments by name: :meth:`KernelInterface.launch` orders them, converts
scalars to the declared type (``real`` is the build's precision) and refuses missing or
unknown names. An argument declared ``only=`` a build option is used by that build alone;
others may leave it out (it then gets 0, or a one-element buffer). Adding an argument is
one edit here and one in the kernel; ``tests/test_kernel_interface.py`` parses every
``__kernel`` signature in ``kernels/`` and checks it against its declaration.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

#: Scalar argument types and their host types (``real``: the build's precision).
SCALAR_TYPES: dict[str, object] = {"int": np.int32, "uint": np.uint32, "float": np.float32}


@dataclass(frozen=True)
class Arg:
    """One kernel argument: ``__global`` pointer to ``type`` (``pointer``), or a scalar.

    ``const`` is the pointee's (by-value scalars are copies: their ``const`` is the
    kernel's business); ``only`` names the build option that uses it, if one does.
    """

    name: str
    type: str  # "real", "int", "uint", "float"
    pointer: bool = False
    const: bool = False
    only: str = ""


def buffer(name: str, type: str, *, const: bool = True, only: str = "") -> Arg:
    """A ``__global [const] type *`` argument."""
    return Arg(name, type, pointer=True, const=const, only=only)


def scalar(name: str, type: str, *, only: str = "") -> Arg:
    """A by-value scalar argument."""
    return Arg(name, type, only=only)


_dummies: dict[int, cl.Buffer] = {}


def _dummy(context: cl.Context) -> cl.Buffer:
    """A small read-write buffer standing in for an argument its build does not use."""
    key = context.int_ptr
    if key not in _dummies:
        _dummies[key] = cl.Buffer(context, cl.mem_flags.READ_WRITE, 64)
    return _dummies[key]


@dataclass(frozen=True)
class KernelInterface:
    """A ``__kernel``: its name, the ``kernels/`` file defining it, its ordered arguments."""

    name: str
    file: str
    args: tuple[Arg, ...]

    def build(self, dc, options: tuple[str, ...]) -> cl.Kernel:
        """The kernel from the cached build of :attr:`file` with ``options``."""
        return cl.Kernel(dc.program(self.file, options), self.name)

    def bind(self, context: cl.Context, dtype, values: Mapping[str, object]) -> list:
        """The arguments in declared order, scalars converted; ``TypeError`` names any
        unknown, missing or mistyped argument."""
        unknown = sorted(set(values) - {a.name for a in self.args})
        if unknown:
            raise TypeError(f"{self.name} has no argument {', '.join(map(repr, unknown))}")
        out = []
        for a in self.args:
            if a.name not in values:
                if not a.only:
                    raise TypeError(f"{self.name} needs argument {a.name!r}")
                out.append(_dummy(context) if a.pointer else self._host(a, dtype)(0))
                continue
            v = values[a.name]
            if a.pointer:
                if not isinstance(v, cl.MemoryObjectHolder):
                    raise TypeError(f"{self.name} argument {a.name!r} must be a buffer, got {v!r}")
                out.append(v)
            else:
                out.append(self._host(a, dtype)(v))
        return out

    @staticmethod
    def _host(arg: Arg, dtype):
        return dtype if arg.type == "real" else SCALAR_TYPES[arg.type]

    def launch(
        self,
        queue: cl.CommandQueue,
        kernel: cl.Kernel,
        global_size: tuple[int, ...],
        local_size: tuple[int, ...] | None = None,
        *,
        dtype=np.float32,
        global_offset: tuple[int, ...] | None = None,
        **values,
    ) -> cl.Event:
        """Enqueue ``kernel`` (built from this interface) with arguments by name."""
        args = self.bind(queue.context, dtype, values)
        return kernel(queue, global_size, local_size, *args, global_offset=global_offset)


def _pixels_and_materials() -> tuple[Arg, ...]:
    """The G-buffer planes and the material records every shading kernel starts with."""
    return (
        buffer("position", "real"),
        buffer("normal", "real"),
        buffer("material_id", "int"),
        buffer("materials", "real"),
    )


SHADE_BRUTE = KernelInterface(
    "shade_brute",
    "brute.cl",
    (
        *_pixels_and_materials(),
        buffer("lights", "real"),
        buffer("light_ranges", "int"),
        scalar("d_min2", "real"),
        scalar("bg_r", "real"),
        scalar("bg_g", "real"),
        scalar("bg_b", "real"),
        scalar("accumulate", "int"),
        scalar("plane_stride", "int"),
        buffer("out", "real", const=False),
        buffer("comp", "real", const=False),
        buffer("light_index", "int", only="LIGHT_LIST"),
        buffer("list_offsets", "int", only="LIGHT_LIST"),
        buffer("workitem_list", "int", only="LIGHT_LIST"),
        buffer("light_spread", "real", only="LIGHT_SPREAD"),
        buffer("light_mixture", "real", only="LIGHT_MIXTURE"),
    ),
)

_CULL_INPUTS = (
    buffer("box", "float"),
    buffer("light_x", "float"),
    buffer("light_y", "float"),
    buffer("light_z", "float"),
    buffer("light_r2", "float"),
    scalar("n_blocks", "int"),
)
COUNT_LIGHTS = KernelInterface(
    "count_lights", "cull.cl", (*_CULL_INPUTS, buffer("counts", "int", const=False))
)
FILL_LIGHTS = KernelInterface(
    "fill_lights",
    "cull.cl",
    (*_CULL_INPUTS, buffer("offsets", "int"), buffer("light_index", "int", const=False)),
)


def _tree_kernel(name: str, file: str, method_args: tuple[Arg, ...], tail: tuple[Arg, ...]):
    return KernelInterface(
        name,
        file,
        (
            *_pixels_and_materials(),
            buffer("nodes", "real"),
            buffer("leaves", "real"),
            buffer("roots", "int"),
            scalar("n_roots", "int"),
            scalar("d_min2", "real"),
            *method_args,
            scalar("bg_r", "real"),
            scalar("bg_g", "real"),
            scalar("bg_b", "real"),
            scalar("plane_stride", "int"),
            scalar("first_tile", "int"),
            buffer("out", "real", const=False),
            buffer("tile_stats", "int", const=False),
            *tail,
        ),
    )


SHADE_LIGHTCUTS = _tree_kernel(
    "shade_lightcuts",
    "lightcuts.cl",
    (scalar("eps", "real"), scalar("max_cut", "int")),
    (
        buffer("cut_out", "int", const=False, only="WRITE_CUT"),
        scalar("cut_stride", "int", only="WRITE_CUT"),
        scalar("n_internal", "int", only="WRITE_CUT"),
    ),
)
SHADE_REFINE_CUTS = _tree_kernel(
    "shade_refine_cuts",
    "refine_cuts.cl",
    (scalar("eps", "real"), scalar("max_cut", "int")),
    (
        buffer("cut_in", "int"),
        buffer("cut_lists", "int"),
        buffer("tile_block", "int"),
        scalar("n_internal", "int"),
    ),
)
SHADE_STOCHASTIC = _tree_kernel(
    "shade_stochastic",
    "stochastic.cl",
    (scalar("seed", "uint"), scalar("samples", "int")),
    (),
)
FMA_PEAK = KernelInterface(
    "fma_peak",
    "fma_peak.cl",
    (
        buffer("out", "real", const=False),
        scalar("iterations", "int"),
        scalar("a", "real"),
        scalar("b", "real"),
    ),
)

#: Every kernel, by name.
KERNELS: dict[str, KernelInterface] = {
    k.name: k
    for k in (
        SHADE_BRUTE,
        COUNT_LIGHTS,
        FILL_LIGHTS,
        SHADE_LIGHTCUTS,
        SHADE_REFINE_CUTS,
        SHADE_STOCHASTIC,
        FMA_PEAK,
    )
}
