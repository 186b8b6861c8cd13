"""Ctrl-C during kernel launches, in ``render`` and ``bench`` (issue 15, issue 11 item 9).

A real SIGINT to a real process: ``manylights render`` of work that would take minutes
(the demo at 640x360 with 2e6 lights: ~3e11 pixel-lights, ~4-5 min here) must stop and
exit cleanly — status 130, "interrupted", no output file — within a generous bound. The
bound is a liveness check (it stops at all, long before the work could finish), not a
speed target. Without a progress bar it stops too (issue 11 item 9: once a strict xfail,
while all of a tile's launches were queued; it passes at this stop, which change made it
pass is not traced, and it stays a slow test). In-process
``ml.shade`` without a bar (one launch in flight at a time) stops within about a second,
and a second call in the same process still works.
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


# ------------------------------------------------------------------ ml.shade without a bar

#: A long in-process shade (``argv``: method, light count), then a second small call.
SHADE_SCRIPT = r"""
import sys, time
import numpy as np, manylights as ml

method, n = sys.argv[1], int(sys.argv[2])
rng = np.random.default_rng(0)
h, w = 256, 256
pos = np.c_[rng.uniform(-1, 1, (h * w, 2)), np.zeros(h * w)].reshape(h, w, 3)
gb = ml.GBuffer(pos, np.tile([0.0, 0, 1], (h, w, 1)), np.zeros((h, w), int), (0, 0, 3))
mats = ml.Materials([[0] * 3], [[0.7] * 3], [[0.2] * 3], [10])
lp = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(0.3, 2, n), np.ones(n)]
lights = ml.Lights(lp, rng.uniform(0, 1, (n, 3)), attenuation="inverse_square")
opts = {
    "lightcuts": {"error_threshold": 1e-4, "max_cut": 4000, "cut_block": 1},  # per tile: long
    "stochastic": {"samples": 4096},
    "tiled": {"epsilon": 1e-9},
}.get(method, {})
small = ml.GBuffer(pos[:2, :2], gb.normal[:2, :2], gb.material_id[:2, :2], gb.eye)
ml.shade(small, lights, mats, method=method, progress=False, **opts)  # build the kernels
print("shading", flush=True)
t0 = time.perf_counter()
try:
    ml.shade(gb, lights, mats, method=method, progress=False, **opts)
    print("finished", time.perf_counter() - t0, flush=True)
except KeyboardInterrupt:
    print("interrupted", time.perf_counter() - t0, flush=True)
again = ml.shade(small, lights, mats, method=method, progress=False, **opts)
print("second call ok", bool(np.isfinite(again).all()), flush=True)
"""


@pytest.mark.parametrize(
    "method",
    [
        "brute",
        *(pytest.param(m, marks=pytest.mark.slow) for m in ("lightcuts", "stochastic", "tiled")),
    ],
)
def test_sigint_stops_a_long_shade_without_a_bar(tmp_path, method):
    n = 200_000  # tens of seconds to minutes of work on 2 cores
    script = tmp_path / "long_shade.py"
    script.write_text(SHADE_SCRIPT)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, str(script), method, str(n)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("shading"):
                break
        assert lines and lines[-1].startswith("shading"), "".join(lines)
        time.sleep(2.0)  # well inside the long shade
        t_sig = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
        waited = time.perf_counter() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = "".join(lines) + out
    assert "interrupted" in text, text
    assert "second call ok True" in text, text
    stopped = float(text.split("interrupted", 1)[1].split()[0])
    # liveness bound on a shared 2-core box: the whole shade takes minutes; one launch
    # (~0.25 s of work) is in flight when the signal lands
    assert waited < 20, (waited, text)
    assert stopped < 25, (stopped, text)
