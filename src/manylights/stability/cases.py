"""The stability cases: every degenerate-but-valid input of issue 6, as data.

:data:`CASES` lists them in table order; each is a :class:`~.scenes.Case` whose
``build(quick)`` returns the scene. ``known_bug`` maps variant-label patterns
(:func:`fnmatch.fnmatchcase`, e.g. ``"brute f32*"``) to the reported failure the case
shows there until it is fixed (the table shows those rows as FAIL, with the note).
"""

from __future__ import annotations

from . import cases_geometry as g
from . import cases_scale as s
from .scenes import Case

CASES: tuple[Case, ...] = (
    Case(
        "opposite-view-exact",
        "view",
        "L = −V exactly (axis-aligned), N·L > 0",
        g.opposite_view_exact,
    ),
    Case(
        "opposite-view-rounded",
        "view",
        "L = −V to float64 rounding, general position",
        g.opposite_view_rounded,
    ),
    Case("grazing-1e-3", "view", "N·L = 1e-3, tilted normal", g.grazing_1e3),
    Case("grazing-1e-7", "view", "N·L = 1e-7 (→ 0⁺)", g.grazing_1e7),
    Case("grazing-zero", "view", "N·L = 0 exactly", g.grazing_zero),
    Case("pixel-at-eye", "view", "x = eye (V undefined)", g.pixel_at_eye),
    *(
        Case(f"light-on-point-{att}", "distance", f"d = 0, attenuation {att}", g.on_point(att))
        for att in ("none", "inverse_square", "windowed")
    ),
    *(
        Case(
            f"light-near-point-{att}",
            "distance",
            f"d = 1e-5 < d_min, eye 0.01 away, {att}",
            g.near_point(att),
        )
        for att in ("none", "inverse_square", "windowed")
    ),
    Case("light-near-far-from-eye", "distance", "d = 1e-3, |x − eye| = 4", g.near_far_from_eye),
    Case("light-unresolvable", "distance", "d = 1e-8, |x − eye| = 4", g.unresolvable),
    Case("windowed-edge", "distance", "windowed light at d = r(1 − 1e-6)", g.windowed_edge),
    *(
        Case(f"shininess-{name}", "shininess", f"s = {name}", g.shininess(values))
        for name, values in (
            ("0", [0.0]),
            ("1", [1.0]),
            ("8.5", [8.5]),
            ("1023", [1023.0]),
            ("1024", [1024.0]),
            ("1e4", [1e4]),
            ("mixed", [0.0, 1.0, 8.5, 64.0, 1e4]),
        )
    ),
    Case("normal-1e-20", "normals", "|N| = 1e-20 (float32 input)", g.normal_scaled(1e-20)),
    Case("normal-1e20", "normals", "|N| = 1e20 (float32 input)", g.normal_scaled(1e20)),
    Case(
        "normal-1e-300", "normals", "|N| = 1e-300 (float64 input)", g.normal_scaled(1e-300, float)
    ),
    Case("normal-zero", "normals", "|N| = 0: unlit, ambient only", g.normal_zero),
    Case(
        "offset-1e6-float64",
        "coordinates",
        "scene 1e6 from the origin, float64 G-buffer",
        g.offset_1e6(float),
    ),
    Case(
        "offset-1e6-float32",
        "coordinates",
        "scene 1e6 from the origin, float32 G-buffer",
        g.offset_1e6("float32"),
    ),
    Case(
        "million-lights",
        "summation",
        "1e6 lights of intensity ~1e-6 (quick: 1e5)",
        s.million_lights,
        known_bug={
            f"{m} f32 ε=*": "epsilon is per light: each of these lights adds less than "
            "epsilon = 1e-6, so all are culled and the image is black (the stated "
            "error_bound, epsilon × lights dropped, holds but exceeds the image); "
            "issue 11 item 17, issue 15"
            for m in ("tiled", "clustered")
        },
    ),
    Case("dynamic-range-1e8", "summation", "intensities 1e4 and 1e-4 mixed", s.dynamic_range),
    Case(
        "all-background",
        "image",
        "every pixel background (windowed lights)",
        s.all_background,
    ),
    Case("single-pixel", "image", "1 × 1 image", s.single_pixel),
    Case("one-light", "image", "a single light", s.one_light),
    Case(
        "no-lights",
        "image",
        "empty light set: ambient only",
        s.no_lights,
        known_bug={
            f"{m} f32*": "an empty light set is valid (ambient only) but the light-tree "
            "methods refuse it ('a light tree needs at least one light'); issue 15"
            for m in ("lightcuts", "stochastic")
        },
    ),
    Case(
        "tiled-image",
        "image",
        "several tiles and launches (quick: patched tile size)",
        s.tiled_image,
    ),
    Case(
        "denormal-inputs",
        "denormals",
        "float32-denormal colours, intensities, normals",
        g.denormal_inputs,
    ),
    Case("denormal-results", "denormals", "every light ~1e-40: denormal image", g.denormal_results),
    Case(
        "d-min-underflow",
        "range",
        "d_min = 1e-200 and a light on a pixel",
        s.dmin_underflow,
    ),
    Case(
        "overflow-intensity",
        "range",
        "a light of intensity 1e39",
        s.overflow_intensity,
    ),
    Case(
        "overflow-position",
        "range",
        "a point light at z = 1e39",
        s.overflow_position,
    ),
    Case(
        "overflow-background",
        "range",
        "background colour 1e39",
        s.overflow_background,
    ),
)


def get(name: str) -> Case:
    """The case called ``name``; ``ValueError`` listing the valid names otherwise."""
    for case in CASES:
        if case.name == name:
            return case
    raise ValueError(
        f"unknown stability case {name!r}; expected one of {', '.join(c.name for c in CASES)}"
    )
