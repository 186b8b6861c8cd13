"""Ctrl-C during kernel launches, in ``render`` and ``bench`` (issue 15, issue 11 item 9).

A real SIGINT to a real process: ``manylights render`` of work that would take minutes
(the demo at 640x360 with 2e6 lights: ~3e11 pixel-lights, ~4-5 min here) must stop and
exit cleanly — status 130, "interrupted", no output file — within a generous bound. The
bound is a liveness check (it stops at all, long before the work could finish), not a
speed target. Without a progress bar all of a tile's launches are queued and Ctrl-C waits
for them (issue 11 item 9): a slow, strict xfail until that is fixed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

#: Seconds a process may take to stop after SIGINT (the work takes minutes).
STOP_WITHIN = 30.0
BIG_RENDER = ["render", "--demo", "--lights", "2000000", "--resolution", "640x360"]


class Process:
    """A ``manylights`` subprocess whose output is collected as it comes."""

    def __init__(self, args, cwd):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "manylights.cli", *args],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self.out, self.err = bytearray(), bytearray()
        self.readers = [
            threading.Thread(target=self._read, args=(s, b), daemon=True)
            for s, b in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))
        ]
        for r in self.readers:
            r.start()

    @staticmethod
    def _read(stream, buf):
        for chunk in iter(lambda: stream.read1(4096), b""):
            buf.extend(chunk)

    def wait_for(self, condition, timeout: float) -> None:
        t0 = time.monotonic()
        while not condition():
            if self.proc.poll() is not None:
                raise AssertionError(f"exited early ({self.proc.returncode}): {self.text()}")
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"not seen within {timeout} s: {self.text()}")
            time.sleep(0.05)

    def interrupt_and_wait(self) -> tuple[int | None, float]:
        """Send SIGINT; ``(exit status or None if still running, seconds to stop)``."""
        t0 = time.monotonic()
        self.proc.send_signal(signal.SIGINT)
        try:
            rc = self.proc.wait(STOP_WITHIN)
        except subprocess.TimeoutExpired:
            rc = None
        return rc, time.monotonic() - t0

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for r in self.readers:
            r.join(5)
        self.proc.stdout.close()
        self.proc.stderr.close()

    def text(self) -> str:
        return (self.out + self.err).decode(errors="replace")[-2000:]


@pytest.fixture
def process(tmp_path):
    started = []

    def start(args):
        p = Process(args, tmp_path)
        started.append(p)
        return p

    yield start
    for p in started:
        p.kill()


def test_ctrl_c_stops_render_during_kernel_launches(process, tmp_path):
    out = tmp_path / "out"
    p = process([*BIG_RENDER, "--progress", "--out", str(out)])
    # the bar is drawn before the first launch and updated after each one
    p.wait_for(lambda: b"px" in p.err and b"shade" in p.err, timeout=240)
    time.sleep(1.0)  # well inside the launches
    rc, _ = p.interrupt_and_wait()
    assert rc == 130, p.text()
    assert b"interrupted" in p.err
    assert not out.exists() or os.listdir(out) == []  # no image, no temporary file


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 11 item 9: without a progress bar one blocking finish() waits for all "
    "of a tile's queued launches before Ctrl-C is seen",
)
def test_ctrl_c_stops_render_without_a_progress_bar(process, tmp_path):
    out = tmp_path / "out"
    p = process([*BIG_RENDER, "--no-progress", "--out", str(out)])
    p.wait_for(lambda: b"scene:" in p.out, timeout=240)  # printed just before rasterizing
    time.sleep(8.0)  # rasterized, lights packed, launches queued
    rc, _ = p.interrupt_and_wait()
    assert rc == 130, p.text()


def test_ctrl_c_in_bench_keeps_a_valid_partial_result(process, tmp_path):
    """``bench``: status 130 and a results.json that says it is incomplete and validates."""
    from manylights.bench import schema

    out = tmp_path / "bench"
    p = process(["bench", "--quick", "--no-progress", "--no-charts", "--out", str(out)])
    p.wait_for(lambda: (out / "results.json").exists(), timeout=240)  # first checkpoint
    rc, _ = p.interrupt_and_wait()
    assert rc == 130, p.text()
    assert b"interrupted" in p.err
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is False and schema.validate(doc) == []
    assert [f for f in os.listdir(out) if f.startswith(".")] == []  # no temporary file left
