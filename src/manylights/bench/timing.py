"""Timing (warm-up, repeats to a minimum duration, within a budget), flop counts, FMA peak.

Flop count per pixel-light evaluation of ``kernels/brute.cl`` + ``lights.h`` + ``terms.h``
---------------------------------------------------------------------------------
Convention: add, sub, mul = 1 flop; fma = 2 (an ``a*b + c`` is counted 2 however it is
compiled); ``rsqrt`` = 1; compares, ``select``, ``fmax``/``fmin`` = 0; multiplications by the
constant ``ONE`` are folded by the compiler (exact) and not counted. Counts are per lane,
i.e. per pixel and light. The per-block work (every ``SUM_BLOCK`` = 64 lights:
``cd*dr + cs*sr`` and the Kahan step, 7 flops × 3 channels = 21, i.e. 0.33 per
pixel-light) is left out.

Point light (``lights.h`` ``point_light``, then brute.cl ``ADD_LIGHT``), inverse-square
attenuation::

    to_light = rec - x                      3  (3 sub)
    d2 = dot3(to_light, to_light)           5  (3 mul + 2 add)
    inv_d = rsqrt(d2)                       1
    l = to_light * inv_d                    3
    n_dot_l = dot3(n, l)                    5
    att = inv_d * inv_d                     1  (attenuation_inverse_square; select 0)
    wd = att * fmax(n_dot_l, 0)             1  (ADD_LIGHT)
    dr, dg, db += wd * rec[R|G|B]           6
                                           --
    diffuse only (SPECULAR_NONE)           25   <- FLOPS_DIFFUSE_POINT
    h = l + v                               3  (specular_blinn_phong)
    h2 = dot3(h, h)                         5
    n_dot_h = dot3(n, h) * rsqrt(h2)        7
    spec_power, constant s                  P(s) = floor(log2 s) squarings
                                                   + popcount(s) - 1 multiplies
    ws = att * spec                         1  (ADD_SPECULAR)
    sr, sg, sb += ws * rec[R|G|B]           6
                                           --
    Blinn-Phong, constant s                47 + P(s);  s = 32: P = 5, total 52
                                                        <- FLOPS_BLINN_CONST32_POINT

Directional light: no ``to_light``/``rsqrt``/attenuation (att = ONE folds ``wd``, ``ws``):
diffuse 11, Blinn-Phong 32 + P(s). Other variants, *nominal* (they are dominated by
transcendentals that count 1 here, so their fraction of peak is a lower bound of the
work done): ``pow`` P = 1; ``exp2_log2`` P = 3 (mul, exp2, log2); ``binary`` P = 5 per bit;
``table`` P = Σ_k P(c_k) (every constant power is computed, one is selected); Phong instead
of Blinn-Phong: 12 + P instead of 15 + P; windowed attenuation +5; no attenuation −2
(−3 with specular).

Peers (NumPy, Numba, C) are charged the same nominal flops as the specialized kernel for
the same scene: the fraction of peak compares *useful model work per second*.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

FLOPS_DIFFUSE_POINT = 25
FLOPS_BLINN_CONST32_POINT = 52


def power_flops(
    spec_power: str, shininess: int = 0, table: tuple[int, ...] = (), bits: int = 0
) -> int:
    """Flops of ``spec_power`` in ``kernels/power.h`` (see the module docstring)."""
    if spec_power == "constant":
        s = int(shininess)
        return 0 if s <= 1 else int(math.floor(math.log2(s))) + bin(s).count("1") - 1
    if spec_power == "table":
        return sum(power_flops("constant", c) for c in table)
    if spec_power == "binary":
        return 5 * int(bits)
    return 3 if spec_power == "exp2_log2" else 1


def flops_per_eval(cfg, point_fraction: float = 1.0) -> float:
    """Flops per pixel-light of a kernel build (a :class:`~.device.kernel_config.KernelConfig`).

    Parameters
    ----------
    cfg
        Any object with ``attenuation``, ``specular``, ``spec_power`` (and ``shininess``,
        ``shininess_table``, ``shininess_bits`` where they apply).
    point_fraction : float
        Fraction of the lights that are point lights (the rest directional).

    Returns
    -------
    float
        ``point_fraction * point_flops + (1 - point_fraction) * directional_flops``.
    """
    att = {"inverse_square": 0, "windowed": 5, "none": -2}.get(cfg.attenuation, 0)
    point, direc = FLOPS_DIFFUSE_POINT + att, 11
    if cfg.specular != "none":
        ws = 0 if cfg.attenuation == "none" else 1  # att = ONE folds ws
        p = power_flops(
            cfg.spec_power,
            getattr(cfg, "shininess", 0),
            tuple(getattr(cfg, "shininess_table", ())),
            getattr(cfg, "shininess_bits", 0),
        )
        lobe = (15 if cfg.specular == "blinn-phong" else 12) + p
        point += lobe + ws + 6  # + ws, 3 accumulations
        direc += lobe + 6
    return point_fraction * point + (1.0 - point_fraction) * direc


@dataclass
class Measurement:
    """Timings of one setting: ``first_s`` (the warm-up call, with builds and JIT compiles)
    and per-repeat ``total`` / ``kernel`` / ``upload`` / ``download`` seconds."""

    first_s: float
    total: list[float] = field(default_factory=list)
    kernel: list[float] = field(default_factory=list)
    upload: list[float] = field(default_factory=list)
    download: list[float] = field(default_factory=list)
    build_s: float | None = None
    note: str = ""
    info: dict = field(default_factory=dict)  # the last call's parts (kernel name, ...)

    def summary(self) -> dict:
        """JSON-ready: ``{"repeats", "first_call_s", "build_s", "total_s": {median, min, max},
        "kernel_s": {...}, "upload_s", "download_s", "note"}``."""

        def stat(values):
            if not values:
                return None
            return {"median": statistics.median(values), "min": min(values), "max": max(values)}

        def med(values):
            return statistics.median(values) if values else None

        return {
            "repeats": len(self.total),
            "first_call_s": self.first_s,
            "build_s": self.build_s,
            "total_s": stat(self.total),
            "kernel_s": stat(self.kernel),
            "upload_s": med(self.upload),
            "download_s": med(self.download),
            "note": self.note,
        }


def measure(
    fn: Callable[[], tuple[np.ndarray, dict]],
    *,
    min_time_s: float,
    budget_s: float,
    max_repeats: int = 20,
    warmup: bool | Callable[[dict], bool] = True,
) -> tuple[np.ndarray, Measurement]:
    """Time ``fn``: one warm-up call, then repeats until ``min_time_s`` of repeats.

    Parameters
    ----------
    fn
        Returns ``(image, parts)``; ``parts`` may hold ``kernel_s``, ``upload_s``,
        ``download_s``, ``build_s`` (else the kernel time is the whole call).
    min_time_s : float
        Repeat until the repeats add up to this (at most ``max_repeats``).
    budget_s : float
        Stop repeating when the next repeat would end past this (from the first call's
        start); at least one repeat is made unless the warm-up alone took half the budget,
        in which case the warm-up is the only sample (said in ``note``).
    warmup : bool or callable
        ``False``: the first call is a sample (nothing to compile, e.g. NumPy). A callable
        is given the first call's ``parts`` and says whether that call was a warm-up (it
        paid a one-off cost: a kernel build, a light-tree build); if not, the first call
        is the first sample (said in ``note``).

    Returns
    -------
    image, Measurement
        The image of the last call.
    """
    start = time.perf_counter()
    image, parts = fn()
    first = time.perf_counter() - start
    m = Measurement(first_s=first, build_s=parts.get("build_s"))

    def add(total, parts):
        m.info = parts
        m.total.append(total)
        m.kernel.append(parts.get("kernel_s", total))
        if "upload_s" in parts:
            m.upload.append(parts["upload_s"])
            m.download.append(parts.get("download_s", 0.0))

    if callable(warmup):
        if not warmup(parts):
            add(first, parts)
            m.note = "the first call is a sample (it built nothing)"
    elif not isinstance(warmup, bool):
        raise TypeError(f"warmup must be a bool or a callable, not {type(warmup).__name__}")
    elif not warmup:
        add(first, parts)
    elif first >= 0.5 * budget_s:
        add(first, parts)
        m.note = "warm-up is the only sample (no repeat fits the budget)"
    while len(m.total) < max_repeats:
        elapsed = time.perf_counter() - start
        last = m.total[-1] if m.total else first
        if m.total and (sum(m.total) >= min_time_s or elapsed + last > budget_s):
            break
        t0 = time.perf_counter()
        image, parts = fn()
        add(time.perf_counter() - t0, parts)
    return image, m


def fixed_plus_linear(n1: float, t1: float, n2: float, t2: float) -> tuple[float, float]:
    """``(fixed, per_unit)`` of ``t = fixed + per_unit · n`` through two timings.

    A call's one-off work per call (launches, packing, uploading a light tree) does not
    grow with the pixel count; scaling a pilot's whole time by the pixel ratio charged it
    once per pilot-sized piece of the frame (lightcuts predicted ~3× its time). Noise is
    resolved conservatively: a time that falls as ``n`` grows gives ``per_unit = 0`` and
    the larger time as ``fixed``; a line that would cross zero below ``n1`` keeps its
    slope with ``fixed = 0`` (above both points, never below).

    Parameters
    ----------
    n1, n2 : float
        Two different positive sizes (e.g. foreground pixels of two pilots).
    t1, t2 : float
        Their non-negative times in seconds.

    Returns
    -------
    (float, float)
        Both ≥ 0; ``fixed + per_unit * n`` predicts the time at ``n``.
    """
    n1, t1, n2, t2 = (float(v) for v in (n1, t1, n2, t2))
    if not (n1 > 0 and n2 > 0 and math.isfinite(n1) and math.isfinite(n2)) or n1 == n2:
        raise ValueError(f"need two different positive finite sizes, got {n1:g} and {n2:g}")
    if not (t1 >= 0 and t2 >= 0 and math.isfinite(t1) and math.isfinite(t2)):
        raise ValueError(f"times must be finite and >= 0, got {t1:g} and {t2:g}")
    if n1 > n2:
        n1, t1, n2, t2 = n2, t2, n1, t1
    per_unit = (t2 - t1) / (n2 - n1)
    if per_unit <= 0:
        return max(t1, t2), 0.0
    return max(t1 - per_unit * n1, 0.0), per_unit


def fma_peak(seconds: float = 0.3) -> dict:
    """The device's float32/float64 FMA peak (:func:`~.device.fma_peak.measure_fma_peak`).

    Returns ``{"float32_gflops", "float64_gflops", ..., "note"}``; on failure the
    GFLOP/s are ``None`` and ``note`` says why.
    """
    from ..device.fma_peak import measure_fma_peak

    try:
        result = dict(measure_fma_peak(seconds=seconds))
    except Exception as exc:  # noqa: BLE001 - any failure: report, keep benchmarking
        return {
            "float32_gflops": None,
            "float64_gflops": None,
            "note": f"FMA peak measurement failed: {exc}",
        }
    result.setdefault(
        "note",
        "explicit float16/double8 vectors, independent fma chains, "
        "2 flops per lane per fma; best of 3 launches",
    )
    return result
