"""``relight``: every G-buffer EXR under every light set, one output file per pair."""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

from ..records import Lights, Materials
from . import manifest, options
from .inputs import file_hash, load_lights, load_materials, record_hash
from .runner import BatchSummary, Task, run_tasks
from .tasks import relight_task

NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")


def expand_gbuffers(gbuffer_paths) -> list[Path]:
    """A glob pattern (``'passes/*.exr'``), one path, or an iterable of paths → sorted paths."""
    if isinstance(gbuffer_paths, (str, os.PathLike)):
        text = os.fspath(gbuffer_paths)
        paths = sorted(glob.glob(text)) if glob.has_magic(text) else [text]
        if not paths:
            raise FileNotFoundError(f"gbuffer_paths: no file matches {text!r}")
    elif isinstance(gbuffer_paths, Iterable):
        paths = [os.fspath(p) for p in gbuffer_paths]
    else:
        raise TypeError(
            "gbuffer_paths must be a glob pattern, a path or an iterable of paths, "
            f"got {type(gbuffer_paths).__name__}"
        )
    if not paths:
        raise ValueError("gbuffer_paths is empty: nothing to relight")
    out = [Path(p).resolve() for p in paths]
    for p in out:
        if not p.is_file():
            raise FileNotFoundError(f"gbuffer_paths: G-buffer EXR {str(p)!r} not found")
    stems: dict[str, Path] = {}
    for p in out:
        if p.stem in stems and stems[p.stem] != p:
            raise ValueError(
                f"gbuffer_paths: {str(stems[p.stem])!r} and {str(p)!r} have the same name "
                f"{p.stem!r}; their outputs would collide"
            )
        stems[p.stem] = p
    return sorted(set(out))


def named_light_sets(light_sets, *, attenuation: str, d_min: float) -> dict[str, Lights]:
    """``{name: Lights}`` from Lights objects, ``.npy`` paths, or a mapping of either."""
    if isinstance(light_sets, (Lights, str, os.PathLike)):
        light_sets = [light_sets]
    if isinstance(light_sets, Mapping):
        items = list(light_sets.items())
    elif isinstance(light_sets, Iterable):
        items = []
        for i, ls in enumerate(light_sets):
            name = Path(ls).stem if isinstance(ls, (str, os.PathLike)) else f"lights{i:03d}"
            items.append((name, ls))
    else:
        raise TypeError(
            "light_sets must be Lights, a .npy path, or a list or dict of them, "
            f"got {type(light_sets).__name__}"
        )
    if not items:
        raise ValueError("light_sets is empty: give at least one light set")
    out: dict[str, Lights] = {}
    for name, ls in items:
        if not isinstance(name, str) or not NAME_PATTERN.match(name):
            raise ValueError(
                f"light set name {name!r} must be letters, digits and _.+- (it names outputs)"
            )
        if name in out:
            raise ValueError(f"light_sets: two light sets are named {name!r}")
        if isinstance(ls, Lights):
            out[name] = ls
        elif isinstance(ls, (str, os.PathLike)):
            out[name] = load_lights(ls, attenuation=attenuation, d_min=d_min)
        else:
            raise TypeError(
                f"light set {name!r} must be Lights or a .npy path, got {type(ls).__name__}"
            )
    return out


def gbuffer_input(path: Path, previous: dict | None, cache: dict[Path, dict]) -> dict:
    """``{"path", "hash", "size", "mtime_ns"}``; the hash is reused while size+mtime match."""
    if path not in cache:
        stat = manifest.stat_fields(path)
        old = (previous or {}).get("inputs", {}).get("gbuffer", {})
        if old.get("path") == str(path) and all(old.get(k) == v for k, v in stat.items()):
            digest = old["hash"]
        else:
            digest = file_hash(path)
        cache[path] = {"path": str(path), "hash": digest, **stat}
    return cache[path]


