"""One benchmark group (scene, resolution, placement, light count) and its run records."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scenes import BenchScene


@dataclass
class Group:
    """A scene with one light set, and the float64 reference at ``pixels``."""

    scene: BenchScene
    placement: str
    lights: object
    pixels: np.ndarray  # flat indices the reference was evaluated at
    truth: np.ndarray  # (k, 3) float64
    subset: bool

    @property
    def base(self) -> dict:
        h, w = self.scene.gbuffer.shape
        return {
            "scene": self.scene.name,
            "placement": self.placement,
            "width": w,
            "height": h,
            "n_lights": len(self.lights),
            "n_foreground": int(self.scene.foreground.size),
        }

    def run_id(self, key: str) -> str:
        """``scene/WxH/placement/n_lights/key``: a run's id in ``results.json``."""
        b = self.base
        return f"{b['scene']}/{b['width']}x{b['height']}/{b['placement']}/{b['n_lights']}/{key}"

    def record(self, key: str, impl: str, method: str, label: str, **fields) -> dict:
        """A run record of this group with every field at its "skipped, nothing measured"
        value, then ``fields``."""
        return {
            **self.base,
            "id": self.run_id(key),
            "key": key,
            "impl": impl,
            "method": method,
            "label": label,
            "precision": None,
            "specialize": None,
            "setting": {},
            "exact": True,
            "status": "skipped",
            "reason": None,
            "kernel": None,
            "timing": None,
            "accuracy": None,
            "pixel_lights_per_s": None,
            "speedup_vs_brute": None,
            "model_check": None,
            "flops_per_eval": None,
            "gflops": None,
            "fraction_of_peak": None,
            **fields,
        }
