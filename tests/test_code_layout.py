"""The code's shape: files readable in one sitting, no import cycles, no private imports."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import manylights
from manylights.device.runtime import kernel_dir

PACKAGE = Path(manylights.__file__).parent
#: Longest source file (lines) in src/ and kernels/ (the guide's "~400 lines").
MAX_LINES = 400
#: None known: exr.py no longer imports records (issue #13) and image's OpenImageIO
#: writer is public.
KNOWN_CYCLES: set[frozenset[str]] = set()
KNOWN_PRIVATE: set[tuple[str, str, str]] = set()


def modules() -> dict[str, Path]:
    """``dotted name -> path`` of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]):
    """``(target module, imported name or None)`` of every import in the module, function
    bodies included (a lazy import is a dependency all the same)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    text = path.read_text()
    if path.name == "__init__.py" and "pkgutil.iter_modules" in text:  # imports them all
        yield from ((m, None) for m in known if m.rpartition(".")[0] == name)
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("manylights"):
                    yield alias.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not source.startswith("manylights"):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                yield (sub, None) if sub in known else (source, alias.name)


def test_no_file_is_longer_than_one_sitting():
    paths = [*PACKAGE.rglob("*.py"), *PACKAGE.rglob("*.c"), *Path(kernel_dir()).iterdir()]
    long = {p.name: n for p in paths if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_no_import_cycles():
    known = modules()
    graph = {
        n: {t for t, _ in imports(n, p, known) if t in known and t != n} for n, p in known.items()
    }
    cycles = set()

    def visit(node, stack):
        for nxt in graph[node]:
            if nxt in stack:
                cycles.add(frozenset(stack[stack.index(nxt) :]))
            elif len(stack) < 12:
                visit(nxt, [*stack, nxt])

    for start in graph:
        visit(start, [start])
    assert cycles <= KNOWN_CYCLES, cycles - KNOWN_CYCLES


def test_the_methods_never_import_shade():
    """The registry is imported by shade(), never the other way round."""
    known = modules()
    for name, path in known.items():
        if name.startswith("manylights.methods"):
            assert "manylights.shading" not in {t for t, _ in imports(name, path, known)}, name


def test_no_private_names_imported_across_modules():
    known = modules()
    found = {
        (name, source, alias)
        for name, path in known.items()
        for source, alias in imports(name, path, known)
        if alias and alias.startswith("_") and not alias.startswith("__")  # dunders are public
    }
    assert found <= KNOWN_PRIVATE, found - KNOWN_PRIVATE


@pytest.mark.parametrize("name", ["io.image", "bench.report", "stability.report"])
def test_one_atomic_writer(name):
    """Outputs go through manylights.io.files, not a writer of their own."""
    text = (PACKAGE / (name.replace(".", "/") + ".py")).read_text()
    assert "os.replace" not in text and "mkstemp" not in text


def test_no_private_modules():
    """A module imported across the package has a public name (``validation``, not
    ``_validate``)."""
    private = [n for n in modules() if any(p.startswith("_") for p in n.split("."))]
    assert not private, private


def test_no_module_only_re_exports():
    """No compatibility shims: every module other than a package's ``__init__`` defines
    something (a function, class or constant), not just imports."""
    shims = []
    for name, path in modules().items():
        if path.name == "__init__.py":
            continue
        body = ast.parse(path.read_text()).body
        defines = [
            n
            for n in body
            if not isinstance(n, ast.Import | ast.ImportFrom)
            and not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))  # docstring
            and not (
                isinstance(n, ast.Assign)
                and [getattr(t, "id", None) for t in n.targets] == ["__all__"]
            )
        ]
        if not defines:
            shims.append(name)
    assert not shims, shims


@pytest.mark.parametrize(
    "package, members",
    [
        ("io", {"image", "exr", "exr_channels", "exr_pixels", "scenefile", "inputfiles",
                "plyfile", "files"}),
        ("device", {"runtime", "kernel_interface", "kernel_config", "layout", "buffers",
                    "fma_peak"}),
    ],
)  # fmt: skip
def test_pipeline_layout(package, members):
    """File I/O lives in ``manylights.io``, the OpenCL side in ``manylights.device``; none of
    those modules is also (or still) at the top level, and the kernels stay package data."""
    known = modules()
    assert {
        n.rpartition(".")[2] for n in known if n.startswith(f"manylights.{package}.")
    } >= members
    assert not {f"manylights.{m}" for m in members} & set(known)
    assert (
        Path(kernel_dir()) == PACKAGE / "kernels" and (PACKAGE / "kernels" / "layout.h").is_file()
    )
