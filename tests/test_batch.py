"""manylights.batch on a real Dask LocalCluster (2 worker processes): bit-for-bit equal to the
in-process run, a killed worker loses nothing (also when it held a scattered input's only
copy: a one-worker cluster of its own), reruns render only what changed, a corrupt EXR fails
its own tasks only, Ctrl-C leaves no partial file. One cluster for the rest of the module."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from distributed import Client, LocalCluster

import manylights as ml
from batch_scenes import ORBIT, materials_toml, write_scene
from conftest import random_gbuffer, random_lights, random_materials
from manylights.batch import manifest, relight, render_frames, runner
from manylights.batch.cli import pocl_environment
from manylights.io.files import TMP_MARK

N_GBUFFERS = 4


def light_table(lights: ml.Lights) -> np.ndarray:
    return np.c_[lights.position, lights.color, lights.intensity]


@pytest.fixture(scope="module")
def client():
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=pocl_environment(2, None),
        ) as cluster,
        Client(cluster) as c,
    ):
        c.wait_for_workers(2)
        yield c


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """4 G-buffer EXRs (32x24, different seeds and eyes) and a materials TOML."""
    root = tmp_path_factory.mktemp("batch")
    rng = np.random.default_rng(2024)
    for i in range(N_GBUFFERS):
        random_gbuffer(rng, h=24, w=32).to_exr(root / "passes" / f"view{i}.exr")
    (root / "materials.toml").write_text(materials_toml(random_materials(rng)))
    return root


@pytest.fixture(scope="module")
def light_sets(data):
    """Two small light sets and two heavy ones (~0.1-0.5 s per task on one PoCL thread)."""
    rng = np.random.default_rng(7)
    out = {}
    for name, n in (("key", 300), ("fill", 200), ("heavyA", 150_000), ("heavyB", 150_000)):
        lights = random_lights(rng, n, attenuation="inverse_square")
        np.save(data / f"{name}.npy", light_table(lights))
        out[name] = data / f"{name}.npy"
    return out


def run(data, sets, out, **kw):
    return relight(
        str(data / "passes" / "*.exr"),
        sets,
        data / "materials.toml",
        out,
        attenuation="inverse_square",
        progress=False,
        **kw,
    )


def copy_inputs(data: Path, root: Path) -> Path:
    """The G-buffers and materials file copied under ``root``; returns the passes folder."""
    (root / "passes").mkdir()
    for p in [*(data / "passes").glob("*.exr"), data / "materials.toml"]:
        (root / p.relative_to(data)).write_bytes(p.read_bytes())
    return root / "passes"


def images(folder: Path) -> dict[str, np.ndarray]:
    return {p.name: ml.read_image(p) for p in sorted(folder.glob("*.exr"))}


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if TMP_MARK in p.name)


@pytest.fixture(scope="module")
def reference(data, light_sets, tmp_path_factory):
    """The in-process (client=None) outputs, small and heavy light sets."""
    out = tmp_path_factory.mktemp("reference")
    small = [light_sets["key"], light_sets["fill"]]
    heavy = [light_sets["heavyA"], light_sets["heavyB"]]
    s1, s2 = run(data, small, out / "small"), run(data, heavy, out / "heavy")
    assert len(s1.done) == len(s2.done) == 2 * N_GBUFFERS and not s1.failed + s2.failed
    return {"small": images(out / "small"), "heavy": images(out / "heavy"), "dir": out}


def test_cluster_outputs_equal_the_in_process_run_bit_for_bit(client, data, light_sets, reference):
    out = data / "cluster"
    summary = run(data, [light_sets["key"], light_sets["fill"]], out, client=client)
    assert sorted(summary.done) == sorted(reference["small"]) and not summary.failed
    got = images(out)
    for name, ref in reference["small"].items():
        assert got[name].dtype == ref.dtype and np.array_equal(got[name], ref), name
        cluster_entry = manifest.read_entry(out / name)
        local_entry = manifest.read_entry(reference["dir"] / "small" / name)
        assert cluster_entry["key"] == local_entry["key"]
        assert cluster_entry["worker"] != local_entry["worker"]  # really ran elsewhere
    fg = sum(int(ml.GBuffer.from_exr(p).foreground.sum()) for p in (data / "passes").glob("*.exr"))
    assert summary.pixel_lights == fg * (300 + 200)
    assert leftovers(out) == []


def test_rerun_after_deleting_two_outputs_renders_exactly_those(
    client, data, light_sets, reference
):
    out = data / "rerun"
    sets = [light_sets["key"], light_sets["fill"]]
    first = run(data, sets, out, client=client)
    assert len(first.done) == 2 * N_GBUFFERS
    again = run(data, sets, out, client=client)
    assert again.done == [] and len(again.skipped) == 2 * N_GBUFFERS
    gone = ["view1.key.exr", "view3.fill.exr"]
    (out / gone[0]).unlink()
    (out / gone[1]).unlink()
    (out / (gone[1] + ".json")).unlink()  # with or without its manifest entry
    third = run(data, sets, out, client=client)
    assert sorted(third.done) == sorted(gone) and len(third.skipped) == 2 * N_GBUFFERS - 2
    got = images(out)
    assert all(np.array_equal(got[n], reference["small"][n]) for n in gone)


def test_changed_input_or_option_rerenders_only_what_it_affects(data, light_sets, tmp_path):
    passes = copy_inputs(data, tmp_path)
    key = tmp_path / "key.npy"
    key.write_bytes(light_sets["key"].read_bytes())
    sets, out = [key, light_sets["fill"]], tmp_path / "out"
    assert len(run(tmp_path, sets, out).done) == 2 * N_GBUFFERS
    # Same bytes, new modification time: hashed again, still current.
    os.utime(passes / "view0.exr", ns=(0, 10**18))
    assert run(tmp_path, sets, out).done == []
    # A changed G-buffer re-renders its two outputs.
    random_gbuffer(np.random.default_rng(99), h=24, w=32).to_exr(passes / "view2.exr")
    assert sorted(run(tmp_path, sets, out).done) == ["view2.fill.exr", "view2.key.exr"]
    # A changed light set re-renders its outputs only.
    table = np.load(key)
    table[0, 4:7] *= 0.5
    np.save(key, table)
    assert sorted(run(tmp_path, sets, out).done) == [f"view{i}.key.exr" for i in range(4)]
    # A changed option re-renders everything; an explicit default changes nothing.
    assert run(tmp_path, sets, out, specular="blinn-phong", precision="float32").done == []
    assert len(run(tmp_path, sets, out, ambient_light=(0.1, 0.1, 0.1)).done) == 8


@pytest.mark.parametrize("where", ["cluster", "in-process"])
def test_corrupt_exr_fails_its_own_tasks_only(client, data, light_sets, reference, where, tmp_path):
    passes = copy_inputs(data, tmp_path)
    good = (passes / "view2.exr").read_bytes()
    (passes / "view2.exr").write_bytes(good[: len(good) // 3])  # truncated
    out = tmp_path / "out"
    summary = run(
        tmp_path,
        [light_sets["key"], light_sets["fill"]],
        out,
        client=client if where == "cluster" else None,
    )
    failed = {f.name: f for f in summary.failed}
    assert sorted(failed) == ["view2.fill.exr", "view2.key.exr"]
    for f in failed.values():
        assert f.attempts == 3 and f.inputs["gbuffer"]["path"] == str(passes / "view2.exr")
        assert "view2.exr" in f.error and "corrupt or truncated" in f.error
        assert f.name in summary.retried
    assert "FAILED: view2.key.exr (inputs: " in summary.report()
    got = images(out)
    assert sorted(got) == sorted(n for n in reference["small"] if not n.startswith("view2"))
    assert all(np.array_equal(got[n], reference["small"][n]) for n in got)


def executing_worker(client) -> tuple[str, list[str]] | None:
    """A worker address and the task keys it is executing now, if any is."""

    def executing(dask_worker=None):
        return [str(ts.key) for ts in dask_worker.state.executing]

    for addr, keys in client.run(executing).items():
        if keys:
            return addr, keys
    return None


def test_killed_worker_loses_nothing(client, data, light_sets, reference):
    out = data / "killed"
    result: dict = {}
    runner = threading.Thread(
        target=lambda: result.update(
            summary=run(data, [light_sets["heavyA"], light_sets["heavyB"]], out, client=client)
        )
    )
    pids = client.run(os.getpid)
    runner.start()
    deadline = time.monotonic() + 60
    victim = None
    while victim is None and time.monotonic() < deadline and runner.is_alive():
        victim = executing_worker(client)
        time.sleep(0.02)
    assert victim is not None, "no task was seen executing"
    addr, keys = victim
    os.kill(pids[addr], signal.SIGKILL)
    runner.join(timeout=120)
    assert not runner.is_alive()
    summary = result["summary"]
    assert not summary.failed and sorted(summary.done) == sorted(reference["heavy"])
    killed_task = keys[0].split("-")[1]
    assert killed_task in summary.retried
    got = images(out)
    assert all(np.array_equal(got[n], ref) for n, ref in reference["heavy"].items())
    assert leftovers(out) == []
    client.wait_for_workers(2, timeout=60)  # the nanny restarted the killed worker
    assert pids[addr] not in client.run(os.getpid).values()


def test_a_lost_scattered_input_is_scattered_again(data, light_sets, reference):
    """One worker: it holds the only copy of the scattered light sets, so killing it loses
    them and Dask cancels every task that needs them ("already forgotten"). The driver
    scatters them again and resubmits those tasks: nothing fails, the images are the
    in-process ones (a flaky failure of the two-worker test above when the killed worker
    held a light set's only copy)."""
    out = data / "lost_input"
    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                     dashboard_address=":0", env=pocl_environment(1, None)) as cluster,
        Client(cluster) as one,
    ):  # fmt: skip
        one.wait_for_workers(1)
        result: dict = {}
        sets = [light_sets["heavyA"], light_sets["heavyB"]]
        runner_thread = threading.Thread(
            target=lambda: result.update(summary=run(data, sets, out, client=one))
        )
        pid = next(iter(one.run(os.getpid).values()))
        runner_thread.start()
        deadline = time.monotonic() + 60
        while executing_worker(one) is None and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(pid, signal.SIGKILL)
        runner_thread.join(timeout=180)
        assert not runner_thread.is_alive()
    summary = result["summary"]
    assert not summary.failed, summary.failed
    assert sorted(summary.done) == sorted(reference["heavy"]) and summary.retried
    got = images(out)
    assert all(np.array_equal(got[n], ref) for n, ref in reference["heavy"].items())


