"""The batch driver: skip current outputs, run the rest in-process or on Dask, summarize.

* ``client=None``: tasks run one after another in this process, each tried up to
  ``retries + 1`` times, under a tqdm bar.
* ``client=distributed.Client``: the light sets and materials are scattered to every worker
  once (``broadcast=True``; past :data:`BROADCAST_MAX_WORKERS` workers, to one and fetched
  from peers once per worker); each task is submitted with ``retries=`` (Dask re-runs a task
  that raised) and the scheduler re-runs a task whose worker died; a task Dask cancels
  because the dead worker held the only copy of a scattered input gets that input scattered
  again and is resubmitted (up to ``retries`` times). Results are collected as
  they arrive (``as_completed``) and released at once, so a worker lost later never makes
  Dask recompute finished work. The tqdm bar counts finished tasks; Dask's dashboard
  (``client.dashboard_link``) shows the cluster's own live view.

Ctrl-C cancels what has not run, removes the temporary files of this batch's outputs and
re-raises ``KeyboardInterrupt``; outputs are renamed into place whole, so none is partial.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import manifest

#: Up to this many workers, the light sets and materials go to every worker at the start
#: (``scatter(broadcast=True)``: the client uploads one copy per worker). Past it they go to
#: one worker each and the others fetch a set from a peer the first time they need it, so the
#: client's uplink does not carry N copies.
BROADCAST_MAX_WORKERS = 32


@dataclass
class Task:
    """One output: its file, manifest key, the task function and its arguments."""

    name: str
    output: Path
    key: str
    fn: Callable
    spec: dict
    lights: str | None  # key of the light set in ``shared``; None: the task reads its own
    materials: str


@dataclass
class Failure:
    """A task that failed every attempt (or could not be planned)."""

    name: str
    inputs: dict
    error: str
    attempts: int | None = None

    def describe(self) -> str:
        paths = ", ".join(
            str(v.get("path") or v.get("name") or v.get("hash", "?"))
            for v in self.inputs.values()
            if isinstance(v, dict)
        )
        tries = f" after {self.attempts} attempts" if self.attempts else ""
        return f"{self.name} (inputs: {paths}){tries}: {self.error}"


@dataclass
class BatchSummary:
    """What a batch did. ``retried`` counts tasks that needed more than one attempt."""

    total: int
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    retried: list[str] = field(default_factory=list)
    failed: list[Failure] = field(default_factory=list)
    wall_s: float = 0.0
    pixel_lights: int = 0
    task_s: float = 0.0
    interrupted: bool = False
    entries: dict[str, dict] = field(default_factory=dict)
    outputs: list[Path] = field(default_factory=list)

    @property
    def rate(self) -> float:
        """Pixel-lights shaded per second of wall time (0 when nothing ran)."""
        return self.pixel_lights / self.wall_s if self.wall_s > 0 else 0.0

    def report(self) -> str:
        lines = [
            f"{self.total} tasks: {len(self.done)} done, {len(self.skipped)} skipped "
            f"(up to date), {len(self.retried)} retried, {len(self.failed)} failed"
            + (" — interrupted" if self.interrupted else ""),
            f"wall {self.wall_s:.2f} s, {self.pixel_lights:,} pixel-lights, "
            f"{self.rate / 1e6:,.1f} M pixel-lights/s",
        ]
        lines += [f"  retried: {name}" for name in self.retried]
        lines += [f"  FAILED: {f.describe()}" for f in self.failed]
        return "\n".join(lines)


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch; ``summary`` says what was finished before it."""

    def __init__(self, summary: BatchSummary) -> None:
        super().__init__("batch interrupted")
        self.summary = summary


def _bar(total: int, progress: bool | None, desc: str):
    from tqdm import tqdm

    if progress is None:
        progress = sys.stderr.isatty()
    return tqdm(total=total, unit="task", desc=desc, disable=not progress, file=sys.stderr)


def _fail(summary: BatchSummary, failure: Failure, bar) -> None:
    summary.failed.append(failure)
    if not bar.disable:
        bar.write(f"FAILED: {failure.describe()}", file=sys.stderr)


def _record(summary: BatchSummary, task: Task, entry: dict) -> None:
    summary.done.append(task.name)
    summary.entries[task.name] = entry
    summary.pixel_lights += int(entry["pixel_lights"])
    summary.task_s += sum(v for k, v in entry["timings"].items() if k.endswith("_s"))


def run_in_process(tasks: list[Task], shared: dict, summary: BatchSummary, *, retries, bar):
    for task in tasks:
        errors = []
        for _ in range(retries + 1):
            try:
                entry = task.fn(task.spec, shared.get(task.lights), shared[task.materials])
            except Exception as exc:  # noqa: BLE001 - reported with the task's inputs
                errors.append(f"{type(exc).__name__}: {exc}")
                continue
            _record(summary, task, entry)
            break
        if len(errors) > 0:
            summary.retried.append(task.name)
        if len(errors) == retries + 1:
            _fail(summary, Failure(task.name, task.spec["inputs"], errors[-1], len(errors)), bar)
        bar.update(1)


