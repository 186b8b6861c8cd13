"""Benchmark every shading method and its peers: speed against accuracy, in one command.

Sweeps scenes × resolutions × light placements × light counts; runs manylights' methods
(float32/float64, specialized/general kernels) and the peers (NumPy float64 reference,
Numba, C OpenMP, pyvista/VTK forward rendering) on the same G-buffers and lights; checks
every image against the float64 reference (full image, or a seeded pixel subset with a
95 % bootstrap interval). A setting predicted to exceed --budget-s is skipped with the
reason recorded.

Writes results.json (schema: manylights.bench.schema.SCHEMA), results.csv, four PNG charts
and report.md into --out, and prints a table. Examples:

  manylights bench --quick --out bench-quick
  manylights bench --preset many --out bench-many
  manylights bench --lights 1,100,1e4 --resolution 640x480 --methods brute,c --out b
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from ..argtypes import parse_counts

HELP = "benchmark methods and peers: speed against accuracy, JSON/CSV/charts/report"


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _resolutions(text: str) -> tuple[tuple[int, int], ...]:
    from ..argtypes import parse_resolution

    return tuple(parse_resolution(v) for v in _names(text))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``manylights bench``."""
    from ..methods import names
    from .runners import KERNELS, PEERS
    from .scenes import ALL_SCENES, FAMILY_PLACEMENT, PLACEMENTS

    a = parser.add_argument
    a(
        "--quick",
        action="store_true",
        help="small preset: every method in float32 at 160x120 and 1..1e5 lights, short "
        "timings (about 90 s on 2 idle cores)",
    )
    a(
        "--preset",
        choices=("quick", "many"),
        help="quick: as --quick; many: scene families clusters, vpl, glossy at 1920x1080 with "
        "1e4..1e6 lights, brute/lightcuts/stochastic/auto (manylights.bench.presets.MANY)",
    )
    a("--out", default="bench-out", help="output folder (default: bench-out)")
    a(
        "--methods",
        type=_names,
        help=f"comma list from {','.join((*names(), *PEERS))} (default: all)",
    )
    a("--precision", type=_names, help="comma list of float32,float64 (default: both)")
    a("--kernels", type=_names, help=f"comma list of {','.join(KERNELS)} (default: both)")
    a("--lights", type=parse_counts, help="light counts, e.g. 1,10,1e3 (default 1..1e6, log scale)")
    a("--max-lights", type=float, help="drop light counts above this")
    a(
        "--resolution",
        type=_resolutions,
        help="comma list, e.g. 320x240,1280x720 (default 320x240,1280x720,1920x1080)",
    )
    a(
        "--scene",
        type=_names,
        help=f"comma list of {','.join(ALL_SCENES)} (default: demo,random); the names after "
        "random are the seeded scene families (manylights.bench.families)",
    )
    a(
        "--placement",
        type=_names,
        help=f"light placements, comma list of {','.join((*PLACEMENTS, FAMILY_PLACEMENT))} "
        "(default: a family scene's own lights, uniform for demo and random)",
    )
    a("--seed", type=int, default=0, help="seed of the lights, G-buffer and pixel subsets")
    a("--budget-s", type=float, help="time budget per measurement in s (default 60; quick 3)")
    a("--min-time-s", type=float, help="repeat a timing until this many s (default 1)")
    a("--max-subset", type=int, help="most pixels the reference is sampled at (default 4096)")
    a(
        "--mesa-shader-cache",
        action="store_true",
        help="keep Mesa's on-disk shader cache (default: off, so VTK's first frame includes "
        "its real shader compile)",
    )
    a(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: on a terminal)",
    )
    a("--no-charts", action="store_true", help="skip the PNG charts and report.md")


