"""Files every output goes through: atomic writes and strict JSON.

An interrupted write (Ctrl-C, a full disk, a crash) never leaves a half-written file: the
content goes to a temporary file beside the target, is flushed to disk, and is renamed
over the target with :func:`os.replace`; on any error the temporary file is removed and
the target is left as it was.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it over ``path``.

    The temporary name keeps the target's extension (``.NAME.<random>.tmp.EXT``), so
    writers that pick the format by extension (OpenImageIO, matplotlib) work. The parent
    directory is created if missing.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp{target.suffix}")
    try:
        write(os.fspath(tmp))
        fd = os.open(tmp, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], data: str | bytes) -> None:
    """Write ``data`` (UTF-8 text, or bytes) to ``path`` atomically."""
    if isinstance(data, bytes):
        atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))
    else:
        atomic_write(path, lambda tmp: Path(tmp).write_text(data, encoding="utf-8"))


def json_ready(value):
    """A strict-JSON copy of ``value``: NumPy scalars as Python numbers, non-finite floats
    as ``None``, tuples as lists, keys as strings."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_json(path: str | os.PathLike[str], doc) -> None:
    """Write ``doc`` as indented strict JSON (no NaN/Infinity: see :func:`json_ready`)."""
    write_text(path, json.dumps(json_ready(doc), indent=1, allow_nan=False) + "\n")
