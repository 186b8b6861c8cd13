"""The sweep: scenes × resolutions × placements × light counts × runners, within a budget.

Per group (scene, resolution, placement, light count) the float64 reference runs first:
on the full image when its predicted time fits ``min(budget_s, full_reference_s)``,
otherwise on a seeded random subset of foreground pixels (``k = budget_s × rate / n``
clamped to ``[min_subset, max_subset]``) shaded as a ``(1, k)`` G-buffer with the same eye.
Every runner then shades the full image; it is compared at the same pixels. A setting
whose predicted time for one call (foreground pixel-lights ÷ the rate measured for it in
this run, or the nominal rate before that) exceeds ``budget_s`` is skipped, with the
prediction as the recorded reason.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import methods as registry
from ..pixels import select_pixels
from . import accuracy, timing, truth, vtk_peer
from . import scenes as _scenes
from .groups import Group
from .presets import MANY, PRESETS, QUICK  # noqa: F401 (the presets live there)
from .runners import KERNELS, NOMINAL_RATES, PEERS, Runner, build_runners, built_something

#: The runner every ``speedup_vs_brute`` is relative to.
BASE_KEY = "brute/float32/specialized"

#: Coarsest pilot (every n-th row and column) an approximate method is timed on when its
#: rate's light-count scaling predicts it over budget: the step makes a brute-force-like
#: pilot cost ~budget / 4, clamped to this (at 16, 1e6-light trees at 1280x720 went
#: unmeasured on a 5,900 s prediction, stochastic from 1e3 lights on in ``--quick``).
MAX_PILOT_STEP = 64

#: :attr:`BenchConfig.warmup` values.
WARMUPS = ("always", "if_built")


@dataclass
class BenchConfig:
    """Everything a sweep depends on (written to ``results.json`` as ``config``)."""

    scenes: tuple[str, ...] = _scenes.SCENES
    resolutions: tuple[tuple[int, int], ...] = ((320, 240), (1280, 720), (1920, 1080))
    lights: tuple[int, ...] = (1, 10, 100, 1000, 10**4, 10**5, 10**6)
    #: ``None``: each scene's own default (:func:`.scenes.default_placement`).
    placements: tuple[str, ...] | None = None
    methods: tuple[str, ...] = field(default_factory=lambda: (*registry.names(), *PEERS))
    precisions: tuple[str, ...] = ("float32", "float64")
    kernels: tuple[str, ...] = KERNELS
    seed: int = 0
    budget_s: float = 60.0
    min_time_s: float = 1.0
    max_repeats: int = 10
    only: tuple[str, ...] | None = None  # fnmatch patterns over manylights runner keys
    max_settings: int | None = None  # first N of each method's bench settings
    max_subset: int = 4096
    min_subset: int = 64
    full_reference_s: float = 60.0
    peak_s: float = 0.5
    vtk_resolutions: tuple[tuple[int, int], ...] | None = None  # None: every resolution
    reference_budget_s: float | None = None  # the reference's budget (None: budget_s)
    #: ``"numpy"`` or ``"float64-kernel"`` (:mod:`.truth`): what shades a subset's truth
    reference: str = "numpy"
    reference_check: int = 8  # float64-kernel truth: pixels NumPy checks it at
    #: ``"always"``: a warm-up call before the timed ones; ``"if_built"``: the first call
    #: is a sample unless it compiled a kernel or built a light tree (auto's tree and
    #: choice are part of its sample, and it runs first in a group, a user's first call;
    #: last in a scene's first group, where the others compile its kernels)
    warmup: str = "always"
    preset: str = "default"

    def to_json(self) -> dict:
        d = asdict(self)
        d["resolutions"] = [f"{w}x{h}" for w, h in self.resolutions]
        if self.vtk_resolutions is not None:
            d["vtk_resolutions"] = [f"{w}x{h}" for w, h in self.vtk_resolutions]
        return d


class Sweep:
    """Run a :class:`BenchConfig`; ``runs`` collects one record per setting.

    ``heatmaps`` holds, per approximate method (or ``"brute"`` when none exists), the
    worst full-image setting: ``(rel_rmse, run id, label, (H, W) error image)``.
    """

    def __init__(
        self,
        cfg: BenchConfig,
        *,
        progress: bool = True,
        checkpoint: Callable[[], None] | None = None,
    ) -> None:
        self.cfg = cfg
        truth.check_engine(cfg.reference)
        if cfg.warmup not in WARMUPS:
            raise ValueError(f"warmup must be one of {WARMUPS}, not {cfg.warmup!r}")
        self.runners, self.left_out = build_runners(
            cfg.methods, cfg.precisions, cfg.kernels, cfg.only, cfg.max_settings
        )
        if cfg.warmup == "if_built":  # auto first: it meets each light set's tree unbuilt
            self.runners.sort(key=lambda r: r.method != "auto")
        self.runs: list[dict] = []
        self.scene_records: list[dict] = []
        self.notes: list[str] = []
        self.heatmaps: dict[str, tuple] = {}
        self.rates: dict[tuple[str, str], float] = {}
        self.prepared: set[str] = set()
        self.vtk = vtk_peer.VTKPeer(cfg)
        self.progress, self.checkpoint = progress, checkpoint
        self.peak: dict = {}

    def _n_steps(self) -> int:
        c = self.cfg
        per = len(self.runners) + 1 + ("vtk" in c.methods)
        n_placements = sum(len(self.placements(s)) for s in c.scenes)
        return n_placements * len(c.resolutions) * len(c.lights) * per

    def placements(self, scene_name: str) -> tuple[str, ...]:
        """The placements ``scene_name`` is swept with."""
        if self.cfg.placements is None:
            return (_scenes.default_placement(scene_name),)
        return self.cfg.placements

    def run(self) -> None:
        """Measure the FMA peak, then every group; checkpoints after each group."""
        from tqdm import tqdm

        self.peak = timing.fma_peak(self.cfg.peak_s)
        bar = tqdm(
            total=self._n_steps(), desc="bench", unit="run", disable=not self.progress, leave=False
        )
        try:
            for name in self.cfg.scenes:
                for res in self.cfg.resolutions:
                    bar.set_postfix_str(f"{name} {res[0]}x{res[1]} rasterizing")
                    scene = _scenes.make_scene(name, res, self.cfg.seed)
                    self.scene_records.append(
                        {
                            "scene": name,
                            "width": res[0],
                            "height": res[1],
                            "n_foreground": int(scene.foreground.size),
                            "raster_s": scene.raster_s,
                        }
                    )
                    for placement in self.placements(name):
                        for n in sorted(self.cfg.lights):
                            lights = _scenes.make_lights(placement, n, scene, self.cfg.seed)
                            self._group(scene, placement, lights, bar)
                            if self.checkpoint is not None:
                                self.checkpoint()
        finally:
            bar.close()

    # -- one group ------------------------------------------------------------------------
    def _group(self, scene, placement, lights, bar) -> None:
        bar.set_postfix_str(
            f"{scene.name} {scene.gbuffer.shape[1]}x{scene.gbuffer.shape[0]} "
            f"{placement} {len(lights)} lights: reference"
        )
        t0 = time.perf_counter()
        group = self._reference(scene, placement, lights)
        self.runs[-1]["sweep_s"] = time.perf_counter() - t0  # (with the NumPy check)
        bar.update(1)
        start = len(self.runs)
        runners = self.runners
        if self.cfg.warmup == "if_built" and not any(
            (r.key, scene.name) in self.rates for r in runners
        ):  # a scene's first group: auto last, its kernels then built (a tree: a few ms)
            runners = sorted(runners, key=lambda r: r.method == "auto")
        for runner in runners:
            bar.set_postfix_str(f"{scene.name} {len(lights)} lights: {runner.label}")
            t0 = time.perf_counter()
            self.runs.append(self._run(group, runner))
            self.runs[-1]["sweep_s"] = time.perf_counter() - t0  # pilots, calls, accuracy
            bar.update(1)
        if "vtk" in self.cfg.methods:
            self.runs.append(self._vtk(group))
            bar.update(1)
        base = next((r for r in self.runs[start:] if r.get("key") == BASE_KEY), None)
        base_s = None  # brute force's seconds per call: measured, else predicted
        if base is not None and base["status"] == "ok":
            base_s = base["timing"]["total_s"]["median"]
        elif base is not None:
            base_s = base.get("predicted_s")
        for r in self.runs[start - 1 :]:
            t = r.get("timing") or {}
            if base_s is not None and r["status"] == "ok" and t.get("total_s"):
                scope = t.get("pixels_timed", r["n_foreground"]) / max(r["n_foreground"], 1)
                r["speedup_vs_brute"] = base_s * scope / t["total_s"]["median"]
                r["speedup_predicted"] = base["status"] != "ok"

    def _rate(self, key: str, scene_name: str, nominal: float) -> tuple[float, str]:
        if (key, scene_name) in self.rates:
            return self.rates[key, scene_name], "measured"
        return nominal, "nominal"

    def _reference(self, scene, placement, lights) -> Group:
        cfg, n = self.cfg, len(lights)
        fg = scene.foreground
        nominal = NOMINAL_RATES["reference" if cfg.reference == "numpy" else cfg.reference]
        rate, _ = self._rate("reference", scene.name, nominal)
        budget = cfg.budget_s if cfg.reference_budget_s is None else cfg.reference_budget_s
        full = fg.size * n / rate <= min(budget, cfg.full_reference_s)
        k = fg.size if full else min(int(budget * rate / n), cfg.max_subset)
        engine, label = cfg.reference, "NumPy reference float64"
        if engine != "numpy":
            label = f"float64 brute force (checked against NumPy at {cfg.reference_check} px)"
        if k < cfg.min_subset:  # not even min_subset pixels fit: no ground truth here
            group = Group(scene, placement, lights, fg[:0], np.zeros((0, 3)), True)
            why = (
                f"over budget: {cfg.min_subset} pixels × {n} lights predicted "
                f"{cfg.min_subset * n / rate:,.0f} s > the reference's budget {budget:g} s; "
                "no accuracy for this group"
            )
            self.runs.append(
                group.record(
                    "reference", "reference", "brute", label, precision="float64", reason=why
                )
            )
            return group
        pixels = fg if full else accuracy.sample_pixels(fg, k, cfg.seed)
        gb = scene.gbuffer if full else select_pixels(scene.gbuffer, pixels)

        def call():
            return truth.shade_rows(engine, gb, scene, lights), {}

        img, m = timing.measure(
            call,
            min_time_s=cfg.min_time_s,
            budget_s=budget,
            max_repeats=cfg.max_repeats,
            warmup=False,
        )
        rows = img[fg] if full else img
        t = m.summary()
        t.update(scope="full" if full else "subset", pixels_timed=int(pixels.size))
        evals = pixels.size * n / t["kernel_s"]["median"]
        check = None
        if engine != "numpy":  # (NumPy's pixels alone where the kernel fails its check)
            pixels, rows, check = truth.verified(scene, lights, pixels, rows, cfg.reference_check)
        group = Group(scene, placement, lights, pixels, rows, not full)
        self.rates["reference", scene.name] = evals
        truth_acc = accuracy.compare(rows, rows, subset=not full, seed=cfg.seed)
        rec = group.record(
            "reference",
            "reference",
            "brute",
            label,
            precision="float64",
            status="ok",
            timing=t,
            pixel_lights_per_s=evals,
            accuracy={**truth_acc, "comparable": True, "note": "the ground truth itself"},
            truth_check=check,
        )
        if check is not None and not check["ok"]:
            self.notes.append(f"{rec['id']}: {check['note']}")
        self._throughput(
            rec,
            Runner("reference", "reference", "brute", "float64", None, "", None),
            scene,
            lights,
        )
        self.runs.append(rec)
        return group

    def _throughput(self, rec: dict, runner: Runner, scene, lights) -> None:
        """GFLOP/s and fraction of peak: pixel-light rate × nominal flops (an approximate
        method is charged for the evaluations it reports, ``pixel_light_evaluations``)."""
        rec["flops_per_eval"] = rec["gflops"] = rec["fraction_of_peak"] = None
        rate = rec.get("pixel_lights_per_s")
        evals = (rec.get("method_stats") or {}).get("pixel_light_evaluations")
        if not runner.exact and evals is not None and rec.get("timing"):
            rate = evals / rec["timing"]["kernel_s"]["median"]
        elif not runner.exact:
            return
        if rate is None:
            return
        flops = runner.flops(scene, lights)
        peak = self.peak.get(f"{runner.precision}_gflops") or self.peak.get("float32_gflops")
        rec["flops_per_eval"] = flops
        rec["gflops"] = rate * flops / 1e9
        rec["fraction_of_peak"] = rec["gflops"] / peak if peak else None

    def _run(self, group: Group, runner: Runner) -> dict:
        cfg, scene, lights = self.cfg, group.scene, group.lights
        rec = group.record(
            runner.key,
            runner.impl,
            runner.method,
            runner.label,
            precision=runner.precision,
            specialize=runner.specialize,
            setting=runner.setting,
            exact=runner.exact,
        )
        self._throughput(rec, runner, scene, lights)
        rec["reason"] = runner.applies(scene)
        if rec["reason"] is not None:
            return rec
        work = scene.foreground.size * len(lights)
        rate, source = self._rate(runner.key, scene.name, runner.nominal_rate(scene, lights))
        # warm-up + one call; one call where a first call is a sample unless it builds
        # and this setting has run on this scene (its kernels are built)
        calls = 1 if cfg.warmup == "if_built" and source == "measured" else 2
        predicted = calls * work / rate
        how = f"{work:.3g} pixel-lights each at {rate / 1e6:,.3g} M/s, {source}"
        if runner.method == "auto":  # auto bounds its own cost (methods/auto_cost.py):
            predicted = 0.0  # on a pilot it would choose for the pilot (brute force, small)
        if predicted > cfg.budget_s and not runner.exact:
            # an approximation need not scale with the light count: time it on a pilot
            # (the coarsest pilot still runs when the prediction is far over: an
            # approximation's cost per pixel need not grow with the light count at all)
            step = min(math.ceil(math.sqrt(4 * predicted / cfg.budget_s)), MAX_PILOT_STEP)
            if step > 1:
                try:
                    rec["pilot"] = runner.pilot(scene, lights, step)
                    predicted = calls * rec["pilot"]["predicted_s"]
                    how = (
                        f"pilots on 1/{step * step} and 1/{4 * step * step} of the frame in "
                        "16x16 windows, fixed + per-pixel cost fitted"
                    )
                except Exception:  # noqa: BLE001 - the full call will report it
                    pass
        if predicted > cfg.budget_s:
            rec["predicted_s"] = predicted / calls  # one call
            rec["reason"] = (
                f"over budget: {'warm-up + ' * (calls == 2)}one call predicted "
                f"{predicted:,.3g} s ({how}) "
                f"> --budget-s {cfg.budget_s:g}"
            )
            return rec
        try:
            build_s = None
            if runner.key not in self.prepared:
                t0 = time.perf_counter()
                runner.prepare(scene, lights)
                self.prepared.add(runner.key)
                build_s = time.perf_counter() - t0 if runner.jit else None
            warmup = True
            if cfg.warmup == "if_built":  # (auto's tree build is part of its sample)
                warmup = functools.partial(built_something, tree_counts=runner.method != "auto")
            img, m = timing.measure(
                lambda: runner.call(scene, lights),
                min_time_s=cfg.min_time_s,
                budget_s=cfg.budget_s,
                max_repeats=cfg.max_repeats,
                warmup=warmup,
            )
        except Exception as exc:  # noqa: BLE001 - record any failure, keep going
            rec.update(status="failed", reason=f"{type(exc).__name__}: {exc}")
            return rec
        t = m.summary()
        if build_s is not None:
            t["build_s"] = build_s  # JIT compile / gcc build, done once before timing
        rate = work / t["kernel_s"]["median"] if t["kernel_s"]["median"] > 0 else None
        self.rates[runner.key, scene.name] = rate or self.rates.get((runner.key, scene.name), 1.0)
        rec.update(status="ok", timing=t, pixel_lights_per_s=rate)
        rec["kernel"] = m.info.get("kernel")
        if "method_stats" in m.info:
            rec["method_stats"] = m.info["method_stats"]
        self._throughput(rec, runner, scene, lights)
        flat = np.asarray(img).reshape(-1, 3)
        if group.pixels.size:
            rec["accuracy"] = {
                **accuracy.compare(
                    flat[group.pixels], group.truth, subset=group.subset, seed=cfg.seed
                ),
                "comparable": True,
            }
        if not group.subset:
            self._heatmap(rec, runner, flat[scene.foreground], group)
        return rec

    def _heatmap(self, rec: dict, runner: Runner, fg_image: np.ndarray, group: Group) -> None:
        if runner.impl != "manylights":
            return
        slot = runner.method
        worst = self.heatmaps.get(slot)
        err = rec["accuracy"]["rel_rmse"]
        if worst is None or err > worst[0]:
            img = accuracy.error_image(
                fg_image, group.truth, group.scene.foreground, group.scene.gbuffer.shape
            )
            self.heatmaps[slot] = (err, rec["id"], rec["label"], img)

    # -- VTK --------------------------------------------------------------------------------
    def _vtk(self, group: Group) -> dict:
        rec = group.record(
            "vtk", "vtk", "forward", "pyvista/VTK forward", precision="float32", exact=False
        )
        return self.vtk.run_group(group, rec)
