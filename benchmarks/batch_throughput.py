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


def scaling(m: dict, n_tasks: int, n_sets: int, n: int, net: float, storage: float) -> dict:
    """Predicted speed-up of N single-threaded workers over one, and what limits it.

    Wall = the largest of: compute (tasks in waves of N, each ``t1 + o_task``), the
    scheduler (``o_sched`` per task, one at a time), shared storage (every task reads its
    G-buffer and writes its output), and the light sets (sent from the client to each of up
    to 32 workers; past that to one, and workers fetch them from peers in parallel).
    """
    t1, o_task, o_sched = m["task_mean_s"], m["overhead_per_task_s"], m["dask"]["noop_per_task_s"]
    limits = {
        "compute": -(-n_tasks // n) * (t1 + o_task),
        "scheduler": n_tasks * o_sched,
        "storage": n_tasks * m["task_io_bytes"] / storage,
        "light sets": (n if n <= 32 else 1) * n_sets * m["light_set_bytes"] / net,
    }
    wall = max(limits.values())
    return {"n": n, "speedup": n_tasks * t1 / wall, "limit": max(limits, key=limits.get)}


def summarize(m: dict, net_gbs: float, storage_gbs: float) -> dict:
    """Print the table, ratios, overheads and the scaling estimate of measurements ``m``."""
    tot = {c: [r for r in m["rounds"] if r["config"] == c] for c in "AB"}
    rate = {
        c: sum(r["pixel_lights"] for r in v) / sum(r["wall_s"] for r in v) for c, v in tot.items()
    }
    ratios = [rb["pixel_lights"] / rb["wall_s"] / (ra["pixel_lights"] / ra["wall_s"])
              for ra, rb in zip(tot["A"], tot["B"], strict=True)]  # fmt: skip
    b_task = [t for r in tot["B"] for t in r["task_s"]]
    b_wall = sum(r["wall_s"] for r in tot["B"])
    m["overhead_per_task_s"] = (2 * b_wall - sum(b_task)) / len(b_task)  # worker time not in tasks
    m["task_mean_s"] = t1 = statistics.mean(b_task)
    o_task, over, a = m["overhead_per_task_s"], m["dask"], m["args"]
    print(f"\n{a['tasks']} relights of {a['resolution']} ({m['foreground_px']} foreground px) x "
          f"{int(a['lights'])} lights; cluster start {m['cluster_start_s']:.1f} s")  # fmt: skip
    print("| config | tasks | wall s | M pixel-lights/s |\n|---|---:|---:|---:|")
    for c, label in (("A", "1 process, PoCL 2 threads"), ("B", "2 Dask workers x 1 thread")):
        print(f"| {label} | {sum(r['tasks'] for r in tot[c])} | "
              f"{sum(r['wall_s'] for r in tot[c]):.1f} | {rate[c] / 1e6:,.0f} |")  # fmt: skip
    print(f"B/A throughput: {rate['B'] / rate['A']:.3f} overall; per round (A B, B A, ...) "
          + ", ".join(f"{x:.3f}" for x in ratios))  # fmt: skip
    print(
        f"task (1 worker thread): {t1:.3f} s mean; per-task overhead in B (scheduling, "
        f"transfer, tail idle): {o_task * 1e3:.1f} ms = {o_task / t1:.1%} of a task"
    )
    print(f"Dask no-op tasks: {over['noop_per_task_s'] * 1e3:.2f} ms each (throughput), "
          f"{over['roundtrip_median_s'] * 1e3:.1f} ms round trip; scatter "
          f"{over['scatter_bytes_per_s'] / 1e6:,.0f} MB/s; light set "
          f"{m['light_set_bytes'] / 1e6:.2f} MB; task I/O "
          f"{m['task_io_bytes'] / 1e6:.2f} MB")  # fmt: skip
    net, storage = net_gbs * 1e9, storage_gbs * 1e9
    print(f"stops scaling (large jobs) where the scheduler saturates, N = t1 / o_sched = "
          f"{t1 / over['noop_per_task_s']:,.0f}, or shared storage at {storage_gbs} GB/s, "
          f"N = B t1 / io = {storage * t1 / m['task_io_bytes']:,.0f}")  # fmt: skip
    model = {}
    for job, n_tasks in ((f"{a['tasks']} tasks", a["tasks"]), ("64 sets x 1000 G-buffers", 64000)):
        rows = [scaling(m, n_tasks, min(64, n_tasks), n, net, storage) for n in (2, 8, 64, 512)]
        model[job] = rows
        print(f"predicted speed-up over 1 worker, {job} (net {net_gbs} GB/s, storage "
              f"{storage_gbs} GB/s): "
              + ", ".join(f"N={r['n']}: {r['speedup']:.1f}x ({r['limit']})"
                          for r in rows))  # fmt: skip
    m.update(rate=rate, ratio_B_over_A=rate["B"] / rate["A"], round_ratios=ratios, model=model)
    return m


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--tasks", type=int, default=64)
    p.add_argument("--lights", type=float, default=1e4)
    p.add_argument("--resolution", default="640x480")
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--noop", type=int, default=400, help="no-op tasks for the overhead")
    p.add_argument("--net-gbs", type=float, default=1.25, help="assumed cluster link, GB/s")
    p.add_argument("--storage-gbs", type=float, default=1.0, help="assumed shared FS, GB/s")
    p.add_argument("--from-json", help="summarize a saved batch_bench.json instead of measuring")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    out = Path(args.out)
    if args.from_json:
        m = json.loads(Path(args.from_json).read_text())
    else:
        m = measure(args, out)
    m = summarize(m, args.net_gbs, args.storage_gbs)
    out.mkdir(parents=True, exist_ok=True)
    (out / "batch_bench.json").write_text(json.dumps(m, indent=1))
    return 0


def measure(args, out: Path) -> dict:
    """Run the interleaved rounds and the Dask overhead probes; return the raw figures."""
    from distributed import Client, LocalCluster

    from manylights.batch.cli import pocl_environment
    from manylights.io.image import read_image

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
            for cfg in ("A", "B") if r % 2 == 0 else ("B", "A"):
                res = run_config(cfg, client if cfg == "B" else None, path, chunk, mats,
                                 work / f"r{r}{cfg}", opts)  # fmt: skip
                res["round"] = r
                results.append(res)
                print(f"round {r} {cfg}: {res['tasks']} tasks {res['wall_s']:.2f} s "
                      f"{res['pixel_lights'] / res['wall_s'] / 1e6:,.0f} M px-light/s",
                      flush=True)  # fmt: skip
            for f in sorted((work / f"r{r}A").glob("*.exr")):
                assert np.array_equal(read_image(f), read_image(work / f"r{r}B" / f.name)), f
        over = dask_overheads(client, args.noop, min(args.tasks, 16), int(args.lights))
    task_io = path.stat().st_size + statistics.mean(
        f.stat().st_size for f in (work / "r0B").glob("*.exr")
    )
    shutil.rmtree(work)
    return {"args": vars(args), "foreground_px": fg, "cluster_start_s": cluster_start_s,
            "rounds": results, "dask": over, "task_io_bytes": task_io,
            "light_set_bytes": over["scatter_bytes_per_worker"] / min(args.tasks, 16)}  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())
