"""Which method refuses which input, and why: the refusals the stability verdicts accept.

A ``ValueError`` is a pass ("refused") only when one of :data:`RULES` says this variant
refuses this scene: the rule names the exception type, a pattern its message must match
(the argument's name, so a different error from the same call is not mistaken for it)
and the documented reason. Any other exception is a FAIL, and so is a listed refusal
that does not happen (the method returned an image): the list must stay true.

The rules are predicates on the scene (and, for fp64, the device), computed here in
float64 NumPy independently of the code that raises, so they apply to inputs beyond
:data:`~.cases.CASES` too (``tests/test_properties.py`` uses them on random scenes).
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scenes import Scene

FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class Refusal:
    """One documented refusal: variants (fnmatch on the label), when, what and why.

    ``when(scene, label)`` returns the regular expression the message must match (built
    from the offending argument's name) or ``None`` when the rule does not apply.
    """

    name: str
    variants: tuple[str, ...]
    when: Callable[[Scene, str], str | None]
    exception: type[Exception]
    why: str

    def applies(self, scene: Scene, label: str) -> str | None:
        if not any(fnmatch.fnmatchcase(label, p) for p in self.variants):
            return None
        return self.when(scene, label)


def _beyond_float32(scene: Scene, label: str) -> str | None:
    """The arguments holding a value float32 cannot represent (after the host's float64
    preparation: eye-relative positions), as one alternation. Light radiance ``I·C`` and
    ambient ``Ca·A`` beyond float32 are not refused: they are scaled by a power of two
    (issue 11, methods/radiance_range.py); see :func:`_result_beyond_float32`."""
    gb, lights = scene.gbuffer, scene.lights
    names = []
    background = np.asarray(scene.options.get("background", (0, 0, 0)), np.float64)
    if np.any(np.abs(background) > FLOAT32_MAX):
        names.append("background")
    fg = gb.material_id >= 0
    if np.any(np.abs(gb.position[fg].astype(np.float64) - gb.eye) > FLOAT32_MAX):
        names.append(r"gbuffer\.position")
    xyz = np.where(lights.is_point[:, None], lights.position[:, :3] - gb.eye, 0.0)
    if np.any(np.abs(xyz) > FLOAT32_MAX):
        names.append("lights")
    if not names:
        return None
    return rf"^({'|'.join(names)})\b[^:]* has values up to \S+, beyond the float32 range"


def _result_beyond_float32(scene: Scene, label: str) -> str | None:
    """A foreground pixel whose true (float64 reference) value float32 cannot hold: the
    scaled run cannot be scaled back (methods/radiance_range.py). The reference is only
    computed when a crude bound of the sum (``Ca·A + n · max(I·C) · max(1, Cd + Cs) /
    d_min²``) exceeds the range."""
    from .. import reference

    gb, lights, mats = scene.gbuffer, scene.lights, scene.materials
    if _beyond_float32(scene, label) is not None or not np.any(gb.material_id >= 0):
        return None  # (refused before any kernel runs)
    ambient = np.asarray(scene.options.get("ambient_light", (0, 0, 0)), np.float64)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        light = len(lights) * np.max(lights.radiance, initial=0.0)
        if lights.attenuation != "none":
            light = light / np.float64(lights.d_min) ** 2  # (inf when d_min² underflows)
        lobe = max(1.0, float(np.max(mats.diffuse + mats.specular)))
        bound = float(np.max(mats.ambient * ambient)) + float(light) * lobe
    if bound <= FLOAT32_MAX:
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        truth = reference.shade(gb, lights, mats, **scene.options)
    if not np.any(np.abs(truth[gb.material_id >= 0]) > FLOAT32_MAX):
        return None
    return (
        r"^the result at pixel \(row \d+, column \d+\) channel \d is \S+, beyond the float32 range"
    )


def _no_falloff(scene: Scene, label: str) -> str | None:
    if scene.lights.attenuation != "none":
        return None
    return r"attenuation='none' lights reach every pixel"


def _no_epsilon(scene: Scene, label: str) -> str | None:
    if "ε=" in label or scene.lights.attenuation != "inverse_square":
        return None
    return r"attenuation='inverse_square' lights never reach zero: give epsilon="


def _no_fp64(scene: Scene, label: str) -> str | None:
    from ..device.runtime import get_context

    if get_context().has_fp64:
        return None
    return r"^precision='float64' needs fp64, which .* lacks"


RULES: tuple[Refusal, ...] = (
    Refusal(
        "beyond-float32",
        ("* f32*",),
        _beyond_float32,
        ValueError,
        "float32 kernels refuse values beyond ±3.4e38 rather than round them to inf "
        "(conventions.py); precision='float64' takes them",
    ),
    Refusal(
        "result-beyond-float32",
        ("* f32*",),
        _result_beyond_float32,
        ValueError,
        "a pixel's true value exceeds ±3.4e38: intensities scaled for the kernels cannot "
        "be scaled back in float32 (methods/radiance_range.py); precision='float64' takes it",
    ),
    Refusal(
        "no-fp64",
        ("* f64*",),
        _no_fp64,
        ValueError,
        "the device has no fp64 (runtime.DeviceContext.has_fp64)",
    ),
    Refusal(
        "culling-needs-falloff",
        ("tiled *", "clustered *"),
        _no_falloff,
        ValueError,
        "attenuation='none' never falls off: no light can be culled (methods/light_lists.py)",
    ),
    Refusal(
        "culling-needs-epsilon",
        ("tiled *", "clustered *"),
        _no_epsilon,
        ValueError,
        "inverse-square lights never reach zero: the culling error (epsilon) is the "
        "user's choice, not a default (methods/light_lists.py)",
    ),
)


def expected(scene: Scene, label: str) -> list[tuple[Refusal, str]]:
    """Every rule that says variant ``label`` refuses ``scene``, with its message pattern."""
    out = []
    for rule in RULES:
        pattern = rule.applies(scene, label)
        if pattern is not None:
            out.append((rule, pattern))
    return out


def accepted(exc: BaseException, rules: list[tuple[Refusal, str]]) -> Refusal | None:
    """The rule among ``rules`` that ``exc`` is (type and message), else ``None``."""
    for rule, pattern in rules:
        if isinstance(exc, rule.exception) and re.search(pattern, str(exc)):
            return rule
    return None
