"""Batch relighting and frame sequences, in-process or on a Dask cluster; resumable.

* :func:`relight` — every G-buffer EXR under every light set.
* :func:`render_frames` — frames of a scene file's ``[animation]`` (see
  :mod:`manylights.batch.animation`).

Each task is pure: its inputs → one output file, renamed into place whole, with a manifest
entry beside it (:mod:`manylights.batch.manifest`). A rerun skips outputs whose entry still
matches; a changed input or option re-renders only the outputs it affects. ``client=None``
runs in this process without Dask; ``client=distributed.Client(...)`` runs on a cluster
(install the ``[distributed]`` extra). See :mod:`manylights.batch.runner` for retries,
lost workers and Ctrl-C.
"""

from __future__ import annotations

from .frames import render_frames
from .relighting import relight
from .runner import BatchInterrupted, BatchSummary, Failure

__all__ = ["BatchInterrupted", "BatchSummary", "Failure", "relight", "render_frames"]
