"""The stability suite: where each method stops being right (issue 6).

* :mod:`.cases` — the degenerate-but-valid inputs, as data (:data:`~.cases.CASES`);
* :mod:`.run` — every case against every method variant, with verdicts;
* :mod:`.refusals` — which method refuses which input, and why (the accepted refusals);
* :mod:`.summation` — float32 error against light count (naive, compensated, float64);
* :mod:`.report` — the Markdown/JSON table and the chart, written atomically;
* :mod:`.cli` — ``manylights stability``.
"""

from __future__ import annotations

from .cases import CASES
from .run import TOLERANCE, run_suite, variants

__all__ = ["CASES", "TOLERANCE", "run_suite", "variants"]
