"""Float32 summation error against light count: naive, compensated and float64.

For each light count ``n`` (1e2 … 1e6) the scene is :func:`~.cases_scale.tiny_lights_scene`
(32 pixels, ``n`` inverse-square lights of intensity ~1e-6). Truth is the float64 kernel
(compensated), itself checked against the float64 NumPy reference on 4 pixels. Plotted:
rel-RMSE (:func:`manylights.metrics.rel_rmse`) of the float32 naive
(``compensated=False``) and compensated (default) kernels, and of the float64 naive
kernel, against that truth.
"""

from __future__ import annotations

import numpy as np

from .. import reference, shading
from ..metrics import rel_rmse
from ..pixels import foreground_index, select_pixels
from .cases_scale import tiny_lights_scene

#: Light counts of the chart (``--quick`` stops at 1e5).
COUNTS: tuple[int, ...] = (100, 1_000, 10_000, 100_000, 1_000_000)
#: Errors of exactly 0 are drawn at this value on the log axis.
PLOT_FLOOR = 1e-17


def summation_errors(counts: tuple[int, ...] = COUNTS, seed: int = 5) -> dict:
    """Rel-RMSE per light count for each summation; see the module docstring.

    Returns
    -------
    dict
        ``counts``, ``float32_naive``, ``float32_compensated``, ``float64_naive`` (lists,
        one value per count) and ``truth_vs_reference`` (the float64 kernel's rel-RMSE
        against the reference on 4 pixels, per count).
    """
    out: dict[str, list] = {
        "counts": list(counts),
        "float32_naive": [],
        "float32_compensated": [],
        "float64_naive": [],
        "truth_vs_reference": [],
    }
    for n in counts:
        s = tiny_lights_scene(n, np.random.default_rng(seed))
        args = (s.gbuffer, s.lights, s.materials)
        truth = shading.shade(*args, precision="float64")
        few = select_pixels(s.gbuffer, foreground_index(s.gbuffer)[:4])
        ref = reference.shade(few, s.lights, s.materials)
        out["truth_vs_reference"].append(rel_rmse(truth.reshape(-1, 3)[:4], ref[0]))
        out["float32_naive"].append(rel_rmse(shading.shade(*args, compensated=False), truth))
        out["float32_compensated"].append(rel_rmse(shading.shade(*args), truth))
        naive64 = shading.shade(*args, precision="float64", compensated=False)
        out["float64_naive"].append(rel_rmse(naive64, truth))
    return out


def plot_summation(data: dict, path) -> None:
    """Write the log-log chart of :func:`summation_errors` to ``path`` (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.files import atomic_write

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    n = np.asarray(data["counts"], float)
    for key, label, style in (
        ("float32_naive", "float32 naive (compensated=False)", "o-"),
        ("float32_compensated", "float32 compensated (default)", "s-"),
        ("float64_naive", "float64 naive", "^-"),
    ):
        y = np.maximum(np.asarray(data[key], float), PLOT_FLOOR)
        ax.loglog(n, y, style, label=label)
    ax.axhline(2.0**-24, color="grey", lw=0.8, ls=":", label="float32 unit roundoff 2^-24")
    ax.set_xlabel("lights per pixel")
    ax.set_ylabel("rel-RMSE vs float64 kernel (32 pixels)")
    ax.set_title("Summation error against light count")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)
