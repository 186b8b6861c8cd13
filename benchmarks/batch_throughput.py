"""Batch throughput: 2 single-threaded Dask workers vs one process using both cores.

    python benchmarks/batch_throughput.py --out out/batch-bench          # the issue's case
    python benchmarks/batch_throughput.py --tasks 8 --lights 2000 --out /tmp/b   # quick

Relights one rasterized demo G-buffer (640x480) under ``--tasks`` light sets of ``--lights``
lights each, with :func:`manylights.batch.relight`, in two configurations measured
interleaved in ``--rounds`` rounds (order A B, B A, ...) on the same machine:

* A: ``client=None`` in this process, PoCL with all cores;
* B: ``LocalCluster(n_workers=2, threads_per_worker=1)``, PoCL with one thread per worker.

It then measures Dask's per-task overhead (no-op tasks: throughput and round-trip latency),
the light-set scatter bandwidth, and prints a scaling estimate for N workers from those
figures. Everything measured goes to ``OUT/batch_bench.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def noop(i):
    return i


def make_inputs(work: Path, n_sets: int, n_lights: int, resolution):
    from manylights.demo import DEMO_MATERIALS, demo_lights, demo_scene
    from manylights.raster import rasterize
    from manylights.scene import Camera

    scene, cam = demo_scene()
    cam = Camera(cam.position, cam.focal_point, cam.view_up, cam.view_angle, resolution=resolution)
    gbuffer = rasterize(scene, cam)
    path = work / "gbuffer.exr"
    gbuffer.to_exr(path)
    sets = {f"L{s:03d}": demo_lights(n_lights, seed=s) for s in range(n_sets)}
    return path, sets, DEMO_MATERIALS, int(gbuffer.foreground.sum())


def run_config(name, client, path, sets, mats, out, opts):
    from manylights.batch import relight

    shutil.rmtree(out, ignore_errors=True)
    s = relight([path], sets, mats, out, client=client, progress=False, **opts)
    assert not s.failed and len(s.done) == len(sets), s.report()
    task_s = [
        sum(v for k, v in e["timings"].items() if k.endswith("_s")) for e in s.entries.values()
    ]
    return {"config": name, "wall_s": s.wall_s, "pixel_lights": s.pixel_lights,
            "tasks": len(s.done), "task_s": task_s}  # fmt: skip


def dask_overheads(client, n_noop: int, n_sets: int, n_lights: int):
    from manylights.demo import demo_lights

    client.gather(client.map(noop, range(50), pure=False))  # warm
    t0 = time.perf_counter()
    client.gather(client.map(noop, range(n_noop), pure=False))
    per_task = (time.perf_counter() - t0) / n_noop
    lat = []
    for i in range(30):
        t0 = time.perf_counter()
        client.submit(noop, i, pure=False).result()
        lat.append(time.perf_counter() - t0)
    sets = [demo_lights(n_lights, seed=1000 + s) for s in range(n_sets)]
    nbytes = sum(ls.position.nbytes + ls.color.nbytes + ls.intensity.nbytes for ls in sets)
    n_workers = len(client.nthreads())
    t0 = time.perf_counter()
    futures = client.scatter(sets, broadcast=True)
    client.wait_for_workers(n_workers)
    scatter_s = time.perf_counter() - t0
    client.cancel(futures)
    return {
        "noop_per_task_s": per_task,
        "roundtrip_median_s": statistics.median(lat),
        "scatter_bytes_per_worker": nbytes,
        "scatter_s": scatter_s,
        "scatter_bytes_per_s": nbytes * n_workers / scatter_s,
    }


def scaling(t1: float, o_task: float, o_sched: float, set_bytes: float, task_io: float,
            n_sets: int, n_tasks: int, n: int, net: float, storage: float) -> dict:  # fmt: skip
    """Predicted speed-up of N single-threaded workers over one, and what limits it."""
    compute = -(-n_tasks // n) * (t1 + o_task)  # tasks in waves over N workers
    limits = {
        "compute": compute,
        "scheduler": n_tasks * o_sched,  # the scheduler handles tasks one at a time
        "storage": n_tasks * task_io / storage,  # all G-buffer reads and output writes
        # light sets: broadcast from the client up to 32 workers, else peer-to-peer fetches
        "light sets": (min(n, 32) * n_sets * set_bytes) / net,
    }
    wall = max(limits.values())
    return {"n": n, "speedup": n_tasks * t1 / wall, "limit": max(limits, key=limits.get)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--tasks", type=int, default=64)
    p.add_argument("--lights", type=float, default=1e4)
    p.add_argument("--resolution", default="640x480")
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--noop", type=int, default=400, help="no-op tasks for the overhead")
    p.add_argument("--net-gbs", type=float, default=1.25, help="assumed cluster link, GB/s")
    p.add_argument("--storage-gbs", type=float, default=1.0, help="assumed shared FS, GB/s")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    from distributed import Client, LocalCluster

    from manylights.batch.cli import pocl_environment

    out = Path(args.out)
    work = out / "work"
    work.mkdir(parents=True, exist_ok=True)
    w, h = (int(v) for v in args.resolution.split("x"))
    path, sets, mats, fg = make_inputs(work, args.tasks, int(args.lights), (w, h))
    opts = {"ambient_light": (0.03, 0.03, 0.04), "background": (0.02, 0.02, 0.03)}
    names = list(sets)
    per_round = -(-len(names) // args.rounds)
    results = []
    t0 = time.perf_counter()
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                     env=pocl_environment(2, 1)) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        client.wait_for_workers(2)
        cluster_start_s = time.perf_counter() - t0
        warm = {n: sets[n] for n in names[:2]}
        run_config("A", None, path, warm, mats, work / "warmA", opts)
        run_config("B", client, path, warm, mats, work / "warmB", opts)
        for r in range(args.rounds):
            chunk = {n: sets[n] for n in names[r * per_round : (r + 1) * per_round]}
            if not chunk:
                break
            order = ("A", "B") if r % 2 == 0 else ("B", "A")
            for cfg in order:
                res = run_config(cfg, client if cfg == "B" else None, path, chunk, mats,
                                 work / f"r{r}{cfg}", opts)  # fmt: skip
                res["round"] = r
                results.append(res)
                print(f"round {r} {cfg}: {res['tasks']} tasks {res['wall_s']:.2f} s "
                      f"{res['pixel_lights'] / res['wall_s'] / 1e6:,.0f} M px-light/s")  # fmt: skip
            a, b = (work / f"r{r}A", work / f"r{r}B")
            for f in sorted(a.glob("*.exr")):
                from manylights.image import read_image

                assert np.array_equal(read_image(f), read_image(b / f.name)), f.name
        over = dask_overheads(client, args.noop, min(args.tasks, 16), int(args.lights))
    tot = {c: [r for r in results if r["config"] == c] for c in "AB"}
    rate = {
        c: sum(r["pixel_lights"] for r in v) / sum(r["wall_s"] for r in v) for c, v in tot.items()
    }
    ratios = [rb["pixel_lights"] / rb["wall_s"] / (ra["pixel_lights"] / ra["wall_s"])
              for ra, rb in zip(tot["A"], tot["B"], strict=True)]  # fmt: skip
    b_task = [t for r in tot["B"] for t in r["task_s"]]
    b_wall = sum(r["wall_s"] for r in tot["B"])
    o_task = (2 * b_wall - sum(b_task)) / len(b_task)  # per task: worker time not in tasks
    t1 = statistics.mean(b_task)
    set_bytes = over["scatter_bytes_per_worker"] / min(args.tasks, 16)
    task_io = path.stat().st_size + statistics.mean(
        f.stat().st_size for f in (work / "r0B").glob("*.exr")
    )
    print(f"\n{args.tasks} relights of {w}x{h} ({fg} foreground px) x {int(args.lights)} lights;"
          f" cluster start {cluster_start_s:.1f} s")  # fmt: skip
    print("| config | tasks | wall s | M pixel-lights/s |\n|---|---:|---:|---:|")
    for c, label in (("A", "1 process, PoCL 2 threads"), ("B", "2 Dask workers x 1 thread")):
        print(f"| {label} | {sum(r['tasks'] for r in tot[c])} | "
              f"{sum(r['wall_s'] for r in tot[c]):.1f} | {rate[c] / 1e6:,.0f} |")  # fmt: skip
    print(f"B/A throughput: {rate['B'] / rate['A']:.3f} overall; per round "
          + ", ".join(f"{x:.3f}" for x in ratios))  # fmt: skip
    print(
        f"task (1 worker thread): {t1:.3f} s mean; per-task overhead in B (scheduling, "
        f"transfer, tail idle): {o_task * 1e3:.1f} ms = {o_task / t1:.1%} of a task"
    )
    print(f"Dask no-op tasks: {over['noop_per_task_s'] * 1e3:.2f} ms each (throughput), "
          f"{over['roundtrip_median_s'] * 1e3:.1f} ms round trip; scatter "
          f"{over['scatter_bytes_per_s'] / 1e6:,.0f} MB/s; light set {set_bytes / 1e6:.2f} MB; "
          f"task I/O {task_io / 1e6:.2f} MB")  # fmt: skip
    model = {}
    for job, n_tasks in ((f"{args.tasks} tasks", args.tasks), ("64 sets x 1000 G-buffers", 64000)):
        n_sets = min(64, n_tasks)
        net, storage = args.net_gbs * 1e9, args.storage_gbs * 1e9
        rows = [
            scaling(t1, o_task, over["noop_per_task_s"], set_bytes, task_io, n_sets, n_tasks, n,
                    net, storage)
            for n in (2, 8, 64, 512)
        ]  # fmt: skip
        model[job] = rows
        print(f"predicted speed-up over 1 worker, {job} (net {args.net_gbs} GB/s, storage "
              f"{args.storage_gbs} GB/s): "
              + ", ".join(f"N={r['n']}: {r['speedup']:.1f}x ({r['limit']})"
                          for r in rows))  # fmt: skip
    report = {"args": vars(args), "foreground_px": fg, "cluster_start_s": cluster_start_s,
              "rounds": results, "rate": rate, "ratio_B_over_A": rate["B"] / rate["A"],
              "round_ratios": ratios, "task_mean_s": t1, "overhead_per_task_s": o_task,
              "dask": over, "task_io_bytes": task_io, "light_set_bytes": set_bytes,
              "model": model}  # fmt: skip
    (out / "batch_bench.json").write_text(json.dumps(report, indent=1))
    shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
