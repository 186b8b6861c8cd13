"""The ``manylights`` command line: ``info`` and ``render`` here, the sub-commands of
:data:`EXTRA_COMMANDS` in their own modules. ``--help`` shows :data:`DESCRIPTION` and the
modules' docstrings as plain text (:func:`plain_text`)."""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path

from .argtypes import OPTION_HELP, parse_count, parse_options, parse_resolution

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

#: Sub-commands that live in their own modules: name → module with add_arguments/run.
EXTRA_COMMANDS: dict[str, str] = {
    "bench": "manylights.bench.cli",
    "stability": "manylights.stability.cli",
    "relight": "manylights.batch.cli",
}


#: What ``manylights --help`` says above the list of commands.
DESCRIPTION = (
    "Shade images lit by thousands to millions of lights: rasterize a scene, evaluate the "
    "lighting sum with OpenCL kernels, check it against a float64 reference, and benchmark "
    "every method's speed against its accuracy. Run 'manylights COMMAND --help' for a "
    "command's options."
)


def plain_text(doc: str | None) -> str:
    """A docstring without its reST markup, for ``--help``.

    >>> plain_text("Run ``manylights bench`` (see :func:`~manylights.shade`)::")
    'Run manylights bench (see manylights.shade):'
    """
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc or "")
    text = text.replace("``", "")
    return re.sub(r"::$", ":", text, flags=re.MULTILINE).strip()


def _close_matches(parser: argparse.ArgumentParser, extra: list[str]) -> str:
    """``" (did you mean --method?)"`` for mistyped options, or ``""``."""
    known = [o for a in parser._actions for o in a.option_strings if o.startswith("--")]
    hints = []
    for item in extra:
        guess = difflib.get_close_matches(item.split("=")[0], known, n=1, cutoff=0.6)
        if item.startswith("-") and guess:
            hints.append(guess[0])
    return f" (did you mean {' or '.join(hints)}?)" if hints else ""


def _cmd_info(args: argparse.Namespace) -> int:
    from .device.runtime import info_lines

    print("\n".join(info_lines()))
    return 0


def _scene_source(args: argparse.Namespace):
    """``(scene, camera, lights, materials, settings)`` of ``--demo`` or the scene file;
    ``settings`` holds the shade keywords, method, options, output, supersample, filter
    and exposure the source asks for (command-line flags override them later)."""
    if args.demo:
        from .demo import DEMO_MATERIALS, DEMO_SETTINGS, demo_lights, demo_scene

        scene, camera = demo_scene()
        settings = {**DEMO_SETTINGS, "options": {}}
        settings["output"] = Path(args.out or "out") / "demo.png"
        return scene, camera, demo_lights(args.lights), DEMO_MATERIALS, settings
    from .io.scenefile import load_scene_file

    sf = load_scene_file(args.scene)
    settings = dict(sf.render)
    stem = Path(args.scene).stem + ".png"
    if args.out is not None or "output" not in settings:
        name = Path(settings["output"]).name if "output" in settings else stem
        settings["output"] = Path(args.out or "out") / name
    settings["output"] = Path(settings["output"])
    settings.update(method=sf.method, options=sf.options, supersample=sf.supersample)
    settings.update(filter=sf.filter, exposure=sf.exposure)
    return sf.scene, sf.camera, sf.lights, sf.materials, settings


def _normals_summary(scene) -> str:
    kinds = [m.normals for m in scene.mesh_info]
    split = sum(m.n_split for m in scene.mesh_info)
    angles = sorted({m.feature_angle for m in scene.mesh_info if m.normals == "computed"}, key=str)
    parts = [f"{kinds.count(k)} {k}" for k in ("given", "computed", "flat") if k in kinds]
    if "computed" in kinds:
        parts[-2 if "flat" in kinds else -1] += (
            f" (split at {', '.join(f'{a:g}°' if a is not None else 'none' for a in angles)}: "
            f"{split} vertices added)"
        )
    return "normals: " + ", ".join(parts)