def config_from_args(args: argparse.Namespace):
    """The :class:`~manylights.bench.sweep.BenchConfig` the options describe."""
    from .sweep import PRESETS, BenchConfig

    preset = "quick" if args.quick else args.preset
    if args.quick and args.preset not in (None, "quick"):
        raise ValueError(f"--quick and --preset {args.preset} contradict each other; give one")
    cfg = BenchConfig(**PRESETS[preset], preset=preset) if preset else BenchConfig()
    updates = {
        "methods": args.methods,
        "precisions": args.precision,
        "kernels": args.kernels,
        "lights": args.lights,
        "resolutions": args.resolution,
        "scenes": args.scene,
        "placements": args.placement,
        "budget_s": args.budget_s,
        "min_time_s": args.min_time_s,
        "max_subset": args.max_subset,
    }
    for key, value in updates.items():
        if value is not None:
            setattr(cfg, key, value)
    cfg.seed = args.seed
    if args.max_lights is not None:
        cfg.lights = tuple(n for n in cfg.lights if n <= args.max_lights)
    _check(cfg)
    return cfg


def _check(cfg) -> None:
    from .scenes import ALL_SCENES, FAMILY_PLACEMENT, PLACEMENTS, SCENES

    placements = ("uniform",) if cfg.placements is None else cfg.placements
    for name, values, valid in (
        ("--scene", cfg.scenes, ALL_SCENES),
        ("--placement", placements, (*PLACEMENTS, FAMILY_PLACEMENT)),
        ("--precision", cfg.precisions, ("float32", "float64")),
        ("--kernels", cfg.kernels, ("specialized", "general")),
    ):
        bad = [v for v in values if v not in valid]
        if bad or not values:
            raise ValueError(
                f"{name} {','.join(bad) or '(empty)'} is not valid; expected "
                f"a comma list of {', '.join(valid)}"
            )
    plain = [s for s in cfg.scenes if s in SCENES]
    if FAMILY_PLACEMENT in placements and plain:
        raise ValueError(
            f"--placement {FAMILY_PLACEMENT} is a family scene's own lights; the scenes "
            f"{','.join(plain)} have none (give them another placement or leave --placement out)"
        )
    if not cfg.lights:
        raise ValueError("no light count left (see --lights and --max-lights)")
    if not cfg.budget_s > 0 or not cfg.min_time_s >= 0:
        raise ValueError("--budget-s must be > 0 and --min-time-s >= 0")


def _truth_text(cfg) -> str:
    from .truth import CHECK_TOLERANCE

    if cfg.reference == "numpy":
        return "the float64 NumPy reference"
    return (
        "float64 brute force (the OpenCL kernel; the NumPy reference shades the first "
        f"{cfg.reference_check} sampled pixels too, and the kernel is the truth only where "
        f"they agree to {CHECK_TOLERANCE:g})"
    )


def _notes(sweep) -> list[str]:
    from .accuracy import BOOTSTRAP
    from .timing import FLOPS_BLINN_CONST32_POINT, FLOPS_DIFFUSE_POINT

    cfg = sweep.cfg
    notes = [
        "Rates are foreground pixels × lights per second of kernel time (manylights: the "
        "kernel launches with queue.finish(); peers: the whole call, including packing).",
        "total_s is the whole shading call (packing, upload, kernel, download) without the "
        "one-off build/JIT (first_call_s); rasterization is timed separately (scenes).",
        f"Accuracy is over foreground pixels against {_truth_text(cfg)}: the full "
        f"image when affordable, else {cfg.min_subset}..{cfg.max_subset} seeded random "
        f"pixels (k = budget × reference rate / lights) with a 95 % percentile-bootstrap "
        f"interval ({BOOTSTRAP} resamples) of rel-RMSE.",
        f"Flops per pixel-light (manylights.bench.timing): {FLOPS_BLINN_CONST32_POINT} for "
        f"Blinn-Phong s=32 inverse-square point lights, {FLOPS_DIFFUSE_POINT} diffuse only; "
        "transcendental paths (pow, exp2/log2) are nominal, so their % of peak is a lower "
        "bound; peers are charged the same nominal flops.",
        "VTK forward rendering follows another model (Phong, 1/d² without d_min, 8-bit "
        "clamp): its rel-RMSE is a model mismatch (marked not comparable); model_check "
        "compares it with the Phong reference where the models match.",
        f"Settings predicted to exceed --budget-s {cfg.budget_s:g} s are skipped with the "
        "prediction as the reason; the machine may be shared, so timings are noisy.",
    ]
    if cfg.warmup == "if_built":
        notes.append(
            "Warm-up only where needed: a setting's first call is its sample unless it "
            "compiled a kernel or built a light tree (then a second call is timed); auto "
            "runs first in each group and once: its time is a user's first call on the new "
            "light set, the tree build and the choice included (kernels warm: in a scene's "
            "first group, where the tree costs milliseconds, it runs last)."
        )
    if os.environ.get("MESA_SHADER_CACHE_DISABLE", "").lower() not in ("", "false", "0"):
        notes.append("Mesa's shader cache was off: VTK's first frame includes the compile.")
    notes += [f"{x['name']} left out: {x['reason']}" for x in sweep.left_out]
    notes += sweep.notes  # what the sweep found on the way (a truth that failed its check)
    if sweep.peak.get("note"):
        notes.append(f"FMA peak: {sweep.peak['note']}")
    return notes


