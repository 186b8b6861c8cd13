"""Options: method option values are checked by name (#11), numpy scalars are numbers, seeds
are whole; the command lines' parsers for counts and ``--option KEY=VALUE``."""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from conftest import plane_scene

METHOD_OPTS = {"tiled": {"epsilon": 1e-3}, "clustered": {"epsilon": 1e-3}}


@pytest.mark.parametrize(
    ("method", "options", "match"),
    [
        ("tiled", {"epsilon": "abc"}, r"epsilon must be a finite number > 0 or None, got 'abc'"),
        ("clustered", {"epsilon": [1e-3]}, r"epsilon must be .*, got \[0\.001\]"),
        ("tiled", {"tile_size": 8.0}, r"tile_size must be an integer in \[1, 4096\], got 8\.0"),
        ("auto", {"truth_pixels": 0}, r"truth_pixels must be an integer >= 1, got 0"),
        ("auto", {"seed": "x"}, r"seed must be an integer >= 0, got 'x'"),
        ("auto", {"max_error": "0.1"}, r"max_error must be a number in \(0, 1\)"),
        ("lightcuts", {"tree_seed": -1}, r"tree_seed must be an integer >= 0, got -1"),
        ("lightcuts", {"tree_seed": 1.5}, r"tree_seed must be an integer >= 0, got 1\.5"),
        ("lightcuts", {"criterion": 3}, r"criterion=3 is not valid; expected one of 'hoeffding'"),
        ("stochastic", {"seed": "x"}, r"seed must be an integer in \[0, 4294967295\], got 'x'"),
        ("stochastic", {"seed": 2**32}, r"seed must be an integer in \[0, 4294967295\]"),
        ("stochastic", {"tree_seed": True}, r"tree_seed must be an integer >= 0, got True"),
        ("brute", {"compensated": 1}, r"compensated must be True or False, got 1"),
    ],
)
def test_option_values_named(method, options, match):
    gb, mats, lp, col = plane_scene()
    lights = ml.Lights(lp, col, attenuation="inverse_square")
    opts = {**METHOD_OPTS.get(method, {}), **options}
    with pytest.raises((ValueError, TypeError), match=match):
        ml.shade(gb, lights, mats, method=method, **opts)


@pytest.mark.parametrize(
    ("method", "numpy_opts"),
    [
        ("tiled", {"epsilon": np.float32(0.02), "tile_size": np.int64(8)}),
        ("clustered", {"epsilon": np.float64(1e-3), "slices": np.int32(4)}),
        ("lightcuts", {"error_threshold": np.float32(0.02), "max_cut": np.int64(64)}),
        ("stochastic", {"samples": np.int64(16), "seed": np.uint32(7)}),
        ("brute", {"specialize": np.bool_(False)}),
    ],
)
def test_numpy_scalars_are_numbers(method, numpy_opts):
    gb, mats, lp, col = plane_scene()
    lights = ml.Lights(lp, col, attenuation="inverse_square")
    plain = {k: v.item() for k, v in numpy_opts.items()}
    got = ml.shade(gb, lights, mats, method=method, **numpy_opts)
    np.testing.assert_array_equal(got, ml.shade(gb, lights, mats, method=method, **plain))


def test_stochastic_seed_uses_all_its_bits():
    gb, mats, lp, col = plane_scene(n=200)
    lights = ml.Lights(lp, col, attenuation="inverse_square")
    run = {"method": "stochastic", "samples": 4}
    top = ml.shade(gb, lights, mats, seed=2**32 - 1, **run)
    assert not np.array_equal(top, ml.shade(gb, lights, mats, seed=0, **run))
    with pytest.raises(ValueError, match="seed must be an integer in"):
        ml.shade(gb, lights, mats, seed=2**32, **run)


def test_every_option_has_a_declared_type():
    from manylights import methods

    for m in methods.REGISTRY.values():
        assert set(m.option_types) == set(m.options), m.name
        for name, default in m.options.items():
            assert m.option_types[name].check(name, default) == default


