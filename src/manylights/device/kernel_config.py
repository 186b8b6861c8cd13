"""Compile-time options of the brute-force kernel: one general build and scene specializations.

"Model no more than a scene needs": :func:`kernel_config` looks at what a scene actually
contains (light kinds, attenuation, the materials its pixels use) and builds a kernel
with only that code. ``specialize=False`` gives the general kernel, the fallback and the
comparison; both give the same image within float32 rounding (``tests/test_specialize.py``).

Numeric choices kept in every float32 build (their error, measured against float64):

* ``-cl-denorms-are-zero``: results below 2^-126 ≈ 1.2e-38 (deep in a high-shininess
  lobe's tail) are flushed to zero, an absolute error ≤ 1.2e-38 per term. Without it,
  denormal arithmetic in those lanes made the specular path ~6× slower on x86.
* Attenuation ``1/d²`` as ``rsqrt(d²)²`` (shares the rsqrt of L): ≤ 4 ulp.
* Kahan-compensated block sums (``SUM_COMPENSATED``): float32 error independent of the
  light count (see ``kernels/brute.cl``). Measured (32 pixels × 1e6 inverse-square
  lights, ``tests/test_summation.py``): rel-RMSE 4e-8 compensated, 1.2e-5 naive,
  against the float64 kernel.
* Non-integer shininess ``s = n + f``: ``x^n`` by squarings (as for integer s) times
  ``x^f`` (a square root for ``f = 1/2``, else ``2^(f·log2 x)`` by polynomial log2 and exp2,
  only in work-items with a fractional lane). Error: up to about
  ``(n + 2|f·log2 x| + 8)·2^-24`` relative (``tests/test_shininess_split.py``; the
  polynomials' part ``(1.5|f·log2 x| + 5)·2^-24``, ``tests/test_shininess_fast.py``);
  ``n·2^-24`` is also what rounding x to float32 costs. Measured (glossy family, seeds 0–1,
  960×540 × 1e6 lights, lightcuts default): shading CPU 0.78–0.81× the library's exp2/log2.
* Integer powers: a work-item whose 16 lanes share one exponent (one material) takes a
  scalar square-and-multiply loop, bitwise equal to the vector paths
  (``tests/test_shininess_fast.py``). Measured (materials family, seed 0, 960×540 × 1e6):
  shading CPU 0.51× the "binary" loop's. Which path, and the split ``s = n + f``, are
  decided once per work-item (``kernels/power.h`` ``power_plan``; its lanes without a
  lit pixel take a lit lane's exponent), and brute force takes a block of lights' powers
  after their other terms (``kernels/brute.cl``): 1.3× the pixel-lights per second on
  the glossy family, the same images bit for bit.
* Positions split into float32 high + low parts (``POSITION_SPLIT``, brute force only,
  where :func:`needs_position_split`): ``p − x`` exact where p and x are close. Measured
  (families at seeds 0–1, 320×240 × 256 lights, against float64): rel-RMSE far 5.9e-6 /
  1.8e-6 → 1.9e-7 / 1.4e-7, clusters 4.4e-6 / 2.7e-6 → 2.1e-7 / 1.4e-7, vpl 7.0e-6 /
  4.5e-6 → 1.5e-6 / 3.8e-7 (vpl seed 0 keeps the specular lobe's float32 error in N·H,
  amplified by s = 128; diffuse alone 1.5e-7 at 160×120), for 2–6 % more CPU seconds
  (640×480 × 2048 lights, far and vpl seed 0; wall time 10–17 % on a loaded box).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..conventions import ATTENUATION_CODES, LIGHT_KINDS, SPECULAR_CODES
from ..records import GBuffer, Lights, Materials

#: Pixels per work-item in float64. PoCL 3.1 (LLVM 15, AVX-512) miscompiles the kernel
#: with double8/double16 (wrong specular lanes, some inf, with directional lights);
#: double4 agrees with the reference (tests/test_shade_vs_reference.py covers float64).
FLOAT64_VEC = 4
FLOAT32_VEC = 16

#: Block length of the naive build: longer than any launch's light range, so the sum is
#: one plain running sum (the comparison for the compensated default).
NAIVE_SUM_BLOCK = 1 << 24

#: Ways to raise to the shininess, by -D SPEC_POWER code (see kernels/power.h).
SPEC_POWER_CODES = {"pow": 0, "exp2_log2": 1, "binary": 2, "constant": 3, "table": 4}
#: Fractional parts of the shininess, by -D SHININESS_FRACTION code (kernels/power.h):
#: "none" (every s an integer), "half" (every fractional part 0 or 1/2: a square root),
#: "any" (exp2(f·log2 x) on the lanes with a fractional part f).
SHININESS_FRACTION_CODES = {"none": 0, "half": 1, "any": 2}
#: With fractional parts other than 1/2, x^floor(s)·x^f beats exp2(s·log2 x) on every lane
#: unless nearly every work-item (VEC pixels) has a fractional lane and pays for both.
#: Measured (glossy geometry 320×240 × 256 lights, s ∈ {4, 37.3, 1000}): 1.9× faster with
#: materials per object, 0.93× with materials drawn per pixel (every work-item mixed).
MAX_FRACTIONAL_SHARE = 0.9
#: At most this many distinct integer shininess values get the "table" power.
MAX_TABLE = 8
#: Largest integer shininess (or integer part ``floor(s)``) handled by squarings
#: ("constant", "table", "binary"); larger exponents use exp2(s·log2 x). Measured here
#: (320×240 × 256 inverse-square lights, demo materials, s ∈ {2,4,32,64,128}): table
#: ~1,000 M pixel-lights/s, binary ~560, exp2_log2 ~500, pow ~170.
MAX_SQUARING_SHININESS = 2**10 - 1


@dataclass(frozen=True)
class KernelConfig:
    """Compile-time options of ``kernels/brute.cl`` (``-D`` flags)."""

    precision: str = "float32"
    vec: int = FLOAT32_VEC
    attenuation: str = "none"
    specular: str = "blinn-phong"
    spec_power: str = "pow"
    shininess: int = 0  # the constant, with spec_power="constant"
    shininess_table: tuple[int, ...] = ()  # the constants, with spec_power="table"
    shininess_bits: int = 0  # with spec_power="binary"
    shininess_fraction: str = "none"  # fractional parts: "none", "half" or "any"
    light_kinds: tuple[str, ...] = LIGHT_KINDS  # the kinds the scene has (``LIGHT_KINDS_USED``)
    compensated: bool = True
    light_list: bool = False  # per-work-item light lists (tiled / clustered culling)
    position_split: bool = False  # positions as high + low parts (brute force, float32)
    light_spread: bool = False  # spread fields in light_spread (the shared-cut shade pass)
    light_mixture: bool = False  # windows as mixtures, from light_mixture (windowed, ditto)

    @property
    def dtype(self):
        return np.float64 if self.precision == "float64" else np.float32

    @property
    def kinds_mask(self) -> int:
        """Bit ``k`` set for kind code ``k`` (``kernels/lights.h`` HAS_KIND)."""
        return sum(1 << LIGHT_KINDS.index(k) for k in self.light_kinds)

    def options(self) -> tuple[str, ...]:
        opts = [
            f"-DVEC={self.vec}",
            f"-DREAL_DOUBLE={int(self.precision == 'float64')}",
            f"-DATTENUATION={ATTENUATION_CODES[self.attenuation]}",
            f"-DSPECULAR={SPECULAR_CODES[self.specular]}",
            f"-DSPEC_POWER={SPEC_POWER_CODES[self.spec_power]}",
            f"-DLIGHT_KINDS_USED={self.kinds_mask}",
            f"-DSUM_COMPENSATED={int(self.compensated)}",
            f"-DLIGHT_LIST={int(self.light_list)}",
        ]
        if not self.compensated:
            opts.append(f"-DSUM_BLOCK={NAIVE_SUM_BLOCK}")  # one running sum: truly naive
        if self.spec_power == "constant":
            opts.append(f"-DSHININESS={self.shininess}")
        if self.spec_power == "table":
            opts.append(f"-DSHININESS_COUNT={len(self.shininess_table)}")
            opts += [f"-DSHININESS_{k}={c}" for k, c in enumerate(self.shininess_table)]
        if self.spec_power == "binary":
            opts.append(f"-DSHININESS_BITS={self.shininess_bits}")
        if self.shininess_fraction != "none":
            opts.append(f"-DSHININESS_FRACTION={SHININESS_FRACTION_CODES[self.shininess_fraction]}")
        if self.position_split:
            opts.append("-DPOSITION_SPLIT=1")
        if self.light_spread:
            opts.append("-DLIGHT_SPREAD=1")
        if self.light_mixture:
            opts.append("-DLIGHT_MIXTURE=1")
        if self.precision == "float32":
            opts.append("-cl-denorms-are-zero")
        return tuple(opts)

    def describe(self) -> str:
        """Short human-readable name, e.g. ``float32 blinn-phong s=32 point``."""
        table = ",".join(map(str, self.shininess_table))
        power = {
            "constant": f"s={self.shininess}",
            "binary": f"s<2^{self.shininess_bits}",
            "table": f"s in {{{table}}}",
            "exp2_log2": "s:exp2/log2",
            "pow": "s:pow",
        }[self.spec_power]
        if self.shininess_fraction != "none":
            power += {"half": "+1/2", "any": "+f"}[self.shininess_fraction]
        short = {"directional": "dir"}
        kinds = "+".join(short.get(k, k) for k in LIGHT_KINDS if k in self.light_kinds)
        spec = self.specular if self.specular == "none" else f"{self.specular} {power}"
        split = " split" if self.position_split else ""
        return f"{self.precision}{split} {self.attenuation} {spec} {kinds}"


def shininess_fraction(shininess: np.ndarray) -> str:
    """How the fractional parts of ``shininess`` are raised to (``SHININESS_FRACTION_CODES``).

    >>> shininess_fraction(np.array([4.0, 12.5])), shininess_fraction(np.array([37.3]))
    ('half', 'any')
    """
    fraction = shininess - np.floor(shininess)
    if not np.any(fraction > 0):
        return "none"
    return "half" if np.all((fraction == 0) | (fraction == 0.5)) else "any"


def fractional_workitems(gbuffer: GBuffer, materials: Materials, vec: int, dtype) -> float:
    """Share of the work-items (``vec`` consecutive pixels, row-major) that show a material
    whose shininess (in ``dtype``) has a fractional part: those pay for ``x^f``."""
    s = materials.shininess.astype(dtype)
    fractional = np.r_[s != np.floor(s), False]  # id -1 (background): last entry
    ids = gbuffer.material_id.reshape(-1)
    pad = -ids.size % vec
    lanes = fractional[np.r_[ids, np.full(pad, -1)]].reshape(-1, vec)
    return float(lanes.any(axis=1).mean()) if lanes.size else 0.0


def used_materials(gbuffer: GBuffer) -> np.ndarray:
    """Sorted material ids that some pixel shows."""
    ids = gbuffer.material_id.reshape(-1)
    if ids.size and ids.max() < 1 << 16:  # (a count: 10x faster than np.unique's sort)
        return np.flatnonzero(np.bincount(ids + 1)[1:]).astype(ids.dtype)
    ids = np.unique(ids)
    return ids[ids >= 0]


def kernel_config(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    precision: str,
    specular: str,
    specialize: bool = True,
    compensated: bool = True,
) -> KernelConfig:
    """The kernel build for this scene (``specialize=False``: the general build)."""
    vec = FLOAT32_VEC if precision == "float32" else FLOAT64_VEC
    general = KernelConfig(
        precision=precision,
        vec=vec,
        attenuation=lights.attenuation,
        specular=specular,
        compensated=compensated,
    )
    if not specialize:
        return general
    used = used_materials(gbuffer)
    spec_colour = materials.specular[used]
    if specular != "none" and (used.size == 0 or not np.any(spec_colour > 0)):
        specular = "none"  # no pixel has a specular colour: no specular code
    # as the kernel sees them: rounded to its precision (4 - 1e-9 is 4 in float32)
    s = materials.shininess[used].astype(general.dtype).astype(np.float64)
    whole = np.floor(s)  # s = whole + fraction, x^s = x^whole · x^fraction
    distinct = tuple(int(v) for v in np.unique(whole))
    spec_power, constant, table, bits, fraction = "exp2_log2", 0, (), 0, "none"
    if specular == "none" or used.size == 0:
        spec_power = "pow"  # unused
    elif max(distinct) <= MAX_SQUARING_SHININESS and (
        shininess_fraction(s) != "any"
        or fractional_workitems(gbuffer, materials, vec, general.dtype) <= MAX_FRACTIONAL_SHARE
    ):
        fraction = shininess_fraction(s)
        if len(distinct) == 1:
            spec_power, constant = "constant", distinct[0]
        elif len(distinct) <= MAX_TABLE:
            spec_power, table = "table", distinct
        else:
            spec_power, bits = "binary", max(distinct).bit_length()
    present = np.unique(lights.kind)
    return KernelConfig(
        precision=precision,
        vec=vec,
        attenuation=lights.attenuation,
        specular=specular,
        spec_power=spec_power,
        shininess=constant,
        shininess_table=table,
        shininess_bits=bits,
        shininess_fraction=fraction,
        light_kinds=tuple(LIGHT_KINDS[k] for k in present),
        compensated=compensated,
    )


#: Split positions (``POSITION_SPLIT``) where rounding the eye-relative positions to
#: float32 is predicted to cost more than this relative error (:func:`rounding_error`).
SPLIT_THRESHOLD = 1e-6
#: Samples of :func:`rounding_error`: point lights, and foreground pixels they are near.
SPLIT_SAMPLE_LIGHTS, SPLIT_SAMPLE_PIXELS = 256, 2048


def rounding_error(gbuffer: GBuffer, lights: Lights) -> float:
    """Predicted relative error from rounding eye-relative positions to float32.

    A coordinate ``c`` rounds by up to ``2^-24·|c|``, so ``p − x`` for a light at distance
    ``d`` from a shaded point moves by about ``2^-24·R / d`` of itself (R: the largest
    eye-relative coordinate of the shaded points), and with it ``L``, ``N·L`` and ``1/d²``.
    The prediction is ``2^-24·R / d_near``, with ``d_near`` the 10th percentile of the
    distance from a strided sample of point lights to the nearest of a strided sample of
    foreground pixels, and R taken over that sample (``SPLIT_SAMPLE_*``). 0 with no point
    lights or no foreground.
    """
    fg = np.flatnonzero(gbuffer.material_id.reshape(-1) >= 0)
    pos = lights.position[:, :3][lights.is_point]
    if fg.size == 0 or pos.shape[0] == 0:
        return 0.0
    fg = fg[:: -(-fg.size // SPLIT_SAMPLE_PIXELS)]
    x = gbuffer.position.reshape(-1, 3)[fg].astype(np.float64) - gbuffer.eye
    p = pos[:: -(-pos.shape[0] // SPLIT_SAMPLE_LIGHTS)] - gbuffer.eye
    # |p - x|² = |p|² + |x|² - 2 p·x: cancellation ~1e-16·R², far below d_near² here
    d2 = np.sum(p * p, axis=1)[:, None] + np.sum(x * x, axis=1) - 2.0 * (p @ x.T)
    d_near = float(np.sqrt(max(np.percentile(d2.min(axis=1), 10), 0.0)))
    eps = float(np.finfo(np.float32).eps) / 2
    return eps * float(np.abs(x).max()) / d_near if d_near > 0 else float("inf")


def needs_position_split(gbuffer: GBuffer, lights: Lights, precision: str) -> bool:
    """Whether a brute-force build for this scene splits positions into high + low parts:
    float32 kernels whose :func:`rounding_error` exceeds ``SPLIT_THRESHOLD``."""
    return precision == "float32" and rounding_error(gbuffer, lights) > SPLIT_THRESHOLD


def with_position_split(cfg: KernelConfig, gbuffer: GBuffer, lights: Lights) -> KernelConfig:
    """``cfg`` splitting positions if this scene needs it (the brute-force kernel's
    specialized builds: ``methods/brute.py`` and the light-list methods)."""
    split = needs_position_split(gbuffer, lights, cfg.precision)
    return dataclasses.replace(cfg, position_split=split) if split else cfg