def relight(
    gbuffer_paths,
    light_sets,
    materials,
    out_dir,
    *,
    client=None,
    retries: int = 2,
    progress: bool | None = None,
    suffix: str = ".exr",
    exposure: float = 0.0,
    attenuation: str = "none",
    d_min: float = 1e-4,
    **shade_options,
) -> BatchSummary:
    """Shade every G-buffer EXR under every light set; skip outputs already current.

    Parameters
    ----------
    gbuffer_paths : str, path or iterable of paths
        G-buffer EXRs (:meth:`manylights.GBuffer.from_exr` reads them): a glob pattern such
        as ``"passes/*.exr"``, one path, or a list. File names (stems) must be unique.
    light_sets : Lights, path, list or dict
        :class:`~manylights.Lights` or ``.npy`` tables (``x y z w r g b [intensity
        [radius]]``, see :mod:`manylights.batch.inputs`); a dict gives the names, else a
        path's stem or ``lights000``, ``lights001``, ...
    materials : Materials or path
        A :class:`~manylights.Materials` or a materials TOML file.
    out_dir : path
        Outputs ``{gbuffer stem}.{light set name}{suffix}``, each with a manifest entry
        ``….json`` beside it (see :mod:`manylights.batch.manifest`).
    client : distributed.Client, optional
        Run on this Dask cluster; ``None`` runs in this process, without Dask.
    retries : int
        Extra attempts for a task that raises (``retries=2``: three in all).
    progress : bool, optional
        A progress bar over tasks (default: when stderr is a terminal).
    suffix : {".exr", ".png"}
        Output format: linear float EXR, or sRGB PNG after ``exposure`` stops.
    attenuation, d_min
        For light sets given as ``.npy`` paths (see :class:`~manylights.Lights`).
    **shade_options
        Passed to :func:`manylights.shade` (``method=``, ``precision=``, ...).

    Returns
    -------
    BatchSummary
        Tasks done, skipped, retried and failed (with their inputs and error), wall time
        and pixel-lights per second.

    Examples
    --------
    >>> import os, tempfile, numpy as np, manylights as ml
    >>> from manylights.batch import relight
    >>> d = tempfile.mkdtemp()
    >>> p = np.zeros((2, 2, 3), np.float32); n = np.tile(np.float32([0, 0, 1]), (2, 2, 1))
    >>> ml.GBuffer(p, n, np.zeros((2, 2), np.int32), eye=(0, 0, 5)).to_exr(f"{d}/a.exr")
    >>> mats = ml.Materials([[0, 0, 0]], [[0.5, 0.5, 0.5]], [[0, 0, 0]], [1])
    >>> key = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]], attenuation="inverse_square")
    >>> s = relight(f"{d}/*.exr", {"key": key}, mats, f"{d}/out", progress=False)
    >>> len(s.done), sorted(os.listdir(f"{d}/out"))
    (1, ['a.key.exr', 'a.key.exr.json'])
    >>> len(relight(f"{d}/*.exr", {"key": key}, mats, f"{d}/out", progress=False).skipped)
    1
    """
    paths = expand_gbuffers(gbuffer_paths)
    sets = named_light_sets(light_sets, attenuation=attenuation, d_min=d_min)
    if isinstance(materials, (str, os.PathLike)):
        materials = load_materials(materials)
    if not isinstance(materials, Materials):
        raise TypeError(f"materials must be Materials or a path, got {type(materials).__name__}")
    shade_opts = options.check_shade_options(shade_options, materials)
    output_opts = options.check_output_options(suffix, exposure)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shared: dict = {"materials": materials}
    set_inputs = {}
    for name, ls in sets.items():
        shared[f"lights:{name}"] = ls
        set_inputs[name] = {"name": name, "hash": record_hash(ls), "lights": len(ls)}
    mat_input = {"hash": record_hash(materials), "materials": len(materials)}
    tasks, hashes = [], {}
    for path in paths:
        for name in sets:
            output = out / f"{path.stem}.{name}{suffix}"
            gb = gbuffer_input(path, manifest.read_entry(output), hashes)
            inputs = {"gbuffer": gb, "lights": set_inputs[name], "materials": mat_input}
            ident = options.identity("relight", inputs, shade_opts, output_opts)
            key = manifest.identity_key(ident)
            spec = {
                "key": key,
                "identity": ident,
                "inputs": inputs,
                "shade": shade_opts,
                "output": str(output),
                "exposure": output_opts["exposure"],
            }
            tasks.append(
                Task(output.name, output, key, relight_task, spec, f"lights:{name}", "materials")
            )
    return run_tasks(
        tasks, shared, client=client, retries=retries, progress=progress, desc="relight"
    )