def test_light_trees_are_built_once_per_worker_and_light_set(client, data, light_sets):
    out = data / "trees"
    summary = run(data, [light_sets["key"]], out, client=client, method="lightcuts")
    assert len(summary.done) == N_GBUFFERS and not summary.failed
    entries = summary.entries.values()
    workers = {e["worker"] for e in entries}
    built = [e for e in entries if not e["stats"]["tree_cached"]]
    assert len(built) == len(workers)  # one build per worker, every other task reused it
    assert {e["worker"] for e in built} == workers


@pytest.mark.parametrize("where", [["--workers", "2"], []], ids=["cluster", "in-process"])
def test_ctrl_c_cancels_cleanly(data, light_sets, reference, tmp_path, where):
    out = tmp_path / "out"
    cmd = [
        sys.executable, "-m", "manylights.cli", "relight", str(data / "passes" / "*.exr"),
        "--lights", str(light_sets["heavyA"]), "--lights", str(light_sets["heavyB"]),
        "--materials", str(data / "materials.toml"), "--attenuation", "inverse_square",
        "--out", str(out), "--no-progress", *where,
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        if list(out.glob("*.exr.json")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=90)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stdout + stderr
    assert leftovers(out) == []
    got = images(out)
    assert 1 <= len(got) < len(reference["heavy"])
    for name, image in got.items():  # whole (its manifest entry may not be written yet)
        assert np.array_equal(image, reference["heavy"][name])


def test_frames_on_the_cluster_equal_the_in_process_run(client, tmp_path):
    scene = write_scene(tmp_path / "scene", ORBIT, frames=3)  # frame 3's lights are missing
    local = render_frames(scene, None, tmp_path / "local", progress=False)
    remote = render_frames(scene, range(4), tmp_path / "remote", client=client, progress=False)
    for summary in (local, remote):
        assert sorted(summary.done) == [f"scene.{f:04d}.exr" for f in range(3)]
        assert [f.name for f in summary.failed] == ["scene.0003.exr"]
        assert "lights_0003.npy" in summary.failed[0].error
    a, b = images(tmp_path / "local"), images(tmp_path / "remote")
    assert sorted(a) == sorted(b) and all(np.array_equal(a[n], b[n]) for n in a)
    assert not np.array_equal(a["scene.0000.exr"], a["scene.0001.exr"])


def test_light_sets_fetched_from_peers_past_the_broadcast_limit(
    client, data, light_sets, reference, monkeypatch
):
    monkeypatch.setattr(runner, "BROADCAST_MAX_WORKERS", 1)  # 2 workers: no broadcast
    out = data / "peers"
    summary = run(data, [light_sets["key"], light_sets["fill"]], out, client=client)
    assert sorted(summary.done) == sorted(reference["small"])
    got = images(out)
    assert all(np.array_equal(got[n], ref) for n, ref in reference["small"].items())