@pytest.mark.parametrize("command", [["render", "--demo", "--lights"], ["bench", "--lights"]])
@pytest.mark.parametrize(
    ("text", "value"), [("1e5", 100_000), ("2048", 2048), ("100_000", 100_000), ("-5", None)]
)
def test_one_parser_for_counts(command, text, value):
    from manylights import cli

    parser = cli.build_parser()
    if value is None:
        with pytest.raises(SystemExit):
            parser.parse_args([*command, text])
        return
    got = parser.parse_args([*command, text]).lights
    assert got == value or got == (value,)


@pytest.mark.parametrize("text", ["-5", "0", "1.5", "abc", "inf", ""])
def test_counts_refused_with_their_text(text):
    import argparse

    from manylights.argtypes import parse_count

    with pytest.raises(argparse.ArgumentTypeError, match=repr(text).replace(".", r"\.")):
        parse_count(text)


@pytest.mark.parametrize(
    ("items", "expected"),
    [
        (["tile_size=16", "epsilon=1e-3"], {"tile_size": 16, "epsilon": 1e-3}),
        (["specialize=false", "compensated=TRUE"], {"specialize": False, "compensated": True}),
        (["epsilon=none", "seed=None"], {"epsilon": None, "seed": None}),
        (["precision=float64", "name=Key Light"], {"precision": "float64", "name": "Key Light"}),
        (["note=a=b", " max_cut =100_000"], {"note": "a=b", "max_cut": 100_000}),
        ([], {}),
    ],
)  # fmt: skip
def test_option_parser_types_values(items, expected):
    from manylights.argtypes import parse_options

    got = parse_options(items)
    assert got == expected
    assert [type(v) for v in got.values()] == [type(v) for v in expected.values()]


@pytest.mark.parametrize(
    ("items", "match"),
    [
        (["max_error"], r"--option must look like KEY=VALUE, got 'max_error'"),
        (["=0.1"], r"--option must look like KEY=VALUE, got '=0\.1'"),
        (["seed=1", "seed=2"], r"--option seed is given twice \(seed=1 and 'seed=2'\)"),
        (["max_error=nan"], r"--option max_error: must be a finite number, got 'nan'"),
        (["epsilon=1e400"], r"--option epsilon: must be a finite number, got '1e400'"),
    ],
)
def test_option_parser_refuses(items, match):
    from manylights.argtypes import parse_options

    with pytest.raises(ValueError, match=match):
        parse_options(items)


@pytest.mark.parametrize("command", ["render", "relight"])
def test_render_and_relight_read_options_alike(command, monkeypatch, tmp_path):
    """``render`` (in-process and ``--frames``) and ``relight`` hand the same typed options
    to the method: ``--option specialize=false`` is False everywhere, not the text."""
    from manylights import cli
    from manylights.batch import cli as batch_cli
    from manylights.batch import relighting

    seen = {}

    def record(*args, **kwargs):
        seen.update(kwargs)
        raise SystemExit(0)

    argv = ["--option", "specialize=false", "--option", "tile_size=8"]
    if command == "render":
        monkeypatch.setattr(batch_cli, "run_frames", lambda args, opts: record(**opts))
        argv = ["render", str(tmp_path / "s.toml"), "--frames", "0:2", *argv]
    else:
        monkeypatch.setattr(relighting, "relight", record)
        (tmp_path / "g.exr").write_bytes(b"")
        argv = ["relight", str(tmp_path / "g.exr"), "--lights", "l.npy", "--materials", "m.toml",
                "--out", str(tmp_path / "o"), *argv]  # fmt: skip
    with pytest.raises(SystemExit):
        cli.main(argv)
    assert seen["specialize"] is False and seen["tile_size"] == 8


def test_argtypes_examples_run():
    import doctest

    from manylights import argtypes

    result = doctest.testmod(argtypes, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 2 and result.failed == 0
