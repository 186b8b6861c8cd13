"""The command line as a new user meets it: plain help, every option explained, the method
choices from the registry, usage errors from the right sub-command, SIGTERM cleans up."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from manylights.cli import build_parser, main, plain_text
from manylights.methods import get, names


def help_of(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as info:
        main([*argv, "--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", [(), ("render",), ("bench",), ("stability",), ("relight",)])
def test_help_is_plain_text(capsys, command):
    text = help_of(capsys, *command)
    assert "``" not in text and not re.search(r":[a-z]+:`", text), text
    assert "registered below" not in text


def test_every_render_option_has_help_and_method_lists_the_registry(capsys):
    render = build_parser().commands["render"]
    silent = [a.option_strings for a in render._actions if a.option_strings and not a.help]
    assert silent == []
    text = re.sub(r"\s+", "", help_of(capsys, "render"))  # argparse wraps lines (and at "-")
    for name in names():  # every registered method, with its one-line summary
        assert f"{name}:" in text and re.sub(r"\s+", "", get(name).summary) in text
    assert "--precision{float32,float64}" in text and "progressbar" in text


def test_an_unknown_method_is_refused_with_the_choices(capsys):
    with pytest.raises(SystemExit) as info:
        main(["render", "--demo", "--method", "lightcut"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "usage: manylights render" in err
    assert "invalid choice: 'lightcut'" in err and "lightcuts" in err


def test_a_mistyped_option_gets_render_usage_and_a_suggestion(capsys):
    with pytest.raises(SystemExit) as info:
        main(["render", "--demo", "--methd", "auto"])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert err.startswith("usage: manylights render")
    assert "unrecognized arguments: --methd (did you mean --method?)" in err


def test_plain_text_strips_roles_and_literals():
    doc = "Runs :func:`~manylights.methods.names` and ``x``; see :mod:`.report`::\n\n  a"
    assert plain_text(doc) == "Runs manylights.methods.names and x; see .report:\n\n  a"


TERMINATE_DURING_WRITE = """
import os, signal, sys
import manylights.io.image as image
from manylights.cli import main
real = image.write_oiio
def write_then_terminated(tmp, *args):
    real(tmp, *args)
    print("TMP", os.path.basename(tmp), flush=True)
    os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` would, mid-write
image.write_oiio = write_then_terminated
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_during_render_leaves_no_temporary_file(tmp_path):
    out = tmp_path / "out"
    argv = ["--demo", "--lights", "4", "--resolution", "16x12", "--supersample", "1"]
    proc = subprocess.run(
        [sys.executable, "-c", TERMINATE_DURING_WRITE, "render", *argv, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert proc.returncode == 128 + 15, proc.stderr
    assert "TMP .demo.png." in proc.stdout and "terminated" in proc.stderr
    assert os.listdir(out) == []  # the temporary was removed; no half-written demo.png
