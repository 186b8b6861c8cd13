"""The progress bar of long shading work (tqdm on stderr)."""

from __future__ import annotations

import sys


def progress_bar(progress: bool | None, total: int, *, long: bool, unit: str, desc: str):
    """A tqdm bar of ``total`` units when asked, else None.

    ``progress=None`` shows one only for ``long`` work on a terminal.
    """
    if progress is None:
        progress = long and sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, unit_scale=True, desc=desc)