def _attempts_on_scheduler(client, keys: list[str], retries: int) -> dict[str, int]:
    """Attempts per task key, from the scheduler's records (empty if it refuses to say)."""

    def attempts(keys, retries, dask_scheduler=None):  # pickled by value: runs anywhere
        out = {}
        for k in keys:
            ts = dask_scheduler.tasks.get(k)
            if ts is not None:
                out[k] = 1 + (retries - ts.retries) + ts.suspicious
        return out

    try:
        return client.run_on_scheduler(attempts, keys, retries)
    except Exception:  # noqa: BLE001 - e.g. a scheduler that forbids run_on_scheduler
        return {}


def run_on_client(client, tasks: list[Task], shared: dict, summary: BatchSummary, *, retries, bar):
    from distributed import as_completed

    names = sorted({t.lights for t in tasks if t.lights} | {t.materials for t in tasks})
    broadcast = len(client.nthreads()) <= BROADCAST_MAX_WORKERS
    data = client.scatter([shared[n] for n in names], broadcast=broadcast)
    scattered = dict(zip(names, data, strict=True))
    by_key: dict[str, Task] = {}
    resubmitted: dict[str, int] = {}
    generation = dict.fromkeys(names, 0)  # (times each shared input was scattered again)
    inputs_of: dict[str, dict[str, int]] = {}  # task name -> its inputs' generations
    futures = []

    def submit(task: Task):
        again = resubmitted.get(task.name, 0)
        key = f"manylights-{task.name}-{task.key[:16]}" + (f"-again{again}" if again else "")
        by_key[key] = task
        inputs_of[task.name] = {n: generation[n] for n in (task.lights, task.materials) if n}
        args = (task.spec, scattered.get(task.lights), scattered[task.materials])
        future = client.submit(task.fn, *args, key=key, retries=retries, pure=True)
        futures.append(future)
        return future

    try:
        for task in tasks:
            submit(task)
        completed = as_completed(futures, with_results=True, raise_errors=False)
        for batch in completed.batches():
            attempts = _attempts_on_scheduler(client, [f.key for f, _ in batch], retries)
            for future, result in batch:
                task = by_key[future.key]
                n = attempts.get(future.key)
                if future.status == "cancelled" and resubmitted.get(task.name, 0) < retries:
                    # (not by us: a killed worker held the only copy of a scattered input,
                    # and Dask forgets the tasks that need it; scatter it again, run again)
                    stale = [i for i, g in inputs_of[task.name].items() if g == generation[i]]
                    for name in stale:
                        generation[name] += 1
                    _scatter_again(client, scattered, shared, stale, generation, broadcast)
                    resubmitted[task.name] = resubmitted.get(task.name, 0) + 1
                    completed.add(submit(task))
                    summary.retried.append(task.name)
                    future.release()
                    continue
                if future.status == "finished":
                    _record(summary, task, result)
                else:
                    error = f"{type(result).__name__}: {result}"
                    _fail(summary, Failure(task.name, task.spec["inputs"], error, n), bar)
                if (n is not None and n > 1) and task.name not in summary.retried:
                    summary.retried.append(task.name)
                future.release()
                bar.update(1)
    except BaseException:
        client.cancel([f for f in futures if not f.done()], force=True)
        raise
    finally:
        client.cancel(list(scattered.values()))


def _scatter_again(client, scattered: dict, shared: dict, names, generation, broadcast) -> None:
    """Scatter the shared inputs ``names`` again (those a cancelled task had: the scheduler
    may not have marked them lost yet) under keys of their new ``generation``, replacing
    their futures in ``scattered``."""
    if names:
        keys = {f"manylights-input-{generation[n]}-{n}": n for n in names}
        again = client.scatter({k: shared[n] for k, n in keys.items()}, broadcast=broadcast)
        scattered.update({n: again[k] for k, n in keys.items()})


def run_tasks(
    tasks: list[Task],
    shared: dict,
    *,
    client=None,
    retries: int = 2,
    progress: bool | None = None,
    desc: str = "batch",
    failures: list[Failure] | None = None,
) -> BatchSummary:
    """Run the tasks whose output is not current; return the :class:`BatchSummary`."""
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    summary = BatchSummary(
        total=len(tasks) + len(failures or []),
        failed=list(failures or []),
        outputs=[t.output for t in tasks],
    )
    pending = []
    for task in tasks:
        if manifest.is_current(task.output, task.key):
            summary.skipped.append(task.name)
        else:
            pending.append(task)
    manifest.remove_temporaries(summary.outputs)
    t0 = time.perf_counter()
    bar = _bar(len(pending), progress if pending else False, desc)
    try:
        if pending and client is None:
            run_in_process(pending, shared, summary, retries=retries, bar=bar)
        elif pending:
            if not bar.disable and "dashboard" in client.scheduler_info().get("services", {}):
                bar.write(f"Dask dashboard: {client.dashboard_link}")
            run_on_client(client, pending, shared, summary, retries=retries, bar=bar)
    except KeyboardInterrupt as exc:
        summary.interrupted = True
        raise BatchInterrupted(summary) from exc
    finally:
        bar.close()
        summary.wall_s = time.perf_counter() - t0
        manifest.remove_temporaries(summary.outputs)
    return summary
