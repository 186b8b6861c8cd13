"""Batch inputs: light-set ``.npy`` tables, materials TOML files, and their content hashes.

A light-set table is an ``(N, 7..9)`` array ``x y z w r g b [intensity [radius]]`` saved with
:func:`numpy.save` (the same layout as a scene file's ``[lights] file``). A materials file is
TOML with the scene file's ``[[materials]]`` tables and nothing else::

    [[materials]]            # material 0
    ambient = [0.02, 0.02, 0.02]
    diffuse = [0.8, 0.2, 0.2]
    specular = [0.5, 0.5, 0.5]
    shininess = 32

    [[materials]]            # material 1
    ...

Content hashes (BLAKE2b, hex) identify what a task consumed, for the batch manifest: records
are hashed by their validated arrays, files by their bytes.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

import numpy as np

from ..io.inputfiles import light_table_columns, load_npy_table
from ..records import GBuffer, Lights, Materials

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Keys of one ``[[materials]]`` table.
MATERIAL_KEYS = ("ambient", "diffuse", "specular", "shininess")
HASH_BYTES = 16


def file_hash(path: str | os.PathLike[str]) -> str:
    """BLAKE2b-128 of a file's bytes, hex."""
    h = hashlib.blake2b(digest_size=HASH_BYTES)
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _update_array(h, name: str, a: np.ndarray | None) -> None:
    h.update(name.encode())
    if a is None:
        h.update(b"<none>")
        return
    a = np.ascontiguousarray(a)
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())


def record_hash(record: Lights | Materials | GBuffer) -> str:
    """BLAKE2b-128 of a validated record's arrays and settings, hex.

    Examples
    --------
    >>> import manylights as ml
    >>> a = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]])
    >>> b = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]], intensity=[1.0])
    >>> record_hash(a) == record_hash(b), record_hash(a) == record_hash(ml.Lights([[0, 0, 3, 1]], [[1, 1, 1]]))
    (True, False)
    """  # noqa: E501
    h = hashlib.blake2b(digest_size=HASH_BYTES)
    h.update(type(record).__name__.encode())
    if isinstance(record, Lights):
        for name in ("position", "color", "intensity", "radius"):
            _update_array(h, name, getattr(record, name))
        h.update(f"{record.attenuation}|{record.d_min!r}".encode())
    elif isinstance(record, Materials):
        for name in MATERIAL_KEYS:
            _update_array(h, name, getattr(record, name))
    elif isinstance(record, GBuffer):
        for name in ("position", "normal", "material_id", "eye"):
            _update_array(h, name, getattr(record, name))
    else:
        raise TypeError(
            f"record must be a Lights, Materials or GBuffer, got {type(record).__name__}"
        )
    return h.hexdigest()


def scene_hash(scene) -> str:
    """BLAKE2b-128 (hex) of a :class:`~manylights.scene.Scene`'s merged geometry and ids."""
    poly = scene.merged()
    h = hashlib.blake2b(digest_size=HASH_BYTES)
    _update_array(h, "faces", poly.faces)
    for name in ("ml_position", "ml_normal", "ml_id"):
        _update_array(h, name, poly.point_data[name])
    return h.hexdigest()


def lights_from_table(
    table: np.ndarray, *, attenuation: str = "none", d_min: float = 1e-4, name: str = "table"
) -> Lights:
    """:class:`~manylights.records.Lights` from an ``(N, 7..9)`` table (see the module doc;
    parsed by :func:`manylights.io.inputfiles.light_table_columns`, as scene files are)."""
    columns = light_table_columns(table, name)
    try:
        return Lights(**columns, attenuation=attenuation, d_min=d_min)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{name}: {exc}") from exc


def load_lights(
    path: str | os.PathLike[str], *, attenuation: str = "none", d_min: float = 1e-4
) -> Lights:
    """Read a light-set ``.npy`` table (see the module docstring).

    The file is checked by :func:`manylights.io.inputfiles.load_npy_table` (missing, empty,
    text, pickled objects, truncated: each its own message, never unpickled).

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> path = os.path.join(tempfile.mkdtemp(), "key.npy")
    >>> np.save(path, np.array([[0, 3, 0, 1, 1, 1, 1, 5.0]]))
    >>> load_lights(path, attenuation="inverse_square")
    Lights(1: 1 point, 0 directional, attenuation='inverse_square')
    """
    p = Path(path)
    if p.suffix.lower() != ".npy":
        raise ValueError(f"light set {str(p)!r}: expected a .npy table, got suffix {p.suffix!r}")
    table = load_npy_table(p, "light set")
    return lights_from_table(table, attenuation=attenuation, d_min=d_min, name=f"light set {p}")


def materials_from_tables(tables: object, *, name: str = "materials") -> Materials:
    """:class:`~manylights.records.Materials` from a list of ``[[materials]]`` tables."""
    if not isinstance(tables, list) or not tables:
        raise ValueError(f"{name}: [[materials]] must be a non-empty list of tables")
    cols: dict[str, list] = {k: [] for k in MATERIAL_KEYS}
    for i, m in enumerate(tables):
        if not isinstance(m, dict):
            raise TypeError(f"{name}: materials[{i}] must be a table, got {type(m).__name__}")
        missing = [k for k in MATERIAL_KEYS if k not in m]
        unknown = sorted(set(m) - set(MATERIAL_KEYS))
        if missing or unknown:
            raise ValueError(
                f"{name}: materials[{i}] needs exactly the keys {list(MATERIAL_KEYS)}; "
                f"missing {missing}, unknown {unknown}"
            )
        for k in MATERIAL_KEYS:
            cols[k].append(m[k])
    try:
        return Materials(**cols)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{name}: {exc}") from exc


def load_materials(path: str | os.PathLike[str]) -> Materials:
    """Read a materials TOML file (see the module docstring).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "m.toml"
    >>> _ = path.write_text(
    ...     "[[materials]]\\nambient = [0, 0, 0]\\ndiffuse = [0.8, 0.8, 0.8]\\n"
    ...     "specular = [0.2, 0.2, 0.2]\\nshininess = 16\\n")
    >>> load_materials(path)
    Materials(1)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"materials file {str(p)!r} not found")
    if p.suffix.lower() != ".toml":
        raise ValueError(f"materials file {str(p)!r} must be .toml, got suffix {p.suffix!r}")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"materials file {str(p)!r}: not valid TOML: {exc}") from exc
    unknown = sorted(set(data) - {"materials"})
    if unknown:
        raise ValueError(
            f"materials file {str(p)!r}: unknown top-level keys {unknown}; "
            "it holds only [[materials]] tables"
        )
    if "materials" not in data:
        raise ValueError(f"materials file {str(p)!r} has no [[materials]] tables")
    return materials_from_tables(data["materials"], name=f"materials file {str(p)!r}")
