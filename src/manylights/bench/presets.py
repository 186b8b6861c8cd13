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
#: 1e5 and 1e6 lights for brute force, lightcuts, stochastic and auto (float32), within
#: 5 min on 2 cores. auto runs first in each group, once: its call is a user's first call
#: on a new light set (tree build and choice included; last in a scene's first group, so
#: that the others compile its kernels). Every other setting is called
#: once, and once more only when that call compiled a kernel or built a light tree
#: (``warmup="if_built"``); brute force is predicted where over budget, other settings
#: predicted over 30 s from two pilots (fixed + per-pixel cost) are skipped. The truth is
#: float64 brute force on a seeded sample of up to 1024 pixels within 8 s (~500 at 1e6
#: lights on the glossy family), checked against the NumPy reference at 8 of them.
MANY = {
    "scenes": ("clusters", "vpl", "glossy"),
    "resolutions": ((1920, 1080),),
    "lights": (10**4, 10**5, 10**6),
    "methods": ("brute", "lightcuts", "stochastic", "auto"),
    # lightcuts: its default. The earlier best shared-cut setting ("criterion=walter
    # cut_block=4 error_threshold=0.02 estimate=representative") was slower than it in
    # all 24 groups of three runs (2026-12-15 and -22) and 2-5x less accurate in all but
    # two (there the default's rel-RMSE, 3-4 %, came from a few outlier pixels of a
    # 770-pixel sample); it cost ~20 % of the preset. The per-tile, bounded and Hoeffding ones
    # cost 20-250 s a frame at 1e6 here, or stop at max_cut on 36-85 % of pixels at
    # 1e4-1e5 (issue 12's closing note).
    "only": (
        "brute/*",
        "stochastic/*",
        "auto/*",
        "lightcuts/float32/error_threshold=0.03",
    ),
    "precisions": ("float32",),
    "kernels": ("specialized",),
    "budget_s": 30.0,
    "min_time_s": 0.0,
    "max_repeats": 1,
    "max_subset": 1024,
    "min_subset": 64,
    "full_reference_s": 0.0,
    "reference": "float64-kernel",
    "reference_check": 8,  # NumPy at 8 px of 1e6 lights: ~1.2 s
    "reference_budget_s": 8.0,
    "warmup": "if_built",
    "peak_s": 0.15,
}
PRESETS = {"quick": QUICK, "many": MANY}