def _cmd_render(args: argparse.Namespace) -> int:
    from . import shade
    from .io import image
    from .raster import rasterize
    from .scene import Camera

    if any(getattr(args, k) is not None for k in ("frames", "workers", "scheduler")):
        from .batch.cli import run_frames  # frame sequences, as a batch (manylights.batch)

        return run_frames(args, parse_options(args.option))
    times: dict[str, float] = {}
    if args.demo == (args.scene is not None):
        print("manylights render: give either --demo or a SCENE file", file=sys.stderr)
        return 2
    scene, camera, lights, materials, settings = _scene_source(args)
    output = settings.pop("output")
    method, options = settings.pop("method", None), settings.pop("options", {})
    if args.method is not None and method is not None and args.method != method and options:
        note = f"--method {args.method} replaces the file's method {method!r}"
        print(f"note: {note}; its options {options} are not used")
        options = {}
    file_k, file_filter, file_exposure = (
        settings.pop(key, None) for key in ("supersample", "filter", "exposure")
    )
    k = args.supersample if args.supersample is not None else file_k or 2
    filt = args.filter or file_filter or "box"
    exposure = args.exposure if args.exposure is not None else file_exposure or 0.0
    opts = dict(settings)  # the shade keywords: ambient_light, background, ...
    if args.resolution is not None:
        camera = Camera(
            camera.position,
            camera.focal_point,
            camera.view_up,
            camera.view_angle,
            resolution=args.resolution,
        )
    if args.precision is not None:
        opts["precision"] = args.precision
    if args.method is not None or method is not None:
        opts["method"] = args.method or method
    opts.update(options)
    opts.update(parse_options(args.option))
    w, h = camera.resolution
    print(f"scene: {len(scene)} meshes, {scene.n_triangles} triangles; {lights}; {w}x{h}")
    print(_normals_summary(scene))
    t0 = time.perf_counter()
    gbuffer = rasterize(scene, camera, supersample=k)
    times["raster"] = time.perf_counter() - t0
    stats: dict = {}
    radiance = shade(gbuffer, lights, materials, stats=stats, progress=args.progress, **opts)
    for stage in ("build", "cull", "upload", "shade", "download"):
        if f"{stage}_s" in stats:  # approximate methods report the stages they have
            times[stage] = stats[f"{stage}_s"]
    t0 = time.perf_counter()
    radiance = image.resolve(radiance, k, filter=filt)
    times["resolve"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    image.write_image(output.with_suffix(".png"), radiance, exposure=exposure)
    image.write_image(output.with_suffix(".exr"), radiance)
    times["write"] = time.perf_counter() - t0
    print(f"device: {stats['device']}")
    if "auto" in stats:
        print(_auto_summary(stats["auto"]))
    n_eval = int(gbuffer.foreground.sum()) * len(lights)
    for stage, t in times.items():
        print(f"  {stage:9s} {t * 1e3:9.1f} ms")
    rate = n_eval / times["shade"] / 1e6 if times["shade"] > 0 else float("inf")
    print(
        f"  effective rate {rate:,.0f} M pixel-lights/s (foreground samples × lights: {n_eval:,})"
    )
    if k > 1:
        print(
            f"anti-aliasing: {k}x{k} samples per pixel ({k * w}x{k * h} G-buffer, {filt} filter): "
            f"raster and shading do {k * k}x the work of one sample (--supersample 1 turns it off)"
        )
    print(f"wrote {output.with_suffix('.png')} and {output.with_suffix('.exr')}")
    return 0


def _auto_summary(auto: dict) -> str:
    """Two lines: what ``method="auto"`` chose, and why (``stats["auto"]``)."""
    chosen = auto["chosen"]
    opts = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in chosen["options"].items())  # fmt: skip
    bound = chosen["rel_rmse_upper95"]
    error = "exact (float rounding)" if bound is None else f"pilot rel-RMSE bound {bound:.3g}"
    ran = sum("predicted_s" in c for c in auto["candidates"])
    if auto["cached"]:
        how = "the decision made for these inputs earlier in this process"
    elif auto["pilot"]:
        how = f"{ran} of {len(auto['candidates'])} candidates run on the pilot"
    else:
        how = "no pilot"
    return (
        f"auto chose {chosen['method']} ({opts or 'defaults'}): predicted "
        f"{chosen['predicted_s']:.3g} s, {error}, max_error {auto['max_error']:g}\n"
        f"  why: {chosen['reason']}; {how}; choosing took {auto['overhead_s']:.3g} s"
    )


def build_parser() -> argparse.ArgumentParser:
    from .batch.cli import add_render_arguments
    from .methods import get, names

    parser = argparse.ArgumentParser(prog="manylights", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("info", help="list OpenCL platforms and devices, and which one is used")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("render", help="rasterize a scene and shade it with many lights")
    p.add_argument("scene", nargs="?", help="a scene file (.toml or .json)")
    p.add_argument("--demo", action="store_true", help="render the built-in demo scene")
    p.add_argument("--lights", type=parse_count, default=2048, help="light count of the demo")
    p.add_argument("--resolution", type=parse_resolution, help="override, e.g. 1280x720")
    p.add_argument(
        "--precision",
        choices=["float32", "float64"],
        help="floating-point type of the shading sum (default float32)",
    )
    methods = "; ".join(f"{n}: {get(n).summary}" for n in names())
    p.add_argument(
        "--method",
        choices=names(),
        metavar="{" + ",".join(names()) + "}",
        help=f"shading method (default brute, or the scene file's). {methods}",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=OPTION_HELP,
    )
    p.add_argument(
        "--supersample",
        type=int,
        metavar="K",
        help="anti-aliasing: KxK samples per pixel (default 2, or the scene file's; 1 = off)",
    )
    p.add_argument("--filter", choices=["box", "tent"], help="anti-aliasing filter (default box)")
    p.add_argument(
        "--exposure", type=float, help="PNG exposure in stops (default: the scene's, else 0)"
    )
    p.add_argument("--out", help="output folder (default: out, or the scene file's output)")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar while shading (default: for long work on a terminal)",
    )
    add_render_arguments(p)  # --frames, --workers, --scheduler: frame sequences as a batch
    p.set_defaults(func=_cmd_render)
    for name, module in EXTRA_COMMANDS.items():
        mod = importlib.import_module(module)
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=plain_text(mod.__doc__),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(func=mod.run)
    parser.commands = sub.choices  # name → sub-command parser (for its own usage errors)
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse ``argv``; an unknown option is reported with its sub-command's usage."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        sub = parser.commands[args.command]
        sub.error(f"unrecognized arguments: {' '.join(extra)}{_close_matches(sub, extra)}")
    return args


class Terminated(SystemExit):
    """SIGTERM as an exception: cleanup (``finally``, temporary files) runs as on Ctrl-C."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated(128 + signal.SIGTERM)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print("terminated", file=sys.stderr)
        return int(exc.code)
    except (ValueError, TypeError, FileNotFoundError, RuntimeError) as exc:
        print(f"manylights {args.command}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
