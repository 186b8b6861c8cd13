"""Input files checked before anything parses them: mesh files and ``.npy`` (light) tables.

Every function here says what is wrong with the file it was given (missing, a directory,
unreadable, empty, the wrong kind of file, truncated) in a :class:`ValueError` (or
:class:`FileNotFoundError`) that names it, instead of letting a reader crash or guess.

Meshes: PLY is read by :func:`manylights.io.plyfile.read_ply` (VTK's PLY reader segfaults
on truncated binary files); every other format goes to :func:`pyvista.read` after a
header check for the formats whose headers are simple (STL: binary size or ASCII
``solid … endsolid``; OBJ: text; legacy VTK; VTK XML; glTF JSON; GLB length), with VTK's
own errors and warnings turned into a ``ValueError``. Formats without declared counts
(OBJ, ASCII legacy VTK) cut exactly at a line boundary cannot be told from a smaller
complete file; they read as what is there.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from vtkmodules.vtkCommonCore import vtkLogger

from .plyfile import read_ply

#: Mesh formats with a header check here; any other extension pyvista reads also works.
CHECKED_FORMATS = (".ply", ".obj", ".stl", ".vtk", ".vtp", ".vtu", ".gltf", ".glb")
_XML_FORMATS = (".vtp", ".vtu", ".vts", ".vtr", ".vti", ".vtm")
_NPY_MAGIC = b"\x93NUMPY"
#: A light table's columns (``w``: 1 a point light, 0 a directional one).
LIGHT_TABLE_COLUMNS = "x y z w r g b [intensity [radius]]"


def check_input_file(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is an existing, readable, non-empty file.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file is for, used in messages (e.g. ``"mesh file"``).

    Raises
    ------
    FileNotFoundError
        Nothing exists at ``path``.
    ValueError
        ``path`` is a directory or not a regular file, cannot be read, or is empty.

    Examples
    --------
    >>> import tempfile
    >>> from manylights.io.inputfiles import check_input_file
    >>> check_input_file(tempfile.gettempdir(), "mesh file")
    Traceback (most recent call last):
    ...
    ValueError: mesh file '...' is a directory, not a file
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{what} not found: {str(p)!r}")
    if p.is_dir():
        raise ValueError(f"{what} {str(p)!r} is a directory, not a file")
    if not p.is_file():
        raise ValueError(f"{what} {str(p)!r} is not a regular file")
    if not os.access(p, os.R_OK):
        raise ValueError(f"{what} {str(p)!r} cannot be read (permission denied)")
    if p.stat().st_size == 0:
        raise ValueError(f"{what} {str(p)!r} is empty (0 bytes)")
    return p


def _head(path: Path, n: int = 4096) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def _check_header(path: Path, ext: str) -> None:
    """Refuse files whose first bytes cannot be the format their extension names."""
    head, name, size = _head(path), str(path), path.stat().st_size
    if ext == ".stl":
        n_tri = int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1
        if 84 + 50 * n_tri == size:
            return  # binary STL of exactly the declared triangle count
        if not head.lstrip().lower().startswith(b"solid") or b"\0" in head:
            raise ValueError(
                f"mesh file {name!r} is not an STL file: neither ASCII ('solid ...') nor "
                f"binary with 84 + 50 * {max(n_tri, 0)} bytes (it has {size})"
            )
        with open(path, "rb") as f:
            f.seek(max(size - 512, 0))
            if b"endsolid" not in f.read().lower():
                raise ValueError(f"mesh file {name!r}: ASCII STL is truncated (no 'endsolid')")
    elif ext == ".obj":
        if b"\0" in head:
            raise ValueError(
                f"mesh file {name!r} is not an OBJ file (binary data in a text format)"
            )
    elif ext == ".vtk":
        if not head.startswith(b"# vtk DataFile"):
            raise ValueError(
                f"mesh file {name!r} is not a legacy VTK file (no '# vtk DataFile' first line)"
            )
    elif ext in _XML_FORMATS:
        start = head.lstrip(b"\xef\xbb\xbf \t\r\n")
        if not (start.startswith(b"<?xml") or start.startswith(b"<VTKFile")):
            raise ValueError(f"mesh file {name!r} is not a VTK XML file (no '<VTKFile' element)")
    elif ext == ".gltf":
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"mesh file {name!r} is not a glTF file (not JSON: {exc})") from None
        if not isinstance(doc, dict) or "asset" not in doc:
            raise ValueError(f"mesh file {name!r} is not a glTF file (no 'asset' object)")
    elif ext == ".glb":
        declared = int.from_bytes(head[8:12], "little") if len(head) >= 12 else -1
        if not head.startswith(b"glTF") or declared != size:
            raise ValueError(
                f"mesh file {name!r} is not a binary glTF file of the length its header "
                f"declares (magic {head[:4]!r}, declared {declared} bytes, file {size})"
            )


def _alert_text(alert: str) -> str:
    """A VTK alert without its pipeline dump: the lines before ``vtkInformation``, joined."""
    lines = []
    for line in alert.strip().splitlines():
        if "vtkInformation" in line or line.startswith("  "):
            break
        lines.append(line.strip())
    return " ".join(lines)[:240]


def _has_reader(path: Path) -> bool:
    from pyvista.core.utilities.reader import CLASS_READERS

    name = path.name.lower()
    return any(name.endswith(ext) for ext in CLASS_READERS)


def read_mesh(path: str | os.PathLike[str]):
    """Read a mesh file, refusing files that are missing, not meshes, or damaged.

    Parameters
    ----------
    path : str or path-like
        Any format :func:`pyvista.read` opens, chosen by the extension (case-insensitive).

    Returns
    -------
    pyvista.DataSet or pyvista.MultiBlock
        What the reader gives.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        A directory, an unreadable or empty file, an extension no reader takes (the
        message lists the checked ones), a header that is not the format's, a PLY body
        that does not match its header (see :mod:`manylights.io.plyfile`), or a file VTK
        reports errors or warnings on.

    Examples
    --------
    >>> import pathlib, tempfile, pyvista as pv
    >>> from manylights.io.inputfiles import read_mesh
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "box.stl"
    >>> pv.Cube().triangulate().save(path)
    >>> read_mesh(path).n_cells
    12
    >>> path.write_bytes(b"solid x\\n" + b"\\0" * 90)
    98
    >>> read_mesh(path)
    Traceback (most recent call last):
    ...
    ValueError: mesh file '...box.stl' is not an STL file: ...
    """
    import pyvista as pv

    p = check_input_file(path, "mesh file")
    ext = p.suffix.lower()
    if not ext:
        raise ValueError(
            f"mesh file {str(p)!r} has no extension; the format is chosen by it "
            f"(e.g. {', '.join(CHECKED_FORMATS)})"
        )
    if ext == ".ply":
        return read_ply(p)
    if not _has_reader(p):
        raise ValueError(
            f"mesh file {str(p)!r}: pyvista has no reader for {ext!r} files "
            f"(mesh formats include {', '.join(CHECKED_FORMATS)})"
        )
    _check_header(p, ext)
    failure = None
    quiet = vtkLogger.GetCurrentVerbosityCutoff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)  # the errors are reported below
    try:
        with pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False) as caught:
            try:
                mesh = pv.get_reader(str(p)).read()
            except (RuntimeError, ValueError, OSError) as exc:
                failure = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    finally:
        vtkLogger.SetStderrVerbosity(quiet)
    alerts = [_alert_text(e.alert) for e in caught.events]
    alerts = [a for a in dict.fromkeys(alerts) if a and "returned failure for request" not in a]
    if failure is not None or alerts:
        said = "; ".join(alerts[:3] + ([failure] if failure and not alerts else []))
        raise ValueError(f"mesh file {str(p)!r} is damaged or not a {ext} file: VTK says {said}")
    return mesh


def load_npy_table(path: str | os.PathLike[str], what: str) -> np.ndarray:
    """A numeric array from a ``.npy`` file (``numpy.save``), never unpickling anything.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        Not a file, unreadable, empty, not a NumPy ``.npy`` file (e.g. text), holding
        Python objects or a non-numeric dtype, or truncated.

    Examples
    --------
    >>> import pathlib, tempfile, numpy as np
    >>> from manylights.io.inputfiles import load_npy_table
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "lights.npy"
    >>> np.save(path, np.ones((2, 7)))
    >>> load_npy_table(path, "lights file").shape
    (2, 7)
    >>> path.write_text("0 0 1 1 1 1 1\\n")
    14
    >>> load_npy_table(path, "lights file")
    Traceback (most recent call last):
    ...
    ValueError: lights file '...lights.npy' is not a NumPy .npy array file ...
    """
    p = check_input_file(path, what)
    head = _head(p, 16)
    if not head.startswith(_NPY_MAGIC):
        kind = "text" if head.isascii() and b"\0" not in head else "binary data"
        raise ValueError(
            f"{what} {str(p)!r} is not a NumPy .npy array file (it holds {kind}, not the "
            f"'\\x93NUMPY' header numpy.save writes); save an (N, k) float array with numpy.save"
        )
    try:
        table = np.load(p, allow_pickle=False)
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickled" in str(exc):
            raise ValueError(
                f"{what} {str(p)!r} holds Python objects (dtype=object); it must be a numeric array"
            ) from None
        raise ValueError(f"{what} {str(p)!r} is a damaged or truncated .npy file: {exc}") from None
    except (OSError, EOFError) as exc:
        raise ValueError(f"{what} {str(p)!r} is a damaged or truncated .npy file: {exc}") from None
    if not isinstance(table, np.ndarray) or not (
        np.issubdtype(table.dtype, np.integer) or np.issubdtype(table.dtype, np.floating)
    ):
        raise ValueError(
            f"{what} {str(p)!r} must hold a real numeric array, got dtype {table.dtype}"
        )
    return table


def light_table_columns(table: np.ndarray, name: str) -> dict[str, np.ndarray]:
    """The :class:`~manylights.records.Lights` arrays of an ``(N, 7..9)`` light table.

    The one parser of the light tables of scene files (``[lights] file``) and of
    ``manylights relight --lights``: columns ``x y z w r g b [intensity [radius]]``.
    ``name`` (the file) starts every message.

    Raises ``ValueError`` for another shape and ``TypeError`` for a non-numeric table.

    Examples
    --------
    >>> import numpy as np
    >>> from manylights.io.inputfiles import light_table_columns
    >>> sorted(light_table_columns(np.ones((3, 8)), "lights.npy"))
    ['color', 'intensity', 'position']
    >>> light_table_columns(np.ones((3, 5)), "lights.npy")
    Traceback (most recent call last):
    ...
    ValueError: lights.npy must be an (N, 7..9) array (x y z w r g b [intensity [radius]]), got shape (3, 5)
    """  # noqa: E501
    table = np.asarray(table)
    if table.ndim != 2 or not 7 <= table.shape[1] <= 9:
        raise ValueError(
            f"{name} must be an (N, 7..9) array ({LIGHT_TABLE_COLUMNS}), got shape {table.shape}"
        )
    if not (np.issubdtype(table.dtype, np.floating) or np.issubdtype(table.dtype, np.integer)):
        raise TypeError(f"{name} must hold numbers, got dtype {table.dtype}")
    columns = {"position": table[:, :4], "color": table[:, 4:7]}
    if table.shape[1] >= 8:
        columns["intensity"] = table[:, 7]
    if table.shape[1] == 9:
        columns["radius"] = table[:, 8]
    return columns
