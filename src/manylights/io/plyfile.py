"""A validating PLY reader: the header and every element checked before any value is used.

VTK's ``vtkPLYReader`` trusts the header: a truncated or garbage binary PLY makes it read
past its buffers and the process dies with SIGSEGV. This reader parses the header itself,
checks the file holds every element the header declares (exact size for scalar-only
binary elements, row by row for lists), checks face indices against the vertex count,
and only then builds a :class:`pyvista.PolyData`. Vertex ``x y z`` become the points,
``nx ny nz`` (if all three are there) the active point normals, and the ``face`` element's
list property (``vertex_indices`` or ``vertex_index``) the polygons; other elements and
properties are checked and skipped.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: PLY scalar type names (both spellings of the spec) → NumPy type characters.
SCALAR_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_FACE_LISTS = ("vertex_indices", "vertex_index")


class PLYError(ValueError):
    """A PLY file that cannot be read; the message names the file and what is wrong."""


@dataclass
class Property:
    name: str
    dtype: str  # NumPy type character, e.g. "f4"
    count_dtype: str | None = None  # list properties: type of the per-row count


@dataclass
class Element:
    name: str
    count: int
    properties: list[Property]


def _parse_header(name: str, data: bytes) -> tuple[str, list[Element], int]:
    """``(format, elements, offset of the body)``; PLYError for any malformed line."""
    if not data.startswith(b"ply"):
        raise PLYError(f"{name}: not a PLY file (it does not start with 'ply')")
    end = data.find(b"end_header")
    if end < 0:
        raise PLYError(f"{name}: PLY header has no 'end_header' line")
    body = end + len(b"end_header")
    if data[body : body + 2] == b"\r\n":
        body += 2
    elif data[body : body + 1] in (b"\n", b"\r"):
        body += 1
    else:
        raise PLYError(f"{name}: 'end_header' must end its line")
    try:
        lines = data[:end].decode("ascii").splitlines()[1:]
    except UnicodeDecodeError:
        raise PLYError(f"{name}: PLY header is not ASCII text") from None
    fmt, elements = None, []
    for number, line in enumerate(lines, start=2):
        words = line.split()
        where = f"{name}: header line {number} {line.strip()!r}"
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) != 3 or words[1] not in FORMATS or words[2] != "1.0":
                raise PLYError(f"{where}: expected 'format <{'|'.join(FORMATS)}> 1.0'")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise PLYError(f"{where}: expected 'element NAME COUNT'")
            elements.append(Element(words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                raise PLYError(f"{where}: property before any element")
            if len(words) == 3 and words[1] in SCALAR_TYPES:
                elements[-1].properties.append(Property(words[2], SCALAR_TYPES[words[1]]))
            elif (
                len(words) == 5
                and words[1] == "list"
                and words[2] in SCALAR_TYPES
                and SCALAR_TYPES[words[2]][0] in "iu"
                and words[3] in SCALAR_TYPES
            ):
                elements[-1].properties.append(
                    Property(words[4], SCALAR_TYPES[words[3]], SCALAR_TYPES[words[2]])
                )
            else:
                raise PLYError(
                    f"{where}: expected 'property TYPE NAME' or 'property list "
                    f"INTTYPE TYPE NAME' with TYPE one of {sorted(set(SCALAR_TYPES))}"
                )
        else:
            raise PLYError(f"{where}: unknown header keyword {words[0]!r}")
    if fmt is None:
        raise PLYError(f"{name}: PLY header has no 'format' line")
    return fmt, elements, body


def _binary_lists(
    name: str, data: bytes, offset: int, element: Element, order: str
) -> tuple[dict[str, object], int]:
    """Read a binary element with list properties; returns ({name: values}, new offset).

    Fast path: every row has the list lengths of the first row (triangle or quad meshes),
    checked over all rows at once. Otherwise the rows are walked one by one.
    """
    props = element.properties
    size = len(data)

    def row_dtype(counts: list[int]) -> np.dtype:
        fields = []
        for p, c in zip(props, counts, strict=True):
            if p.count_dtype is None:
                fields.append((p.name, order + p.dtype))
            else:
                fields += [(f"{p.name}#n", order + p.count_dtype), (p.name, order + p.dtype, (c,))]
        return np.dtype(fields)

    def first_counts(at: int) -> list[int] | None:
        counts = []
        for p in props:
            if p.count_dtype is None:
                at += np.dtype(p.dtype).itemsize
                counts.append(-1)
                continue
            width = np.dtype(p.count_dtype).itemsize
            if at + width > size:
                return None
            c = int(np.frombuffer(data, order + p.count_dtype, 1, at)[0])
            if c < 0:
                return None
            counts.append(c)
            at += width + c * np.dtype(p.dtype).itemsize
        return counts

    if element.count == 0:
        return {p.name: [] for p in props}, offset
    counts = first_counts(offset)
    if counts is None:
        raise PLYError(f"{name}: element {element.name!r} row 0 is truncated or has a bad count")
    dt = row_dtype([max(c, 0) for c in counts])
    if offset + element.count * dt.itemsize <= size:
        rows = np.frombuffer(data, dt, element.count, offset)
        if all(
            np.all(rows[f"{p.name}#n"] == c)
            for p, c in zip(props, counts, strict=True)
            if p.count_dtype
        ):
            out = {p.name: rows[p.name] for p in props}
            return out, offset + element.count * dt.itemsize
    values: dict[str, list] = {p.name: [] for p in props}
    for row in range(element.count):
        counts = first_counts(offset)
        if counts is None:
            raise PLYError(
                f"{name}: element {element.name!r} row {row} of {element.count} is "
                f"truncated or has a bad list count (file is {size} bytes)"
            )
        dt = row_dtype([max(c, 0) for c in counts])
        if offset + dt.itemsize > size:
            raise PLYError(
                f"{name}: element {element.name!r} row {row} of {element.count} is "
                f"truncated (file is {size} bytes)"
            )
        rec = np.frombuffer(data, dt, 1, offset)[0]
        for p in props:
            values[p.name].append(rec[p.name])
        offset += dt.itemsize
    return values, offset


def _read_binary(name: str, fmt: str, data: bytes, offset: int, elements: list[Element]):
    order = FORMATS[fmt]
    out = {}
    for element in elements:
        if any(p.count_dtype for p in element.properties):
            out[element.name], offset = _binary_lists(name, data, offset, element, order)
            continue
        dt = np.dtype([(p.name, order + p.dtype) for p in element.properties])
        need = element.count * dt.itemsize
        if offset + need > len(data):
            raise PLYError(
                f"{name}: truncated: element {element.name!r} needs {need} bytes "
                f"({element.count} rows of {dt.itemsize}) at offset {offset}, but the "
                f"file has {max(len(data) - offset, 0)} left"
            )
        rows = np.frombuffer(data, dt, element.count, offset) if dt.itemsize else None
        out[element.name] = {p.name: rows[p.name] for p in element.properties}
        offset += need
    if offset != len(data):
        raise PLYError(
            f"{name}: {len(data) - offset} bytes after the last element the header declares"
        )
    return out


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _ascii_values(name: str, text: bytes) -> np.ndarray:
    """Every whitespace-separated value of an ascii PLY body as float64 (exact for ints)."""
    try:
        body = text.decode("ascii")
    except UnicodeDecodeError:
        raise PLYError(f"{name}: ascii PLY body holds non-ASCII bytes") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)  # NumPy < 2 warns, then stops
            values = np.fromstring(body, dtype=np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        tokens = body.split()
        bad = next((t for t in tokens if not _is_number(t)), "?")
        raise PLYError(
            f"{name}: ascii PLY body holds a value that is not a number: {bad[:40]!r}"
        ) from None
    return values


def _read_ascii(name: str, data: bytes, offset: int, elements: list[Element]):
    values = _ascii_values(name, data[offset:])
    at, out = 0, {}

    def take(n: int, element: Element, row: int, dtype: str = "f8") -> np.ndarray:
        nonlocal at
        if at + n > len(values):
            raise PLYError(
                f"{name}: truncated: element {element.name!r} row {row} of {element.count} "
                f"needs {n} more values, the file has {len(values) - at}"
            )
        at += n
        chunk = values[at - n : at]
        if dtype[0] != "f" and not np.all(np.mod(chunk, 1) == 0):
            raise PLYError(
                f"{name}: element {element.name!r} row {row}: {dtype} property holds "
                f"a non-integer {chunk[np.mod(chunk, 1) != 0][0]!r}"
            )
        return chunk

    for element in elements:
        props = element.properties
        if not any(p.count_dtype for p in props):
            table = take(element.count * len(props), element, 0).reshape(element.count, -1)
            out[element.name] = {p.name: table[:, k] for k, p in enumerate(props)}
            continue
        fixed = _ascii_fixed_rows(values, at, element)
        if fixed is not None:
            out[element.name], at = fixed
            continue
        rows: dict[str, list] = {p.name: [] for p in props}
        for row in range(element.count):
            for p in props:
                if p.count_dtype is None:
                    rows[p.name].append(take(1, element, row, p.dtype)[0])
                    continue
                n = int(take(1, element, row, "i8")[0])
                if n < 0:
                    raise PLYError(f"{name}: element {element.name!r} row {row}: count {n} < 0")
                rows[p.name].append(take(n, element, row, p.dtype))
        out[element.name] = rows
    if at != len(values):
        raise PLYError(f"{name}: {len(values) - at} values after the last declared element")
    return out


def _ascii_fixed_rows(values: np.ndarray, at: int, element: Element):
    """Rows that all have the first row's list lengths, read at once; None otherwise."""
    widths, pos = [], at
    for p in element.properties:
        if p.count_dtype is None:
            widths.append(1)
            pos += 1
            continue
        if pos >= len(values) or not (values[pos] >= 0 and values[pos] % 1 == 0):
            return None
        widths.append(1 + int(values[pos]))
        pos += widths[-1]
    width = sum(widths)
    if element.count == 0 or at + element.count * width > len(values):
        return None
    table = values[at : at + element.count * width].reshape(element.count, width)
    out, col = {}, 0
    for p, w in zip(element.properties, widths, strict=True):
        if p.count_dtype is None:
            out[p.name] = table[:, col]
        elif np.all(table[:, col] == w - 1):
            chunk = table[:, col + 1 : col + w]
            if p.dtype[0] != "f" and not np.all(np.mod(chunk, 1) == 0):
                return None  # the row-by-row reader names the bad value
            out[p.name] = chunk.astype(np.int64) if p.dtype[0] != "f" else chunk
        else:
            return None
        col += w
    return out, at + element.count * width