def build_document(sweep, argv: list[str], started: float, complete: bool) -> dict:
    """The ``results.json`` document (see :data:`manylights.bench.schema.SCHEMA`)."""
    from .report import machine_info, versions
    from .schema import SCHEMA_VERSION
    from .timing import FLOPS_BLINN_CONST32_POINT, FLOPS_DIFFUSE_POINT

    peak = dict(sweep.peak)
    device = {"description": peak.pop("device", None) or _device(), **peak}
    device.setdefault("float32_gflops", None)
    return {
        "schema_version": SCHEMA_VERSION,
        "complete": complete,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "elapsed_s": time.perf_counter() - started,
        "command": ["manylights", *argv],
        "config": sweep.cfg.to_json(),
        "machine": machine_info(),
        "device": device,
        "versions": versions(),
        "flops": {
            "blinn_phong_constant32_point": FLOPS_BLINN_CONST32_POINT,
            "diffuse_point": FLOPS_DIFFUSE_POINT,
            "derivation": "manylights.bench.timing module docstring",
        },
        "scenes": sweep.scene_records,
        "runs": sweep.runs,
        "left_out": sweep.left_out,
        "notes": _notes(sweep),
    }


def _command(args: argparse.Namespace) -> list[str]:
    """``bench`` and the options given (reconstructed from ``args``)."""
    out = ["bench"]
    for key, value in sorted(vars(args).items()):
        if key in ("func", "command") or value in (None, False):
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            out.append(flag)
        else:
            if isinstance(value, tuple):
                value = ",".join(
                    "x".join(map(str, v)) if isinstance(v, tuple) else str(v) for v in value
                )
            out.append(f"{flag}={value}")
    return out


def _device() -> str:
    from ..device.runtime import get_context

    return get_context().describe()


def run(args: argparse.Namespace) -> int:
    """Run the sweep and write the outputs; 130 after Ctrl-C (partial outputs kept)."""
    if not args.mesa_shader_cache:
        os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
    from ..io.files import write_json
    from .report import format_table, write_csv, write_report
    from .sweep import Sweep

    cfg = config_from_args(args)
    out = Path(args.out)
    argv = _command(args)
    started = time.perf_counter()
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    sweep = Sweep(cfg, progress=progress)
    sweep.checkpoint = lambda: write_json(
        out / "results.json", build_document(sweep, argv, started, False)
    )
    complete = False
    try:
        sweep.run()
        complete = True
    finally:
        doc = build_document(sweep, argv, started, complete)
        write_json(out / "results.json", doc)
        write_csv(out / "results.csv", doc["runs"])
        if not args.no_charts:
            from .charts import write_charts

            charts = write_charts(doc, sweep.heatmaps, out)
            write_report(out / "report.md", doc, charts)
    print(format_table(doc["runs"]))
    print(
        f"\n{len(doc['runs'])} runs in {doc['elapsed_s']:.1f} s; wrote {out}/results.json, "
        f"results.csv" + ("" if args.no_charts else ", 4 charts, report.md")
    )
    return 0
