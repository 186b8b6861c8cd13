"""Relight G-buffer EXRs under light sets, in this process or on a Dask cluster.

    manylights relight 'passes/*.exr' --lights key.npy --lights fill.npy \\
        --materials materials.toml --out relit/ [--workers 2 | --scheduler tcp://host:8786]

Outputs are ``OUT/{gbuffer}.{lights}.exr`` with a manifest entry ``….json`` beside each;
a rerun renders only outputs whose inputs or options changed. ``--workers N`` starts a local
Dask cluster of N single-threaded worker processes, each with one OpenCL context whose PoCL
uses cores/N threads; ``--scheduler`` joins a running cluster (see the README).
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import os
import sys

from ..argtypes import OPTION_HELP, parse_options

HELP = "relight G-buffer EXRs under many light sets (in-process or on a Dask cluster)"
INSTALL_HINT = "install the extra: pip install 'manylights[distributed]'"


def parse_frames(text: str) -> list[int] | str:
    """``"0:240"`` (stop exclusive), ``"0:240:2"``, ``"7"``, ``"1,5,9"``, or ``"all"``."""
    if text == "all":
        return text
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
            return list(range(*parts))
        return [int(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--frames must look like START:STOP[:STEP] (stop exclusive), N, N,M,... or all; "
            f"got {text!r}"
        ) from None


def pocl_environment(n_workers: int, threads: int | None) -> dict[str, str]:
    """Environment for worker processes: PoCL threads so N workers share the cores."""
    if threads is None:
        threads = max(1, len(os.sched_getaffinity(0)) // n_workers)
    # PoCL 3.x reads POCL_MAX_PTHREAD_COUNT; 4.x renamed it POCL_CPU_MAX_CU_COUNT.
    env = {"POCL_MAX_PTHREAD_COUNT": str(threads), "POCL_CPU_MAX_CU_COUNT": str(threads)}
    env["VTK_DEFAULT_OPENGL_WINDOW"] = os.environ.get(
        "VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow"
    )
    return env


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None, pocl_threads: int | None = None):
    """None (in-process), a LocalCluster of ``workers`` processes, or a scheduler's client."""
    if workers is None and scheduler is None:
        yield None
        return
    if workers is not None and scheduler is not None:
        raise ValueError("give --workers N (a local cluster) or --scheduler ADDRESS, not both")
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise RuntimeError(
            f"--workers/--scheduler need Dask distributed ({exc}); {INSTALL_HINT}"
        ) from None
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            env=pocl_environment(workers, pocl_threads),
            dashboard_address=":0",
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(workers)
        yield client


def add_cluster_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("batch and cluster")
    g.add_argument("--workers", type=int, help="start a local Dask cluster of N worker processes")
    g.add_argument("--scheduler", metavar="ADDRESS", help="join a Dask scheduler (tcp://host:8786)")
    g.add_argument(
        "--pocl-threads",
        type=int,
        help="PoCL threads per local worker (default: cores / workers)",
    )
    g.add_argument("--retries", type=int, default=2, help="extra attempts of a failing task")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("gbuffers", nargs="+", help="G-buffer EXRs or glob patterns ('passes/*.exr')")
    p.add_argument("--lights", action="append", required=True, metavar="L.npy",
                   help="a light set: (N, 7..9) .npy x y z w r g b [intensity [radius]]"
                   " (repeatable)")  # fmt: skip
    p.add_argument("--materials", required=True, metavar="M.toml", help="[[materials]] TOML")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--attenuation", default="none", help="of the light sets",
                   choices=["none", "inverse_square", "windowed"])  # fmt: skip
    p.add_argument("--d-min", type=float, default=1e-4, help="inverse-square distance clamp")
    p.add_argument("--method", help="shading method (default brute)")
    p.add_argument("--precision", choices=["float32", "float64"])
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help=OPTION_HELP)  # fmt: skip
    p.add_argument("--format", choices=["exr", "png"], default="exr", help="output format")
    p.add_argument("--exposure", type=float, default=0.0, help="PNG exposure in stops")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    add_cluster_arguments(p)


def add_render_arguments(p: argparse.ArgumentParser) -> None:
    """``manylights render SCENE --frames ...``: the batch flags of ``render``."""
    p.add_argument("--frames", type=parse_frames, metavar="START:STOP",
                   help="render these frames of the scene's [animation] (stop exclusive, or"
                   " 'all') as a batch into --out")  # fmt: skip
    add_cluster_arguments(p)


def run_batch(call, args) -> int:
    """Run ``call(client)`` inside the requested cluster; print the summary; exit code."""
    from . import manifest
    from .runner import BatchInterrupted

    interrupted = None
    try:
        with dask_client(args.workers, args.scheduler, args.pocl_threads) as client:
            summary = call(client)
    except BatchInterrupted as exc:
        interrupted = exc.summary
    if interrupted is not None:
        # Workers stopped with the cluster; sweep what a stopped writer left.
        manifest.remove_temporaries(interrupted.outputs)
        print(interrupted.report())
        print("interrupted: unfinished tasks cancelled, no partial output left", file=sys.stderr)
        return 130
    print(summary.report())
    return 1 if summary.failed else 0


def expand(patterns: list[str]) -> list[str]:
    paths: list[str] = []
    for pattern in patterns:
        found = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        if not found:
            raise FileNotFoundError(f"no G-buffer EXR matches {pattern!r}")
        paths += found
    return paths


def run(args: argparse.Namespace) -> int:
    from .relighting import relight

    opts = parse_options(args.option)
    for name in ("method", "precision"):
        if getattr(args, name) is not None:
            opts[name] = getattr(args, name)
    paths = expand(args.gbuffers)

    def call(client):
        return relight(
            paths,
            args.lights,
            args.materials,
            args.out,
            client=client,
            retries=args.retries,
            progress=args.progress,
            suffix="." + args.format,
            exposure=args.exposure,
            attenuation=args.attenuation,
            d_min=args.d_min,
            **opts,
        )

    return run_batch(call, args)


def run_frames(args: argparse.Namespace, options: dict) -> int:
    """``manylights render SCENE --frames ...`` (``options``: the parsed ``--option``s)."""
    from .frames import render_frames

    if args.frames is None:
        raise ValueError("--workers/--scheduler render frame sequences: give --frames too")
    if args.scene is None or args.demo:
        raise ValueError("--frames renders a scene file's [animation]; give SCENE, not --demo")
    opts = dict(options)
    for name in ("method", "precision"):
        if getattr(args, name) is not None:
            opts[name] = getattr(args, name)

    def call(client):
        return render_frames(
            args.scene,
            None if args.frames == "all" else args.frames,
            args.out or "out",
            client=client,
            retries=args.retries,
            progress=args.progress,
            exposure=args.exposure,
            resolution=args.resolution,
            supersample=getattr(args, "supersample", None),
            filter=getattr(args, "filter", None),
            **opts,
        )

    return run_batch(call, args)
