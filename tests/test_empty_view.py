"""Nothing in view (#11 item 4): every method fills the common stats, the CLI renders."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import manylights as ml
from manylights import cli, methods
from manylights.methods.protocol import COMMON_STATS

SCENE = """
[camera]
position = [0, 0, 5]
focal_point = [0, 0, 10]   # looking away from the ball
resolution = [16, 12]

[[materials]]
ambient = [0.1, 0.1, 0.1]
diffuse = [0.8, 0.2, 0.2]
specular = [0.5, 0.5, 0.5]
shininess = 32

[[meshes]]
path = "ball.ply"

[lights]
attenuation = "inverse_square"
position = [[0, 3, 0, 1], [1, 2, 0, 1], [0, 1, 1, 0]]
color = [[1, 1, 1], [1, 0, 0], [0, 0, 1]]

[render]
background = [0.25, 0.5, 0.75]
"""


@pytest.mark.parametrize(
    "argv",
    [
        ["--method", "auto"],
        ["--method", "lightcuts", "--option", "cut_block=4"],
        ["--method", "stochastic"],
        ["--method", "tiled", "--option", "epsilon=1e-3"],
    ],
)
def test_render_nothing_in_view(tmp_path, capsys, argv):
    pv.Sphere().save(tmp_path / "ball.ply")
    (tmp_path / "scene.toml").write_text(SCENE)
    out = tmp_path / "out" / "img.png"
    rc = cli.main(["render", str(tmp_path / "scene.toml"), "--out", str(out.parent), *argv])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "device:" in captured.out and "wrote" in captured.out
    written = sorted(p.name for p in out.parent.iterdir())
    assert any(n.endswith(".png") for n in written) and any(n.endswith(".exr") for n in written)


@pytest.mark.parametrize("name", methods.names())
def test_common_stats_with_no_foreground(name):
    gb = ml.GBuffer(np.zeros((5, 7, 3)), np.ones((5, 7, 3)), -np.ones((5, 7), int), (0, 0, 1))
    lights = ml.Lights(
        [[0, 0, 1, 1], [0, 1, 0, 0]], [[1, 1, 1]] * 2, attenuation="windowed", radius=[1, 1]
    )
    mats = ml.Materials([[0] * 3], [[0.5] * 3], [[0] * 3], [1])
    for extra in ({}, {"cut_block": 4}) if name == "lightcuts" else ({},):
        stats: dict = {}
        img = ml.shade(gb, lights, mats, method=name, stats=stats, background=(1, 0, 0), **extra)
        assert set(COMMON_STATS) <= set(stats), (name, extra)
        assert stats["method"] == name and isinstance(stats["shade_s"], float)
        np.testing.assert_array_equal(img, np.broadcast_to(np.float32([1, 0, 0]), img.shape))
        if name == "auto":
            assert stats["auto"]["chosen"]["method"] == "brute"
            assert "no foreground" in stats["auto"]["chosen"]["reason"]
