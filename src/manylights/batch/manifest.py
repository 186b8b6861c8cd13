"""The batch manifest: one small JSON file beside each output, written atomically.

``out/a.key.exr`` has its entry in ``out/a.key.exr.json``::

    {"key": "<hash of everything the output depends on>",
     "identity": {"kind": ..., "version": ..., "inputs": {name: content hash}, "shade": {...},
                  "output": {...}},
     "inputs": {name: {"path": ..., "hash": ..., "size": ..., "mtime_ns": ...}},
     "method": "brute", "pixel_lights": ..., "timings": {...}, "stats": {...},
     "output": {"size": ..., "mtime_ns": ..., "hash": ...}, "worker": ..., "created": ...}

The ``key`` hashes the ``identity`` only: inputs' *content* hashes (not their paths), the
shading options, the output settings and the manylights version. An output is current when
its entry exists, the key matches and the output file still has the size and modification
time recorded after it was renamed into place. One file per output means concurrent tasks
never write the same manifest file; each write is a temporary file + :func:`os.replace`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..io.files import is_temporary_of, write_text

#: Suffix appended to an output's name to get its manifest entry.
ENTRY_SUFFIX = ".json"


def canonical(value: object, name: str = "value") -> object:
    """``value`` as plain JSON types (tuples/arrays → lists, NumPy scalars → Python).

    Raises ``TypeError`` naming ``name`` for anything else (e.g. a ``pyopencl.Device``).
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
        return v
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, np.ndarray):
        return canonical(value.tolist(), name)
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{name}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): canonical(v, f"{name}[{k!r}]") for k, v in sorted(value.items())}
    raise TypeError(
        f"{name} must be a number, string, bool, None or a list/dict of them to be "
        f"recorded in the batch manifest, got {type(value).__name__}"
    )


def identity_key(identity: dict) -> str:
    """BLAKE2b-128 (hex) of the canonical JSON of ``identity``."""
    text = json.dumps(canonical(identity, "identity"), sort_keys=True, separators=(",", ":"))
    return hashlib.blake2b(text.encode(), digest_size=16).hexdigest()


def entry_path(output: str | os.PathLike[str]) -> Path:
    """The manifest entry beside ``output``."""
    out = Path(output)
    return out.with_name(out.name + ENTRY_SUFFIX)


def read_entry(output: str | os.PathLike[str]) -> dict | None:
    """The manifest entry of ``output``, or None when missing or unreadable."""
    try:
        entry = json.loads(entry_path(output).read_text())
    except (OSError, ValueError):
        return None
    return entry if isinstance(entry, dict) else None


def stat_fields(path: str | os.PathLike[str]) -> dict:
    """``{"size", "mtime_ns"}`` of a file (its cheap fingerprint)."""
    st = os.stat(path)
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def is_current(output: str | os.PathLike[str], key: str) -> bool:
    """True when ``output`` exists with an entry for ``key`` and was not touched since."""
    entry = read_entry(output)
    if entry is None or entry.get("key") != key:
        return False
    try:
        now = stat_fields(output)
    except OSError:
        return False
    recorded = entry.get("output") or {}
    return all(recorded.get(k) == v for k, v in now.items())


def write_entry(output: str | os.PathLike[str], entry: dict) -> None:
    """Write the manifest entry of ``output`` (atomically)."""
    text = json.dumps(canonical(entry, "manifest entry"), indent=1, sort_keys=True) + "\n"
    write_text(entry_path(output), text)


def remove_temporaries(outputs: Iterable[str | os.PathLike[str]]) -> int:
    """Delete leftover temporary files of ``outputs`` (a killed writer's); return the count.

    Only the temporaries (:func:`manylights.io.files.temp_path`) of these outputs and of their
    manifest entries are touched.
    """
    by_dir: dict[Path, set[str]] = {}
    for out in outputs:
        p = Path(out)
        by_dir.setdefault(p.parent, set()).update((p.name, entry_path(p).name))
    removed = 0
    for folder, names in by_dir.items():
        try:
            listing = os.listdir(folder)
        except OSError:
            continue
        for fname in listing:
            if any(is_temporary_of(fname, n) for n in names):
                try:
                    (folder / fname).unlink()
                    removed += 1
                except FileNotFoundError:
                    pass
    return removed
