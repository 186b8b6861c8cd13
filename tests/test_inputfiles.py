"""Mesh and lights files: damaged, wrong or odd files give clear errors, never a crash.

VTK's own PLY reader segfaults on truncated binary PLY; manylights reads PLY itself, so
every case here runs in the test process: a crash would take the whole run down.
"""

from __future__ import annotations

import doctest
import os
import re

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

from manylights.io import inputfiles, plyfile
from manylights.io.inputfiles import check_input_file, load_npy_table, read_mesh
from manylights.io.plyfile import PLYError, read_ply
from manylights.scene import Scene


def _mesh_variants():
    rng = np.random.default_rng(11)
    sphere = pv.Sphere(theta_resolution=9, phi_resolution=7)
    quads = pv.Plane(i_resolution=3, j_resolution=2)  # quads, with normals
    mixed = pv.PolyData(
        np.r_[sphere.points, quads.points + 2.0],
        np.r_[sphere.faces, (quads.faces.reshape(-1, 5) + [0, *[sphere.n_points] * 4]).ravel()],
    )
    noisy = pv.PolyData(
        rng.normal(size=(30, 3)), np.c_[np.full(20, 3), rng.integers(0, 30, (20, 3))]
    )
    return {"sphere": sphere, "quads": quads, "mixed": mixed, "no normals": noisy}


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
@pytest.mark.parametrize("name", list(_mesh_variants()))
def test_ply_reader_matches_vtk_on_valid_files(tmp_path, name, binary):
    mesh = _mesh_variants()[name]
    path = tmp_path / "m.ply"
    mesh.save(path, binary=binary)
    ours, vtks = read_ply(path), pv.read(path)
    np.testing.assert_array_equal(ours.faces, vtks.faces)
    np.testing.assert_allclose(ours.points, vtks.points, rtol=0, atol=0)
    if vtks.point_data.active_normals is not None:
        np.testing.assert_array_equal(ours.point_data.active_normals, vtks.point_data["Normals"])
    else:
        assert ours.point_data.active_normals is None


def test_ply_big_endian_and_types(tmp_path):
    header = (
        "ply\nformat binary_big_endian 1.0\ncomment made by hand\nelement vertex 3\n"
        "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
        "element face 1\nproperty list uint short vertex_indices\nelement extra 2\n"
        "property int value\nend_header\n"
    )
    vert = np.array(
        [(0, 0, 0, 1), (1, 0, 0, 2), (0, 1, 0, 3)],
        dtype=[("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("r", "u1")],
    )
    face = np.array([(3, (0, 1, 2))], dtype=[("n", ">u4"), ("i", ">i2", (3,))])
    extra = np.array([5, 6], ">i4")
    (tmp_path / "be.ply").write_bytes(
        header.encode() + vert.tobytes() + face.tobytes() + extra.tobytes()
    )
    mesh = read_ply(tmp_path / "be.ply")
    np.testing.assert_array_equal(mesh.points, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(mesh.faces, [3, 0, 1, 2])


def _binary_sphere(tmp_path) -> bytes:
    path = tmp_path / "src.ply"
    pv.Sphere(theta_resolution=12, phi_resolution=10).save(path)
    return path.read_bytes()


@pytest.mark.parametrize("fraction", [0.0, 0.05, 0.3, 0.6, 0.9, 0.999])
def test_truncated_binary_ply_is_refused_not_a_crash(tmp_path, fraction):
    data = _binary_sphere(tmp_path)
    body = data.index(b"end_header") + 11
    cut = data[: body + int((len(data) - body) * fraction)]
    (tmp_path / "cut.ply").write_bytes(cut)
    with pytest.raises(ValueError, match=r"PLY file '.*cut\.ply': .*truncated"):
        read_mesh(tmp_path / "cut.ply")


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_garbage_binary_ply_body_is_refused(tmp_path, seed):
    data = bytearray(_binary_sphere(tmp_path))
    body = data.index(b"end_header") + 11
    rng = np.random.default_rng(seed)
    data[body:] = rng.integers(0, 256, len(data) - body, dtype=np.uint8).tobytes()
    (tmp_path / "junk.ply").write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"junk\.ply': .*(truncated|index|vertices|bytes after)"):
        read_mesh(tmp_path / "junk.ply")


def _more_vertices(data: bytes) -> bytes:
    """The header declares 5 vertices more than the body holds."""
    return re.sub(rb"element vertex (\d+)", lambda m: b"element vertex %d" % (int(m[1]) + 5), data)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: b"plx" + d[3:], "not a PLY file"),
        (lambda d: d.replace(b"end_header", b"end_headr"), "no 'end_header'"),
        (lambda d: d.replace(b"binary_little_endian", b"binary_middle_endian"), "format"),
        (lambda d: d.replace(b"element vertex", b"element vertex x"), "element NAME COUNT"),
        (lambda d: d.replace(b"property float x", b"property quad x"), "property TYPE NAME"),
        (lambda d: d.replace(b"property float x", b"properly float x"), "unknown header keyword"),
        (_more_vertices, "truncated|outside|bytes after|vertices"),
        (lambda d: d + b"\0\0\0\0", "4 bytes after the last element"),
    ],
)
def test_bad_ply_headers(tmp_path, edit, match):
    (tmp_path / "bad.ply").write_bytes(edit(_binary_sphere(tmp_path)))
    with pytest.raises(PLYError, match=match):
        read_ply(tmp_path / "bad.ply")