def _faces(name: str, lists: object, n_points: int) -> np.ndarray:
    """VTK's flat face array ``[n, i0, .., n, ...]`` from a list property, indices checked."""
    if isinstance(lists, np.ndarray):  # fixed-length rows: (m, k)
        faces = lists.astype(np.int64).reshape(len(lists), -1)
        sizes = np.full(len(faces), faces.shape[1], np.int64)
        flat_idx = faces.reshape(-1)
        flat = np.c_[sizes, faces].reshape(-1)
    else:
        rows = [np.asarray(r, np.int64).reshape(-1) for r in lists]
        sizes = np.array([len(r) for r in rows], np.int64)
        flat_idx = np.concatenate(rows) if rows else np.empty(0, np.int64)
        flat = np.concatenate([np.r_[len(r), r] for r in rows]) if rows else flat_idx
    if sizes.size and sizes.min() < 3:
        row = int(np.argmin(sizes))
        raise PLYError(f"{name}: face {row} has {sizes[row]} vertices; faces need at least 3")
    bad = (flat_idx < 0) | (flat_idx >= n_points)
    if bad.any():
        raise PLYError(
            f"{name}: face vertex index {int(flat_idx[bad][0])} is outside [0, {n_points}) "
            f"({int(bad.sum())} such indices)"
        )
    return flat


