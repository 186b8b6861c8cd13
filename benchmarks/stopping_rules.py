"""Lightcuts stopping-rule study (issue 12): which criterion, threshold, cut_block and strata
buy the error they cost, per scene family.

``grid``: for each family (:mod:`manylights.bench.families`) and tuning seed, on a reduced
image and at each light count, every setting of
criterion × error_threshold × cut_block × strata (``max_cut`` at its default unless a
``--setting`` names it) is timed.
The reduced image (``--mosaic``, default) is four 240x128 windows of the 1920x1080 frame,
one centred in each quadrant and aligned to 16 pixels: 480x256 pixels with the pixel
density of the full frame, so tiles and shared-cut blocks cover what they cover there
(``--resolution WxH`` instead renders the whole view smaller). Each setting is timed
once after a warm-up on a 64x64 mosaic of the scene's pixels (the same kernel build, so
PoCL's first-launch compile is not timed) and compared with float64 brute force on a
seeded sample of foreground pixels (OpenCL float64, within 1e-15 of the NumPy reference).

``e2e``: chosen settings at full resolution, end to end: rasterization + light-tree build
and pack (a fresh :class:`~manylights.records.Lights`, tree not cached) + shading, kernels
warm; the stats' parts are recorded.

``report``: the markdown tables from the JSON-lines files of both.

Per row: ``time_s`` (the shade call's wall time) and ``cpu_s`` (its CPU seconds over all
threads: on a shared machine the steadier measure of cost; ``cpu_s / cores`` is the wall
time of an idle machine), ``rel_rmse`` and ``within_2pct`` (fraction of sample
pixels within 2 %), ``above_bound`` (fraction of sample pixels whose relative error exceeds
the setting's ``error_threshold``: the bound both rules aim at, a probable one for
"hoeffding" per tile, none for "walter"; with ``cut_block > 1`` only the block's sample
pixels are refined), and the method's ``cut_mean``, ``unmet_fraction`` (pixels whose cut
stopped at ``max_cut``) and ``virtual_lights_mean``. Rows are appended as they come and a
rerun skips rows already written, so an interrupted study resumes::

    python benchmarks/stopping_rules.py grid --out /tmp/study
    python benchmarks/stopping_rules.py e2e --out /tmp/study --setting walter:0.02:4:2
    python benchmarks/stopping_rules.py report --out /tmp/study \\
        --md benchmarks/results/stopping_rules.md
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

import manylights as ml
from manylights import metrics
from manylights.bench import accuracy, families, scenes
from manylights.pixels import select_pixels

CRITERIA = ("hoeffding", "walter", "bound")
ESTIMATES = ("representative", "centroid")
THRESHOLDS = (0.01, 0.02, 0.05)
BLOCKS = (1, 4)
STRATA = (2, 3)
#: The issue's target, per scene.
TARGET_RMSE, TARGET_WITHIN = 0.01, 0.99
#: float32 light-tree tiles are 4x4 pixels (methods/treetiles.py).
TILE = 4


#: Further lightcuts options a ``--setting`` may name as ``:name=value`` fields.
NAMED = {"cut_reuse": str, "block_threshold": float}


def setting_key(s: dict) -> str:
    """``criterion:threshold:cut_block:strata[:max_cut][:name=value...]`` (the
    ``--setting`` syntax; names from :data:`NAMED`, e.g. ``:cut_reuse=refine``), then
    ``@estimate`` where ``--estimate`` named one."""
    key = f"{s['criterion']}:{s['error_threshold']:g}:{s['cut_block']}:{s['strata']}"
    key += f":{s['max_cut']}" if "max_cut" in s else ""
    key += "".join(f":{k}={s[k]:g}" if k == "block_threshold" else f":{k}={s[k]}"
                   for k in NAMED if k in s)  # fmt: skip
    return key + (f"@{s['estimate']}" if "estimate" in s else "")


def parse_setting(text: str) -> dict:
    try:
        crit, eps, block, strata, *rest = text.split(":")
        s = dict(error_threshold=float(eps), cut_block=int(block), strata=int(strata))
        named = [r.split("=", 1) for r in rest if "=" in r]
        rest = [r for r in rest if "=" not in r]
        if len(rest) > 1 or any(k not in NAMED for k, _ in named):
            raise ValueError
        s.update({"max_cut": int(rest[0])} if rest else {})
        s.update({k: NAMED[k](v) for k, v in named})
    except ValueError:
        raise argparse.ArgumentTypeError(
            "expected criterion:threshold:cut_block:strata[:max_cut][:name=value...] with "
            f"names from {sorted(NAMED)}, e.g. walter:0.02:4:2:cut_reuse=refine, got {text!r}"
        ) from None
    if crit not in CRITERIA:
        raise argparse.ArgumentTypeError(f"criterion must be one of {CRITERIA}, got {crit!r}")
    return {"criterion": crit, **s}


def grid() -> list[dict]:
    return [
        {"criterion": c, "error_threshold": t, "cut_block": b, "strata": s}
        for c, t, b, s in itertools.product(CRITERIA, THRESHOLDS, BLOCKS, STRATA)
    ]


def warm_gbuffer(scene, seed: int) -> ml.GBuffer:
    """A mosaic of the scene's foreground pixels with every material in use, one 4x4 tile
    high and 256 + (the image's tile count mod 16) tiles wide: the warm-up builds exactly
    the kernel the image needs, and launches work-groups of the same sizes (PoCL compiles
    one function per work-group size at its first launch: ~3 s for per-tile lightcuts)."""
    fg = scene.foreground
    h, w = scene.gbuffer.shape
    n_tiles = -(-h // TILE) * -(-w // TILE)
    shape = (TILE, TILE * (256 + n_tiles % 16))
    size = shape[0] * shape[1]
    ids = scene.gbuffer.material_id.reshape(-1)[fg]
    first = fg[np.unique(ids, return_index=True)[1]]
    rest = accuracy.sample_pixels(fg, max(size - first.size, 1), seed)
    pick = np.resize(np.r_[first, rest], size)
    gb = scene.gbuffer
    return ml.GBuffer(
        gb.position.reshape(-1, 3)[pick].reshape(*shape, 3),
        gb.normal.reshape(-1, 3)[pick].reshape(*shape, 3),
        gb.material_id.reshape(-1)[pick].reshape(shape),
        eye=gb.eye,
    )


MOSAIC_WINDOW = (240, 128)


def mosaic(scene):
    """The scene with its G-buffer cut down to four windows (see the module docstring)."""
    gb = scene.gbuffer
    h, w = gb.shape
    ww, wh = MOSAIC_WINDOW
    ys = [max(0, (h * q // 4 - wh // 2) // 16 * 16) for q in (1, 3)]
    xs = [max(0, (w * q // 4 - ww // 2) // 16 * 16) for q in (1, 3)]
    rows = np.concatenate([np.arange(y, min(y + wh, h)) for y in ys])
    cols = np.concatenate([np.arange(x, min(x + ww, w)) for x in xs])
    cut = ml.GBuffer(
        gb.position[np.ix_(rows, cols)],
        gb.normal[np.ix_(rows, cols)],
        gb.material_id[np.ix_(rows, cols)],
        eye=gb.eye,
    )
    return dataclasses.replace(scene, gbuffer=cut, mesh_scene=None, camera=None)


def truth(scene, lights, pixels) -> np.ndarray:
    """float64 brute force at ``pixels`` (flat indices): ``(k, 3)``."""
    gb = select_pixels(scene.gbuffer, pixels)
    img = ml.shade(
        gb, lights, scene.materials, precision="float64", progress=False, **scene.shade_kwargs
    )
    return img.reshape(-1, 3).astype(np.float64)


def errors(image, pixels, ref, eps: float) -> dict:
    got = np.asarray(image, np.float64).reshape(-1, 3)[pixels]
    per = metrics.per_pixel_rel_error(got, ref)
    return {
        "rel_rmse": metrics.rel_rmse(got, ref),
        "within_2pct": float(np.mean(per <= 0.02)),
        "above_bound": float(np.mean(per > eps)),
        "max_rel": float(per.max()),
        "nan": int(np.isnan(got).any(axis=1).sum()),
    }


STAT_KEYS = (
    "cut_mean",
    "cut_max",
    "unmet_fraction",
    "virtual_lights_mean",
    "tree_build_s",
    "tree_pack_s",
    "build_s",
    "upload_s",
    "select_s",
    "block_cut_mean",
    "block_unmet_fraction",
    "shade_s",
    "download_s",
    "kernel",
)


def cpu_seconds() -> float:
    """CPU seconds of this process, every thread (PoCL's workers included)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def shade_lightcuts(scene, lights, gbuffer, setting: dict) -> tuple[np.ndarray, dict, float]:
    """``(image, stats, wall s)``; ``stats["cpu_s"]``: the call's CPU seconds, of which
    ``host_cpu_s`` in this (the calling) thread: tree build, packing, NumPy preparation;
    the rest is PoCL's workers running the kernels. ``idle_s = host_cpu_s + (cpu_s -
    host_cpu_s) / cores`` estimates the call's wall time on an idle machine."""
    st: dict = {}
    c0, h0 = cpu_seconds(), time.thread_time()
    t0 = time.perf_counter()
    img = ml.shade(
        gbuffer,
        lights,
        scene.materials,
        method="lightcuts",
        stats=st,
        progress=False,
        **scene.shade_kwargs,
        **setting,
    )
    wall = time.perf_counter() - t0
    cpu, host = cpu_seconds() - c0, time.thread_time() - h0
    cores = os.cpu_count() or 1
    out = {k: st[k] for k in STAT_KEYS if k in st}
    out.update(cpu_s=cpu, host_cpu_s=host, idle_s=host + max(cpu - host, 0.0) / cores)
    return img, out, wall


def fresh(lights: ml.Lights) -> ml.Lights:
    """An equal copy (a new object: its light tree is not cached)."""
    return ml.Lights(
        lights.position.copy(),
        lights.color.copy(),
        lights.intensity.copy(),
        attenuation=lights.attenuation,
        radius=None if lights.radius is None else lights.radius.copy(),
        d_min=lights.d_min,
    )


def done_keys(path: Path) -> set[str]:
    if not path.exists():
        return set()
    return {json.loads(line)["key"] for line in path.read_text().splitlines() if line.strip()}


def append(path: Path, row: dict) -> None:
    """Add ``row`` to the JSON-lines file ``path`` (values JSON lacks, as their str)."""
    with path.open("a") as f:
        f.write(json.dumps(row, default=str) + "\n")


def pending_scenes(done: set[str], lights, families, seeds):
    """``(key, family, seed, n)`` of each scene not yet in ``done`` (:func:`done_keys`),
    light counts outermost, ``key = "family/seed/n"``."""
    for n in lights:
        for fam in families:
            for seed in seeds:
                key = f"{fam}/{seed}/{n}"
                if key not in done:
                    yield key, fam, seed, n


def scene_rows(args, mode: str, family: str, seed: int, resolution, n: int, settings):
    """Run ``settings`` on one scene and light count; yields the result rows."""
    t0, c0 = time.perf_counter(), cpu_seconds()
    scene = scenes.make_scene(family, resolution, seed)
    raster_s, raster_cpu_s = time.perf_counter() - t0, cpu_seconds() - c0
    if mode == "grid" and args.mosaic:
        scene = mosaic(scene)
    lights = scenes.make_lights("family", n, scene, seed)
    pixels = accuracy.sample_pixels(scene.foreground, args.sample, seed)
    t0 = time.perf_counter()
    ref = truth(scene, lights, pixels)
    truth_s = time.perf_counter() - t0
    warm = warm_gbuffer(scene, seed)
    h, w = scene.gbuffer.shape
    base = dict(family=family, seed=seed, width=w, height=h, n=n, image=args.tag)
    base.update(mode=mode, raster_s=raster_s, truth_s=truth_s, sample=int(pixels.size))
    base.update(raster_cpu_s=raster_cpu_s, scene_raster_s=scene.raster_s)
    for setting in settings:
        key = f"{mode}/{family}/{seed}/{args.tag}/{n}/{setting_key(setting)}"
        if key in args.done:
            continue
        warm_lights = fresh(lights) if mode == "e2e" else lights
        _, warm_stats, _ = shade_lightcuts(scene, warm_lights, warm, setting)
        run_lights = fresh(lights) if mode == "e2e" else lights
        img, st, wall = shade_lightcuts(scene, run_lights, scene.gbuffer, setting)
        row = {**base, "key": key, "setting": setting_key(setting), **setting}
        row.update(time_s=wall, **st, **errors(img, pixels, ref, setting["error_threshold"]))
        row["warm_same_kernel"] = warm_stats.get("kernel") == st.get("kernel")
        if mode == "e2e":
            row["end_to_end_s"] = raster_s + wall
            # (rasterizing: Mesa's llvmpipe threads; counted as if parallel on every core)
            row["end_to_end_idle_s"] = raster_cpu_s / (os.cpu_count() or 1) + st["idle_s"]
        yield row


def run(args, mode: str) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{mode}.jsonl"
    args.done = done_keys(path)
    settings = args.setting or grid()
    if args.estimate:
        settings = [{**s, "estimate": e} for e in args.estimate for s in settings]
    args.mosaic = mode == "grid" and args.resolution is None
    resolution = args.resolution or (1920, 1080)
    tag = args.tag = "mosaic" if args.mosaic else f"{resolution[0]}x{resolution[1]}"
    # light counts outermost (in the order given): the heaviest first gives every family
    # its decisive rows before the session could end
    jobs = [(f, s, n) for n in args.lights for f in args.families for s in args.seeds]
    for i, (family, seed, n) in enumerate(jobs):
        prefix = f"{mode}/{family}/{seed}/{tag}/{n}/"
        if all(prefix + setting_key(s) in args.done for s in settings):
            continue
        t0 = time.perf_counter()
        for row in scene_rows(args, mode, family, seed, resolution, n, settings):
            append(path, row)
            print(
                f"{row['key']}: {row['time_s']:.2f} s rel {row['rel_rmse']:.2e} within2 "
                f"{row['within_2pct']:.3f} cut {row.get('cut_mean', 0):.0f} "
                f"unmet {row.get('unmet_fraction', 0):.3f} above {row['above_bound']:.3f}",
                flush=True,
            )
        print(f"[{i + 1}/{len(jobs)}] {family} {seed} {n}: {time.perf_counter() - t0:.0f} s")


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(float(v)) for v in text.split(","))


def _resolution(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=("grid", "e2e", "report"))
    p.add_argument("--out", default="/tmp/issue12/stopping")
    p.add_argument("--families", type=lambda t: tuple(t.split(",")), default=families.FAMILIES)
    p.add_argument("--seeds", type=_ints, default=(0, 1), help="tuning seeds (default 0,1)")
    p.add_argument("--lights", type=_ints, default=None, help="grid 1e4,1e5,1e6; e2e 1e5,1e6")
    p.add_argument(
        "--resolution", type=_resolution, help="render WxH (default: 1920x1080; grid: its mosaic)"
    )
    p.add_argument("--sample", type=int, default=1024, help="pixels compared with float64")
    p.add_argument(
        "--setting", type=parse_setting, action="append", help="c:eps:block:strata[:max_cut]"
    )
    p.add_argument(
        "--estimate",
        type=lambda t: tuple(t.split(",")),
        help=f"lightcuts estimates to run each setting with ({', '.join(ESTIMATES)})",
    )
    p.add_argument("--md", help="report: write the markdown here")
    args = p.parse_args(argv)
    for name in args.estimate or ():
        if name not in ESTIMATES:
            p.error(f"unknown estimate {name!r}; expected names from {', '.join(ESTIMATES)}")
    for name in args.families:
        if name not in families.FAMILIES:
            p.error(f"unknown family {name!r}; expected names from {', '.join(families.FAMILIES)}")
    if args.mode == "report":
        from stopping_report import write_report

        write_report(Path(args.out), args.md, " ".join(["python", *sys.argv]))
        return 0
    if args.lights is None:
        args.lights = (10**4, 10**5, 10**6) if args.mode == "grid" else (10**5, 10**6)
    run(args, args.mode)
    return 0


if __name__ == "__main__":
    sys.exit(main())