def test_ply_face_indices_and_sizes_are_checked(tmp_path):
    pts = np.eye(3)
    for faces, match in (
        (np.array([3, 0, 1, 7]), r"vertex index 7 is outside \[0, 3\)"),
        (np.array([3, 0, -1, 2]), r"vertex index -1 is outside"),
        (np.array([2, 0, 1]), "face 0 has 2 vertices"),
    ):
        text = (
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
            "end_header\n"
            + "\n".join(" ".join(map(str, p)) for p in pts)
            + "\n"
            + " ".join(map(str, faces))
            + "\n"
        )
        (tmp_path / "f.ply").write_text(text)
        with pytest.raises(PLYError, match=match):
            read_ply(tmp_path / "f.ply")
    text = (tmp_path / "f.ply").read_text().replace("2 0 1", "3 0 1 x")
    (tmp_path / "f.ply").write_text(text)
    with pytest.raises(PLYError, match="not a number: 'x'"):
        read_ply(tmp_path / "f.ply")


def _other_formats(tmp_path):
    sphere = pv.Sphere(theta_resolution=10, phi_resolution=8)
    out = {}
    for name, kw in (("m.stl", {}), ("a.stl", {"binary": False}), ("m.vtk", {}), ("m.vtp", {})):
        sphere.save(tmp_path / name, **kw)
        out[name] = (tmp_path / name).read_bytes()
    return out


def test_other_formats_read_and_damaged_ones_are_refused(tmp_path):
    pv.Sphere().save(tmp_path / "m.obj")  # OBJ declares no counts: only garbage is caught
    assert read_mesh(tmp_path / "m.obj").n_cells > 0
    for name, data in _other_formats(tmp_path).items():
        mesh = read_mesh(tmp_path / name)
        assert mesh.n_cells > 0, name
        for fraction in (0.1, 0.5):
            (tmp_path / f"cut_{name}").write_bytes(data[: int(len(data) * fraction)])
            with pytest.raises(ValueError, match=rf"mesh file '.*cut_{name}'[ :]"):
                read_mesh(tmp_path / f"cut_{name}")
    rng = np.random.default_rng(5)
    for ext in (".stl", ".vtk", ".vtp", ".obj", ".gltf", ".glb"):
        junk = tmp_path / f"junk{ext}"
        junk.write_bytes(rng.integers(0, 256, 3000, dtype=np.uint8).tobytes())
        with pytest.raises(ValueError, match=rf"junk\{ext}' is (not|damaged)"):
            read_mesh(junk)


def test_gltf_opens(tmp_path):
    pl = pv.Plotter(off_screen=True)
    pl.add_mesh(pv.Sphere(theta_resolution=8, phi_resolution=8))
    pl.export_gltf(tmp_path / "m.gltf")
    pl.close()
    scene = Scene()
    info = scene.add_mesh(tmp_path / "m.gltf")
    assert info.n_triangles > 50 and info.source.endswith("m.gltf")


def test_paths_that_are_not_mesh_files(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"mesh file not found: '.*nope\.ply'"):
        read_mesh(tmp_path / "nope.ply")
    with pytest.raises(ValueError, match=r"is a directory, not a file"):
        read_mesh(tmp_path)
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.stl' is empty \(0 bytes\)"):
        read_mesh(tmp_path / "empty.stl")
    passwd = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin:/usr/sbin/nologin\n"
    (tmp_path / "passwd").write_text(passwd)
    with pytest.raises(ValueError, match=r"'.*passwd' has no extension; the format is chosen"):
        read_mesh(tmp_path / "passwd")
    (tmp_path / "passwd.ply").write_text(passwd)
    with pytest.raises(ValueError, match=r"not a PLY file \(it does not start with 'ply'\)"):
        read_mesh(tmp_path / "passwd.ply")
    (tmp_path / "passwd.xyz").write_text(passwd)
    with pytest.raises(ValueError, match=r"pyvista has no reader for '\.xyz' files"):
        read_mesh(tmp_path / "passwd.xyz")
    if os.path.exists("/etc/passwd"):
        with pytest.raises(ValueError, match="has no extension"):
            Scene().add_mesh("/etc/passwd")
    fifo = tmp_path / "pipe.ply"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="is not a regular file"):
        check_input_file(fifo, "mesh file")


def test_npy_tables(tmp_path):
    good = tmp_path / "lights.npy"
    np.save(good, np.arange(14.0).reshape(2, 7))
    np.testing.assert_array_equal(
        load_npy_table(good, "lights file"), np.arange(14.0).reshape(2, 7)
    )
    text = tmp_path / "text.npy"
    text.write_text("0 0 1 1 1 1 1\n")
    with pytest.raises(
        ValueError, match=r"text\.npy' is not a NumPy \.npy array file \(it holds text"
    ):
        load_npy_table(text, "lights file")
    objects = tmp_path / "objects.npy"
    np.save(objects, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match=r"holds Python objects \(dtype=object\)"):
        load_npy_table(objects, "lights file")
    cut = tmp_path / "cut.npy"
    cut.write_bytes(good.read_bytes()[:-20])
    with pytest.raises(ValueError, match="damaged or truncated"):
        load_npy_table(cut, "lights file")
    strings = tmp_path / "strings.npy"
    np.save(strings, np.array(["a", "b"]))
    with pytest.raises(ValueError, match="must hold a real numeric array, got dtype <U1"):
        load_npy_table(strings, "lights file")
    with pytest.raises(ValueError, match="is a directory"):
        load_npy_table(tmp_path, "lights file")


@pytest.mark.parametrize("module", [inputfiles, plyfile])
def test_docstring_examples(module):
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    result = doctest.testmod(module, optionflags=flags)
    assert result.attempted > 0 and result.failed == 0
