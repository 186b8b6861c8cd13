"""Files every output goes through: atomic writes and strict JSON.

An interrupted write (Ctrl-C, a full disk, a crash) never leaves a half-written file: the
content goes to a temporary file beside the target, is flushed to disk, and is renamed
over the target with :func:`os.replace`; on any error the temporary file is removed and
the target is left as it was.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: The longest file name (bytes) of common file systems (ext4, XFS, APFS, NTFS).
NAME_MAX = 255
#: Marker in every temporary file name.
TMP_MARK = ".tmp"
_SUFFIX_MAX = 16


def _temp_parts(name: str) -> tuple[str, str]:
    """``(head, suffix)`` of the temporaries of a file called ``name``: each is
    ``head + ".<8 hex>.tmp" + suffix``; a long ``name`` is cut short in ``head`` and a hash
    of the whole name is added, so a head names one file."""
    suffix = Path(name).suffix
    suffix = suffix if len(suffix.encode()) <= _SUFFIX_MAX else ""
    tail = len(f".{'0' * 8}{TMP_MARK}{suffix}".encode())
    if 1 + len(name.encode()) + tail <= NAME_MAX:
        return "." + name, suffix
    digest = hashlib.blake2b(name.encode(), digest_size=4).hexdigest()
    cut = name.encode()[: NAME_MAX - tail - 1 - 9].decode("utf-8", errors="ignore")
    return f".{cut}~{digest}", suffix


def temp_path(path: str | os.PathLike[str]) -> Path:
    """A fresh temporary name beside ``path``: ``.NAME.<8 hex>.tmp.EXT``.

    It keeps the target's extension (writers such as OpenImageIO pick the format by it)
    and never exceeds :data:`NAME_MAX` bytes: a long ``NAME`` is cut short (plus a hash of
    the whole name), so any name that is valid for the target is valid for its temporary.

    >>> t = temp_path("out/" + "a" * 250 + ".exr")
    >>> len(t.name.encode()) <= NAME_MAX and t.name.endswith(".tmp.exr")
    True
    """
    target = Path(path)
    head, suffix = _temp_parts(target.name)
    return target.with_name(f"{head}.{secrets.token_hex(4)}{TMP_MARK}{suffix}")


def is_temporary_of(file_name: str, name: str) -> bool:
    """True when ``file_name`` is a :func:`temp_path` name of a file called ``name``.

    >>> is_temporary_of(temp_path("a.exr").name, "a.exr"), is_temporary_of(".b.exr.x", "b.exr")
    (True, False)
    """
    head, suffix = _temp_parts(name)
    pattern = re.escape(head) + r"\.[0-9a-f]{8}" + re.escape(TMP_MARK + suffix)
    return re.fullmatch(pattern, file_name) is not None


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it over ``path``.

    The temporary name (:func:`temp_path`) keeps the target's extension, so writers that
    pick the format by extension (OpenImageIO, matplotlib) work, and stays within
    :data:`NAME_MAX`. The parent directory is created if missing.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(target)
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
