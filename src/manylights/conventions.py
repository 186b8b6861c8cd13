"""The lighting convention: the one contract every implementation checks against.

Both the OpenCL kernels (``kernels/terms.h``) and the NumPy reference
(:mod:`manylights.reference`) cite this module; the README repeats it.

The model (the final model of the lecture notes, Gleicher 2007, with the
clamps every real implementation needs)::

    color = Ca ⊙ A + Σ_i I_i · C_i · att_i · ( Cd · max(0, N·L_i)
                                             + [N·L_i > 0] · Cs · max(0, N·H_i)^s )

Symbols
-------
x        shaded point (G-buffer position), world space.
N        ``normalize(normal)``. A normal of exactly zero length is *unlit*: it
         receives the ambient term only (documented limit, both implementations).
         In G-buffers read from other renderers' files (``GBuffer.from_exr``) a pixel
         whose position and normal are both all zero is background (their empty pixel).
V        ``normalize(eye − x)``.
L_i      point light (``w = 1``): ``normalize(p_i − x)``, with ``d = |p_i − x|``;
         directional light (``w = 0``): ``normalize(p_i.xyz)``; xyz points *towards*
         the light. A point light exactly at the shaded point (``d = 0``) has no
         direction and adds nothing.
H_i      ``normalize(L_i + V)``; the specular term is 0 where ``|L_i + V| = 0``.
specular ``"blinn-phong"``: ``max(0, N·H)^s``; ``"phong"``: ``max(0, R·V)^s`` with
         ``R = 2(N·L)N − L``; both gated by ``[N·L > 0]``. ``pow(0, 0) = 1``.
att_i    ``"none"``: 1; ``"inverse_square"``: ``1 / max(d², d_min²)``;
         ``"windowed"``: ``clamp(1 − (d/r)⁴, 0, 1)² / max(d², d_min²)`` (finite
         support, Karis 2013); always 1 for directional lights.
A        ``ambient_light`` (RGB), ``Ca, Cd, Cs, s`` the pixel's material.
         Background pixels (``material_id < 0``) get ``background`` unchanged.

Numerics shared by both implementations
---------------------------------------
* Positions and point-light positions are taken relative to the eye in float64
  on the host before anything is rounded to float32, so a scene far from the
  origin loses nothing to cancellation in ``p − x`` (the eye is near the scene).
* Normals are normalized on the host in float64 (lengths 1e-20 or 1e20 are fine).
* ``d_min²`` is floored at the smallest normal number of the working precision
  (``d_min`` ≳ 1.1e-19 in float32, 1.5e-154 in float64), so ``1 / max(d², d_min²)``
  stays finite at ``d = 0``.
* float32 kernels refuse (``ValueError``) inputs beyond float32's range (±3.4e38) rather
  than rounding them to infinity; ``precision="float64"`` takes them.
* float32 kernels flush denormal results to zero (``-cl-denorms-are-zero``): an absolute
  error below 1.2e-38 per term.
"""

from __future__ import annotations

ATTENUATIONS: tuple[str, ...] = ("none", "inverse_square", "windowed")
#: Light kinds; a light's kind code is its index here (``Lights.kind``, ``layout.h``).
LIGHT_KINDS: tuple[str, ...] = ("point", "directional")
SPECULARS: tuple[str, ...] = ("blinn-phong", "phong", "none")
PRECISIONS: tuple[str, ...] = ("float32", "float64")

#: Kernel-side integer codes (``-D`` values); ``device/layout.py`` checks they match.
ATTENUATION_CODES: dict[str, int] = {"none": 0, "inverse_square": 1, "windowed": 2}
SPECULAR_CODES: dict[str, int] = {"none": 0, "blinn-phong": 1, "phong": 2}


def check_choice(name: str, value: object, valid: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``valid``, else raise a ``ValueError`` naming both."""
    if not isinstance(value, str) or value not in valid:
        raise ValueError(f"{name}={value!r} is not valid; expected one of {', '.join(valid)}")
    return value
