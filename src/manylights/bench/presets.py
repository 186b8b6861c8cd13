"""The sweep's presets: ``--quick`` (CI) and ``--preset many`` (issue 12's scene families)."""

from __future__ import annotations

QUICK = {
    "scenes": ("demo", "random"),
    "resolutions": ((160, 120),),
    "lights": (1, 1000, 10**4, 10**5),  # 1e5: where the approximations pay
    "placements": ("uniform",),
    "kernels": ("specialized", "general"),
    # every method in float32 (a key without a setting part too: "stochastic/float32")
    "only": ("*/float32", "*/float32/*", "brute/float64/specialized"),
    "max_settings": 1,
    "budget_s": 3.0,
    "min_time_s": 0.05,
    "max_repeats": 3,
    "max_subset": 512,
    "min_subset": 32,  # so the reference fits the budget at 1e5 lights
    "full_reference_s": 3.0,  # full-image truth (and error maps) at 1,000 lights
    "peak_s": 0.15,
    "vtk_resolutions": ((160, 120),),
}

#: ``--preset many``: families 1, 3 and 5 (clusters, vpl, glossy) at 1920x1080 with 1e4,
#: 1e5 and 1e6 lights for brute force, lightcuts, stochastic and auto (float32): one
#: warm-up (which builds the light tree and the kernels: ``first_call_s``) and one timed
#: call per setting, brute force predicted where over budget, the reference on a seeded
#: sample of at most 1024 pixels within 8 s. About 5 min on 2 cores when the approximate
#: methods take a few seconds per frame (their settings predicted over 20 s are skipped).
MANY = {
    "scenes": ("clusters", "vpl", "glossy"),
    "resolutions": ((1920, 1080),),
    "lights": (10**4, 10**5, 10**6),
    "methods": ("brute", "lightcuts", "stochastic", "auto"),
    "precisions": ("float32",),
    "kernels": ("specialized",),
    "budget_s": 20.0,
    "min_time_s": 0.0,
    "max_repeats": 1,
    "max_subset": 1024,
    "min_subset": 64,
    "full_reference_s": 0.0,
    "reference_budget_s": 8.0,
    "peak_s": 0.15,
}
PRESETS = {"quick": QUICK, "many": MANY}
