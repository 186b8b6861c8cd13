"""What the benchmark runs: manylights' methods × precisions × kernels, and the peers.

manylights variants are generated from the method registry
(:func:`manylights.methods.names`), so a registered method shows up here without
changes; its settings are its ``"bench"`` presets (:func:`settings`; each dict is passed
to :func:`manylights.shade`, ``--quick`` keeps the first; a method without any runs its
defaults). The peers are the NumPy reference (the ground truth, run by the sweep itself),
Numba, the C OpenMP loop (runtime and compile-time shininess) and VTK forward rendering
(:mod:`.vtk_peer`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from fnmatch import fnmatch

import numpy as np

from .. import methods as registry
from ..device.kernel_config import kernel_config, used_materials
from ..pixels import select_pixels, window_mosaic
from ..records import Lights
from .scenes import BenchScene
from .timing import fixed_plus_linear, flops_per_eval

#: Edge of the pilot's windows (a multiple of every screen tile and shared-cut block).
PILOT_WINDOW = 16


def settings(method: str) -> list[dict]:
    """The ``shade()`` settings the benchmark runs for ``method``: its ``"bench"`` presets
    (:class:`manylights.methods.Preset`), or its defaults ``[{}]`` if it has none."""
    return [dict(p.options) for p in registry.get(method).presets_for("bench")] or [{}]


#: Peer names accepted by ``--methods`` (besides the registered method names).
PEERS: tuple[str, ...] = ("reference", "numba", "c", "vtk")
KERNELS: tuple[str, ...] = ("specialized", "general")

#: Foreground pixel-lights per second assumed before a setting's first measurement
#: (quiet machine, 320×240 × 256 lights; see benchmarks/README.md). Only used to decide
#: what fits the budget; later predictions use the rate measured in this run.
NOMINAL_RATES: dict[str, float] = {
    "reference": 7e6,
    "float64-kernel": 7e7,  # the truth's float64 brute force at 1e6 lights (glossy: pow)
    "numba": 1.1e8,
    "c": 1.4e8,
    "c-constant": 1.9e9,
    "float32/constant": 1.8e9,
    "float32/table": 1.0e9,
    "float32/binary": 5.6e8,
    "float32/exp2_log2": 5e8,
    "float32/pow": 1.7e8,
    "float32/general": 8.5e7,
}
#: float64 kernels relative to float32 (measured here: about a third).
FLOAT64_FACTOR = 1 / 3


@dataclass
class Runner:
    """One implementation/setting: ``call(scene, lights) -> (image, parts)``."""

    key: str
    impl: str  # "manylights", "numba", "c-omp"
    method: str
    precision: str
    specialize: bool | None
    label: str
    call: Callable[[BenchScene, Lights], tuple[np.ndarray, dict]]
    setting: dict = field(default_factory=dict)
    constant_shininess: bool = False
    #: JIT-compiled peers: one call on a one-pixel G-buffer compiles/builds them, so the
    #: compile is timed apart (``build_s``) and never mistaken for a sample.
    jit: bool = False

    def prepare(self, scene: BenchScene, lights: Lights) -> None:
        """Compile/build ahead of timing (a no-op unless ``jit``)."""
        if not self.jit:
            return
        import dataclasses

        tiny = select_pixels(scene.gbuffer, scene.foreground[:1])
        self.call(dataclasses.replace(scene, gbuffer=tiny, mesh_scene=None), lights)

    def pilot(self, scene: BenchScene, lights: Lights, step: int) -> dict:
        """Predicted time of one call on ``scene`` from two pilots in full-resolution 16x16
        windows (:func:`manylights.pixels.window_mosaic`: tiles and shared-cut blocks keep
        their size, where every ``step``-th row and column made a 16x16 block span 16·step
        pixels, and lightcuts' predictions came out 4-5x its time): about ``1/step²`` and
        a quarter of that of its pixels, each timed warm (called again when a call built
        a kernel or a light tree, :func:`built_something`), and
        :func:`.timing.fixed_plus_linear` through them evaluated at the foreground pixel
        count (one pilot scaled by the pixel ratio charged the per-call
        fixed costs once per pilot-sized piece: lightcuts came out ~3× its time).

        Returns ``{"pixels": [n1, n2], "seconds": [t1, t2], "fixed_s", "per_pixel_s",
        "predicted_s"}`` (foreground pixels and warm seconds of the two pilots).
        """
        import dataclasses
        import time

        h, w = scene.gbuffer.shape
        big = max(h * w // step**2, 1)
        points = []
        for pixels in (max(big // 4, PILOT_WINDOW**2), big):
            mosaic, _ = window_mosaic(scene.gbuffer, pixels, PILOT_WINDOW)
            small = dataclasses.replace(scene, gbuffer=mosaic, mesh_scene=None, camera=None)
            for _ in range(2):  # again if it built a kernel or the light tree
                t0 = time.perf_counter()
                _, parts = self.call(small, lights)
                seconds = time.perf_counter() - t0
                if not built_something(parts):
                    break
            points.append((int((mosaic.material_id >= 0).sum()), seconds))
        (n1, t1), (n2, t2) = points
        if n1 == n2 or min(n1, n2) == 0:  # one pilot (the frame is small): scale it
            fixed, per_pixel = 0.0, t2 / max(n2, 1)
        else:
            fixed, per_pixel = fixed_plus_linear(n1, t1, n2, t2)
        return {
            "pixels": [n1, n2],
            "seconds": [t1, t2],
            "fixed_s": fixed,
            "per_pixel_s": per_pixel,
            "predicted_s": fixed + per_pixel * int(scene.foreground.size),
        }

    @property
    def exact(self) -> bool:
        """A method registered as exact (brute force: every light for every pixel)."""
        return self.method in registry.REGISTRY and registry.get(self.method).exact

    def applies(self, scene: BenchScene) -> str | None:
        """``None`` if this runner can shade ``scene``, else why not."""
        if self.constant_shininess:
            s = np.unique(scene.materials.shininess[used_materials(scene.gbuffer)])
            if s.size != 1:
                return (
                    f"C constant-shininess build needs one shininess; the materials in "
                    f"use have {s.tolist()}"
                )
        return None

    def config(self, scene: BenchScene, lights: Lights):
        """The kernel build charged for flops (specialized build for the peers)."""
        return kernel_config(
            scene.gbuffer,
            lights,
            scene.materials,
            precision=self.precision,
            specular="blinn-phong",
            specialize=self.specialize is not False,
        )

    def flops(self, scene: BenchScene, lights: Lights) -> float:
        """Nominal flops per pixel-light (:func:`.timing.flops_per_eval`)."""
        return flops_per_eval(self.config(scene, lights), float(lights.is_point.mean()))

    def nominal_rate(self, scene: BenchScene, lights: Lights) -> float:
        """Assumed pixel-lights/s before a first measurement."""
        if self.impl != "manylights":
            return NOMINAL_RATES[
                "c-constant"
                if self.constant_shininess
                else {"c-omp": "c"}.get(self.impl, self.impl)
            ]
        power = self.config(scene, lights).spec_power if self.specialize else "general"
        rate = NOMINAL_RATES.get(f"float32/{power}", NOMINAL_RATES["float32/general"])
        return rate * (FLOAT64_FACTOR if self.precision == "float64" else 1.0)


def _manylights_call(method: str, precision: str, specialize: bool, setting: dict):
    from ..device.runtime import programs_built
    from ..shading import shade

    # (methods without a kernel build of their own refuse specialize=)
    build = {"specialize": specialize} if "specialize" in registry.get(method).options else {}

    def call(scene: BenchScene, lights: Lights):
        st: dict = {}
        programs = programs_built()
        img = shade(
            scene.gbuffer,
            lights,
            scene.materials,
            method=method,
            precision=precision,
            stats=st,
            **build,
            progress=False,
            **scene.shade_kwargs,
            **setting,
        )
        parts = {k: st[k] for k in ("kernel", "device", "build_s") if k in st}
        parts["programs_built"] = programs_built() - programs  # kernels compiled in it
        # brute: kernel launches; light-list methods: list build (cull_s) + shading
        parts["kernel_s"] = st["shade_s"] + st.get("cull_s", 0.0)
        for k in ("upload_s", "download_s"):
            if k in st:
                parts[k] = st[k]
        extra = {k: st[k] for k in METHOD_STATS if k in st}
        if isinstance(st.get("auto"), dict) and "chosen" in st["auto"]:
            chosen = st["auto"]["chosen"]
            extra["auto_chosen"] = {k: chosen.get(k) for k in ("method", "options")}
        if extra:
            parts["method_stats"] = extra
        return img, parts

    return call


#: Keys of an approximate method's ``stats`` copied into the run record.
METHOD_STATS = (
    "cull_s",
    "lists",
    "mean_lights_per_pixel",
    "max_list_length",
    "pixel_light_evaluations",
    "error_bound",
    # light trees (lightcuts, stochastic)
    "cut_mean",
    "cut_max",
    "unmet_fraction",
    "virtual_lights_mean",
    "max_cut",
    "tree_build_s",
    "tree_pack_s",
    "select_s",
)


def built_something(parts: dict, *, tree_counts: bool = True) -> bool:
    """Whether a call (its ``parts``) compiled a kernel (``programs_built``) or, if
    ``tree_counts``, built a light tree (``method_stats["tree_build_s"] > 0``): then it
    was a warm-up, not a sample."""
    tree_s = (parts.get("method_stats") or {}).get("tree_build_s") or 0.0
    return bool(parts.get("programs_built")) or (tree_counts and tree_s > 0)


def _peer_parts(st: dict) -> dict:
    """Peers' ``stats`` (``pack_s``, ``shade_s``) as timing parts: the loop is the kernel."""
    if "shade_s" not in st:
        return {}
    return {"kernel_s": st["shade_s"], "upload_s": st.get("pack_s", 0.0), "download_s": 0.0}


def _numba_call(scene: BenchScene, lights: Lights):
    from ..peers.numba_brute import shade_numba

    st: dict = {}
    img = shade_numba(scene.gbuffer, lights, scene.materials, stats=st, **scene.shade_kwargs)
    return img, _peer_parts(st)


def _c_call(constant: bool):
    def call(scene: BenchScene, lights: Lights):
        from ..peers.c_brute import shade_c

        s = None
        if constant:
            s = float(scene.materials.shininess[used_materials(scene.gbuffer)][0])
        st: dict = {}
        img = shade_c(
            scene.gbuffer,
            lights,
            scene.materials,
            constant_shininess=s,
            stats=st,
            **scene.shade_kwargs,
        )
        return img, _peer_parts(st)

    return call


def _setting_text(setting: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(setting.items()))


def build_runners(
    methods: tuple[str, ...],
    precisions: tuple[str, ...],
    kernels: tuple[str, ...],
    only: tuple[str, ...] | None = None,
    max_settings: int | None = None,
) -> tuple[list[Runner], list[dict]]:
    """Runners for the selected names, and ``{"name", "reason"}`` for peers left out.

    Parameters
    ----------
    methods : tuple of str
        Registered method names and :data:`PEERS` (``"reference"`` and ``"vtk"`` are run
        by the sweep itself and produce no runner here).
    precisions : tuple of {"float32", "float64"}
    kernels : tuple of {"specialized", "general"}
    only : tuple of str, optional
        ``fnmatch`` patterns over manylights runner keys (``method/precision[/kernel]
        [/setting]``, e.g. ``brute/float64/specialized``): keep only the matching ones.
    max_settings : int, optional
        Keep the first this many of each method's :func:`settings`.
    """
    names = registry.names()
    unknown = set(methods) - set(names) - set(PEERS)
    if unknown:
        raise ValueError(
            f"unknown --methods {sorted(unknown)}; expected names from "
            f"{', '.join((*names, *PEERS))}"
        )
    runners: list[Runner] = []
    left_out: list[dict] = []
    for method in (m for m in names if m in methods):
        # the specialized/general dimension is brute force's own; every other method runs
        # once per precision (light lists with their specialized build)
        method_kernels = kernels if method == "brute" else ("",) * ("specialized" in kernels)
        for precision in precisions:
            for kernel in method_kernels:
                spec = kernel != "general"
                for setting in settings(method)[:max_settings]:
                    extra = _setting_text(setting)
                    key = "/".join(filter(None, [method, precision, kernel, extra]))
                    if only is not None and not any(fnmatch(key, p) for p in only):
                        continue
                    label = " ".join(filter(None, ["manylights", method, precision, kernel, extra]))
                    runners.append(
                        Runner(
                            key,
                            "manylights",
                            method,
                            precision,
                            spec,
                            label,
                            _manylights_call(method, precision, spec, setting),
                            setting,
                        )
                    )
    if "numba" in methods:
        from ..peers import numba_brute

        if numba_brute.is_available():
            runners.append(
                Runner(
                    "numba",
                    "numba",
                    "brute",
                    "float32",
                    None,
                    "Numba parallel fastmath",
                    _numba_call,
                    jit=True,
                )
            )
        else:
            left_out.append({"name": "numba", "reason": numba_brute.INSTALL_HINT})
    if "c" in methods:
        from ..peers import c_brute

        if c_brute.is_available():
            runners.append(
                Runner(
                    "c-omp",
                    "c-omp",
                    "brute",
                    "float32",
                    None,
                    "C OpenMP (runtime shininess)",
                    _c_call(False),
                    jit=True,
                )
            )
            runners.append(
                Runner(
                    "c-omp-constant",
                    "c-omp",
                    "brute",
                    "float32",
                    None,
                    "C OpenMP (constant shininess)",
                    _c_call(True),
                    constant_shininess=True,
                    jit=True,
                )
            )
        else:
            left_out.append({"name": "c", "reason": c_brute.GCC_HINT})
    return runners, left_out