def read_ply(path: str | Path):
    """Read a PLY mesh (ascii or binary, either byte order) into a :class:`pyvista.PolyData`.

    Parameters
    ----------
    path : str or pathlib.Path
        A PLY file with a ``vertex`` element holding ``x y z`` (any numeric types) and,
        optionally, a ``face`` element with a list property ``vertex_indices``.

    Returns
    -------
    pyvista.PolyData
        Points in float64, polygons as stored, and ``nx ny nz`` as active point normals
        when the vertex element has all three.

    Raises
    ------
    PLYError
        (a ``ValueError``) naming the file for a malformed header, a body shorter or
        longer than the header declares, a non-number, a face with fewer than 3 vertices
        or a vertex index out of range.

    Examples
    --------
    >>> import os, tempfile, pyvista as pv
    >>> from manylights.io.plyfile import read_ply
    >>> path = os.path.join(tempfile.mkdtemp(), "ball.ply")
    >>> pv.Sphere(theta_resolution=8, phi_resolution=8).save(path)
    >>> mesh = read_ply(path)
    >>> mesh.n_points, mesh.n_cells, mesh.point_data.active_normals is not None
    (50, 96, True)
    """
    import pyvista as pv

    name = f"PLY file {str(path)!r}"
    data = Path(path).read_bytes()
    fmt, elements, offset = _parse_header(name, data)
    if fmt == "ascii":
        values = _read_ascii(name, data, offset, elements)
    else:
        values = _read_binary(name, fmt, data, offset, elements)
    vertex = values.get("vertex")
    if vertex is None or not all(k in vertex for k in "xyz"):
        raise PLYError(f"{name}: PLY needs a 'vertex' element with properties x, y, z")
    if any(isinstance(vertex[k], list) for k in "xyz"):
        raise PLYError(f"{name}: vertex x, y, z must be scalar properties, not lists")
    points = np.column_stack([np.asarray(vertex[k], np.float64) for k in "xyz"])
    face = values.get("face", {})
    key = next((k for k in _FACE_LISTS if k in face), None)
    if face and key is None:
        raise PLYError(
            f"{name}: element 'face' has none of the list properties {list(_FACE_LISTS)}"
        )
    if key is not None:
        mesh = pv.PolyData(points, faces=_faces(name, face[key], len(points)))
    else:
        mesh = pv.PolyData(points)
    if all(k in vertex for k in ("nx", "ny", "nz")):
        normals = np.column_stack([np.asarray(vertex[k], np.float64) for k in ("nx", "ny", "nz")])
        mesh.point_data.active_normals = normals  # stored as "Normals"
    return mesh
