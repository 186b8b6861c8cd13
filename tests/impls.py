"""Every implementation of the lighting sum, in a configuration where it is exact.

Known-answer tests (``test_known_answers.py``) run each documented convention through all
of them: the float64 reference, brute force in both precisions (specialized and general),
the Numba and C peers, culling with no light culled, Lightcuts refined to the leaves and
stochastic sampling with a sample per light. Each entry states the precision it is
checked at and the attenuations it takes (culling refuses ``"none"``: documented).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest

import manylights as ml

ALL = ("none", "inverse_square", "windowed")
#: Relative tolerance of a value computed by hand in float64, by working precision: float32
#: rounding ~6e-8 per operation, amplified by shininess up to 16 (s·2^-24 ≈ 1e-6).
RTOL = {"float32": 4e-6, "float64": 1e-12}


@dataclass(frozen=True)
class Impl:
    name: str
    shade: Callable
    precision: str
    attenuations: tuple[str, ...] = ALL


def _kernel(**fixed) -> Callable:
    return lambda gb, lights, mats, **kw: ml.shade(gb, lights, mats, **fixed, **kw)


def _numba(gb, lights, mats, **kw):
    pytest.importorskip("numba")
    from manylights.peers import numba_brute

    return numba_brute.shade_numba(gb, lights, mats, **kw)


def _c(gb, lights, mats, **kw):
    from manylights.peers import c_brute

    if not c_brute.is_available():
        pytest.skip("gcc with OpenMP not available")
    return c_brute.shade_c(gb, lights, mats, **kw)


#: epsilon far below any term here: inverse-square lights reach every pixel (none culled)
NO_CULL = 1e-30

#: Lightcuts refined as far as its deterministic rule asks (criterion="bound" at 1e-7: the
#: per-pixel error is below 1e-7 plus rounding), per tile.
EXACT_LIGHTCUTS = {"cut_block": 1, "criterion": "bound", "estimate": "representative"}


IMPLS: dict[str, Impl] = {
    i.name: i
    for i in (
        Impl("reference", ml.reference.shade, "float64"),
        Impl("brute-f32", _kernel(), "float32"),
        Impl("brute-f32-general", _kernel(specialize=False), "float32"),
        Impl("brute-f32-naive", _kernel(compensated=False), "float32"),
        Impl("brute-f64", _kernel(precision="float64"), "float64"),
        Impl("brute-f64-general", _kernel(precision="float64", specialize=False), "float64"),
        Impl("numba", _numba, "float32"),
        Impl("c", _c, "float32"),
        Impl("tiled", _kernel(method="tiled", epsilon=NO_CULL), "float32", ALL[1:]),
        Impl(
            "clustered-f64",
            _kernel(method="clustered", epsilon=NO_CULL, precision="float64"),
            "float64",
            ALL[1:],
        ),
        Impl(
            "lightcuts",
            _kernel(method="lightcuts", error_threshold=1e-7, **EXACT_LIGHTCUTS),
            "float32",
        ),
        Impl(
            "lightcuts-f64",
            _kernel(
                method="lightcuts", error_threshold=1e-7, precision="float64", **EXACT_LIGHTCUTS
            ),
            "float64",
        ),
        Impl(
            "lightcuts-shared",
            _kernel(method="lightcuts", error_threshold=1e-7, cut_block=2),
            "float32",
        ),
        Impl(
            "lightcuts-refine",
            _kernel(method="lightcuts", error_threshold=1e-7, cut_block=2, cut_reuse="refine"),
            "float32",
        ),
        Impl("stochastic", _kernel(method="stochastic", samples=64), "float32"),
    )
}


def applicable(attenuation: str) -> list[str]:
    """Names of the implementations that take lights of this attenuation."""
    return [n for n, i in IMPLS.items() if attenuation in i.attenuations]
