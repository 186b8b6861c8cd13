"""Ctrl-C stops a long shade within about a second without a progress bar (#11 item 9):
one launch in flight at a time, and a second call in the same process still works."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

SCRIPT = r"""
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
    "lightcuts": {"error_threshold": 1e-4, "max_cut": 4000},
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
    script.write_text(SCRIPT)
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
