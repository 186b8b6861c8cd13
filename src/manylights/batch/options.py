"""Shading and output options of a batch: checked once on the driver, recorded canonically."""

from __future__ import annotations

import inspect

import numpy as np

from .. import __version__
from ..records import GBuffer, Lights, Materials
from ..shading import shade
from .manifest import canonical

#: ``shade`` keywords the batch sets itself.
RESERVED = ("progress", "stats")
#: Output suffixes a batch writes.
SUFFIXES = (".exr", ".png")
#: Input fields that locate a file but are not its content (left out of the key).
LOCATION_FIELDS = ("path", "size", "mtime_ns")


def shade_defaults() -> dict:
    """``shade``'s keyword defaults (so an explicit default gives the same manifest key)."""
    out = {}
    for name, p in inspect.signature(shade).parameters.items():
        if p.kind is p.KEYWORD_ONLY and name not in RESERVED + ("device",):
            out[name] = p.default
    return out


def check_shade_options(options: dict, materials: Materials) -> dict:
    """Canonical shade options, after one 1-pixel :func:`manylights.shade` with them.

    A misspelt method, option or value fails here, once, with ``shade``'s own message,
    instead of in every task. (A driver machine without an OpenCL device skips the probe.)
    """
    given = sorted(set(options) & set(RESERVED))
    if given:
        raise TypeError(
            f"batch shade options may not include {given}: the batch shows its own "
            "progress and records each task's stats in the manifest"
        )
    merged = {**shade_defaults(), **options}
    recorded = canonical(merged, "shade option")
    probe = GBuffer(
        np.zeros((1, 1, 3), np.float32),
        np.float32([[[0, 0, 1]]]),
        np.zeros((1, 1), np.int32),
        eye=(0, 0, 1),
    )
    lights = Lights([[0, 0, 2, 1]], [[1, 1, 1]])
    try:
        shade(probe, lights, materials, progress=False, **merged)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"shade options {options!r}: {exc}") from exc
    except RuntimeError:  # no OpenCL device on this (driver) machine: the tasks will check
        pass
    return recorded


def check_output_options(suffix: str, exposure: float) -> dict:
    if suffix not in SUFFIXES:
        raise ValueError(f"suffix must be one of {SUFFIXES}, got {suffix!r}")
    if isinstance(exposure, bool) or not isinstance(exposure, (int, float, np.number)):
        raise TypeError(f"exposure must be a number of stops, got {type(exposure).__name__}")
    return {"suffix": suffix, "exposure": float(exposure)}


def identity(kind: str, inputs: dict, shade_options: dict, output: dict, **extra) -> dict:
    """What a manifest key hashes: content hashes of the inputs, never their paths."""
    return {
        "kind": kind,
        "version": __version__,
        "inputs": {
            k: {f: v[f] for f in sorted(v) if f not in LOCATION_FIELDS} for k, v in inputs.items()
        },
        "shade": shade_options,
        "output": output,
        **extra,
    }
